"""The gain ``delta`` of the reduced model (8), and its design for attractivity.

With ``u = l(omega(t))``, the error ``e = xi - omega`` of (8) obeys
``de/dt = s(xi) - s(omega) - delta(xi) (l(xi) - l(omega))``; linearized along the
generator's orbit, ``de/dt = (J_s(omega(t)) - delta(omega(t)) J_l(omega(t))) e``. On a
periodic orbit the manifold ``xi = omega`` is locally attractive if and only if the
monodromy matrix of that equation over one period has spectral radius below 1
(Floquet). :func:`floquet_radius` computes it; :func:`design_delta` chooses a
constant delta that brings it to a target within a bound on the gain. For a linear
generator (``s(w) = S w``, ``l(w) = L w``, several tones too) the error dynamics are
``S - delta L``, and the design is pole placement (docs/design.md, "Designing delta").
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np
from scipy.optimize import minimize

from ._checks import as_float_array, positive_float, positive_int
from .errors import ValidationError
from .simulation import integrate
from .systems import SignalGenerator, check_neutrally_stable, linear_parts

#: Default target of :func:`design_delta`: the error shrinks 100-fold per period of the orbit.
DEFAULT_RADIUS = 1e-2

#: Default bound on the gain's Frobenius norm: beyond it the reduced model only gets stiff
#: (docs/design.md, "Designing delta").
DEFAULT_MAX_GAIN = 10.0

#: Steps per period of the piecewise-constant (midpoint) product that gives the monodromy matrix.
STEPS_PER_PERIOD = 500

_JACOBIAN_STEP = 1e-6


class ConstantDelta:
    """A constant ``delta``: the same gain at every ``xi`` (saved as its value, not as code).

    Attributes
    ----------
    value : ndarray, shape (d_omega,) or (d_omega, n_inputs)
    floquet_radius : float or None
        Set by :func:`design_delta`: the spectral radius of the monodromy matrix of
        the linearized error dynamics over one period (below 1: attractive).

    Examples
    --------
    >>> import numpy as np
    >>> import momentmatch as mm
    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    >>> gen = mm.SignalGenerator(lambda w: S @ w, lambda w: w[:1], [1.0, 0.0])
    >>> plant = mm.NonlinearSystem(lambda x, u: -x - x**3 + u, lambda x, u: x, 1)
    >>> delta = mm.ConstantDelta([1.0, 0.0])
    >>> delta(np.array([0.3, -0.2]))        # the same gain at every xi
    array([1., 0.])
    >>> round(mm.floquet_radius(gen, delta), 4)
    0.0432
    """

    def __init__(self, value, floquet_radius: Optional[float] = None):
        self.value = as_float_array("delta", value, (1, 2))  # a copy: frozen below
        self.floquet_radius = floquet_radius
        self.value.setflags(write=False)

    def __call__(self, _xi: np.ndarray) -> np.ndarray:
        return self.value

    def __repr__(self) -> str:
        radius = "" if self.floquet_radius is None else f", floquet_radius={self.floquet_radius:.3g}"
        return f"ConstantDelta({self.value.tolist()}{radius})"


def as_delta(delta, generator: SignalGenerator) -> Callable[[np.ndarray], np.ndarray]:
    """``delta`` as a function of ``xi`` (a constant array becomes a :class:`ConstantDelta`), checked at omega0.

    Raises
    ------
    ValidationError
        If it is neither a callable nor an array of numbers, or its value at
        ``omega0`` is not finite of shape ``(d_omega,)`` or ``(d_omega, n_inputs)``.
    """
    delta_fn = delta if callable(delta) else ConstantDelta(delta)
    d, m = generator.d_omega, generator.n_inputs
    try:
        value = np.asarray(delta_fn(generator.omega0), dtype=float)
    except Exception as exc:  # a user callback: say which one failed
        raise ValidationError("delta", f"calling it at omega0 raised {type(exc).__name__}: {exc}") from exc
    shapes = ((d,), (d, m)) if m == 1 else ((d, m),)
    if value.shape not in shapes:
        expected = " or ".join(str(shape) for shape in shapes)
        raise ValidationError("delta", f"expected shape {expected} at omega0 (d_omega = {d}, n_inputs = {m}), got "
                              f"{value.shape}")
    if not np.all(np.isfinite(value)):
        raise ValidationError("delta", f"returned non-finite values {value} at omega0")
    return delta_fn


def _jacobian(func: Callable, w: np.ndarray, size: int) -> np.ndarray:
    """Central differences of a user function at ``w`` (no Jacobian is asked of the user)."""
    out = np.empty((size, w.size))
    for j in range(w.size):
        step = _JACOBIAN_STEP * max(1.0, abs(w[j]))
        up, down = w.copy(), w.copy()
        up[j] += step
        down[j] -= step
        out[:, j] = (np.atleast_1d(func(up)) - np.atleast_1d(func(down))) / (2.0 * step)
    return out


@dataclass(frozen=True)
class _Orbit:
    """The generator's periodic orbit on a midpoint grid, with the Jacobians of s and l there."""

    period: float
    h: float
    J_s: np.ndarray   # (steps, d, d)
    J_l: np.ndarray   # (steps, m, d)
    omega: np.ndarray  # (steps, d)


