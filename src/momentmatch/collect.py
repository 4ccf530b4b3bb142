"""Collecting steady-state data (9) by simulating the interconnection (3)."""

from __future__ import annotations

import numpy as np

from ._checks import check_memory, nonnegative_float, number_pair, positive_int
from .data import Dataset
from .errors import ValidationError
from .simulation import simulate
from .systems import NonlinearSystem, SignalGenerator, check_neutrally_stable

#: Float64 copies of each sample's numbers (t, w, x, u, y) that collecting holds at
#: once, at most: the solver's output and its pieces, the checked copies, the noise.
#: An upper bound to an order of magnitude (tests/test_collect.py measures the path).
COPIES_PER_SAMPLE = 8

#: Bytes of the small arrays built one sample at a time (the inputs ``l(w)`` and the
#: outputs ``h(x, u)``: an ndarray header each, and its list entry).
OBJECT_BYTES_PER_SAMPLE = 256


def collected_bytes(n: int, system: NonlinearSystem, generator: SignalGenerator) -> int:
    """An upper bound, within an order of magnitude, on the bytes :func:`collect_data` holds for ``n`` samples."""
    numbers = 1 + generator.d_omega + system.n_states + system.n_inputs + system.n_outputs
    return n * (8 * COPIES_PER_SAMPLE * numbers + OBJECT_BYTES_PER_SAMPLE)


def collect_data(
    system: NonlinearSystem,
    generator: SignalGenerator,
    window: tuple[float, float],
    n_samples: int = 1500,
    noise_variance: float = 0.0,
    x0=None,
    rng=None,
    **solver_options,
) -> Dataset:
    """Simulate (3) and sample ``n_samples`` uniform noisy measurements in ``window``.

    Parameters
    ----------
    system, generator
        The interconnection (3).
    window : (float, float)
        Time window ``[t0, t1]``, ``0 <= t0 < t1``.
    n_samples : int
        Number N of samples, at least 2.
    noise_variance : float
        Variance of the additive noise ``e`` (``z = y + e``).
    x0 : array_like, optional
        Initial system state; zero by default.
    rng : numpy.random.Generator or int, optional
        Source of the noise; required when ``noise_variance > 0``.
    **solver_options
        Passed to :func:`momentmatch.simulate` (``method``, ``rtol``, ``atol``).

    Returns
    -------
    Dataset

    Raises
    ------
    ValidationError
        On a malformed argument; on ``n_samples`` too, before anything is simulated,
        when the trajectory of ``N`` samples would not fit in the memory available
        (the message gives the GiB needed and the largest ``N`` that fits); on
        ``generator`` when ``|w(t)|`` leaves ``[|w0| / 10, 10 |w0|]`` over the
        simulated span (``systems.check_neutrally_stable``).
    SimulationError
        When the simulation fails (``momentmatch.simulate``).

    Examples
    --------
    >>> import numpy as np
    >>> import momentmatch as mm
    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    >>> gen = mm.SignalGenerator(lambda w: S @ w, lambda w: w[:1], [1.0, 0.0])
    >>> plant = mm.NonlinearSystem(lambda x, u: -x - x**3 + u, lambda x, u: x, 1)
    >>> data = mm.collect_data(plant, gen, (20.0, 40.0), 200, noise_variance=1e-4, rng=0)
    >>> data.n_samples, data.d_omega, data.n_outputs
    (200, 2, 1)
    >>> float(data.t[0]), float(data.t[-1])
    (20.0, 40.0)
    """
    t0, t1 = number_pair("window", window, "(t0, t1)")
    if not (np.isfinite(t0) and np.isfinite(t1) and 0 <= t0 < t1):
        raise ValidationError("window", f"expected finite 0 <= t0 < t1, got ({t0}, {t1})")
    n_samples = positive_int("n_samples", n_samples, minimum=2)
    noise_variance = nonnegative_float("noise_variance", noise_variance)
    if noise_variance > 0 and rng is None:
        raise ValidationError("rng", "noise_variance > 0 needs an explicit seed or numpy.random.Generator")
    if isinstance(system, NonlinearSystem) and isinstance(generator, SignalGenerator):  # else simulate says so
        check_memory("n_samples", n_samples, lambda n: collected_bytes(n, system, generator),
                     "the trajectory of w, x and y")
    trajectory = simulate(system, generator, np.linspace(t0, t1, n_samples), x0, **solver_options)
    check_neutrally_stable(generator, trajectory.t, trajectory.omega)
    return Dataset.from_trajectory(trajectory, noise_variance, rng, generator, system.strictly_proper)
