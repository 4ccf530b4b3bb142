"""The system (1) to be reduced and the signal generator (2) that drives it."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Optional

import numpy as np
from scipy import sparse
from scipy.integrate import solve_ivp

from ._checks import as_float_array, call_checked, one_line, positive_float, positive_int
from .errors import SimulationError, ValidationError
from .interrupts import raise_if_stopped

#: Largest magnitude accepted for f(0,0), h(0,0), s(0) and l(0); the origin must be
#: an equilibrium, so anything above rounding level is a modelling error.
ORIGIN_TOLERANCE = 1e-12

#: Random points at which from_control probes a python-control model for t and u dependence.
CONTROL_PROBES = 3

#: First horizon, in seconds, of the search for the generator's period (doubled until a return).
FIRST_PERIOD_HORIZON = 16.0

#: A generator's ``|w(t)|`` must stay within this factor of ``|w(0)|``, up and down: the
#: moment is defined on a neutrally stable orbit (the assumption of (2)). S2's
#: Lotka-Volterra orbit stays within 1.08 times its ``|w(0)|``.
NEUTRAL_FACTOR = 10.0

#: A linear generator's eigenvalues may lie this far off the imaginary axis, relative to
#: ``max(1, |S|)``: rounding. The eigenvalues of a Jordan block scatter by about
#: ``sqrt(eps |S|)``; S +- 0.05 I lies far beyond.
EIGENVALUE_TOLERANCE = 1e-6

Array = np.ndarray


def _check_vanishes(name: str, value: Array) -> None:
    if np.max(np.abs(value), initial=0.0) > ORIGIN_TOLERANCE:
        raise ValidationError(
            name, f"expected 0 at the origin (the origin must be an equilibrium), got {value}"
        )


def _check_jacobian(jac: Callable, x0: Array, u0: Array, n: int) -> None:
    """Call ``jac`` at the origin: a finite dense or ``scipy.sparse`` matrix of shape ``(n, n)``."""
    try:
        value = jac(x0, u0)
    except Exception as exc:  # a user callback: report which one failed and why
        raise ValidationError("jac", f"calling it at the origin raised {type(exc).__name__}: {one_line(exc)}") from exc
    if not sparse.issparse(value):
        call_checked("jac", lambda: value, (), (n, n))
        return
    if value.shape != (n, n):
        raise ValidationError("jac", f"expected a result of shape {(n, n)} at the origin, got a sparse matrix of "
                              f"shape {value.shape}")
    if not np.all(np.isfinite(value.data)):
        raise ValidationError("jac", "returned a sparse matrix with non-finite entries at the origin")


def _sparsity_pattern(pattern: Any, n: int) -> sparse.csc_matrix:
    """``jac_sparsity`` as a 0/1 CSC matrix of shape ``(n, n)``."""
    if sparse.issparse(pattern):
        if pattern.shape != (n, n):
            raise ValidationError("jac_sparsity", f"expected shape {(n, n)}, got a sparse matrix of shape {pattern.shape}")
        return (sparse.csc_matrix(pattern) != 0).astype(float)
    try:
        dense = np.asarray(pattern, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValidationError("jac_sparsity", f"expected an (n_states, n_states) pattern, got {type(pattern).__name__}"
                              ) from exc
    if dense.shape != (n, n):
        raise ValidationError("jac_sparsity", f"expected shape {(n, n)}, got shape {dense.shape}")
    return sparse.csc_matrix((dense != 0).astype(float))


@dataclass(frozen=True, eq=False)
class NonlinearSystem:
    """The nonlinear system (1): ``x' = f(x, u)``, ``y = h(x, u)``.

    Parameters
    ----------
    f : callable
        ``f(x, u) -> dx`` with ``x`` of shape ``(n_states,)`` and ``u`` of shape
        ``(n_inputs,)``; returns shape ``(n_states,)``. Must satisfy ``f(0, 0) = 0``.
    h : callable
        ``h(x, u) -> y`` of shape ``(n_outputs,)``. Must satisfy ``h(0, 0) = 0``.
    n_states, n_inputs, n_outputs : int
        Dimensions ``d_x``, ``d_u`` and ``d_y``.
    strictly_proper : bool
        True when ``h`` does not depend on ``u``; this selects ``q(w)`` in (10).
    jac : callable, optional
        ``jac(x, u) -> df/dx`` of shape ``(n_states, n_states)``: a numpy array,
        or a ``scipy.sparse`` matrix for a large plant. Used by the implicit
        solvers; stiff systems such as the RC ladder need it. A sparse one reaches
        BDF and Radau as it is, so their memory stays O(nnz); LSODA, which only
        takes dense Jacobians, gets it densified.
    jac_sparsity : array_like, optional
        The pattern of ``df/dx``, dense or ``scipy.sparse`` (nonzero where an entry may be nonzero), shape
        ``(n_states, n_states)``, for a plant without ``jac``: BDF and Radau then
        estimate the Jacobian by finite differences over groups of columns, as
        :func:`scipy.integrate.solve_ivp` documents. Ignored when ``jac`` is given.

    Raises
    ------
    ValidationError
        If a dimension is not a positive integer, a function returns the wrong
        shape, ``f(0,0)`` or ``h(0,0)`` is not zero, or ``strictly_proper`` is
        claimed while ``h`` depends on ``u`` at the origin.

    Examples
    --------
    >>> import numpy as np
    >>> import momentmatch as mm
    >>> plant = mm.NonlinearSystem(lambda x, u: -x - x**3 + u, lambda x, u: x, 1)
    >>> plant.n_states, plant.n_inputs, plant.n_outputs, plant.strictly_proper
    (1, 1, 1, True)
    >>> mm.NonlinearSystem(lambda x, u: 1.0 - x + u, lambda x, u: x, 1)     # f(0, 0) = 1
    Traceback (most recent call last):
        ...
    momentmatch.errors.ValidationError: f(0, 0): expected 0 at the origin (the origin must be an equilibrium), got [1.]
    """

    f: Callable[[Array, Array], Array]
    h: Callable[[Array, Array], Array]
    n_states: int
    n_inputs: int = 1
    n_outputs: int = 1
    strictly_proper: bool = True
    jac: Optional[Callable[[Array, Array], Array]] = None
    jac_sparsity: Optional[Any] = None

    def __post_init__(self) -> None:
        for field_name in ("n_states", "n_inputs", "n_outputs"):
            object.__setattr__(self, field_name, positive_int(field_name, getattr(self, field_name)))
        for field_name in ("f", "h"):
            if not callable(getattr(self, field_name)):
                raise ValidationError(field_name, f"expected a callable {field_name}(x, u)")
        if self.jac is not None and not callable(self.jac):
            raise ValidationError("jac", "expected a callable jac(x, u) -> df/dx, or None")
        x0, u0 = np.zeros(self.n_states), np.zeros(self.n_inputs)
        _check_vanishes("f(0, 0)", call_checked("f", self.f, (x0, u0), (self.n_states,)))
        h0 = call_checked("h", self.h, (x0, u0), (self.n_outputs,))
        _check_vanishes("h(0, 0)", h0)
        if self.jac is not None:
            _check_jacobian(self.jac, x0, u0, self.n_states)
        if self.jac_sparsity is not None:
            object.__setattr__(self, "jac_sparsity", _sparsity_pattern(self.jac_sparsity, self.n_states))
        if self.strictly_proper:
            h_u = call_checked("h", self.h, (x0, np.ones(self.n_inputs)), (self.n_outputs,), "at x=0, u=1")
            if np.max(np.abs(h_u - h0)) > ORIGIN_TOLERANCE:
                raise ValidationError(
                    "strictly_proper", "h depends on u (h(0, 1) != h(0, 0)); "
                    "pass strictly_proper=False so that q(w) = (w, l(w)) as in (10)"
                )


    @classmethod
    def from_control(cls, sys, jac: Optional[Callable[[Array, Array], Array]] = None,
                     params: Optional[dict] = None, strictly_proper: Optional[bool] = None) -> "NonlinearSystem":
        """Wrap a python-control model (``pip install 'momentmatch[control]'``).

        Parameters
        ----------
        sys : control.NonlinearIOSystem or control.StateSpace
            A continuous-time, time-invariant system. A ``StateSpace`` gives
            ``f = A x + B u``, ``h = C x + D u`` and the Jacobian ``A``.
        jac : callable, optional
            ``jac(x, u) -> df/dx`` for a ``NonlinearIOSystem`` (the implicit solvers use it).
        params : dict, optional
            Passed to the update and output functions, over ``sys.params``.
        strictly_proper : bool, optional
            Default: ``D == 0`` for a ``StateSpace``; for a ``NonlinearIOSystem``,
            whether the output function ignores ``u`` at a few probe points.

        Raises
        ------
        ValidationError
            For another kind of object, a discrete-time system, an update or output
            function that depends on ``t`` (probed at a few points), or ``f(0, 0)``
            or ``h(0, 0)`` not zero.
        """
        try:
            import control
        except ImportError as exc:
            raise ValidationError("sys", "from_control needs python-control: pip install 'momentmatch[control]'") from exc
        if params is not None and not isinstance(params, dict):
            raise ValidationError("params", f"expected a dict of parameters or None, got {params!r}")
        if strictly_proper is not None and not isinstance(strictly_proper, bool):
            raise ValidationError("strictly_proper", f"expected True, False or None, got {strictly_proper!r}")
        if not isinstance(sys, (control.StateSpace, control.NonlinearIOSystem)):
            raise ValidationError("sys", f"expected a control.NonlinearIOSystem or StateSpace, got {type(sys).__name__}")
        if sys.isdtime(strict=True):
            raise ValidationError("sys", f"is a discrete-time system (dt = {sys.dt}); expected a continuous-time one")
        if isinstance(sys, control.StateSpace):
            A, B, C, D = (np.asarray(m, dtype=float) for m in (sys.A, sys.B, sys.C, sys.D))
            return cls(lambda x, u: A @ x + B @ u, lambda x, u: C @ x + D @ u, sys.nstates, sys.ninputs,
                       sys.noutputs, strictly_proper=not np.any(D) if strictly_proper is None else strictly_proper,
                       jac=jac if jac is not None else (lambda _x, _u: A))
        merged = {**(sys.params or {}), **(params or {})}

        def f(x: Array, u: Array) -> Array:
            return np.asarray(sys.updfcn(0.0, x, u, merged), dtype=float).reshape(sys.nstates)

        def h(x: Array, u: Array) -> Array:
            y = x if sys.outfcn is None else sys.outfcn(0.0, x, u, merged)
            return np.asarray(y, dtype=float).reshape(sys.noutputs)

        probes = np.random.default_rng(0).standard_normal((CONTROL_PROBES, sys.nstates + 2 * sys.ninputs))
        depends_on_u = False
        for probe in probes:
            x, u, other_u = np.split(probe, [sys.nstates, sys.nstates + sys.ninputs])
            for name, fn in (("update", sys.updfcn), ("output", sys.outfcn)):
                if fn is None:
                    continue
                at = [np.asarray(fn(t, x, u, merged), dtype=float) for t in (0.0, 1.7, -3.1)]
                if any(not np.allclose(v, at[0], rtol=1e-12, atol=1e-12) for v in at[1:]):
                    raise ValidationError("sys", f"its {name} function depends on t; expected a time-invariant system")
            if sys.outfcn is not None:
                depends_on_u |= not np.allclose(h(x, u), h(x, other_u), rtol=1e-12, atol=1e-12)
        return cls(f, h, sys.nstates, sys.ninputs, sys.noutputs, jac=jac,
                   strictly_proper=not depends_on_u if strictly_proper is None else strictly_proper)


def linear_parts(generator: "SignalGenerator") -> Optional[tuple[Array, Array]]:
    """``(S, L)`` when ``s(w) = S w`` and ``l(w) = L w``, else None (tested at random states, from seed 0).

    Probed once, when the generator is made (:func:`check_neutrally_stable` needs it
    then), and kept: the reduced model's simulation and ``design_delta`` ask again.

    Examples
    --------
    >>> import numpy as np
    >>> import momentmatch as mm
    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    >>> gen = mm.SignalGenerator(lambda w: S @ w, lambda w: w[:1], [1.0, 0.0])
    >>> S_found, L_found = mm.systems.linear_parts(gen)
    >>> bool(np.array_equal(S_found, S)), L_found
    (True, array([[1., 0.]]))
    """
    if "_linear" in vars(generator):
        return generator._linear  # type: ignore[attr-defined]
    return _probe_linear(generator)


def _probe_linear(generator: "SignalGenerator") -> Optional[tuple[Array, Array]]:
    d, m = generator.d_omega, generator.n_inputs
    scale = max(1.0, float(np.linalg.norm(generator.omega0)))
    # The probes may lie outside the domain of a nonlinear s (a logarithm, a square root):
    # whatever fails or overflows there is simply not linear.
    with np.errstate(all="ignore"):
        try:
            S = np.column_stack([np.asarray(generator.s(e), dtype=float) for e in np.eye(d)]).reshape(d, d)
            L = np.column_stack([np.atleast_1d(np.asarray(generator.l(e), dtype=float))
                                 for e in np.eye(d)]).reshape(m, d)
            for w in np.random.default_rng(0).standard_normal((3, d)) * scale:
                if not (np.allclose(generator.s(w), S @ w, rtol=1e-9, atol=1e-12 * scale)
                        and np.allclose(np.atleast_1d(generator.l(w)), L @ w, rtol=1e-9, atol=1e-12 * scale)):
                    return None
        except Exception as exc:  # noqa: BLE001 - a user's s or l, evaluated where it need not be defined
            raise_if_stopped(exc)
            return None
    if not (np.all(np.isfinite(S)) and np.all(np.isfinite(L))):
        return None
    return S, L


def check_neutrally_stable(generator: "SignalGenerator", t: Optional[Array] = None,
                           omega: Optional[Array] = None) -> None:
    """Raise unless the generator is neutrally stable: the one check of SignalGenerator, collect_data and design_delta.

    A linear generator (``s(w) = S w``) is refused if an eigenvalue of ``S`` lies off
    the imaginary axis beyond rounding (:data:`EIGENVALUE_TOLERANCE`): its orbits grow
    or decay, from every ``omega0``. A nonlinear one is refused if ``|w|`` leaves
    ``[|w0| / NEUTRAL_FACTOR, NEUTRAL_FACTOR |w0|]`` over a simulated span, the
    samples ``omega`` at ``t``; without them only the linear test runs.

    Raises
    ------
    ValidationError
        On ``generator``, naming the eigenvalue, or the time and norm where the
        orbit left the band.

    Examples
    --------
    >>> import numpy as np
    >>> import momentmatch as mm
    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    >>> mm.SignalGenerator(lambda w: (S + 0.05 * np.eye(2)) @ w, lambda w: w[:1], [1.0, 0.0])
    Traceback (most recent call last):
        ...
    momentmatch.errors.ValidationError: generator: s(w) = S w has the eigenvalue 0.05+1j, off the imaginary axis: ...
    """
    if t is None:
        linear = linear_parts(generator)
        if linear is None:
            return
        S = linear[0]
        eigenvalues = np.linalg.eigvals(S)
        k = int(np.argmax(np.abs(eigenvalues.real)))
        if abs(eigenvalues[k].real) > EIGENVALUE_TOLERANCE * max(1.0, float(np.linalg.norm(S, 2))):
            value = complex(np.round(eigenvalues[k], 12))
            grows = "grow" if value.real > 0 else "decay"
            raise ValidationError(
                "generator", f"s(w) = S w has the eigenvalue {value:g}, off the imaginary axis: its orbits {grows} "
                f"like exp({value.real:.3g} t); expected a neutrally stable generator, whose eigenvalues lie on "
                "the imaginary axis and whose orbit neither grows nor decays"
            )
        return
    norms = np.linalg.norm(np.asarray(omega, dtype=float), axis=1)
    start = float(np.linalg.norm(generator.omega0))
    outside = np.flatnonzero(~((norms >= start / NEUTRAL_FACTOR) & (norms <= NEUTRAL_FACTOR * start)))
    if outside.size:
        k = int(outside[0])
        if not np.isfinite(norms[k]):
            raise ValidationError("generator", f"|w(t)| is not finite at t={float(t[k])!r}; expected a neutrally stable "
                                  "generator, whose orbit neither grows nor decays")
        where = "over" if norms[k] > start else "under"
        bound = f"{NEUTRAL_FACTOR:g} times" if norms[k] > start else f"1/{NEUTRAL_FACTOR:g} of"
        raise ValidationError(
            "generator", f"|w(t)| = {norms[k]:.3g} at t={float(t[k])!r}, {where} {bound} |w(0)| = {start:.3g}; "
            "expected a neutrally stable generator, whose orbit neither grows nor decays"
        )


@dataclass(frozen=True, eq=False)
class SignalGenerator:
    """The signal generator (2): ``w' = s(w)``, ``u = l(w)``, ``w(0) = omega0``.

    Parameters
    ----------
    s : callable
        ``s(w) -> dw`` of shape ``(d_omega,)``, with ``s(0) = 0``.
    l : callable
        ``l(w) -> u`` of shape ``(n_inputs,)`` (a scalar is read as one input),
        with ``l(0) = 0``.
    omega0 : array_like
        Initial state ``w(0)``, shape ``(d_omega,)``.

    Raises
    ------
    ValidationError
        If ``omega0`` is not a finite vector, a function returns the wrong shape,
        ``s(0)`` or ``l(0)`` is not zero, or ``s(w) = S w`` is linear with an
        eigenvalue off the imaginary axis (``systems.check_neutrally_stable``; a
        nonlinear ``s`` is checked where it is simulated).

    Examples
    --------
    >>> import numpy as np
    >>> import momentmatch as mm
    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]])               # a harmonic oscillator: u = cos(t)
    >>> gen = mm.SignalGenerator(lambda w: S @ w, lambda w: w[:1], [1.0, 0.0])
    >>> gen.d_omega, gen.n_inputs
    (2, 1)
    >>> gen.s(np.array([1.0, 0.0])), gen.input(np.array([1.0, 0.0]))
    (array([ 0., -1.]), array([1.]))
    """

    s: Callable[[Array], Array]
    l: Callable[[Array], Array]  # noqa: E741 - the paper's name
    omega0: Array

    def __post_init__(self) -> None:
        omega0 = as_float_array("omega0", self.omega0, 1)
        if omega0.size == 0:
            raise ValidationError("omega0", "expected at least one generator state, got an empty array")
        if not np.any(omega0):
            raise ValidationError(
                "omega0", "expected a non-zero initial state; from w(0) = 0 the generator stays at 0 (s(0) = 0), "
                "so the input u = l(0) = 0 is identically zero"
            )
        omega0.setflags(write=False)
        object.__setattr__(self, "omega0", omega0)
        for field_name in ("s", "l"):
            if not callable(getattr(self, field_name)):
                raise ValidationError(field_name, f"expected a callable {field_name}(w)")
        d = omega0.size
        where = f"at the origin, with w of shape ({d},) as omega0 has"
        try:
            s0 = call_checked("s", self.s, (np.zeros(d),), (d,), where)
        except ValidationError as exc:
            if exc.__cause__ is None:  # s ran, and returned the wrong shape: s's fault, its message says so
                raise
            # s could not even run on a state of omega0's shape: most often omega0 has the wrong length.
            raise ValidationError(
                "omega0", f"has shape ({d},), and s failed on a state of that shape at the origin "
                f"({type(exc.__cause__).__name__}: {one_line(exc.__cause__)}); expected omega0 with as many "
                "entries as the state that s takes"
            ) from exc.__cause__
        _check_vanishes("s(0)", s0)
        u0 = np.atleast_1d(np.asarray(self.l(np.zeros(d)), dtype=float))
        if u0.ndim != 1:
            raise ValidationError("l", f"expected a scalar or 1-D result, got shape {u0.shape}")
        _check_vanishes("l(0)", u0)
        call_checked("s", self.s, (omega0,), (d,), "at omega0")
        object.__setattr__(self, "_n_inputs", u0.size)
        object.__setattr__(self, "_linear", _probe_linear(self))
        check_neutrally_stable(self)

    @property
    def d_omega(self) -> int:
        """Dimension of the generator state."""
        return int(self.omega0.size)

    @property
    def n_inputs(self) -> int:
        """Dimension of ``u = l(w)``."""
        return int(self._n_inputs)  # type: ignore[attr-defined]

    def input(self, omega: Array) -> Array:
        """Evaluate ``u = l(w)`` (2b) for one state ``(d_omega,)`` or many ``(n, d_omega)``."""
        omega = as_float_array("omega", omega, (1, 2))
        if omega.shape[-1] != self.d_omega:
            raise ValidationError("omega", f"expected {self.d_omega} entries per state (d_omega), got shape {omega.shape}")
        if omega.ndim == 1:
            return np.atleast_1d(np.asarray(self.l(omega), dtype=float))
        return self.input_rows(omega)

    def input_rows(self, omega: Array) -> Array:
        """``u = l(w)`` for each row of ``omega``, shape ``(n, n_inputs)``, without checking ``omega``.

        For callers that have checked ``omega`` already, a finite float array of
        shape ``(n, d_omega)`` (:func:`momentmatch.moment_input`, an
        estimator's ``predict``): a prediction checks its states once, not once per
        layer. Users call :meth:`input`, which checks them.
        """
        return np.array([np.atleast_1d(np.asarray(self.l(w), dtype=float)) for w in omega]).reshape(
            len(omega), self.n_inputs
        )

    def period(self, t_max: float = 1000.0, rtol: float = 1e-12, atol: float = 1e-14) -> float:
        """Time of the first return of ``w(t)`` to ``omega0``.

        The generator is integrated with DOP853 and the return is located as the
        first crossing, in the starting direction, of the hyperplane through
        ``omega0`` normal to ``s(omega0)`` at which ``w`` is back near ``omega0``.

        Raises
        ------
        ValidationError
            If ``omega0`` is an equilibrium, no return happens before ``t_max``, or
            an argument is not a positive number.
        """
        t_max, rtol, atol = (positive_float(name, value) for name, value in (("t_max", t_max), ("rtol", rtol),
                                                                              ("atol", atol)))
        w0 = self.omega0
        v0 = np.asarray(self.s(w0), dtype=float)
        if not np.any(v0):
            raise ValidationError("omega0", "is an equilibrium of s, so the generator has no period")

        def section(_t: float, w: Array) -> float:
            return float(np.dot(w - w0, v0))

        def section_down(t: float, w: Array) -> float:
            return section(t, w)

        # w starts on the section moving up, so a return is an upward crossing that
        # follows a downward one (the orbit has left to the other side first).
        section.direction = 1.0  # type: ignore[attr-defined]
        section_down.direction = -1.0  # type: ignore[attr-defined]
        # Doubling horizons, not (0, t_max) at once: the return is found in at most about
        # twice the work of integrating up to it (S1's period is 15.7 s; t_max is 1000).
        scale = max(float(np.linalg.norm(w0)), 1.0)
        horizon = min(t_max, FIRST_PERIOD_HORIZON)
        while True:
            sol = solve_ivp(
                lambda _t, w: self.s(w), (0.0, horizon), w0, method="DOP853",
                rtol=rtol, atol=atol, events=(section, section_down),
            )
            if sol.status < 0:
                raise SimulationError(f"generator integration failed at t={sol.t[-1]:.6g}: {sol.message}", sol.t[-1])
            if sol.t_events[1].size:
                first_down = sol.t_events[1][0]
                for t_event, w_event in zip(sol.t_events[0], sol.y_events[0]):
                    if t_event > first_down and np.linalg.norm(w_event - w0) < 1e-6 * scale:
                        return float(t_event)
            if horizon >= t_max:
                break
            horizon = min(t_max, 2.0 * horizon)
        raise ValidationError("generator", f"w(t) does not return to omega0 within t_max={t_max}")
