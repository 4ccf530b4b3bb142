"""The paper's benchmarks (Section 6) and their registry.

``get("s1")`` is the nonlinear RC ladder exactly as printed, ``get("s2")`` the
spring-mass-damper, and ``get("s1-periodic")`` is S1 with its test window moved
one generator period later, onto the arc the data cover (docs/design.md, "F1").
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import lru_cache
from typing import Callable, Mapping, NamedTuple

import numpy as np

from ._checks import as_rng
from .data import Dataset
from .errors import ValidationError
from .references import resolve_reference
from .simulation import Trajectory, simulate
from .systems import NonlinearSystem, SignalGenerator

#: Number of test points, N_test in (17).
N_TEST = 10_000


class SampledRun(NamedTuple):
    """One Monte Carlo run of a benchmark: what an estimator sees, and what it is scored on.

    Examples
    --------
    >>> import numpy as np
    >>> import momentmatch as mm
    >>> run = mm.benchmarks.get("s2").sample_run(0)
    >>> bool(np.array_equal(run.data.t, run.clean.t))
    True
    >>> noise = run.data.z - run.clean.y        # the data are the clean output plus noise
    >>> bool(0.01 < noise.var() < 0.02)          # S2's noise variance is 1.5e-2
    True
    """

    #: The noisy dataset (9) on the data window.
    data: Dataset
    #: The noise-free trajectory on the test window, for the Fit index (17).
    test: Trajectory
    #: The noise-free trajectory at the data times (``data.z`` without the noise).
    clean: Trajectory


@dataclass(frozen=True, eq=False)
class Benchmark:
    """A reduction problem: system, generator, ROM gain, noise and sampling protocol.

    Attributes
    ----------
    name, description : str
    system : NonlinearSystem
    generator : SignalGenerator
    delta : callable
        ``delta(w)`` of the reduced model (8).
    noise_variance : float
        Variance of the measurement noise ``e``.
    x0_variance : float
        Variance of each entry of the random initial state ``x0 ~ N(0, v I)``.
    data_window : (float, float)
        Time window of the data (9).
    n_samples : int
        Number N of uniform samples in ``data_window``.
    test_times : ndarray
        Test instants of the Fit index (17).
    solver : mapping
        Keyword arguments for :func:`momentmatch.simulate` (method, tolerances).
    steady_data : bool
        Whether the data window is known to be at steady state (the paper's
        windows are). A study then ignores :class:`~momentmatch.SteadyStateUnknownWarning`,
        which S1's window, less than one pass of its orbit, would give in every run.

    Examples
    --------
    >>> import momentmatch as mm
    >>> b = mm.benchmarks.get("s2")
    >>> b.system.n_states, b.n_samples, b.data_window, b.noise_variance
    (4, 1500, (400.0, 450.0), 0.015)
    >>> run = b.sample_run(0)           # run 0 of the Monte Carlo study
    >>> run.data.n_samples, run.test.t.size
    (1500, 10000)
    """

    name: str
    description: str
    system: NonlinearSystem
    generator: SignalGenerator
    delta: Callable[[np.ndarray], np.ndarray]
    noise_variance: float
    x0_variance: float
    data_window: tuple[float, float]
    n_samples: int
    test_times: np.ndarray
    solver: Mapping[str, object] = field(default_factory=dict)
    steady_data: bool = False

    @property
    def data_times(self) -> np.ndarray:
        """The N uniform sample times of the data window."""
        return np.linspace(self.data_window[0], self.data_window[1], self.n_samples)

    def sample_x0(self, rng) -> np.ndarray:
        """Draw an initial state ``x0 ~ N(0, x0_variance I)`` from ``rng`` (a Generator or seed)."""
        rng = as_rng("rng", rng)
        return np.sqrt(self.x0_variance) * rng.standard_normal(self.system.n_states)

    def sample_run(self, seed) -> SampledRun:
        """Simulate one Monte Carlo run and split it into data and test samples.

        From ``seed`` (a Generator or an integer) it draws ``x0`` first, then the
        measurement noise, so a seed always gives the same run. The system is
        simulated once, from ``t = 0`` over the union of the data and test times.
        """
        rng = as_rng("seed", seed)
        x0 = self.sample_x0(rng)
        times = np.union1d(self.data_times, self.test_times)
        trajectory = simulate(self.system, self.generator, times, x0, **self.solver)
        clean = trajectory.at(np.isin(times, self.data_times))
        data = Dataset.from_trajectory(clean, self.noise_variance, rng, self.generator, self.system.strictly_proper)
        return SampledRun(data, trajectory.at(np.isin(times, self.test_times)), clean)


# --- S1: nonlinear RC ladder (MORwiki model 1) -------------------------------------

RC_LADDER_STATES = 25


def _g(v: np.ndarray) -> np.ndarray:
    """Diode characteristic g(v) = v + exp(40 v) - 1, with expm1 so that g(0) = 0 exactly."""
    return v + np.expm1(40.0 * v)


def _dg(v: np.ndarray) -> np.ndarray:
    return 1.0 + 40.0 * np.exp(40.0 * v)


def rc_ladder_f(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Vector field of S1: ``x1' = -g(x1) - g(x1-x2) + u``, ..., ``x25' = g(x24-x25)``.

    Examples
    --------
    >>> import numpy as np
    >>> from momentmatch.benchmarks import rc_ladder_f
    >>> rc_ladder_f(np.zeros(25), np.array([1.0]))[:3]     # only the first node is driven
    array([1., 0., 0.])
    """
    flow = _g(x[:-1] - x[1:])  # current through the diode between node i and i+1
    dx = np.empty_like(x)
    dx[0] = -_g(x[0]) - flow[0] + u[0]
    dx[1:-1] = flow[:-1] - flow[1:]
    dx[-1] = flow[-1]
    return dx


