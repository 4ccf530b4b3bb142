"""partial_fit over a moving window (estimators/window.py): the on-line estimate against batch fits.

The stream is a closed form: ``w(t) = (sin t, cos t)``, whose orbit is the unit circle
(period 2 pi), and an output that is a moment of known terms times a decaying
transient, plus noise. The window's estimate must equal the batch fit of the same
last ``window`` samples with the same input scale (and terms, or sigma and gamma).
"""

from __future__ import annotations

import pickle

import numpy as np
import pytest

import momentmatch as mm
from momentmatch.estimators import window as window_module

#: The batch twins fit a window of a few periods: the steady-state test cannot judge them, and need not.
pytestmark = pytest.mark.filterwarnings("ignore::momentmatch.SteadyStateWarning")

#: Independent on the circle: w1, w2, w1^3 (a sin 3t part) and w1^2 w2 (a cos 3t part).
TERMS = [[1, 0], [0, 1], [3, 0], [2, 1]]
COEF = np.array([0.5, -0.2, 0.3, 0.1])
PERIOD = 2 * np.pi


def stream(n, dt=0.05, noise=1e-3, decay=50.0, seed=0):
    """``(t, omega, z)``: n samples of the closed-form stream."""
    t = np.arange(n) * dt
    omega = np.column_stack([np.sin(t), np.cos(t)])
    features = np.prod(omega[:, None, :] ** np.array(TERMS)[None], axis=2)
    z = features @ COEF * (1.0 + np.exp(-t / decay)) + noise * np.random.default_rng(seed).standard_normal(n)
    return t, omega, z[:, None]


#: Fixed points on the orbit and off it, where the estimates are compared.
POINTS = np.column_stack([np.sin(np.linspace(0, 7, 50)), 1.1 * np.cos(np.linspace(0, 7, 50))])