def _orbit(generator: SignalGenerator, steps: int = STEPS_PER_PERIOD) -> _Orbit:
    try:
        period = generator.period()
    except ValidationError as exc:
        raise ValidationError(
            "generator", f"its orbit from omega0 is not periodic ({exc}); the Floquet radius and design_delta need a "
            "periodic orbit (or a linear generator and a constant delta)"
        ) from None
    h = period / steps
    midpoints = (np.arange(steps) + 0.5) * h
    sol = integrate(lambda _t, w: generator.s(w), (0.0, period), generator.omega0, midpoints, method="DOP853",
                    rtol=1e-11, atol=1e-13)
    omega = sol.y.T
    check_neutrally_stable(generator, midpoints, omega)
    d, m = generator.d_omega, generator.n_inputs
    J_s = np.array([_jacobian(generator.s, w, d) for w in omega])
    J_l = np.array([_jacobian(generator.l, w, m) for w in omega])
    return _Orbit(period, h, J_s, J_l, omega)


def _expm_batch(X: np.ndarray) -> np.ndarray:
    """``expm`` of each matrix of a stack, by scaling and squaring a degree-8 Taylor sum.

    Written out because scipy's ``expm`` of a stack of small matrices costs far more
    than these batched products, and the search evaluates it thousands of times;
    scaled to a norm below 1/8, the truncation is below 1e-13 per step.
    """
    norm = float(np.max(np.abs(X).sum(axis=1)))  # the largest 1-norm in the stack
    squarings = max(0, math.ceil(math.log2(norm * 8.0))) if norm > 0 else 0
    X = X / 2.0**squarings
    eye = np.eye(X.shape[-1])
    out, term = eye + X, X
    for k in range(2, 9):
        term = term @ X / k
        out = out + term
    for _ in range(squarings):
        out = out @ out
    return out


def _monodromy(A: np.ndarray, h: float) -> np.ndarray:
    """``prod_k expm(A_k h)``, the later steps on the left, multiplied pairwise (log2(steps) batched products)."""
    factors = _expm_batch(A * h)
    while len(factors) > 1:
        if len(factors) % 2:
            factors = np.concatenate((factors, np.eye(A.shape[1])[None]))
        factors = factors[1::2] @ factors[0::2]
    return factors[0]


def _monodromy_of(orbit: _Orbit, gains: np.ndarray) -> np.ndarray:
    """The monodromy matrix with ``delta(omega(t)) = gains[k]`` (steps, d, m)."""
    return _monodromy(orbit.J_s - gains @ orbit.J_l, orbit.h)


def _radius(orbit: _Orbit, gains: np.ndarray) -> float:
    """Spectral radius of the monodromy matrix with ``delta(omega(t)) = gains[k]`` (steps, d, m)."""
    return float(np.max(np.abs(np.linalg.eigvals(_monodromy_of(orbit, gains)))))


def _gain_shape(value: np.ndarray, d: int, m: int) -> np.ndarray:
    return np.asarray(value, dtype=float).reshape(d, m)