def rc_ladder_jac(x: np.ndarray, _u: np.ndarray) -> np.ndarray:
    """Tridiagonal Jacobian ``df/dx`` of S1.

    Examples
    --------
    >>> import numpy as np
    >>> from momentmatch.benchmarks import rc_ladder_f, rc_ladder_jac
    >>> x = np.linspace(0.0, 0.01, 25)
    >>> J = rc_ladder_jac(x, np.zeros(1))
    >>> J.shape, bool(np.count_nonzero(np.triu(J, 2)) == 0)     # tridiagonal
    ((25, 25), True)
    >>> e = np.eye(25)[3] * 1e-7                                  # agrees with a finite difference
    >>> bool(np.allclose((rc_ladder_f(x + e, np.zeros(1)) - rc_ladder_f(x, np.zeros(1))) / 1e-7, J[:, 3], atol=1e-4))
    True
    """
    slope = _dg(x[:-1] - x[1:])
    jac = np.zeros((x.size, x.size))
    idx = np.arange(x.size - 1)
    jac[idx, idx] -= slope          # d flow_i / d x_i leaves node i
    jac[idx, idx + 1] += slope      # ... and is pushed by node i+1
    jac[idx + 1, idx] += slope      # flow_i enters node i+1
    jac[idx + 1, idx + 1] -= slope
    jac[0, 0] -= _dg(x[0])
    return jac


def _rc_ladder_h(x: np.ndarray, _u: np.ndarray) -> np.ndarray:
    return x[:1].copy()


def _s1(w: np.ndarray) -> np.ndarray:
    c = np.cos(w[1]) * np.sin(w[0] ** 2)
    return np.array([w[1] + w[1] * w[0] * c, -w[0] - w[0] ** 2 * c])


def _l1(w: np.ndarray) -> np.ndarray:
    return np.array([5.0 * w[1]])


def _delta1(w: np.ndarray) -> np.ndarray:
    return np.array([10.0 * w[0] ** 2, 10.0])


def _s1_benchmark() -> Benchmark:
    return Benchmark(
        name="s1",
        description="S1: nonlinear RC ladder, 25 states, as printed (test window [10, 15])",
        system=NonlinearSystem(rc_ladder_f, _rc_ladder_h, RC_LADDER_STATES, jac=rc_ladder_jac),
        generator=SignalGenerator(_s1, _l1, np.array([0.8, 0.7])),
        delta=_delta1,
        noise_variance=2.5e-4,
        x0_variance=0.004,
        data_window=(2.0, 7.0),
        n_samples=1500,
        test_times=np.linspace(10.0, 15.0, N_TEST),
        # Stiff (g' reaches 40 e^{40 v}). LSODA runs BDF with the analytic Jacobian
        # once it detects stiffness: at rtol 1e-9 faster than scipy's BDF and at least
        # as accurate (bench/simulation_time.py; docs/performance.md has the figures).
        solver={"method": "LSODA"},
        steady_data=True,
    )


