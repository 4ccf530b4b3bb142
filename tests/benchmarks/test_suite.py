"""The suite beyond the paper: each benchmark against a check coded apart from it.

The equations are written out again here from their sources (dense matrices, the
Hamiltonian with exp, not expm1), so a slip in the package's vectorized code shows.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
from scipy import sparse
from scipy.integrate import solve_ivp

import momentmatch as mm
from momentmatch.benchmarks import SUITE, duffing, ladder, toda


def fd_jacobian(f, x, u, step=1e-7):
    """Central differences of f(x, u) in x."""
    out = np.empty((x.size, x.size))
    for j in range(x.size):
        e = np.zeros(x.size)
        e[j] = step
        out[:, j] = (f(x + e, u) - f(x - e, u)) / (2 * step)
    return out


def test_the_ladder_is_the_sources_tridiagonal_plant():
    n, rng = 40, np.random.default_rng(0)
    T = np.diag(np.full(n, -2.2)) + np.diag(np.ones(n - 1), 1) + np.diag(np.ones(n - 1), -1)
    x, u = 0.3 * rng.standard_normal(n), np.array([0.7])
    expected = T @ x - x * x / 2 - x**3 / 3
    expected[0] += u[0]
    np.testing.assert_allclose(ladder.ladder_f(x, u), expected, rtol=1e-13, atol=1e-15)
    # The linearization at 0 is T, and the sparse Jacobian agrees with differences anywhere.
    np.testing.assert_allclose(fd_jacobian(ladder.ladder_f, np.zeros(n), u), T, atol=1e-7)
    J = ladder.ladder_jac(x, u)
    assert sparse.issparse(J) and J.nnz == 3 * n - 2
    np.testing.assert_allclose(J.toarray(), fd_jacobian(ladder.ladder_f, x, u), atol=1e-7)
    # T's slowest mode, from its dense eigenvalues.
    assert ladder.slowest_time_constant(n) == pytest.approx(-1 / np.linalg.eigvalsh(T).max(), rel=1e-12)


def test_the_van_der_pol_generator_starts_on_its_limit_cycle():
    gen = ladder.vdp_generator()
    np.testing.assert_allclose(ladder.vdp_limit_cycle_point(), gen.omega0, rtol=1e-12)  # the kept values, again
    assert gen.omega0[0] == 0.0 and gen.omega0[1] > 0
    period = gen.period()
    assert period == pytest.approx(ladder.VDP_PERIOD, rel=1e-12) and period == pytest.approx(6.3077, abs=1e-4)
    designed = mm.design_delta(gen)
    np.testing.assert_allclose(designed.value, ladder.VDP_DELTA, rtol=1e-8)
    assert designed.floquet_radius == pytest.approx(ladder.VDP_FLOQUET_RADIUS, rel=1e-8)
    f = lambda _t, w: [w[1], -w[0] + 0.25 * (1 - w[0] ** 2) * w[1]]  # noqa: E731 - the source's equations
    back = solve_ivp(f, (0, period), gen.omega0, method="DOP853", rtol=1e-12, atol=1e-12, dense_output=True)
    np.testing.assert_allclose(back.y[:, -1], gen.omega0, atol=1e-8)  # a closed orbit, not a spiral
    orbit = back.sol(np.linspace(0, period, 20001)).T
    assert np.min(np.linalg.norm(orbit - [-0.7387, 1.7105], axis=1)) < 1e-3  # a point of the cycle, measured apart


def test_the_five_tones_are_far_from_every_small_ratio():
    freqs = ladder.FIVE_TONE_FREQUENCIES
    ratios = [Fraction(p, q) for p in range(1, 11) for q in range(1, 11)]
    for i, a in enumerate(freqs):
        for b in freqs[i + 1:]:
            assert min(abs(b / a - float(r)) for r in ratios) > 1e-3
    gen = ladder.five_tone_generator()
    w = np.random.default_rng(1).standard_normal(10)
    dw = gen.s(w)
    # Each oscillator keeps its own energy w_{2i}^2 + w_{2i+1}^2, at its own frequency.
    np.testing.assert_allclose(w[::2] * dw[::2] + w[1::2] * dw[1::2], 0.0, atol=1e-14)
    np.testing.assert_allclose(np.abs(np.linalg.eigvals(ladder_S := _generator_matrix(gen))).reshape(-1)[::2],
                               np.repeat(freqs, 2)[::2], rtol=1e-12)
    assert gen.l(np.eye(10)[0])[0] == 0.25 and gen.l(np.eye(10)[1])[0] == 0.0
    assert np.allclose(ladder_S, -ladder_S.T)


def _generator_matrix(gen):
    return np.column_stack([gen.s(e) for e in np.eye(gen.d_omega)])


def hamiltonian(q, p):
    """H(q, p) of Chaturantabut, Beattie & Gugercin (2016), as printed."""
    n = q.size
    return 0.5 * p @ p + sum(math.exp(q[i] - q[i + 1]) for i in range(n - 1)) + math.exp(q[-1]) - q[0] - n


def test_the_toda_lattice_balances_its_energy():
    """dH/dt = -gamma |p|^2 + p_1 u along a driven trajectory, H coded apart from the package."""
    n = 6
    plant, gen = toda.toda_system(n), toda.harmonic_generator()
    t = np.linspace(0.0, 20.0, 20001)
    x0 = 0.3 * np.random.default_rng(2).standard_normal(2 * n)
    traj = mm.simulate(plant, gen, t, x0, rtol=1e-11, atol=1e-12)
    q, p = traj.x[:, :n], traj.x[:, n:]
    H = np.array([hamiltonian(qi, pi) for qi, pi in zip(q, p)])
    power = -toda.GAMMA * np.sum(p * p, axis=1) + p[:, 0] * traj.u[:, 0]
    supplied = np.concatenate(([0.0], np.cumsum((power[1:] + power[:-1]) / 2 * np.diff(t))))
    np.testing.assert_allclose(H - H[0], supplied, atol=2e-6)
    assert toda.hamiltonian(traj.x[-1]) == pytest.approx(H[-1], abs=1e-12)


def test_the_toda_linearization_and_its_slowest_mode():
    n = 100
    plant = toda.toda_system(n)
    Q = 2 * np.eye(n) - np.eye(n, k=1) - np.eye(n, k=-1)
    Q[0, 0] = 1.0
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Q, -toda.GAMMA * np.eye(n)]])
    J0 = plant.jac(np.zeros(2 * n), np.zeros(1))
    assert sparse.issparse(J0)
    np.testing.assert_allclose(J0.toarray(), A, atol=1e-15)
    x = 0.2 * np.random.default_rng(3).standard_normal(2 * n)
    np.testing.assert_allclose(plant.jac(x, np.zeros(1)).toarray(), fd_jacobian(plant.f, x, np.zeros(1)), atol=1e-6)
    assert np.linalg.eigvalsh(Q).min() == pytest.approx((math.pi / (2 * n + 1)) ** 2, rel=1e-3)
    assert toda.slowest_decay_rate(n) == pytest.approx(-np.linalg.eigvals(A).real.max(), rel=1e-8)


def test_the_duffing_plant_and_its_two_tones():
    x, u = np.array([0.4, -0.3]), np.array([0.2])
    np.testing.assert_allclose(duffing.duffing_f(x, u), [-0.3, 0.3 * 0.3 - 0.4 - 0.4**3 + 0.2], rtol=1e-14)
    np.testing.assert_allclose(duffing.duffing_jac(x, u), fd_jacobian(duffing.duffing_f, x, u), atol=1e-7)
    gen = duffing.two_tone_generator()
    t = np.linspace(0.0, 30.0, 7)
    w = mm.simulate(mm.NonlinearSystem(lambda x, u: -x, lambda x, u: x, 1), gen, t).omega
    np.testing.assert_allclose(w[:, 0], 0.5 * np.cos(t), atol=1e-8)          # w' = (w2, -w1) from (0.5, 0)
    np.testing.assert_allclose(w[:, 2], 0.5 * np.cos(math.sqrt(2) * t), atol=1e-8)


@pytest.mark.parametrize("name", SUITE)
def test_each_suite_benchmark_has_s2s_noise_share_and_a_steady_attractive_design(name):
    """Noise at S2's variance ratio (8.6), delta from design_delta at radius 0.01, windows after the transient."""
    bench = mm.benchmarks.get(name)
    run = bench.sample_run(0)
    assert run.clean.y.var() / bench.noise_variance == pytest.approx(8.6, rel=0.02)
    assert bench.delta.floquet_radius == pytest.approx(0.01, rel=1e-3)
    other = bench.sample_run(1)  # another x0: at steady state on the windows, the same output
    spread = np.max(np.abs(other.test.y - run.test.y))
    assert spread < 1e-3 * math.sqrt(bench.noise_variance)
    linear = mm.PolynomialMoment(degree=1).fit(run.data.omega, run.clean.y)
    fit = mm.fit_index(run.test.y, linear.predict(run.test.omega))
    # "Clearly nonlinear" (Fit <= 0.95 for degree 1) everywhere but the source's mild harmonic ladders.
    assert fit <= (0.98 if name.startswith("rl-ladder-1") else 0.95)