def floquet_radius(generator: SignalGenerator, delta) -> float:
    """Spectral radius of the monodromy matrix of the reduced model's linearized error dynamics.

    Parameters
    ----------
    generator : SignalGenerator
        Its orbit from ``omega0`` must be periodic, unless the generator is linear
        and ``delta`` constant: then the radius is that of ``expm((S - delta L) T)``
        over the slowest tone's period ``T`` (the Floquet radius, for one tone).
    delta : callable or array_like
        ``delta(xi)`` of shape ``(d_omega,)`` or ``(d_omega, n_inputs)``, or a constant.

    Returns
    -------
    float
        Below 1: the manifold ``xi = omega`` of (8) attracts; above 1, it repels.

    Examples
    --------
    >>> import numpy as np
    >>> import momentmatch as mm
    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    >>> gen = mm.SignalGenerator(lambda w: S @ w, lambda w: w[:1], [1.0, 0.0])
    >>> plant = mm.NonlinearSystem(lambda x, u: -x - x**3 + u, lambda x, u: x, 1)
    >>> round(mm.floquet_radius(gen, [1.0, 0.0]), 4)     # e' = (S - delta L) e, Re(eig) = -1/2
    0.0432
    >>> mm.floquet_radius(gen, [-1.0, 0.0]) > 1           # the error grows: not attractive
    True
    """
    if not isinstance(generator, SignalGenerator):
        raise ValidationError("generator", f"expected a SignalGenerator, got {type(generator).__name__}")
    delta = as_delta(delta, generator)
    d, m = generator.d_omega, generator.n_inputs
    linear = linear_parts(generator)
    if linear is not None and isinstance(delta, ConstantDelta):
        S, L = linear
        return _linear_radius(S, L, _gain_shape(delta.value, d, m))
    orbit = _orbit(generator)
    gains = np.array([_gain_shape(delta(w), d, m) for w in orbit.omega])
    return _radius(orbit, gains)


def slowest_period(S: np.ndarray) -> float:
    """The period of a linear generator's slowest tone (1 where ``S`` has none)."""
    frequencies = np.abs(np.linalg.eigvals(S).imag)
    frequencies = frequencies[frequencies > 1e-12]
    return 2.0 * math.pi / frequencies.min() if frequencies.size else 1.0


def _linear_radius(S: np.ndarray, L: np.ndarray, gain: np.ndarray) -> float:
    """The error's contraction over the slowest tone's period: the spectral radius of ``expm((S - delta L) T)``.

    For one tone it is the Floquet radius of the orbit; for several, whose orbit may
    have no period, the same measure over the slowest tone's period.
    """
    return float(np.max(np.abs(np.exp(np.linalg.eigvals(S - gain @ L) * slowest_period(S)))))


def _check_observable(pairs: list[tuple[np.ndarray, np.ndarray]], h: float) -> None:
    """Raise unless the error is observable through l along the orbit: no delta can fix it otherwise."""
    d = pairs[0][0].shape[0]
    transition, gramian = np.eye(d), np.zeros((d, d))
    for J_s, J_l in pairs:
        transition = _expm_batch(J_s[None] * h)[0] @ transition
        row = J_l @ transition
        gramian += h * row.T @ row
    eig = np.linalg.eigvalsh(gramian)
    if eig[0] <= 1e-10 * max(eig[-1], np.finfo(float).tiny):
        raise ValidationError(
            "generator", "its state is not observable through l along the orbit (the observability Gramian is "
            "singular), so the error xi - omega of the reduced model (8) has directions no delta reaches"
        )


