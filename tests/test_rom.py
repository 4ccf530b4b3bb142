import numpy as np
import pytest

import momentmatch as mm


@pytest.mark.filterwarnings("ignore::momentmatch.ExtrapolationWarning")  # evaluated off the data on purpose
def test_steady_state_output_is_w_hat(lti, lti_data):
    est = mm.PolynomialMoment(1).fit(lti_data)
    rom = mm.ReducedModel(lti.generator, est, np.array([1.0, 0.0]))
    omega = np.array([[0.3, -0.4], [1.0, 2.0]])
    np.testing.assert_array_equal(rom.steady_state_output(omega), est.predict(omega))
    np.testing.assert_allclose(rom.steady_state_output(omega[0]), est.predict(omega[:1]))


def test_manifold_is_invariant(lti, lti_data):
    """Driven by u = l(w) from xi0 = w0, (8) stays on xi = w and outputs W_hat(w)."""
    est = mm.PolynomialMoment(1).fit(lti_data)
    rom = mm.ReducedModel(lti.generator, est, np.array([1.0, 0.0]))
    t = np.linspace(0.0, 10.0, 101)
    traj = mm.simulate(lti.system, lti.generator, t)
    out = rom.simulate(t, lambda tau: np.array([np.cos(0.7 * tau) + 0.5 * np.sin(0.7 * tau)]), lti.generator.omega0)
    np.testing.assert_allclose(out.xi, traj.omega, atol=1e-6)
    np.testing.assert_allclose(out.y, est.predict(traj.omega), atol=1e-6)
    sampled = rom.simulate(t, traj.u, lti.generator.omega0)  # input samples, interpolated
    np.testing.assert_allclose(sampled.xi, traj.omega, atol=5e-3)


def test_harmonic_rom_with_damping_is_attractive(lti):
    """With l(w) = w1 and delta = (2, 0), e' = (S - delta L) e is stable: the manifold attracts."""
    rom = mm.ReducedModel(lti.generator, lambda w: np.zeros((len(w), 1)), np.array([2.0, 0.0]))
    report = rom.attractivity(30.0, perturbation=0.1, seed=1)
    assert report.attractive and report.final_error < 1e-3 * report.initial_error
    assert rom.is_attractive(30.0)
    # delta = 0 leaves the harmonic error undamped: it neither grows nor returns.
    neutral = mm.ReducedModel(lti.generator, lambda w: np.zeros((len(w), 1)), np.zeros(2))
    assert not neutral.is_attractive(30.0)


def test_f2_s2_reduced_model_is_not_attractive_and_diverges():
    """docs/design.md, "F2": with delta2 = [7/3, 1] the manifold repels; from xi0 = 0 the ROM diverges at once."""
    b = mm.benchmarks.get("s2")
    rom = mm.ReducedModel(b.generator, lambda w: np.zeros((len(w), 1)), b.delta)
    report = rom.attractivity(700.0, seed=0)
    assert not report.attractive and report.diverged_at is not None and report.diverged_at < 600
    carrier = mm.NonlinearSystem(lambda x, u: -x + 0 * u, lambda x, u: x, 1)
    t = np.linspace(0.0, 20.0, 4001)
    drive = mm.simulate(carrier, b.generator, t, method="DOP853", rtol=1e-12, atol=1e-14)
    with pytest.raises(mm.DivergenceError, match=r"reduced model: .*passed the bound 1.41e\+06 at t=") as info:
        rom.simulate(t, drive.u, np.zeros(2))
    assert info.value.t_reached < 10.0


def test_s1_reduced_model_is_locally_attractive():
    b = mm.benchmarks.get("s1")
    rom = mm.ReducedModel(b.generator, lambda w: np.zeros((len(w), 1)), b.delta)
    assert all(rom.is_attractive(15.0, seed=s) for s in range(3))


