"""python-control interop: NonlinearSystem.from_control and ReducedModel.to_control."""

import numpy as np
import pytest

import momentmatch as mm

control = pytest.importorskip("control")

OMEGA = 0.7
TOL = {"rtol": 1e-10, "atol": 1e-12}


def _duffing_update(t, x, u, params):
    return np.array([x[1], -x[0] - params["k3"] * x[0] ** 3 - params["c"] * x[1] + u[0]])


def _duffing_output(t, x, u, params):
    return x[:1]


def duffing(**params):
    """A damped Duffing oscillator, a plant of our own, in python-control."""
    return control.NonlinearIOSystem(_duffing_update, _duffing_output, inputs=1, outputs=1, states=2,
                                     params={"k3": 0.5, "c": 0.4, **params}, name="duffing")


def harmonic():
    S = np.array([[0.0, OMEGA], [-OMEGA, 0.0]])
    return mm.SignalGenerator(lambda w: S @ w, lambda w: w[:1], np.array([1.0, 0.0]))


def test_from_control_wraps_update_and_output_with_params():
    sys = duffing()
    plant = mm.NonlinearSystem.from_control(sys, params={"k3": 2.0})
    assert (plant.n_states, plant.n_inputs, plant.n_outputs, plant.strictly_proper) == (2, 1, 1, True)
    rng = np.random.default_rng(0)
    for x, u in zip(rng.standard_normal((5, 2)), rng.standard_normal((5, 1))):
        np.testing.assert_array_equal(plant.f(x, u), _duffing_update(0.0, x, u, {"k3": 2.0, "c": 0.4}))
        np.testing.assert_array_equal(plant.h(x, u), x[:1])


@pytest.mark.filterwarnings("ignore::momentmatch.ExtrapolationWarning")  # evaluated off the data on purpose
def test_from_control_state_space_has_the_transfer_function_moment(lti):
    """The moment of the wrapped StateSpace is C Pi, i.e. W(w) from C (jwI - A)^-1 B."""
    sys = control.ss(lti.A, lti.B, lti.C, lti.D)
    plant = mm.NonlinearSystem.from_control(sys)
    np.testing.assert_array_equal(plant.jac(np.zeros(3), np.zeros(1)), lti.A)
    data = mm.collect_data(plant, lti.generator, (30.0, 40.0), 300)
    est = mm.PolynomialMoment(degree=1).fit(data)
    identified = est.predict(np.eye(2)).T
    np.testing.assert_allclose(identified, lti.moment_matrix, atol=1e-6)
    # With u = w1 and w = r (cos, -sin)(0.7 t + phi), y = Re G w1 + Im G w2 for G = C (j0.7 I - A)^-1 B.
    g = complex(control.evalfr(sys, 1j * 0.7))
    np.testing.assert_allclose(identified[0], [g.real, g.imag], atol=1e-6)


def test_from_control_refuses_what_it_cannot_wrap():
    with pytest.raises(mm.ValidationError, match="^sys: is a discrete-time system"):
        mm.NonlinearSystem.from_control(control.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], dt=0.1))
    timed = control.NonlinearIOSystem(lambda t, x, u, p: -x + np.sin(t) * u, lambda t, x, u, p: x, inputs=1, outputs=1,
                                      states=1)
    with pytest.raises(mm.ValidationError, match="^sys: its update function depends on t"):
        mm.NonlinearSystem.from_control(timed)
    offset = control.NonlinearIOSystem(lambda t, x, u, p: -x + 1.0, None, inputs=1, outputs=1, states=1)
    with pytest.raises(mm.ValidationError, match=r"f\(0, 0\)"):
        mm.NonlinearSystem.from_control(offset)
    with pytest.raises(mm.ValidationError, match="^sys: expected a control.NonlinearIOSystem or StateSpace, got str"):
        mm.NonlinearSystem.from_control("plant")


def test_a_direct_feedthrough_is_detected():
    sys = control.NonlinearIOSystem(lambda t, x, u, p: -x + u, lambda t, x, u, p: x + 0.3 * u, inputs=1, outputs=1,
                                    states=1)
    assert not mm.NonlinearSystem.from_control(sys).strictly_proper


@pytest.fixture(scope="module")
def rom():
    """M2 on the Duffing plant; delta = (2, 0) makes the manifold xi = w attract."""
    plant = mm.NonlinearSystem.from_control(duffing())
    data = mm.collect_data(plant, harmonic(), (40.0, 49.0), 400, noise_variance=1e-6, rng=3)
    return mm.ReducedModel(harmonic(), mm.KernelMoment(n_repeats=1).fit(data), np.array([2.0, 0.0]))


def test_to_control_simulates_as_the_reduced_model(rom):
    assert rom.is_attractive(30.0)
    sys = rom.to_control()
    assert (sys.ninputs, sys.noutputs, sys.nstates) == (1, 1, 2)
    assert sys.input_labels == ["u"] and sys.output_labels == ["y_hat"]
    t = np.linspace(0.0, 20.0, 2001)
    u = np.cos(OMEGA * t)  # l(w(t)) from omega0 = (1, 0)
    xi0 = np.array([1.05, -0.04])
    ours = rom.simulate(t, u, xi0, method="RK45", interpolation="linear", **TOL)  # as python-control reads u
    theirs = control.input_output_response(sys, t, u, xi0, solve_ivp_kwargs=TOL, return_states=True)
    np.testing.assert_allclose(theirs.states.T, ours.xi, rtol=0, atol=1e-6)
    np.testing.assert_allclose(theirs.outputs.reshape(-1, 1), ours.y, rtol=0, atol=1e-6)


def test_the_reduced_models_steady_state_matches_the_plant(rom):
    """The moment matched: the plant's steady-state output is the ROM's, Fit close to 1."""
    t = np.linspace(60.0, 70.0, 500)
    plant = mm.simulate(mm.NonlinearSystem.from_control(duffing()), harmonic(), t)
    assert mm.fit_index(plant.y, rom.steady_state_output(plant.omega)) > 0.99


def test_an_ensemble_network_goes_to_control_unchanged():
    """M3 with ensemble=3 and splits=2: the ROM's output through python-control is the members' mean."""
    plant = mm.NonlinearSystem.from_control(duffing())
    data = mm.collect_data(plant, harmonic(), (40.0, 49.0), 300, noise_variance=1e-6, rng=3)
    est = mm.NeuralMoment(tuner="fast", layers=(2,), widths=(8,), n_trainings=6, n_random=3, ensemble=3,
                          splits=2, max_iter=200).fit(data)
    rom = mm.ReducedModel(harmonic(), est, np.array([2.0, 0.0]))
    sys = rom.to_control()
    t = np.linspace(0.0, 5.0, 501)
    xi0 = np.array([1.0, 0.0])
    ours = rom.simulate(t, np.cos(OMEGA * t), xi0, method="RK45", interpolation="linear", **TOL)
    theirs = control.input_output_response(sys, t, np.cos(OMEGA * t), xi0, solve_ivp_kwargs=TOL)
    np.testing.assert_allclose(theirs.outputs.reshape(-1, 1), ours.y, rtol=0, atol=1e-6)
    assert 3 < len(est.members_) <= 6 and est.best_params_["ensemble"] == 3  # twins among them
