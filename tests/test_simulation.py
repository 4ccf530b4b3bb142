import re

import numpy as np
import pytest
from scipy import sparse
from scipy.linalg import expm

import momentmatch as mm
from momentmatch import simulation as simulation_module


@pytest.mark.parametrize("method", ["LSODA", "BDF", "Radau", "DOP853"])
def test_lti_trajectory_matches_closed_form(lti, method):
    """x(t) = Pi w(t) + e^{At} (x0 - Pi w0): the moment's manifold plus the transient."""
    t = np.linspace(0.0, 12.0, 61)
    x0 = np.array([0.3, -0.2, 0.1])
    traj = mm.simulate(lti.system, lti.generator, t, x0, method=method)
    w_exact = np.array([expm(lti.S * tk) @ lti.generator.omega0 for tk in t])
    x_exact = np.array([lti.Pi @ w + expm(lti.A * tk) @ (x0 - lti.Pi @ lti.generator.omega0) for tk, w in zip(t, w_exact)])
    np.testing.assert_allclose(traj.omega, w_exact, atol=1e-7)
    np.testing.assert_allclose(traj.x, x_exact, atol=1e-7)
    np.testing.assert_allclose(traj.y, x_exact @ lti.C.T, atol=1e-7)
    np.testing.assert_allclose(traj.u, w_exact[:, :1], atol=1e-7)
    assert traj.t.shape == (61,) and traj.y.shape == (61, 1)


def test_analytic_jacobian_is_used(lti):
    calls = []
    system = mm.NonlinearSystem(
        lti.system.f, lti.system.h, 3, jac=lambda x, u: calls.append(1) or lti.A
    )
    mm.simulate(system, lti.generator, np.linspace(0, 5, 11), method="BDF")
    assert len(calls) > 1  # one at construction, then by the solver


def escaping_system():
    """x' = x^2 escapes in finite time, at t = 1/x0."""
    system = mm.NonlinearSystem(lambda x, u: x**2 + 0 * u, lambda x, u: x, 1)
    gen = mm.SignalGenerator(lambda w: np.array([w[1], -w[0]]), lambda w: 0.0 * w[:1], [1.0, 0.0])
    return system, gen


@pytest.mark.parametrize("method", ["LSODA", "RK45", "BDF"])
def test_a_finite_escape_is_stopped_by_the_state_bound(method):
    system, gen = escaping_system()
    bound = mm.simulation.STATE_BOUND_FACTOR * np.linalg.norm([1.0, 0.0, 0.5])
    with pytest.raises(mm.SimulationError, match=rf"solver '{method}' stopped: the state norm .* passed the bound "
                                                 rf"{re.escape(f'{bound:.3g}')}") as info:
        mm.simulate(system, gen, np.linspace(0, 5, 11), x0=[0.5], method=method)
    # |x| = 1.1e6 at t = 2 - 1/1.1e6: the bound, not a step-size failure, stopped the solver.
    assert info.value.t_reached == pytest.approx(2.0, abs=1e-5)
    assert isinstance(info.value, mm.MomentMatchError)


def test_the_bound_and_the_evaluation_limit_are_what_stop_the_solver(lti):
    t = np.linspace(0, 10, 11)
    with pytest.raises(mm.SimulationError, match="the state norm .* passed the bound 0.5") as info:
        mm.simulate(lti.system, lti.generator, t, state_bound=0.5)  # the LTI state starts at |w0| = 1
    assert info.value.t_reached == 0.0
    with pytest.raises(mm.SimulationError, match="more than max_evaluations=10 evaluations"):
        mm.simulate(lti.system, lti.generator, t, max_evaluations=10)
    mm.simulate(lti.system, lti.generator, t)  # the defaults leave a stable run alone


def _rotation(w):
    return np.array([w[1], -w[0]])


def test_a_generator_that_is_not_neutrally_stable_is_refused():
    """One check (systems.check_neutrally_stable) for SignalGenerator, collect_data and design_delta."""
    S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    for sign, what in ((1.0, "grow"), (-1.0, "decay")):  # linear: refused as soon as it is made
        with pytest.raises(mm.ValidationError, match=rf"generator: s\(w\) = S w has the eigenvalue {sign * 0.05:g}\+1j, "
                                                     rf"off the imaginary axis: its orbits {what}"):
            mm.SignalGenerator(lambda w, M=S + sign * 0.05 * np.eye(2): M @ w, lambda w: w[:1], [1.0, 0.0])
    mm.SignalGenerator(lambda w: S @ w + 1e-14 * w, lambda w: w[:1], [1.0, 0.0])  # rounding is not growth
    system = mm.NonlinearSystem(lambda x, u: -x + u, lambda x, u: x, 1)
    growing = mm.SignalGenerator(lambda w: _rotation(w) + 0.05 * w * (w @ w) / (1.0 + w @ w), lambda w: w[:1],
                                 [1.0, 0.0])
    with pytest.raises(mm.ValidationError, match=r"generator: \|w\(t\)\| = 10 at t=.*, over 10 times \|w\(0\)\| = 1; "
                                                 "expected a neutrally stable generator"):
        mm.collect_data(system, growing, (0.0, 60.0), 2000)
    decaying = mm.SignalGenerator(lambda w: _rotation(w) - 0.1 * w * (1.0 + w[0] ** 2), lambda w: w[:1], [1.0, 0.0])
    with pytest.raises(mm.ValidationError, match=r"generator: \|w\(t\)\| = 0.1 at t=.*, under 1/10 of \|w\(0\)\|"):
        mm.collect_data(system, decaying, (0.0, 40.0), 2000)
    with pytest.raises(mm.ValidationError, match="generator: its orbit from omega0 is not periodic"):
        mm.design_delta(growing)  # which a neutrally stable nonlinear generator's orbit must be