def design_delta(generator: SignalGenerator, *, radius: float = DEFAULT_RADIUS,
                 max_gain: float = DEFAULT_MAX_GAIN, seed: int = 0) -> ConstantDelta:
    """A constant delta that makes the reduced model (8) attractive along the generator's orbit.

    Parameters
    ----------
    generator : SignalGenerator
        A periodic orbit from ``omega0``, or a linear generator (any number of tones).
    radius : float
        The target Floquet radius (the error's contraction per period).
    max_gain : float
        Bound on the gain's Frobenius norm: an unbounded minimum only makes the
        reduced model stiff.
    seed : int
        Seed of the restarts of the search (nonlinear generators).

    Returns
    -------
    ConstantDelta
        With ``floquet_radius`` set: the target, or where the gain bound does not
        reach it, the least radius found within it. For a linear generator of one tone the
        eigenvalues of ``S - delta L`` are placed at ``-a (1 + k/10)``, ``k = 0..d-1``, with
        ``exp(-a T) = radius`` for the period ``T`` of the slowest tone; for several
        tones, at the eigenvalues of ``S`` shifted by ``-a``.

    Raises
    ------
    ValidationError
        For a nonlinear generator whose orbit is not periodic, a generator whose
        state is not observable through ``l``, or when no gain within ``max_gain``
        brings the radius below 1.

    Examples
    --------
    >>> import numpy as np
    >>> import momentmatch as mm
    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    >>> gen = mm.SignalGenerator(lambda w: S @ w, lambda w: w[:1], [1.0, 0.0])
    >>> plant = mm.NonlinearSystem(lambda x, u: -x - x**3 + u, lambda x, u: x, 1)
    >>> delta = mm.design_delta(gen)
    >>> delta.floquet_radius < 0.05
    True
    >>> bool(np.isclose(mm.floquet_radius(gen, delta), delta.floquet_radius))
    True
    """
    if not isinstance(generator, SignalGenerator):
        raise ValidationError("generator", f"expected a SignalGenerator, got {type(generator).__name__}")
    radius = positive_float("radius", radius)
    if radius >= 1.0:
        raise ValidationError("radius", f"expected a target below 1 (attractive), got {radius!r}")
    max_gain = positive_float("max_gain", max_gain)
    positive_int("seed", seed, minimum=0)
    d, m = generator.d_omega, generator.n_inputs
    linear = linear_parts(generator)
    if linear is not None:
        return _place(generator, *linear, radius, max_gain)
    orbit = _orbit(generator)
    _check_observable(list(zip(orbit.J_s, orbit.J_l)), orbit.h)
    target = math.log(radius)

    def objective(x: np.ndarray) -> float:
        gain = x.reshape(d, m)
        norm = float(np.linalg.norm(gain))
        monodromy = _monodromy_of(orbit, np.broadcast_to(gain, (len(orbit.omega), d, m)))
        log_radius = math.log(max(float(np.max(np.abs(np.linalg.eigvals(monodromy)))), 1e-300))
        # A small radius with a large norm (a non-normal monodromy) still lets the error grow for
        # periods before it shrinks: ask that one period shrink every error to the target too.
        log_norm = math.log(max(float(np.linalg.norm(monodromy, 2)), 1e-300))
        # Reach the target, then prefer the smaller gain; beyond max_gain, a wall.
        return (max(log_radius - target, 0.0) ** 2 + max(log_norm - target, 0.0) ** 2 + 1e-4 * norm**2
                + 1e3 * max(norm - max_gain, 0.0) ** 2)

    starts = [np.zeros(d * m)]
    mean_J_l = orbit.J_l.mean(axis=0)
    starts.append((np.linalg.pinv(mean_J_l) * min(1.0, max_gain)).reshape(-1))
    starts += list(np.random.default_rng(seed).standard_normal((4, d * m)) * min(1.0, max_gain))
    best = None
    for x0 in starts:
        result = minimize(objective, x0, method="Nelder-Mead", options={"xatol": 1e-4, "fatol": 1e-8,
                                                                       "maxiter": 400 * d * m})
        if best is None or result.fun < best.fun:
            best = result
    gain = best.x.reshape(d, m)
    if np.linalg.norm(gain) > max_gain:
        gain *= max_gain / np.linalg.norm(gain)
    achieved = _radius(orbit, np.broadcast_to(gain, (len(orbit.omega), d, m)))
    if achieved >= 1.0:
        raise ValidationError("max_gain", f"no delta with |delta| <= {max_gain:g} makes the reduced model attractive "
                              f"(best Floquet radius {achieved:.3g}); allow a larger gain")
    return ConstantDelta(gain[:, 0] if m == 1 else gain, floquet_radius=achieved)


def _place(generator: SignalGenerator, S: np.ndarray, L: np.ndarray, radius: float, max_gain: float) -> ConstantDelta:
    """Pole placement of ``S - delta L`` (the observer problem: place the poles of ``S^T - L^T delta^T``)."""
    d, m = generator.d_omega, generator.n_inputs
    observability = np.vstack([L @ np.linalg.matrix_power(S, k) for k in range(d)])
    if np.linalg.matrix_rank(observability) < d:
        raise ValidationError("generator", "its state is not observable through l (the pair (S, L) is not "
                              "observable), so the error xi - omega of the reduced model (8) has directions no "
                              "delta reaches")
    rate = -math.log(radius) / slowest_period(S)
    if d <= 2:
        poles = -rate * (1.0 + 0.1 * np.arange(d))
    else:
        # Several tones: real poles need a gain that grows fast with their number (442 for
        # five tones where this needs 90); shifting S's own eigenvalues keeps each tone's
        # frequency, so the gain stays moderate and the reduced model is no stiffer.
        poles = np.linalg.eigvals(S) - rate
    from scipy.signal import place_poles  # slow to import (scipy.stats with it): only a design needs it

    gain = place_poles(S.T, L.T, poles).gain_matrix.T  # S - gain L has the poles
    if np.linalg.norm(gain) > max_gain:
        raise ValidationError("max_gain", f"placing the poles of S - delta L at {poles.round(4).tolist()} needs "
                              f"|delta| = {np.linalg.norm(gain):.3g} > {max_gain:g}; allow a larger gain or a "
                              "larger radius")
    return ConstantDelta(gain[:, 0] if m == 1 else gain, floquet_radius=_linear_radius(S, L, gain))