def _s1_periodic_benchmark() -> Benchmark:
    s1 = _get_cached("s1")
    period = s1.generator.period()
    t0, t1 = s1.data_window
    return replace(
        s1,
        name="s1-periodic",
        description=(
            f"S1 with the test window one generator period (T={period:.4f} s) after the data "
            f"window: [{t0 + period:.3f}, {t1 + period:.3f}]"
        ),
        test_times=np.linspace(t0 + period, t1 + period, N_TEST),
    )


# --- S2: nonlinear spring-mass-damper (Ionescu & Astolfi 2013) ----------------------

def _s2_f(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    return np.array([x[2], x[3] + u[0], x[1] - 2.0 * x[0], x[0] - x[1] + x[3] * (u[0] - x[3] ** 2 - 1.0)])


def _s2_jac(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    return np.array([
        [0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
        [-2.0, 1.0, 0.0, 0.0],
        [1.0, -1.0, 0.0, u[0] - 3.0 * x[3] ** 2 - 1.0],
    ])


def _s2_h(x: np.ndarray, _u: np.ndarray) -> np.ndarray:
    return np.array([x[3] ** 2 + x[1] - x[0]])


def _s2(w: np.ndarray) -> np.ndarray:
    return np.array([4.0 / 3.0 * w[0] - 5.0 / 3.0 * w[0] * w[1], -0.2 * w[1] + 0.75 * w[0] * w[1]])


def _l2(w: np.ndarray) -> np.ndarray:
    return w[:1].copy()


_DELTA2 = np.array([7.0 / 3.0, 1.0])


def _delta2(_w: np.ndarray) -> np.ndarray:
    return _DELTA2.copy()


def _s2_benchmark() -> Benchmark:
    return Benchmark(
        name="s2",
        description="S2: nonlinear spring-mass-damper, 4 states, Lotka-Volterra generator",
        system=NonlinearSystem(_s2_f, _s2_h, 4, jac=_s2_jac),
        generator=SignalGenerator(_s2, _l2, np.array([1.0, 1.0])),
        delta=_delta2,
        noise_variance=1.5e-2,
        x0_variance=2.0,
        data_window=(400.0, 450.0),
        n_samples=1500,
        test_times=np.linspace(600.0, 710.0, N_TEST),
        solver={"method": "LSODA"},
        steady_data=True,
    )


_FACTORIES: dict[str, Callable[[], Benchmark]] = {
    "s1": _s1_benchmark,
    "s1-periodic": _s1_periodic_benchmark,
    "s2": _s2_benchmark,
}


@lru_cache(maxsize=None)
def _get_cached(name: str) -> Benchmark:
    return _FACTORIES[name]()


@lru_cache(maxsize=None)
def _import_benchmark(spec: str) -> Benchmark:
    value = resolve_reference(spec, "benchmark")
    if not isinstance(value, Benchmark):
        raise ValidationError(f"benchmark: {spec!r} is a {type(value).__name__}, expected a momentmatch.Benchmark")
    return value


def names() -> list[str]:
    """Names of the registered benchmarks.

    Examples
    --------
    >>> import momentmatch as mm
    >>> mm.benchmarks.names()
    ['s1', 's1-periodic', 's2']
    """
    return list(_FACTORIES)


def get(name: str) -> Benchmark:
    """The registered benchmark ``name`` (``"s1"``, ``"s1-periodic"`` or ``"s2"``).

    A name of the form ``"module:attribute"`` imports a user's own
    :class:`Benchmark` (the module must be importable by every worker).

    Raises
    ------
    ValidationError
        If no benchmark of that name is registered or importable.

    Examples
    --------
    >>> import momentmatch as mm
    >>> mm.benchmarks.get("s1").system.n_states
    25
    >>> mm.benchmarks.get("s3")
    Traceback (most recent call last):
        ...
    momentmatch.errors.ValidationError: benchmark: ...
    """
    if not isinstance(name, str):
        raise ValidationError(f"benchmark: expected a name such as 's2' or 'module:attribute', got {name!r}")
    if ":" in name:
        return _import_benchmark(name)
    if name not in _FACTORIES:
        raise ValidationError(f"benchmark: unknown name {name!r}; expected one of {', '.join(_FACTORIES)}")
    return _get_cached(name)