def test_the_lotka_volterra_orbit_of_s2_is_neutrally_stable():
    b = mm.benchmarks.get("s2")
    data = mm.collect_data(b.system, b.generator, (0.0, float(b.test_times[-1])), 2000)
    growth = np.linalg.norm(data.omega, axis=1).max() / np.linalg.norm(b.generator.omega0)
    assert 1.0 < growth < mm.systems.NEUTRAL_FACTOR / 5


@pytest.mark.parametrize(
    "t, x0, message",
    [
        ([0.0, 2.0, 1.0], None, "t: expected strictly increasing"),
        ([0.0, 1.0, 1.0], None, "t: expected strictly increasing"),
        ([-1.0, 1.0], None, "t: expected times >= 0"),
        ([0.0, np.nan], None, "t: expected finite values"),
        ([], None, "t: expected at least one sample"),
        ([0.0, 1.0], [0.0, 1.0], r"x0: expected shape \(3,\)"),
        ([0.0, 1.0], [0.0, np.inf, 0.0], "x0: expected finite values"),
    ],
)
def test_bad_arguments(lti, t, x0, message):
    with pytest.raises(mm.ValidationError, match=message):
        mm.simulate(lti.system, lti.generator, t, x0)


@pytest.mark.parametrize(
    "options, message",
    [
        ({"rtol": -1}, "rtol: expected a positive finite number, got -1"),
        ({"atol": 0.0}, "atol: expected a positive finite number"),
        ({"max_step": "big"}, "max_step: expected a positive number"),
        ({"state_bound": -1.0}, "state_bound: expected a positive number"),
        ({"max_evaluations": 0}, "max_evaluations: expected an integer >= 1"),
    ],
)
def test_bad_solver_options(lti, options, message):
    with pytest.raises(mm.ValidationError, match=message):
        mm.simulate(lti.system, lti.generator, [0.0, 1.0], **options)


def test_arguments_in_the_wrong_order_are_named(lti):
    with pytest.raises(mm.ValidationError, match="expected simulate.system: NonlinearSystem, generator: SignalGenerator"):
        mm.simulate(lti.generator, lti.system, [0.0, 1.0])


def test_unknown_method(lti):
    with pytest.raises(mm.ValidationError, match="method: expected one of"):
        mm.simulate(lti.system, lti.generator, [0.0, 1.0], method="Euler")


def _ladder(n):
    """An n-state RL ladder x' = T x - x^2/2 - x^3/3 + e_1 u, its sparse Jacobian, and the pattern of it."""
    T = sparse.diags([np.ones(n - 1), np.full(n, -2.2), np.ones(n - 1)], [-1, 0, 1], format="csr")

    def f(x, u):
        dx = T @ x - x * x / 2 - x**3 / 3
        dx[0] += u[0]
        return dx

    return f, lambda x, u: (T - sparse.diags(x + x * x)).tocsc(), T != 0


def test_a_sparse_jacobian_reaches_bdf_and_radau_sparse(monkeypatch):
    """scipy's implicit solvers take a sparse Jacobian: it must get there as one, and agree with LSODA."""
    n = 60
    f, jac, pattern = _ladder(n)
    seen = []

    def recording_jac(x, u):
        out = jac(x, u)
        seen.append(type(out))
        return out

    plant = mm.NonlinearSystem(f, lambda x, u: x[:1], n, jac=recording_jac)
    S = np.array([[0.0, 2.0], [-2.0, 0.0]])
    gen = mm.SignalGenerator(lambda w: S @ w, lambda w: w[1:], [0.2, 0.2])
    t = np.linspace(0.0, 20.0, 201)
    reference = mm.simulate(plant, gen, t, method="LSODA")
    handed = []
    original = simulation_module.solve_ivp

    def spy(*args, **kwargs):
        if "jac" in kwargs:
            handed.append(kwargs["jac"](0.0, np.concatenate((gen.omega0, np.zeros(n)))))
        return original(*args, **kwargs)

    monkeypatch.setattr(simulation_module, "solve_ivp", spy)
    for method in ("BDF", "Radau"):
        handed.clear()
        traj = mm.simulate(plant, gen, t, method=method, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(traj.y, reference.y, atol=1e-7)
        jacobian = handed[0]
        assert sparse.issparse(jacobian) and jacobian.shape == (n + 2, n + 2)
        assert jacobian.nnz <= 3 * n + 2 * (n + 2)  # O(nnz): the plant's band and the generator's columns
    # The pattern alone: BDF's grouped finite differences.
    by_pattern = mm.NonlinearSystem(f, lambda x, u: x[:1], n, jac_sparsity=pattern)
    traj = mm.simulate(by_pattern, gen, t, method="BDF", rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(traj.y, reference.y, atol=1e-7)


@pytest.mark.parametrize("jac, jac_sparsity, message", [
    (lambda x, u: sparse.eye(3), None, r"jac: expected a result of shape \(4, 4\) at the origin, got a sparse matrix "
                                       r"of shape \(3, 3\)"),
    (lambda x, u: sparse.diags([np.full(4, np.nan)], [0]), None, "jac: returned a sparse matrix with non-finite"),
    (None, np.ones((4, 3)), r"jac_sparsity: expected shape \(4, 4\), got shape \(4, 3\)"),
    (None, sparse.eye(5), r"jac_sparsity: expected shape \(4, 4\), got a sparse matrix of shape \(5, 5\)"),
])
def test_a_bad_sparse_jacobian_or_pattern_is_refused(jac, jac_sparsity, message):
    with pytest.raises(mm.ValidationError, match=message):
        mm.NonlinearSystem(lambda x, u: -x, lambda x, u: x[:1], 4, jac=jac, jac_sparsity=jac_sparsity)
