"""collect_data: the data (9) by simulating (3), and its memory bound measured against the path."""

import tracemalloc

import numpy as np
import pytest

import momentmatch as mm
from momentmatch.collect import collected_bytes


def test_collect_data_shapes_and_q(lti):
    data = mm.collect_data(lti.system, lti.generator, (1.0, 2.0), n_samples=50)
    assert data.t.shape == (50,) and data.omega.shape == (50, 2) and data.z.shape == (50, 1)
    np.testing.assert_array_equal(data.q, data.omega)  # strictly proper: q = w (10)
    np.testing.assert_allclose(data.t[[0, -1]], [1.0, 2.0])


def test_same_seed_same_dataset(lti):
    a = mm.collect_data(lti.system, lti.generator, (30, 35), 100, noise_variance=0.1, rng=5)
    b = mm.collect_data(lti.system, lti.generator, (30, 35), 100, noise_variance=0.1, rng=np.random.default_rng(5))
    c = mm.collect_data(lti.system, lti.generator, (30, 35), 100, noise_variance=0.1, rng=6)
    np.testing.assert_array_equal(a.z, b.z)
    assert not np.array_equal(a.z, c.z)


def test_noise_has_the_requested_variance(lti):
    clean = mm.collect_data(lti.system, lti.generator, (30, 130), 4000)
    noisy = mm.collect_data(lti.system, lti.generator, (30, 130), 4000, noise_variance=0.04, rng=1)
    assert np.var(noisy.z - clean.z) == pytest.approx(0.04, rel=0.06)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"window": (2.0, 1.0)}, "window: expected finite 0 <= t0 < t1"),
        ({"window": "ab"}, "window: expected two numbers"),
        ({"n_samples": 1}, "n_samples: expected an integer >= 2"),
        ({"noise_variance": -1.0}, "noise_variance: expected a finite number >= 0"),
        ({"noise_variance": 0.1}, "rng: noise_variance > 0 needs an explicit seed"),
        ({"noise_variance": 0.1, "rng": "x"}, "rng: expected a numpy.random.Generator"),
    ],
)
def test_collect_data_validation(lti, kwargs, message):
    args = {"window": (0.0, 1.0), "n_samples": 10} | kwargs
    with pytest.raises(mm.ValidationError, match=message):
        mm.collect_data(lti.system, lti.generator, **args)


@pytest.mark.parametrize("n_states", [1, 200])
def test_the_memory_bound_holds_the_peak_within_an_order_of_magnitude(n_states):
    """The bound collect_data checks is above what it holds at its peak, and less than ten times that."""
    rng = np.random.default_rng(0)
    a = -np.eye(n_states) + 0.1 * rng.standard_normal((n_states, n_states)) / np.sqrt(n_states)
    system = mm.NonlinearSystem(lambda x, u: a @ x + u[0], lambda x, u: x[:1], n_states)
    generator = mm.SignalGenerator(lambda w: np.array([w[1], -w[0]]), lambda w: w[:1], [1.0, 0.0])
    n = 20_000
    mm.collect_data(system, generator, (0.0, 1.0), n_samples=50)  # imports and caches outside the measurement
    tracemalloc.start()
    try:
        data = mm.collect_data(system, generator, (0.0, 20.0), n_samples=n, noise_variance=1e-4, rng=0)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    bound = collected_bytes(n, system, generator)
    assert data.n_samples == n
    assert peak <= bound < 10 * peak, (peak, bound)
