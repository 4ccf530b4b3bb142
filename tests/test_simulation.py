import numpy as np
import pytest
from scipy.linalg import expm

import momentmatch as mm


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


def test_solver_failure_raises_simulation_error():
    """x' = x^2 blows up at t = 1/x0 = 2: the solver must stop with the time reached."""
    system = mm.NonlinearSystem(lambda x, u: x**2 + 0 * u, lambda x, u: x, 1)
    gen = mm.SignalGenerator(lambda w: np.array([w[1], -w[0]]), lambda w: 0.0 * w[:1], [1.0, 0.0])
    with pytest.raises(mm.SimulationError, match=r"solver 'RK45' failed at t=(1\.99\d*|2) of 5: Required step") as info:
        mm.simulate(system, gen, np.linspace(0, 5, 11), x0=[0.5], method="RK45")
    assert info.value.t_reached == pytest.approx(2.0, abs=1e-3)
    assert isinstance(info.value, mm.MomentMatchError)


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


def test_unknown_method(lti):
    with pytest.raises(mm.ValidationError, match="method: expected one of"):
        mm.simulate(lti.system, lti.generator, [0.0, 1.0], method="Euler")
