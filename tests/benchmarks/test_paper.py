import numpy as np
import pytest

import momentmatch as mm
from momentmatch.benchmarks import rc_ladder_f, rc_ladder_jac


def finite_difference_jacobian(f, x, u, step=1e-7):
    jac = np.empty((x.size, x.size))
    for j in range(x.size):
        e = np.zeros_like(x)
        e[j] = step
        jac[:, j] = (f(x + e, u) - f(x - e, u)) / (2 * step)
    return jac


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_s1_jacobian_matches_finite_differences(seed):
    x = np.random.default_rng(seed).normal(0.0, 0.05, 25)
    u = np.array([0.3])
    analytic = rc_ladder_jac(x, u)
    numeric = finite_difference_jacobian(rc_ladder_f, x, u)
    np.testing.assert_allclose(analytic, numeric, rtol=1e-6, atol=1e-6)
    # Tridiagonal: nothing beyond the first off-diagonals.
    assert np.all(np.triu(analytic, 2) == 0) and np.all(np.tril(analytic, -2) == 0)


def test_s2_jacobian_matches_finite_differences():
    b = mm.benchmarks.get("s2")
    x, u = np.array([0.3, -0.4, 0.2, 0.7]), np.array([0.9])
    np.testing.assert_allclose(b.system.jac(x, u), finite_difference_jacobian(b.system.f, x, u), rtol=1e-6, atol=1e-7)


def test_s1_as_printed():
    b = mm.benchmarks.get("s1")
    assert b.system.n_states == 25 and b.generator.d_omega == 2
    np.testing.assert_array_equal(b.generator.omega0, [0.8, 0.7])
    assert b.noise_variance == 2.5e-4 and b.x0_variance == 0.004
    assert b.data_window == (2.0, 7.0) and b.n_samples == 1500
    assert b.test_times.size == 10_000
    np.testing.assert_allclose(b.test_times[[0, 1, -1]], [10.0, 10.0 + 5.0 / 9999, 15.0])
    np.testing.assert_allclose(b.delta(np.array([0.5, 0.2])), [2.5, 10.0])
    np.testing.assert_allclose(b.generator.input(np.array([0.1, 0.3])), [1.5])
    assert b.solver["method"] in ("LSODA", "BDF", "Radau")  # stiff: an implicit method


def test_s2_as_printed():
    b = mm.benchmarks.get("s2")
    assert b.system.n_states == 4
    assert b.noise_variance == 1.5e-2 and b.x0_variance == 2.0
    assert b.data_window == (400.0, 450.0)
    np.testing.assert_allclose(b.test_times[[0, -1]], [600.0, 710.0])
    np.testing.assert_allclose(b.delta(np.array([3.0, 4.0])), [7 / 3, 1.0])
    x = np.array([1.0, 2.0, 3.0, 0.5])
    np.testing.assert_allclose(b.system.h(x, np.array([0.0])), [0.25 + 2.0 - 1.0])


def test_s1_periodic_window_is_one_period_later():
    s1, periodic = mm.benchmarks.get("s1"), mm.benchmarks.get("s1-periodic")
    period = s1.generator.period()
    np.testing.assert_allclose(periodic.test_times[[0, -1]], [2.0 + period, 7.0 + period])
    assert periodic.system is s1.system and periodic.data_window == s1.data_window
    # The generator is back where it was: test states coincide with data states.
    # (A one-state carrier system lets a tight explicit solver integrate the generator.)
    carrier = mm.NonlinearSystem(lambda x, u: -x + 0 * u, lambda x, u: x, 1)
    t = np.concatenate((periodic.data_times[::300], periodic.data_times[::300] + period))
    traj = mm.simulate(carrier, s1.generator, t, method="DOP853", rtol=1e-12, atol=1e-14)
    half = t.size // 2
    np.testing.assert_allclose(traj.omega[:half], traj.omega[half:], atol=1e-8)


def test_f1_s1_data_and_test_arcs_do_not_overlap():
    """docs/design.md, "F1": data in the third quadrant, test window in the second, y ranges disjoint."""
    b = mm.benchmarks.get("s1")
    times = np.union1d(b.data_times[::10], b.test_times[::100])
    traj = mm.simulate(b.system, b.generator, times, b.sample_x0(0), **b.solver)
    data = np.isin(times, b.data_times)
    assert np.all(traj.omega[data] < 0)
    assert np.all(traj.omega[~data, 0] < 0.08) and np.all(traj.omega[~data, 1] > 0.06)
    assert traj.y[data].max() < -0.05 and traj.y[~data].min() > -0.01


def test_sample_x0_is_seeded_with_the_right_variance():
    b = mm.benchmarks.get("s2")
    np.testing.assert_array_equal(b.sample_x0(7), b.sample_x0(np.random.default_rng(7)))
    draws = np.array([b.sample_x0(np.random.default_rng(s)) for s in range(2000)])
    assert draws.var() == pytest.approx(2.0, rel=0.05)
    with pytest.raises(mm.ValidationError, match="rng: expected a numpy.random.Generator"):
        b.sample_x0(None)


def test_unknown_benchmark():
    with pytest.raises(mm.ValidationError, match="benchmark: unknown name 's3'; expected one of s1, s1-periodic, s2, "
                                                 "rl-ladder-100"):
        mm.benchmarks.get("s3")
    assert mm.benchmarks.names() == ["s1", "s1-periodic", "s2", "rl-ladder-100", "rl-ladder-1000", "rl-ladder-vdp",
                                     "toda-100", "duffing-two-tone", "ladder-five-tone"]


@pytest.mark.parametrize("name", ["s2", "s1-periodic"])
def test_sample_run_draws_x0_then_the_noise_as_before(name):
    """The order every study seed relies on: x0 first, then the noise, from one Generator."""
    b = mm.benchmarks.get(name)
    data, test, clean = b.sample_run(12345)
    rng = np.random.default_rng(12345)
    x0 = b.sample_x0(rng)
    times = np.union1d(b.data_times, b.test_times)
    trajectory = mm.simulate(b.system, b.generator, times, x0, **b.solver)
    on_data = np.isin(times, b.data_times)
    noise = np.sqrt(b.noise_variance) * rng.standard_normal((on_data.sum(), 1))
    np.testing.assert_array_equal(data.z, trajectory.y[on_data] + noise)
    np.testing.assert_array_equal(clean.y, trajectory.y[on_data])
    np.testing.assert_array_equal(test.y, trajectory.y[np.isin(times, b.test_times)])
    np.testing.assert_array_equal(data.t, b.data_times)
    assert test.t.size == b.test_times.size