def relative_gap(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def batch_twin(est, t, omega, z, **params):
    """The batch fit of the window's last samples, with the window's scale and its choices."""
    w = est.window
    cls = type(est)
    return cls(**params, input_scale=est.input_scale_).fit(mm.Dataset(t[-w:], omega[-w:], z[-w:]))


def test_m1_after_1e5_single_samples_equals_the_batch_fit_of_the_last_window():
    t, omega, z = stream(100_000)
    est = mm.PolynomialMoment(terms=TERMS, window=300, period=PERIOD)
    for i in range(t.size):
        est.partial_fit(omega[i], z[i], t=t[i])
    twin = batch_twin(est, t, omega, z, terms=TERMS)
    assert relative_gap(est.predict(POINTS, check_extrapolation=False),
                        twin.predict(POINTS, check_extrapolation=False)) < 1e-9
    np.testing.assert_allclose(est.noise_variance_, twin.noise_variance_, rtol=1e-9)
    np.testing.assert_allclose(est.predict(POINTS, return_std=True, check_extrapolation=False)[1],
                               twin.predict(POINTS, return_std=True, check_extrapolation=False)[1], rtol=1e-9)
    assert est.best_params_ == twin.best_params_
    # The transient has decayed: the estimate's change per period is the noise's own size.
    assert est.converged_ and est.history_[-1, 2] < 1e-3 and est.history_[-1, 3] < 1.5
    np.testing.assert_allclose(np.diff(est.history_[:, 0]), PERIOD, atol=0.05)  # once a period, at a sample


@pytest.mark.parametrize("make, params", [
    (mm.PolynomialMoment, {"terms": TERMS}),
    (mm.KernelMoment, {"sigmas": [1.0], "gammas": [1e-6]}),
])
def test_in_batches_of_any_size_equals_single_samples_and_the_batch_fit(make, params):
    t, omega, z = stream(3000)
    singles = make(**params, window=250, period=PERIOD)
    for i in range(t.size):
        singles.partial_fit(omega[i], z[i], t=t[i])
    batches = make(**params, window=250, period=PERIOD)
    edges = np.unique(np.concatenate([[0], np.random.default_rng(1).integers(1, t.size, 40), [t.size]]))
    for lo, hi in zip(edges[:-1], edges[1:]):
        batches.partial_fit(omega[lo:hi], z[lo:hi], t=t[lo:hi])
    twin = batch_twin(singles, t, omega, z, **params)
    for est in (singles, batches):
        assert relative_gap(est.predict(POINTS, check_extrapolation=False),
                            twin.predict(POINTS, check_extrapolation=False)) < 1e-9
    np.testing.assert_array_equal(singles.input_scale_, batches.input_scale_)
    np.testing.assert_allclose(singles.history_, batches.history_, rtol=1e-9)


def test_m1_rank_deficient_start_says_how_many_samples_are_still_needed():
    t, omega, z = stream(50)
    est = mm.PolynomialMoment(terms=TERMS, window=20, input_scale=[1.0, 1.0], period=PERIOD)
    est.partial_fit(omega[:2], z[:2], t=t[:2])
    with pytest.raises(mm.NotFittedError, match="needs 2 more samples"):
        est.predict(POINTS)
    assert not hasattr(est, "coef_") and not est.__sklearn_is_fitted__()
    # Four samples at one state give the four terms rank 1: still no estimate, one sample at a time.
    same = mm.PolynomialMoment(terms=TERMS, window=20, input_scale=[1.0, 1.0], period=PERIOD)
    same.partial_fit(np.repeat(omega[:1], 6, axis=0), np.repeat(z[:1], 6, axis=0), t=t[:6])
    with pytest.raises(mm.NotFittedError, match="needs 1 more sample "):
        same.predict(POINTS)
    same.partial_fit(omega[6:12], z[6:12], t=t[6:12])
    twin = mm.PolynomialMoment(terms=TERMS, input_scale=[1.0, 1.0]).fit(
        np.vstack([np.repeat(omega[:1], 6, axis=0), omega[6:12]]), np.vstack([np.repeat(z[:1], 6, axis=0), z[6:12]]))
    assert relative_gap(same.predict(POINTS, check_extrapolation=False),
                        twin.predict(POINTS, check_extrapolation=False)) < 1e-9


def test_m1_without_a_scale_waits_for_its_first_full_window_and_keeps_its_independent_monomials():
    from momentmatch.estimators.polynomial import graded_independent, monomial_exponents, polynomial_features

    t, omega, z = stream(400)
    est = mm.PolynomialMoment(window=200, period=PERIOD)
    est.partial_fit(omega[:150], z[:150], t=t[:150])
    with pytest.raises(mm.NotFittedError, match=r"needs 50 more samples .*first full window fixes the input scale"):
        est.predict(POINTS)
    est.partial_fit(omega[150:], z[150:], t=t[150:])
    first = mm.PolynomialMoment().fit(mm.Dataset(t[:200], omega[:200], z[:200]))
    np.testing.assert_array_equal(est.input_scale_, first.input_scale_)
    # Every monomial of degree 1 to 5 that is independent on the circle: 11 of the 20, in order of degree.
    exponents = monomial_exponents(2, 5)
    kept, _ = graded_independent(polynomial_features(omega[:200] / first.input_scale_, exponents))
    assert est.best_params_["terms"] == exponents[kept].tolist() and len(kept) == 11
    twin = batch_twin(est, t, omega, z, terms=est.best_params_["terms"])
    assert relative_gap(est.predict(POINTS, check_extrapolation=False),
                        twin.predict(POINTS, check_extrapolation=False)) < 1e-9


def test_m1_terms_that_depend_on_each_other_on_the_orbit_are_refused_at_the_first_full_window():
    t, omega, z = stream(300)
    est = mm.PolynomialMoment(degree=5, selection=None, window=100, period=PERIOD)
    with pytest.raises(mm.ValidationError, match="selection: selection=None keeps every monomial .*span 11 functions"):
        est.partial_fit(omega, z, t=t)


@pytest.mark.parametrize("gamma, tol", [(1e-6, 1e-9), (1e-10, 1e-7)])
def test_m2_after_single_samples_equals_the_batch_fit_of_the_last_window(gamma, tol):
    t, omega, z = stream(100_000 if gamma > 1e-8 else 3000)
    est = mm.KernelMoment(sigmas=[1.0], gammas=[gamma], window=60, period=PERIOD)
    for i in range(t.size):
        est.partial_fit(omega[i], z[i], t=t[i])
    twin = batch_twin(est, t, omega, z, sigmas=[1.0], gammas=[gamma])
    assert relative_gap(est.predict(POINTS, check_extrapolation=False),
                        twin.predict(POINTS, check_extrapolation=False)) < tol
    np.testing.assert_allclose(est.predict(POINTS, return_std=True, check_extrapolation=False)[1],
                               twin.predict(POINTS, return_std=True, check_extrapolation=False)[1], rtol=1e-6)
    np.testing.assert_allclose(est.prior_variance_, twin.prior_variance_, rtol=tol)


def test_m2_cross_validates_its_first_full_window_then_keeps_sigma_and_gamma():
    t, omega, z = stream(700)
    grids = dict(sigmas=[0.5, 1.0, 2.0], gammas=[1e-8, 1e-6, 1e-4], n_folds=3, n_repeats=1)
    est = mm.KernelMoment(**grids, window=300, period=PERIOD)
    est.partial_fit(omega[:299], z[:299], t=t[:299])
    with pytest.raises(mm.NotFittedError, match="needs 1 more sample "):
        est.predict(POINTS)
    est.partial_fit(omega[299:], z[299:], t=t[299:])
    first = mm.KernelMoment(**grids).fit(mm.Dataset(t[:300], omega[:300], z[:300]))
    assert est.best_params_ == first.best_params_ and est.cv_results_["best_index"] == first.cv_results_["best_index"]
    twin = batch_twin(est, t, omega, z, sigmas=[est.sigma_], gammas=[est.gamma_])
    assert relative_gap(est.predict(POINTS, check_extrapolation=False),
                        twin.predict(POINTS, check_extrapolation=False)) < 1e-9


def test_sliding_qr_keeps_the_factor_of_exactly_the_window_rows():
    rows = np.random.default_rng(3).standard_normal((500, 5))
    factor = window_module.SlidingQR(5)
    start = 0
    for stop in (7, 40, 41, 100, 230, 231, 400, 500):
        factor.append(rows[start:stop])
        factor.remove_oldest(max(0, factor.n_rows - 90))
        start = stop
        window = rows[max(0, stop - 90):stop]
        r = factor.factor()
        np.testing.assert_allclose(r.T @ r, window.T @ window, rtol=1e-11, atol=1e-11)
        assert np.array_equal(r, np.triu(r))


def test_sliding_cholesky_updates_equal_a_fresh_factor():
    def kernel(a, b):
        return np.exp(-np.sum((a[:, None] - b[None]) ** 2, axis=2))
    inputs = np.random.default_rng(4).standard_normal((300, 2))
    factor = window_module.SlidingCholesky(kernel, 1e-3, refresh_after=10**9)  # no refresh: updates alone
    factor.reset(inputs[:50])
    for start in range(50, 300, 17):
        factor.update(inputs[start:start + 17], remove=min(17, 300 - start))
        window = factor.inputs
        gram = kernel(window, window) + 1e-3 * np.eye(window.shape[0])
        np.testing.assert_allclose(factor.factor.T @ factor.factor, gram, atol=1e-12)
    np.testing.assert_array_equal(factor.inputs, inputs[-50:])


def test_partial_fit_exists_only_with_a_window():
    assert not hasattr(mm.PolynomialMoment(), "partial_fit") and not hasattr(mm.KernelMoment(), "partial_fit")
    assert not hasattr(mm.NeuralMoment(), "partial_fit")
    assert hasattr(mm.PolynomialMoment(window=10), "partial_fit")
    with pytest.raises(AttributeError, match="pass window=w"):
        mm.PolynomialMoment().partial_fit(np.zeros((1, 2)), np.zeros(1))


@pytest.mark.parametrize("params, calls, message", [
    ({"window": 1}, [], "window: expected an integer >= 2"),
    ({"window": 10, "period": -1.0}, [], "period: expected None or a positive number"),
    ({"window": 10, "convergence_tol": 0.0}, [], "convergence_tol: expected a positive number"),
    ({"window": 10, "input_scale": [1.0]}, [], "input_scale: expected None or 2 positive numbers"),
    ({"window": 10}, [dict(t=[1.0])], r"t: expected increasing sample times, later than the stream's last one \(1.0\)"),
    ({"window": 10}, [dict(t=None)], "t: expected sample times in every call of the stream or in none"),
    ({"window": 10}, [dict(X=np.zeros((1, 3)), t=[2.0])], "X: expected 2 columns, as in the stream's first call"),
    ({"window": 10}, [dict(y=np.zeros((1, 2)), t=[2.0])], "y: expected 1 outputs a sample"),
    ({"window": 10}, [dict(X=np.array([np.nan, 1.0]), t=[2.0])], "X: expected finite values"),
    ({"window": 10}, [dict(y=float("inf"), t=[2.0])], "y: expected finite values"),
])
def test_bad_stream_input_names_the_field(params, calls, message):
    est = mm.PolynomialMoment(terms=TERMS, **params)
    with pytest.raises(mm.ValidationError, match=message):
        est.partial_fit(np.array([[0.0, 1.0]]), np.array([[0.5]]), t=[1.0])
        for call in calls:
            call = {"X": np.array([[0.1, 0.9]]), "y": np.array([[0.4]]), **call}
            est.partial_fit(call["X"], call["y"], t=call["t"])


def test_no_period_warns_and_leaves_the_history_empty():
    t, omega, z = stream(200)
    est = mm.PolynomialMoment(terms=TERMS, window=50)
    with pytest.warns(mm.MomentMatchWarning, match="no period is known"):
        est.partial_fit(omega, z, t=t)
    assert est.history_.shape == (0, 4) and est.converged_ is False
    assert est.predict(POINTS[:2], check_extrapolation=False).shape == (2, 1)


def test_a_dataset_gives_the_times_and_its_generators_period(lti):
    data = mm.collect_data(lti.system, lti.generator, (0.0, 60.0), 1200, noise_variance=1e-6, rng=0)
    est = mm.PolynomialMoment(terms=[[1, 0], [0, 1]], window=200)
    est.partial_fit(data)
    np.testing.assert_allclose(np.diff(est.history_[:, 0]), lti.generator.period(), atol=0.06)
    # An LTI plant: the moment is C Pi, which the window recovers once the transient has left it.
    assert est.converged_
    np.testing.assert_allclose(est.user_coef_[:, 0], lti.moment_matrix.ravel(), atol=1e-3)


def test_fit_ends_the_stream_and_save_load_keeps_the_estimate(tmp_path):
    t, omega, z = stream(1000)
    est = mm.PolynomialMoment(terms=TERMS, window=200, period=PERIOD)
    est.partial_fit(omega, z, t=t)
    expected = est.predict(POINTS, check_extrapolation=False)
    est.save(tmp_path / "m1")
    loaded = mm.load(tmp_path / "m1")
    np.testing.assert_array_equal(loaded.predict(POINTS, check_extrapolation=False), expected)
    np.testing.assert_array_equal(loaded.coverage(POINTS), est.coverage(POINTS))  # the window's data region
    np.testing.assert_array_equal(loaded.history_, est.history_)
    assert loaded.converged_ == est.converged_
    copy = pickle.loads(pickle.dumps(est))
    np.testing.assert_array_equal(copy.predict(POINTS), expected)
    est.fit(mm.Dataset(t, omega, z))
    assert not hasattr(est, "history_") and not hasattr(est, "_stream")
    twin = mm.PolynomialMoment(terms=TERMS).fit(mm.Dataset(t, omega, z))
    np.testing.assert_array_equal(est.coef_, twin.coef_)


def test_input_scale_fixes_the_scale_of_a_batch_fit(lti_data):
    est = mm.PolynomialMoment(input_scale=[2.0, 3.0]).fit(lti_data)
    np.testing.assert_array_equal(est.input_scale_, [2.0, 3.0])
    own = mm.PolynomialMoment().fit(lti_data)
    np.testing.assert_allclose(est.predict(lti_data.omega), own.predict(lti_data.omega), rtol=1e-8, atol=1e-10)
    with pytest.raises(mm.ValidationError, match="input_scale: expected None or 2 positive numbers"):
        mm.KernelMoment(input_scale=[1.0, 0.0]).fit(lti_data)


def test_m2_learned_attributes_read_between_samples_are_the_current_windows():
    t, omega, z = stream(400)
    est = mm.KernelMoment(sigmas=[1.0], gammas=[1e-6], window=60, period=PERIOD)
    for i in range(t.size):
        est.partial_fit(omega[i], z[i], t=t[i])
        if i in (100, 205, 399):  # mid-block: the factor catches up when read
            np.testing.assert_array_equal(est.centers_, omega[i - 59:i + 1] / est.input_scale_)
            twin = batch_twin(est, t[:i + 1], omega[:i + 1], z[:i + 1], sigmas=[1.0], gammas=[1e-6])
            np.testing.assert_allclose(est.coef_, twin.coef_, rtol=1e-7, atol=1e-9)


def test_an_interrupt_inside_an_update_is_mended_at_the_next_one(monkeypatch):
    t, omega, z = stream(2000)
    est = mm.PolynomialMoment(terms=TERMS, window=300, period=PERIOD)
    est.partial_fit(omega[:500], z[:500], t=t[:500])
    update = type(est)._window_update

    def interrupted(self, stream, count):
        stream.factor.append(np.ones((1, 5)))  # half done: a row that is no sample
        raise KeyboardInterrupt
    monkeypatch.setattr(type(est), "_window_update", interrupted)
    with pytest.raises(KeyboardInterrupt):
        est.partial_fit(omega[500:540], z[500:540], t=t[500:540])  # a block: the factor's update is interrupted
    monkeypatch.setattr(type(est), "_window_update", update)
    for i in range(540, t.size):
        est.partial_fit(omega[i], z[i], t=t[i])
    twin = batch_twin(est, t, omega, z, terms=TERMS)
    assert relative_gap(est.predict(POINTS, check_extrapolation=False),
                        twin.predict(POINTS, check_extrapolation=False)) < 1e-9


def test_a_window_that_cannot_estimate_the_noise_is_refused():
    t, omega, z = stream(50)
    with pytest.raises(mm.ValidationError, match="window: window=4 does not exceed the 4 terms it fits"):
        mm.PolynomialMoment(terms=TERMS, input_scale=[1.0, 1.0], window=4).partial_fit(omega, z, t=t)
    with pytest.raises(mm.ValidationError, match="window: window=5 is shorter than n_folds=10"):
        mm.KernelMoment(window=5).partial_fit(omega, z, t=t)


def test_a_failed_first_call_keeps_the_earlier_fit():
    t, omega, z = stream(300)
    est = mm.PolynomialMoment(terms=TERMS, window=100, period=PERIOD).fit(mm.Dataset(t, omega, z))
    coef = est.coef_.copy()
    with pytest.raises(mm.ValidationError, match="t: expected increasing sample times"):
        est.partial_fit(omega[:3], z[:3], t=[0.0, 2.0, 1.0])
    np.testing.assert_array_equal(est.coef_, coef)
    assert not hasattr(est, "_stream")


def test_a_period_below_the_times_resolution_is_refused_not_looped_on():
    t, omega, z = stream(400)
    est = mm.PolynomialMoment(terms=TERMS, window=100, period=1e-9)
    with pytest.raises(mm.ValidationError, match="period: 1e-09 is below the resolution of the sample times"):
        est.partial_fit(omega, z, t=t + 1.7e9)
