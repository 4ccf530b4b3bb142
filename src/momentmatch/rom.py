"""The reduced model (8) built from an estimated moment."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.linalg import expm

from . import persist
from ._checks import as_float_array, as_rng, positive_float, strictly_increasing
from .delta import ConstantDelta, as_delta
from .errors import DivergenceError, SimulationError, ValidationError
from .estimators import MomentEstimator
from .simulation import DEFAULT_ATOL, DEFAULT_RTOL, check_solver_method, integrate, integrate_on_grid
from .systems import SignalGenerator, linear_parts

#: Default bound on |xi|, relative to max(1, |omega0|), beyond which a reduced model
#: counts as divergent.
DEFAULT_BOUND = 1e6


@dataclass(frozen=True, eq=False)
class ReducedTrajectory:
    """Samples of a simulated reduced model: ``t (n,)``, ``xi (n, d)``, ``u (n, m)``, ``y (n, d_y)``.

    Examples
    --------
    >>> import numpy as np
    >>> import momentmatch as mm
    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    >>> gen = mm.SignalGenerator(lambda w: S @ w, lambda w: w[:1], [1.0, 0.0])
    >>> plant = mm.NonlinearSystem(lambda x, u: -x - x**3 + u, lambda x, u: x, 1)
    >>> data = mm.collect_data(plant, gen, (20.0, 40.0), 200, noise_variance=1e-6, rng=0)
    >>> rom = mm.ReducedModel(gen, mm.PolynomialMoment().fit(data), mm.design_delta(gen))
    >>> t = np.linspace(0.0, 10.0, 101)
    >>> traj = rom.simulate(t, np.cos(t), xi0=[1.0, 0.0])     # driven by u = l(w(t)) = cos(t)
    >>> traj.xi.shape, traj.u.shape, traj.y.shape
    ((101, 2), (101, 1), (101, 1))
    """

    t: np.ndarray
    xi: np.ndarray
    u: np.ndarray
    y: np.ndarray


@dataclass(frozen=True)
class Attractivity:
    """Outcome of :meth:`ReducedModel.attractivity`; true when the manifold ``xi = w`` attracts.

    Examples
    --------
    >>> import numpy as np
    >>> import momentmatch as mm
    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    >>> gen = mm.SignalGenerator(lambda w: S @ w, lambda w: w[:1], [1.0, 0.0])
    >>> plant = mm.NonlinearSystem(lambda x, u: -x - x**3 + u, lambda x, u: x, 1)
    >>> data = mm.collect_data(plant, gen, (20.0, 40.0), 200, noise_variance=1e-6, rng=0)
    >>> rom = mm.ReducedModel(gen, mm.PolynomialMoment().fit(data), mm.design_delta(gen))
    >>> result = rom.attractivity(t_end=50.0)
    >>> bool(result), result.diverged_at
    (True, None)
    >>> bool(result.final_error <= 0.1 * result.initial_error)
    True
    """

    attractive: bool
    initial_error: float
    final_error: float
    t_end: float
    diverged_at: Optional[float] = None

    def __bool__(self) -> bool:
        return self.attractive


#: How :meth:`ReducedModel.simulate` interpolates a sampled input: held linear between
#: samples (the default, as python-control and scipy's ``lsim`` do), or a cubic spline.
INTERPOLATIONS = ("linear", "cubic")


class SampledInput:
    """A sampled input ``u(t)`` as piecewise polynomials, for ``solve_ivp``: a callable ``u``.

    ``"cubic"``: scipy's not-a-knot cubic spline, twice continuously
    differentiable, so the solver's steps are not cut at every sample;
    :meth:`ReducedModel.simulate` uses it with ``interpolation="cubic"``.
    ``"linear"``: straight lines between the samples. The solver asks for ``u``
    at times that mostly move forward a little, so a cursor on the last interval
    finds the next in a step or two: constant time per call.
    """

    def __init__(self, t: np.ndarray, samples: np.ndarray, kind: str = "cubic"):
        self.samples = samples
        if kind == "cubic" and t.size >= 3:
            self.coefficients = CubicSpline(t, samples, axis=0).c  # (4, n - 1, m), highest power first
        else:
            self.coefficients = np.stack((np.diff(samples, axis=0) / np.diff(t)[:, None], samples[:-1]))
        self._times = t.tolist()  # Python floats: comparisons without numpy's per-call cost
        self._cursor = 0

    def __call__(self, tau: float) -> np.ndarray:
        times, i = self._times, self._cursor
        last = len(times) - 2
        while i > 0 and tau < times[i]:
            i -= 1
        while i < last and tau > times[i + 1]:
            i += 1
        self._cursor = i
        x = tau - times[i]
        out = self.coefficients[0, i]
        for c in self.coefficients[1:, i]:
            out = out * x + c
        return out


#: Matrix exponentials computed in one batch, so that a long log's temporaries stay small.
_EXPM_BATCH = 4096


def first_order_hold(A: np.ndarray, B: np.ndarray, t: np.ndarray, u: np.ndarray, x0: np.ndarray) -> np.ndarray:
    """``x`` at ``t`` of ``x' = A x + B u`` with ``u`` linear between its samples: exact, up to rounding.

    Over a step ``h`` from ``t_k``, ``u = u_k + s_k (tau - t_k)``; with ``u' = s`` and
    ``s' = 0`` appended to the state, the step is one matrix exponential, whose
    first block row is ``[Phi, Gamma_0, Gamma_1]``: ``x_{k+1} = Phi x_k + Gamma_0
    u_k + Gamma_1 s_k``, the first-order hold of ``scipy.signal.lsim``, here on an
    uneven grid (one exponential per distinct step, in batches).
    """
    d, m = B.shape
    h = np.diff(t)
    augmented = np.zeros((d + 2 * m, d + 2 * m))
    augmented[:d, :d], augmented[:d, d:d + m], augmented[d:d + m, d + m:] = A, B, np.eye(m)
    steps, which = np.unique(h, return_inverse=True)  # an even grid has a few distinct steps, not one per sample
    blocks = np.concatenate([expm(augmented[None] * steps[i:i + _EXPM_BATCH, None, None])[:, :d]
                             for i in range(0, steps.size, _EXPM_BATCH)])[which]
    transition, hold, ramp = blocks[:, :, :d], blocks[:, :, d:d + m], blocks[:, :, d + m:]
    drive = np.einsum("kij,kj->ki", hold, u[:-1]) + np.einsum("kij,kj->ki", ramp, np.diff(u, axis=0) / h[:, None])
    x = np.empty((t.size, d))
    x[0] = x0
    with np.errstate(over="ignore", invalid="ignore"):  # a diverging model: its norm is checked by the caller
        for k in range(t.size - 1):
            x[k + 1] = transition[k] @ x[k] + drive[k]
    return x


@persist.register
class ReducedModel:
    """Model (8): ``xi' = s(xi) - delta(xi) l(xi) + delta(xi) u``, ``y = W_hat(xi)``.

    Parameters
    ----------
    generator : SignalGenerator
        Supplies ``s`` and ``l``.
    moment : estimator or callable
        A fitted estimator (its ``predict``) or a function ``W_hat(omega) -> (n, d_y)``.
    delta : callable or array_like
        ``delta(xi)`` of shape ``(d_omega,)`` or ``(d_omega, n_inputs)``; a constant
        array is accepted too.

    Notes
    -----
    ``xi = w`` is invariant, so the steady-state output is ``W_hat(w(t))``
    (:meth:`steady_state_output`). Whether that manifold attracts depends on
    ``delta`` only (the state equation does not involve ``W_hat``); check it with
    :meth:`is_attractive`.

    Examples
    --------
    >>> import numpy as np
    >>> import momentmatch as mm
    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    >>> gen = mm.SignalGenerator(lambda w: S @ w, lambda w: w[:1], [1.0, 0.0])
    >>> plant = mm.NonlinearSystem(lambda x, u: -x - x**3 + u, lambda x, u: x, 1)
    >>> data = mm.collect_data(plant, gen, (20.0, 40.0), 200, noise_variance=1e-6, rng=0)
    >>> moment = mm.KernelMoment().fit(data)
    >>> rom = mm.ReducedModel(gen, moment, mm.design_delta(gen))
    >>> truth = mm.simulate(plant, gen, np.linspace(40.0, 50.0, 200))
    >>> y_hat = rom.steady_state_output(truth.omega)      # W_hat(w(t)), on the invariant manifold
    >>> bool(mm.fit_index(truth.y, y_hat) > 0.99)
    True
    >>> rom.is_attractive(t_end=50.0)
    True
    """

    def __init__(self, generator: SignalGenerator, moment, delta):
        if not isinstance(generator, SignalGenerator):
            raise ValidationError("generator", f"expected a SignalGenerator, got {type(generator).__name__}")
        if isinstance(moment, MomentEstimator):
            moment.check_fitted()
            if moment.d_omega_ != generator.d_omega:
                raise ValidationError(
                    "moment", f"fitted on data with d_omega = {moment.d_omega_}, but the generator has "
                    f"d_omega = {generator.d_omega}"
                )
        predict = getattr(moment, "predict", moment)
        if not callable(predict):
            raise ValidationError("moment", "expected a fitted estimator or a callable W_hat(omega)")
        delta_fn = as_delta(delta, generator)
        self.generator = generator
        self.moment = moment
        self.delta = delta_fn
        self._predict = predict
        # A constant gain, shaped once: the right-hand side is evaluated thousands of times.
        self._gain = delta_fn.value.reshape(generator.d_omega, -1) if isinstance(delta_fn, ConstantDelta) else None

    def steady_state_output(self, omega, *, return_std: bool = False):
        """``W_hat(w)``, shape ``(n, d_y)``: the output on the invariant manifold ``xi = w``.

        Parameters
        ----------
        omega : array_like, shape (n, d_omega) or (d_omega,)
        return_std : bool
            Also return the standard deviation of ``W_hat(w)`` as an estimate of the
            plant's steady-state output ``W(w)``, of the same shape
            (:meth:`MomentEstimator.predict`): the reduced model's output on its
            invariant manifold is ``W_hat``, so the band of the one is the band of
            the other. ``mean +- 1.96 std`` is the nominal 95% band.

        Raises
        ------
        ValidationError
            On ``return_std`` where the moment is a plain function, which has no
            standard deviation, or an estimator that cannot give one.

        Warns
        -----
        ExtrapolationWarning
            When the moment is an estimator and too many states lie far from its
            data (:meth:`MomentEstimator.coverage`).
        """
        if not return_std:
            return self._output(omega)
        if not isinstance(self.moment, MomentEstimator):
            raise ValidationError("return_std", f"the moment is a {type(self.moment).__name__}, which gives no "
                                  "standard deviation; pass a fitted estimator (PolynomialMoment, KernelMoment, "
                                  "NeuralMoment)")
        mean, std = self.moment.predict(omega, return_std=True)
        return mean.reshape(mean.shape[0], -1), std.reshape(std.shape[0], -1)

    def _output(self, omega) -> np.ndarray:
        if isinstance(self.moment, MomentEstimator):
            out = self.moment.predict(omega)  # checks omega, and warns at the user's line
        else:
            omega = as_float_array("omega", omega, (1, 2))
            out = np.asarray(self._predict(omega if omega.ndim == 2 else omega[None, :]), dtype=float)
        return out.reshape(out.shape[0], -1)

    def vector_field(self, xi: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Right-hand side of (8), for a state ``xi`` of shape ``(d_omega,)`` that a solver gives (not checked again)."""
        gain = self._gain if self._gain is not None else \
            np.asarray(self.delta(xi), dtype=float).reshape(self.generator.d_omega, -1)
        return self.generator.s(xi) + gain @ (np.atleast_1d(u) - np.atleast_1d(np.asarray(self.generator.l(xi),
                                                                                         dtype=float)))

    def _integrate(self, rhs, t_span, y0, t_eval, bound, n_xi, method, rtol, atol, offset=0):
        """:func:`~momentmatch.simulation.integrate` with ``|xi|`` bounded: a stop is a :class:`DivergenceError`."""
        try:
            return integrate(rhs, t_span, y0, t_eval, method=method, rtol=rtol, atol=atol, state_bound=bound,
                             bounded=slice(offset, offset + n_xi))
        except SimulationError as exc:
            raise DivergenceError(f"reduced model: {exc}", exc.t_reached) from None

    def _bound(self, bound: Optional[float]) -> float:
        return DEFAULT_BOUND * max(1.0, float(np.linalg.norm(self.generator.omega0))) if bound is None else float(bound)

    def simulate(
        self, t, u, xi0, *, method: str = "LSODA", rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL,
        bound: Optional[float] = None, interpolation: str = "linear",
    ) -> ReducedTrajectory:
        """Simulate (8) from ``xi(t[0]) = xi0``.

        Parameters
        ----------
        t : array_like, shape (n,)
            Strictly increasing sample times.
        u : callable or array_like
            ``u(t) -> (n_inputs,)``, or samples at ``t`` of shape ``(n,)`` or
            ``(n, n_inputs)``, interpolated in between (``interpolation``).
        xi0 : array_like, shape (d_omega,)
        method : str
            The :func:`scipy.integrate.solve_ivp` method for a callable ``u`` and
            for ``interpolation="cubic"``.
        rtol, atol : float
            Tolerances of every path.
        bound : float, optional
            Divergence threshold on ``|xi|``; default ``1e6 max(1, |omega0|)``.
        interpolation : {"linear", "cubic"}
            Of sampled ``u``. ``"linear"`` (default) holds ``u`` linear between
            samples, as python-control's ``input_output_response`` and scipy's
            ``lsim`` do; right for measured logs, noisy or unevenly sampled. The
            model is integrated on the sample grid, never across a sample: exactly
            (matrix exponentials of the first-order hold) when ``s`` and ``l`` are
            linear and ``delta`` constant, else by Dormand-Prince 5(4) with its
            error estimate (``simulation.integrate_on_grid``). ``"cubic"``: a
            not-a-knot spline through the samples, integrated by ``method``; for
            clean, evenly sampled logs of a smooth input, where it is more accurate
            between samples. Through noisy or irregular samples a spline
            oscillates (docs/design.md, "Sampled inputs").

        Raises
        ------
        DivergenceError
            When ``|xi|`` exceeds ``bound`` or turns non-finite.
        """
        check_solver_method(method)
        if not isinstance(interpolation, str) or interpolation not in INTERPOLATIONS:
            raise ValidationError("interpolation", f"expected one of {', '.join(INTERPOLATIONS)}, got {interpolation!r}")
        t = as_float_array("t", t, 1)
        if t.size < 2:
            raise ValidationError("t", "expected at least two sample times")
        strictly_increasing("t", t)
        d, m = self.generator.d_omega, self.generator.n_inputs
        xi0 = as_float_array("xi0", xi0, 1)
        if xi0.shape != (d,):
            raise ValidationError("xi0", f"expected shape ({d},), got {xi0.shape}")
        positive_float("rtol", rtol)
        positive_float("atol", atol)
        if callable(u):
            u_of_t: Callable[[float], np.ndarray] = u
        else:
            samples = as_float_array("u", u, (1, 2))
            if samples.shape not in ((t.size, m),) + (((t.size,),) if m == 1 else ()):
                raise ValidationError(
                    "u", f"expected a callable or samples of shape ({t.size}, {m}), got shape {samples.shape}"
                )
            samples = samples.reshape(t.size, m)
            if interpolation == "linear":
                xi = self._linear_hold(t, samples, xi0, rtol, atol, self._bound(bound))
                return ReducedTrajectory(t=t, xi=xi, u=samples, y=self._output(xi))
            u_of_t = SampledInput(t, samples, interpolation)
        sol = self._integrate(
            lambda tau, xi: self.vector_field(xi, u_of_t(tau)), (t[0], t[-1]), xi0, t,
            self._bound(bound), d, method, rtol, atol,
        )
        xi = sol.y.T
        inputs = u_of_t.samples if isinstance(u_of_t, SampledInput) else \
            np.array([np.atleast_1d(u_of_t(tau)) for tau in t]).reshape(t.size, m)
        return ReducedTrajectory(t=t, xi=xi, u=inputs, y=self._output(xi))

    def _linear_hold(self, t: np.ndarray, samples: np.ndarray, xi0: np.ndarray, rtol: float, atol: float,
                     bound: float) -> np.ndarray:
        """``xi`` at ``t`` of (8) driven by ``samples`` held linear in between, integrated on the sample grid."""
        d = self.generator.d_omega
        linear = linear_parts(self.generator) if isinstance(self.delta, ConstantDelta) else None
        if linear is not None:
            S, L = linear
            gain = self.delta.value.reshape(d, -1)
            xi = first_order_hold(S - gain @ L, gain, t, samples, xi0)
            norms = np.linalg.norm(xi, axis=1)
            beyond = np.flatnonzero(~(norms <= bound))  # NaN too
            if beyond.size:
                k = int(beyond[0])
                raise DivergenceError(f"reduced model: the state norm {norms[k]:.3g} passed the bound {bound:.3g} at "
                                      f"t={t[k]!r}", float(t[k]))
            return xi
        slopes = np.diff(samples, axis=0) / np.diff(t)[:, None]

        def field(k: int, tau: float, xi: np.ndarray) -> np.ndarray:
            return self.vector_field(xi, samples[k] + slopes[k] * (tau - t[k]))

        try:
            return integrate_on_grid(field, t, xi0, rtol=rtol, atol=atol, state_bound=bound)
        except SimulationError as exc:
            raise DivergenceError(f"reduced model: {exc}", exc.t_reached) from None

    def attractivity(
        self, t_end: float, *, perturbation: float = 1e-3, seed=0, contraction: float = 0.1,
        method: str = "LSODA", rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL, bound: Optional[float] = None,
    ) -> Attractivity:
        """Drive (8) by the generator from a perturbed ``xi0`` and measure ``|xi - w|``.

        ``xi0 = omega0 + perturbation * max(1, |omega0|) * d`` with ``d`` a random
        unit vector drawn from ``seed``. The manifold counts as attractive when
        ``|xi(t_end) - w(t_end)| <= contraction * |xi0 - omega0|`` without divergence
        (docs/design.md, "Attractivity rule").
        """
        t_end = positive_float("t_end", t_end)
        positive_float("perturbation", perturbation)
        check_solver_method(method)
        gen = self.generator
        d = gen.d_omega
        direction = as_rng("seed", seed).standard_normal(d)
        direction /= np.linalg.norm(direction)
        w0 = gen.omega0
        xi0 = w0 + perturbation * max(1.0, float(np.linalg.norm(w0))) * direction
        initial = float(np.linalg.norm(xi0 - w0))

        def rhs(_t, z):
            w, xi = z[:d], z[d:]
            return np.concatenate((gen.s(w), self.vector_field(xi, gen.input(w))))

        try:
            sol = self._integrate(
                rhs, (0.0, float(t_end)), np.concatenate((w0, xi0)), None, self._bound(bound), d,
                method, rtol, atol, offset=d,
            )
        except SimulationError as exc:
            return Attractivity(False, initial, float("inf"), float(t_end), diverged_at=exc.t_reached)
        final = float(np.linalg.norm(sol.y[d:, -1] - sol.y[:d, -1]))
        return Attractivity(final <= contraction * initial, initial, final, float(t_end))

    def is_attractive(self, t_end: float, **options) -> bool:
        """Whether ``xi`` returns to ``w`` from a perturbed start; see :meth:`attractivity`."""
        return bool(self.attractivity(t_end, **options))

    def to_state(self) -> dict:
        """The moment's state, the generator and ``delta``, for ``momentmatch.persist.save``."""
        if not isinstance(self.moment, MomentEstimator):
            raise ValidationError("moment", "only a reduced model of a fitted estimator can be saved, "
                                  f"not of a {type(self.moment).__name__}")
        delta = self.delta.value if isinstance(self.delta, ConstantDelta) else persist.ObjectSlot("delta", self.delta)
        return {"moment_class": type(self.moment).__name__, "moment": self.moment.to_state(),
                "generator": persist.ObjectSlot("generator", self.generator), "delta": delta}

    @classmethod
    def from_state(cls, state: dict) -> "ReducedModel":
        """The reduced model that :meth:`to_state` described."""
        moment = persist.class_named(state["moment_class"]).from_state(state["moment"])
        if moment.generator_ is None:
            moment.generator_ = state["generator"]
        return cls(state["generator"], moment, state["delta"])

    def save(self, path, references=None, overwrite=False):
        """Save to the folder ``path`` (JSON and ``.npz``, no pickle); read it with :func:`momentmatch.load`.

        A lambda ``delta`` or generator is recorded as one to pass again:
        ``load(path, generator=..., delta=...)``. A folder that holds files already
        is refused unless ``overwrite=True``, which replaces the model's own files
        only. See ``momentmatch.persist.save``.
        """
        return persist.save(self, path, references, overwrite=overwrite)

    def to_control(self, name: str = "reduced_model"):
        """The model (8) as a ``control.NonlinearIOSystem`` (``pip install 'momentmatch[control]'``).

        States ``xi``, input ``u`` and output ``y_hat = W_hat(xi)``; simulate it with
        ``control.input_output_response``. Its output is not checked for
        extrapolation: call :meth:`MomentEstimator.coverage` on the states.
        """
        if not isinstance(name, str) or not name:
            raise ValidationError("name", f"expected a non-empty string, got {name!r}")
        try:
            import control
        except ImportError as exc:
            raise ValidationError("to_control", "needs python-control: pip install 'momentmatch[control]'") from exc
        d, m = self.generator.d_omega, self.generator.n_inputs
        n_out = self._output(self.generator.omega0).shape[1]

        def update(_t, xi, u, _params):
            return self.vector_field(np.asarray(xi, dtype=float), np.asarray(u, dtype=float).reshape(m))

        def output(_t, xi, _u, _params):
            xi = np.asarray(xi, dtype=float).reshape(1, d)
            if isinstance(self.moment, MomentEstimator):
                return self.moment.predict(xi, check_extrapolation=False).reshape(n_out)
            return np.asarray(self._predict(xi), dtype=float).reshape(n_out)

        def names(base: str, n: int):
            return base if n == 1 else [f"{base}[{i}]" for i in range(n)]

        return control.NonlinearIOSystem(update, output, inputs=names("u", m), outputs=names("y_hat", n_out),
                                         states=[f"xi[{i}]" for i in range(d)], name=name)