def test_bad_inputs(lti):
    with pytest.raises(mm.ValidationError, match=r"delta: expected shape \(2,\) or \(2, 1\)"):
        mm.ReducedModel(lti.generator, lambda w: w[:, :1], np.ones(3))
    with pytest.raises(mm.ValidationError, match="moment: expected a fitted estimator"):
        mm.ReducedModel(lti.generator, 3.0, np.ones(2))
    with pytest.raises(mm.ValidationError, match="generator: expected a SignalGenerator"):
        mm.ReducedModel(None, lambda w: w, np.ones(2))
    rom = mm.ReducedModel(lti.generator, lambda w: w[:, :1], np.ones(2))
    with pytest.raises(mm.ValidationError, match=r"xi0: expected shape \(2,\)"):
        rom.simulate([0.0, 1.0], lambda t: np.zeros(1), np.zeros(3))
    with pytest.raises(mm.ValidationError, match=r"u: expected a callable or samples of shape \(2, 1\)"):
        rom.simulate([0.0, 1.0], np.zeros(5), np.zeros(2))
    with pytest.raises(mm.ValidationError, match="t_end: expected a positive finite number"):
        rom.attractivity(-1.0)
    with pytest.raises(mm.ValidationError, match="perturbation: expected a positive finite number"):
        rom.attractivity(1.0, perturbation=0.0)


def test_an_unfitted_or_mismatched_moment_is_refused(lti, lti_data):
    with pytest.raises(mm.NotFittedError, match="PolynomialMoment: not fitted yet"):
        mm.ReducedModel(lti.generator, mm.PolynomialMoment(degree=1), np.ones(2))
    one_state = mm.SignalGenerator(lambda w: -0.0 * w, lambda w: w[:1], [1.0])
    fitted = mm.PolynomialMoment(degree=1).fit(lti_data)
    with pytest.raises(mm.ValidationError, match="moment: fitted on data with d_omega = 2, but the generator has d_omega = 1"):
        mm.ReducedModel(one_state, fitted, np.ones(1))


def test_the_reduced_model_integrates_through_the_package_s_ode_paths(monkeypatch):
    """attractivity and a callable or spline u go through simulation.integrate, |xi| (not |w|) bounded; a
    sampled u held linear, through simulation.integrate_on_grid, with the same bound."""
    import momentmatch.rom as rom_module
    from momentmatch.simulation import integrate, integrate_on_grid

    calls = []

    def recorded(*args, **kwargs):
        calls.append(kwargs["bounded"])
        return integrate(*args, **kwargs)

    def on_grid(*args, **kwargs):
        calls.append(("grid", kwargs["state_bound"]))
        return integrate_on_grid(*args, **kwargs)

    monkeypatch.setattr(rom_module, "integrate", recorded)
    monkeypatch.setattr(rom_module, "integrate_on_grid", on_grid)
    b = mm.benchmarks.get("s1")
    rom = mm.ReducedModel(b.generator, lambda w: w[:, :1], b.delta)  # delta depends on xi: not the exact hold
    rom.attractivity(1.0, seed=0)
    t = np.linspace(0.0, 1.0, 11)
    rom.simulate(t, np.zeros(11), b.generator.omega0, interpolation="cubic")
    rom.simulate(t, np.zeros(11), b.generator.omega0)
    assert calls == [slice(2, 4), slice(0, 2), ("grid", rom._bound(None))]


