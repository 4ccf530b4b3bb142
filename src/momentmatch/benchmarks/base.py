"""What a benchmark is: a reduction problem with its sampling protocol, and one Monte Carlo run of it."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Mapping, NamedTuple

import numpy as np

from .._checks import as_rng
from ..data import Dataset
from ..simulation import Trajectory, simulate
from ..systems import NonlinearSystem, SignalGenerator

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


