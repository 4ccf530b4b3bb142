"""Simulation of the interconnection (3) of a system with its signal generator."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np
from scipy import sparse
from scipy.integrate import solve_ivp

from ._checks import as_float_array, positive_float, strictly_increasing
from .errors import SimulationError, ValidationError
from .systems import NonlinearSystem, SignalGenerator

#: Default tolerances of :func:`simulate`. They keep the simulation error orders of
#: magnitude below the benchmarks' noise (standard deviations 0.016 and 0.12) and
#: conserve the S1 generator's radius to better than 1e-6 over the test windows.
DEFAULT_RTOL = 1e-9
DEFAULT_ATOL = 1e-11

#: Methods of :func:`scipy.integrate.solve_ivp`.
METHODS = ("RK45", "RK23", "DOP853", "Radau", "BDF", "LSODA")

#: Methods of :func:`scipy.integrate.solve_ivp` that use a Jacobian.
IMPLICIT_METHODS = ("Radau", "BDF", "LSODA")

#: Relative step of the central differences for the Jacobian's generator columns.
_FD_STEP = 1e-7

#: :func:`simulate` stops when the norm of (w, x) exceeds this many times
#: ``max(1, |(w(0), x0)|)``: a finite escape or an unstable generator, which LSODA
#: would otherwise follow with ever smaller steps for minutes.
STATE_BOUND_FACTOR = 1e6

#: ... or after this many evaluations of the vector field (a few thousand suffice
#: for a benchmark run; a stiff or chattering system that needs more is reported).
MAX_EVALUATIONS = 2_000_000


class _Stop(Exception):
    """Raised inside the vector field to end solve_ivp: a bound or the evaluation limit was hit."""


def check_solver_method(method: str) -> None:
    """Raise unless ``method`` is a :func:`scipy.integrate.solve_ivp` method."""
    if method not in METHODS:
        raise ValidationError("method", f"expected one of {', '.join(METHODS)}, got {method!r}")


@dataclass(frozen=True, eq=False)
class Trajectory:
    """Samples of a simulated interconnection (3).

    Attributes
    ----------
    t : ndarray, shape (n,)
    omega : ndarray, shape (n, d_omega)
        Generator state ``w(t)``.
    x : ndarray, shape (n, n_states)
        System state ``x(t)``.
    u : ndarray, shape (n, n_inputs)
        Input ``u(t) = l(w(t))``.
    y : ndarray, shape (n, n_outputs)
        Noise-free output ``y(t) = h(x(t), u(t))``.

    Examples
    --------
    >>> import numpy as np
    >>> import momentmatch as mm
    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    >>> gen = mm.SignalGenerator(lambda w: S @ w, lambda w: w[:1], [1.0, 0.0])
    >>> plant = mm.NonlinearSystem(lambda x, u: -x - x**3 + u, lambda x, u: x, 1)
    >>> traj = mm.simulate(plant, gen, np.linspace(0.0, 10.0, 101))
    >>> traj.omega.shape, traj.x.shape, traj.u.shape, traj.y.shape
    ((101, 2), (101, 1), (101, 1), (101, 1))
    >>> bool(np.allclose(traj.u[:, 0], np.cos(traj.t), atol=1e-6))     # u = l(w) = w_1
    True
    """

    t: np.ndarray
    omega: np.ndarray
    x: np.ndarray
    u: np.ndarray
    y: np.ndarray

    def at(self, index: np.ndarray) -> "Trajectory":
        """The samples selected by ``index`` (a mask or integer indices)."""
        return Trajectory(self.t[index], self.omega[index], self.x[index], self.u[index], self.y[index])


def _interconnection(system: NonlinearSystem, generator: SignalGenerator, method: str = "LSODA"):
    """Right-hand side of (3) in z = (w, x), and what the solver ``method`` gets of its Jacobian.

    Returns ``(rhs, options)``: ``options`` holds ``jac`` or ``jac_sparsity`` for
    :func:`scipy.integrate.solve_ivp`, empty for an explicit method or a plant
    that gives neither. A sparse ``system.jac`` makes a sparse Jacobian of (3),
    for BDF and Radau (LSODA takes dense ones only, so it gets it densified).
    """
    d = generator.d_omega
    s, l, f = generator.s, generator.l, system.f

    def rhs(_t: float, z: np.ndarray) -> np.ndarray:
        w, x = z[:d], z[d:]
        return np.concatenate((s(w), f(x, np.atleast_1d(l(w)))))

    if method not in IMPLICIT_METHODS:
        return rhs, {}
    if system.jac is None:
        if system.jac_sparsity is None or method == "LSODA":
            return rhs, {}
        # w' = s(w) does not depend on x; every row may depend on w.
        w_columns = sparse.csc_matrix(np.ones((d + system.n_states, d)))
        x_columns = sparse.vstack((sparse.csc_matrix((d, system.n_states)), system.jac_sparsity))
        return rhs, {"jac_sparsity": sparse.hstack((w_columns, x_columns), format="csc")}
    jac_x = system.jac

    def w_columns(t: float, z: np.ndarray) -> np.ndarray:
        # The w-columns couple through the user's s and l, for which no Jacobian is
        # asked; there are only d_omega of them, so central differences are cheap.
        out = np.empty((z.size, d))
        for j in range(d):
            step = _FD_STEP * max(1.0, abs(z[j]))
            zp, zm = z.copy(), z.copy()
            zp[j] += step
            zm[j] -= step
            out[:, j] = (rhs(t, zp) - rhs(t, zm)) / (2 * step)
        return out

    def jac(t: float, z: np.ndarray):
        w, x = z[:d], z[d:]
        block = jac_x(x, np.atleast_1d(l(w)))
        if sparse.issparse(block) and method != "LSODA":
            x_columns = sparse.vstack((sparse.csc_matrix((d, x.size)), block))
            return sparse.hstack((sparse.csc_matrix(w_columns(t, z)), x_columns), format="csc")
        out = np.zeros((z.size, z.size))
        out[d:, d:] = block.toarray() if sparse.issparse(block) else block
        out[:, :d] = w_columns(t, z)
        return out

    return rhs, {"jac": jac}


def integrate(
    field: Callable[[float, np.ndarray], np.ndarray],
    t_span: tuple[float, float],
    z0: np.ndarray,
    t_eval: Optional[np.ndarray],
    *,
    method: str = "LSODA",
    rtol: float = DEFAULT_RTOL,
    atol: float = DEFAULT_ATOL,
    max_step: float = np.inf,
    jac: Optional[Callable[[float, np.ndarray], np.ndarray]] = None,
    jac_sparsity=None,
    state_bound: float = np.inf,
    bounded: slice = slice(None),
    max_evaluations: int = MAX_EVALUATIONS,
):
    """The package's ODE path: :func:`scipy.integrate.solve_ivp` with its bound rules.

    Every integration (the interconnection (3) in :func:`simulate`, the reduced
    model (8) and its attractivity check) runs here, or, for a right-hand side with
    a kink at every point of a grid (a sampled input held linear), in
    :func:`integrate_on_grid`, which keeps the same rules. So all stop the same way:
    when the norm of the ``bounded`` part of the state passes ``state_bound`` (or
    turns NaN), after ``max_evaluations`` evaluations of ``field``, or when the
    solver fails.

    Parameters
    ----------
    field : callable
        ``field(t, z) -> dz``.
    t_span, z0, t_eval
        As for :func:`scipy.integrate.solve_ivp`.
    jac : callable, optional
        Jacobian of ``field`` (dense, or sparse for BDF and Radau), used by the
        implicit methods only.
    jac_sparsity : sparse matrix, optional
        Pattern of the Jacobian for BDF's and Radau's finite differences, when
        ``jac`` is not given.
    bounded : slice
        The components of the state whose norm is bounded (all by default).

    Returns
    -------
    The ``solve_ivp`` solution, finite at every ``t_eval``.

    Raises
    ------
    SimulationError
        With the time reached and the reason.
    """
    options = {"jac": jac} if (jac is not None and method in IMPLICIT_METHODS) else {}
    if jac is None and jac_sparsity is not None and method in ("BDF", "Radau"):
        options["jac_sparsity"] = jac_sparsity
    # With t_eval, solve_ivp reports only sample times; the latest time the vector
    # field was evaluated at is where the solver actually got to.
    reached = [float(t_span[0])]
    evaluations = [0]

    def rhs(t_now: float, z: np.ndarray) -> np.ndarray:
        reached[0] = max(reached[0], t_now)
        evaluations[0] += 1
        norm = float(np.linalg.norm(z[bounded]))
        if not norm <= state_bound:  # NaN too
            raise _Stop(f"the state norm {norm:.3g} passed the bound {state_bound:.3g} at t={t_now:.6g}")
        if evaluations[0] > max_evaluations:
            raise _Stop(f"the solver needed more than max_evaluations={max_evaluations} evaluations "
                        f"(it got to t={reached[0]:.6g})")
        return field(t_now, z)

    with np.errstate(over="ignore", invalid="ignore"):
        try:
            sol = solve_ivp(rhs, t_span, z0, method=method, t_eval=t_eval, rtol=rtol, atol=atol, max_step=max_step,
                            **options)
        except _Stop as stop:
            raise SimulationError(f"solver {method!r} stopped: {stop}", reached[0]) from None
        except (ValueError, ArithmeticError) as exc:
            raise SimulationError(f"solver {method!r} could not run: {exc}") from exc
    if sol.status < 0:
        raise SimulationError(
            f"solver {method!r} failed at t={reached[0]:.6g} of {float(t_span[1]):.6g}: {sol.message}", reached[0]
        )
    if sol.y.size and not np.all(np.isfinite(sol.y)):
        first = int(np.argmax(~np.all(np.isfinite(sol.y), axis=0)))
        raise SimulationError(f"state became non-finite at t={sol.t[first]:.6g}", float(sol.t[first]))
    return sol


#: Dormand-Prince 5(4), the pair of scipy's RK45: nodes, stages (the last row is the
#: 5th-order solution, whose derivative is the next step's first stage), and the
#: weights of the embedded error estimate (5th- minus 4th-order solution).
_DP_NODES = np.array([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0])
_DP_STAGES = np.array([
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [1 / 5, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3 / 40, 9 / 40, 0.0, 0.0, 0.0, 0.0],
    [44 / 45, -56 / 15, 32 / 9, 0.0, 0.0, 0.0],
    [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0.0, 0.0],
    [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656, 0.0],
    [35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84],
])
_DP_ERROR = np.array([71 / 57600, 0.0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40])


def integrate_on_grid(
    field: Callable[[int, float, np.ndarray], np.ndarray],
    t: np.ndarray,
    z0: np.ndarray,
    *,
    rtol: float = DEFAULT_RTOL,
    atol: float = DEFAULT_ATOL,
    state_bound: float = np.inf,
    bounded: slice = slice(None),
    max_evaluations: int = MAX_EVALUATIONS,
) -> np.ndarray:
    """Integrate ``dz/dt = field(k, tau, z)`` from ``z(t[0]) = z0``, stepping within each ``[t[k], t[k+1]]``.

    For a right-hand side that is smooth inside each interval of the grid ``t`` but
    not across its points: a sampled input held linear between samples has a kink
    at every sample, which cuts an adaptive solver's steps there, and restarting
    ``solve_ivp`` at each sample costs more than the steps themselves. This is
    Dormand-Prince 5(4), as scipy's RK45, with its embedded error estimate and
    step control (``rtol``, ``atol``, the RMS norm); its steps land on every grid
    point and never cross one, and its last stage is the next step's first (the
    field is continuous at the grid points). Written out because scipy offers no
    solver that keeps its state across such restarts. ``field`` is only called with
    ``tau`` in ``[t[k], t[k+1]]``.

    Returns
    -------
    ndarray, shape (len(t), z0.size)
        ``z`` at each grid point.

    Raises
    ------
    SimulationError
        As :func:`integrate`: when the norm of the ``bounded`` part passes
        ``state_bound`` (or turns NaN), after ``max_evaluations`` evaluations, or
        when the step falls below rounding.
    """
    z = np.array(z0, dtype=float)
    out = np.empty((len(t), z.size))
    out[0] = z
    stages = np.empty((7, z.size))
    derivative = np.asarray(field(0, float(t[0]), z), dtype=float)
    evaluations = 1
    step = float(t[1] - t[0]) if len(t) > 1 else 0.0
    order = 5.0
    for k in range(len(t) - 1):
        tau, end = float(t[k]), float(t[k + 1])
        while tau < end:
            h = min(step, end - tau)
            if h <= 1e3 * np.finfo(float).eps * max(abs(tau), 1.0):
                raise SimulationError(f"the step fell below rounding at t={tau:.6g}", tau)
            stages[0] = derivative
            for i in range(1, 6):
                stages[i] = field(k, tau + _DP_NODES[i] * h, z + h * (_DP_STAGES[i, :i] @ stages[:i]))
            trial = z + h * (_DP_STAGES[6] @ stages[:6])
            stages[6] = field(k, tau + h, trial)
            evaluations += 6
            scaled = h * (_DP_ERROR @ stages) / (atol + rtol * np.maximum(np.abs(z), np.abs(trial)))
            error = math.sqrt(float(scaled @ scaled) / scaled.size)  # the RMS norm, as scipy's
            if not math.isfinite(error):
                raise SimulationError(f"the state became non-finite at t={tau + h:.6g}", tau + h)
            if error <= 1.0:
                tau = end if h == end - tau else tau + h
                z, derivative = trial, stages[6].copy()
                part = z[bounded]
                norm = math.sqrt(float(part @ part))
                if not norm <= state_bound:
                    raise SimulationError(f"the state norm {norm:.3g} passed the bound {state_bound:.3g} at "
                                          f"t={tau:.6g}", tau)
                grown = h * (min(10.0, 0.9 * error ** (-1.0 / order)) if error > 0 else 10.0)
                # A step cut short by the grid point says nothing against the longer one proposed.
                step = max(step, grown) if h < step else grown
            else:
                step = h * max(0.2, 0.9 * error ** (-1.0 / order))
            if evaluations > max_evaluations:
                raise SimulationError(f"the solver needed more than max_evaluations={max_evaluations} evaluations "
                                      f"(it got to t={tau:.6g})", tau)
        out[k + 1] = z
    return out


def simulate(
    system: NonlinearSystem,
    generator: SignalGenerator,
    t,
    x0=None,
    *,
    method: str = "LSODA",
    rtol: float = DEFAULT_RTOL,
    atol: float = DEFAULT_ATOL,
    max_step: float = np.inf,
    state_bound: float | None = None,
    max_evaluations: int = MAX_EVALUATIONS,
) -> Trajectory:
    """Simulate the interconnection (3) from ``w(0) = omega0``, ``x(0) = x0``.

    Parameters
    ----------
    system : NonlinearSystem
    generator : SignalGenerator
    t : array_like, shape (n,)
        Sample times, strictly increasing, ``t[0] >= 0``. Integration starts at 0.
    x0 : array_like, shape (n_states,), optional
        Initial system state; zero by default.
    method : str
        A :func:`scipy.integrate.solve_ivp` method. ``"LSODA"`` (default) switches
        between Adams and BDF by itself; ``"Radau"`` and ``"BDF"`` are implicit.
        The implicit methods use ``system.jac`` when it is given (a sparse one
        stays sparse in BDF and Radau), and BDF and Radau ``system.jac_sparsity``.
    rtol, atol : float
        Solver tolerances, by default 1e-9 and 1e-11.
    max_step : float
        Largest step the solver may take.
    state_bound : float, optional
        Largest norm of the state ``(w, x)``; default ``STATE_BOUND_FACTOR``
        times ``max(1, |(w(0), x0)|)``.
    max_evaluations : int
        Most evaluations of the vector field (``MAX_EVALUATIONS``).

    Returns
    -------
    Trajectory

    Raises
    ------
    ValidationError
        If ``t`` or ``x0`` is malformed, or ``system`` and ``generator`` disagree on
        the number of inputs.
    SimulationError
        If the solver fails, the state's norm passes ``state_bound``, or the
        solver needs more than ``max_evaluations``; the message gives the time
        reached and the reason.

    Examples
    --------
    >>> import numpy as np
    >>> import momentmatch as mm
    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    >>> gen = mm.SignalGenerator(lambda w: S @ w, lambda w: w[:1], [1.0, 0.0])
    >>> plant = mm.NonlinearSystem(lambda x, u: -x - x**3 + u, lambda x, u: x, 1)
    >>> t = np.linspace(0.0, 30.0, 301)
    >>> traj = mm.simulate(plant, gen, t, x0=[0.5])
    >>> bool(np.allclose(traj.omega[-1], [np.cos(30.0), -np.sin(30.0)], atol=1e-6))
    True
    >>> other = mm.simulate(plant, gen, t, x0=[-2.0])     # at steady state, x0 no longer matters
    >>> bool(np.allclose(traj.y[-1], other.y[-1], atol=1e-6))
    True
    """
    if not isinstance(system, NonlinearSystem) or not isinstance(generator, SignalGenerator):
        raise ValidationError(
            f"system, generator: expected simulate(system: NonlinearSystem, generator: SignalGenerator, t), "
            f"got {type(system).__name__} and {type(generator).__name__}"
        )
    check_solver_method(method)
    positive_float("rtol", rtol)
    positive_float("atol", atol)
    positive_float("max_step", max_step, allow_inf=True)
    if isinstance(max_evaluations, bool) or not isinstance(max_evaluations, (int, np.integer)) or max_evaluations < 1:
        raise ValidationError("max_evaluations", f"expected an integer >= 1, got {max_evaluations!r}")
    t = as_float_array("t", t, 1)
    if t.size == 0:
        raise ValidationError("t", "expected at least one sample time, got an empty array")
    strictly_increasing("t", t)
    if t[0] < 0:
        raise ValidationError("t", f"expected times >= 0 (the generator starts at t=0), got t[0]={t[0]}")
    if generator.n_inputs != system.n_inputs:
        raise ValidationError(
            "generator", f"l(w) has {generator.n_inputs} inputs but the system expects n_inputs={system.n_inputs}"
        )
    x0 = np.zeros(system.n_states) if x0 is None else as_float_array("x0", x0, 1)
    if x0.shape != (system.n_states,):
        raise ValidationError("x0", f"expected shape ({system.n_states},), got {x0.shape}")

    field, options = _interconnection(system, generator, method)
    z0 = np.concatenate((generator.omega0, x0))
    if state_bound is None:
        state_bound = STATE_BOUND_FACTOR * max(1.0, float(np.linalg.norm(z0)))
    else:
        state_bound = positive_float("state_bound", state_bound, allow_inf=True)
    sol = integrate(field, (0.0, float(t[-1])), z0, t, method=method, rtol=rtol, atol=atol, max_step=max_step,
                    state_bound=state_bound, max_evaluations=max_evaluations, **options)
    z = sol.y.T
    d = generator.d_omega
    omega, x = z[:, :d], z[:, d:]
    u = generator.input(omega)
    y = np.array([np.asarray(system.h(xi, ui), dtype=float).reshape(system.n_outputs) for xi, ui in zip(x, u)])
    return Trajectory(t=t, omega=omega, x=x, u=u, y=y.reshape(len(t), system.n_outputs))