def _held(t, u, rom, xi0):
    """The linear hold by DOP853 restarted at every sample, rtol 1e-13: bench/sampled_input.py's reference."""
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location("sampled_input", Path(__file__).parents[1] / "bench" /
                                                  "sampled_input.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    return bench.reference(rom, t, u, xi0)


def test_a_sampled_input_is_held_linear_between_samples_by_default():
    """As python-control and scipy's lsim: exact for an LTI model (8), Dormand-Prince on the grid otherwise."""
    rng = np.random.default_rng(0)
    t = np.r_[0.0, np.sort(rng.uniform(0.0, 10.0, 200)), 10.0]  # uneven, as a lab's log
    u = np.cos(t) + 0.01 * rng.standard_normal(t.size)
    S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    gen = mm.SignalGenerator(lambda w: S @ w, lambda w: w[:1], np.array([1.0, 0.0]))
    delta = mm.design_delta(gen)
    lti = mm.ReducedModel(gen, lambda w: w[:, :1], delta)
    reference = _held(t, u, lti, gen.omega0)
    scale = np.abs(reference).max()
    exact = lti.simulate(t, u, gen.omega0)
    assert np.abs(exact.xi - reference).max() < 1e-12 * scale  # the first-order hold: rounding only
    grid = mm.ReducedModel(gen, lambda w: w[:, :1], lambda xi: delta.value).simulate(t, u, gen.omega0)
    assert np.abs(grid.xi - reference).max() < 1e-9 * scale  # below the default rtol
    assert np.array_equal(exact.u[:, 0], u) and np.array_equal(exact.y, exact.xi[:, :1])
    spline = lti.simulate(t, u, gen.omega0, interpolation="cubic")
    assert np.abs(spline.xi - reference).max() > 1e-4 * scale  # a spline through noisy samples is another input
    with pytest.raises(mm.DivergenceError, match=r"reduced model: the state norm .* passed the bound 10 at t="):
        mm.ReducedModel(gen, lambda w: w[:, :1], [-1.0, 0.0]).simulate(t, u, np.zeros(2), bound=10.0)


def test_integrate_bounds_only_the_chosen_components():
    from momentmatch.simulation import integrate

    grow = lambda _t, z: np.array([z[0], -z[1]])  # noqa: E731 - z0 grows like e^t, z1 decays
    sol = integrate(grow, (0.0, 5.0), np.array([1.0, 1.0]), None, state_bound=10.0, bounded=slice(1, 2))
    assert sol.y[0, -1] > 100.0
    with pytest.raises(mm.SimulationError, match="passed the bound 10 at t=") as info:
        integrate(grow, (0.0, 5.0), np.array([1.0, 1.0]), None, state_bound=10.0, bounded=slice(0, 1))
    assert 2.2 < info.value.t_reached < 2.4  # e^t = 10 at t = 2.30


def test_a_sampled_input_is_built_once_and_read_in_constant_time(monkeypatch):
    from scipy.interpolate import CubicSpline

    import momentmatch.rom as rom_module

    t = np.linspace(0.0, 10.0, 101)
    samples = np.column_stack((np.sin(t), np.cos(2 * t)))
    cubic = rom_module.SampledInput(t, samples)
    linear = rom_module.SampledInput(t, samples, "linear")
    reference = CubicSpline(t, samples, axis=0)
    for tau in (0.0, 0.05, 3.3333, 9.99, 10.0, 2.0, 7.5):  # forward, then back: the cursor walks both ways
        np.testing.assert_allclose(cubic(tau), reference(tau), rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(linear(tau), [np.interp(tau, t, c) for c in samples.T], rtol=1e-12, atol=1e-14)
    built = []
    monkeypatch.setattr(rom_module, "CubicSpline", lambda *a, **k: built.append(1) or CubicSpline(*a, **k))
    monkeypatch.setattr(np, "interp", None)  # no search of the grid inside the right-hand side
    S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    gen = mm.SignalGenerator(lambda w: S @ w, lambda w: w[:1], np.array([1.0, 0.0]))
    rom = mm.ReducedModel(gen, lambda w: w[:, :1], [1.0, 0.5])
    grid = np.linspace(0.0, 20.0, 2001)
    sampled = rom.simulate(grid, np.cos(grid), np.zeros(2), interpolation="cubic")
    smooth = rom.simulate(grid, lambda tau: np.array([np.cos(tau)]), np.zeros(2))
    assert built == [1]
    np.testing.assert_allclose(sampled.xi, smooth.xi, atol=1e-7)
    np.testing.assert_array_equal(sampled.u[:, 0], np.cos(grid))
    with pytest.raises(mm.ValidationError, match="interpolation: expected one of linear, cubic"):
        rom.simulate(grid, np.cos(grid), np.zeros(2), interpolation="spline")
