"""predict(omega, return_std=True): M1's least-squares covariance, M2's posterior, M3's calibrated spread."""

import numpy as np
import pytest
from scipy.linalg import cho_factor, cho_solve

import momentmatch as mm
from momentmatch import persist
from momentmatch.estimators.kernel import vanishing_gaussian_kernel
from momentmatch.estimators.neural import bagging
from momentmatch.estimators.neural.architectures import architecture
from momentmatch.estimators.polynomial import graded_independent, polynomial_features

S = np.array([[0.0, 1.0], [-1.0, 0.0]])
GEN = mm.SignalGenerator(lambda w: S @ w, lambda w: w[:1], [1.0, 0.0])
PLANT = mm.NonlinearSystem(lambda x, u: -x - x**3 + u, lambda x, u: x, 1)
#: Off the data's circle (radius 1): inside it, and beyond it.
QUERIES = np.array([[0.0, 0.0], [0.3, -0.2], [0.9, 0.1], [-0.6, 0.8], [1.4, 0.3], [2.5, -1.0]])


@pytest.fixture(scope="module")
def data():
    return mm.collect_data(PLANT, GEN, (20.0, 40.0), 300, noise_variance=1e-4, rng=0)


def _fixed_m2(**kwargs):
    return mm.KernelMoment(sigmas=[0.8], gammas=[1e-6], **kwargs)


def _closed_form_posterior(est, data, omega):
    """a^2 (k(x, x) - k_x^T (K + N gamma I)^-1 k_x), with a^2 = z^T (K + N gamma I)^-1 z / N, computed directly."""
    q, x = data.q / est.input_scale_, np.asarray(omega) / est.input_scale_
    n, lam = len(q), len(q) * est.gamma_
    factor = cho_factor(vanishing_gaussian_kernel(q, q, est.sigma_) + lam * np.eye(n))
    cross = vanishing_gaussian_kernel(x, q, est.sigma_)
    prior = np.diag(vanishing_gaussian_kernel(x, x, est.sigma_))
    a2 = np.sum(data.z * cho_solve(factor, data.z), axis=0) / n
    variance = prior - np.sum(cross * cho_solve(factor, cross.T).T, axis=1)
    return cross @ cho_solve(factor, data.z), np.sqrt(np.maximum(variance, 0.0)[:, None] * a2[None, :]), a2


def test_m2_std_is_the_closed_form_posterior_and_a2_the_marginal_likelihood_estimate(data):
    est = _fixed_m2().fit(data)
    mean, std = est.predict(QUERIES, return_std=True, check_extrapolation=False)
    expected_mean, expected_std, a2 = _closed_form_posterior(est, data, QUERIES)
    np.testing.assert_allclose(est.prior_variance_, a2, rtol=1e-9)
    np.testing.assert_allclose(est.noise_variance_, a2 * len(data.q) * est.gamma_, rtol=1e-9)
    np.testing.assert_allclose(mean, expected_mean, rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(std, expected_std, rtol=1e-6, atol=1e-6 * std.max())
    assert std[0, 0] == 0.0  # the kernel vanishes at the origin, so does the posterior
    _, on_orbit = est.predict(data.omega[:1], return_std=True)
    assert std[-1, 0] > 10 * on_orbit[0, 0]  # far beyond the data the band widens to the prior's


def test_m2_std_matches_scikit_learns_gaussian_process_with_the_same_kernel(data):
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import Kernel

    est = _fixed_m2().fit(data)

    class Vanishing(Kernel):
        def __init__(self, sigma=1.0):
            self.sigma = sigma

        def __call__(self, X, Y=None, eval_gradient=False):
            return vanishing_gaussian_kernel(X, X if Y is None else Y, self.sigma)

        def diag(self, X):
            return np.diag(self(X))

        def is_stationary(self):
            return False

    q = data.q / est.input_scale_
    gp = GaussianProcessRegressor(Vanishing(est.sigma_), alpha=len(q) * est.gamma_, optimizer=None).fit(q, data.z[:, 0])
    gp_mean, gp_std = gp.predict(QUERIES / est.input_scale_, return_std=True)
    mean, std = est.predict(QUERIES, return_std=True, check_extrapolation=False)
    np.testing.assert_allclose(mean[:, 0], gp_mean, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(std[:, 0], gp_std * np.sqrt(est.prior_variance_[0]), rtol=1e-5, atol=1e-6 * std.max())


def test_m2_low_rank_path_keeps_the_nystroem_residual_and_matches_the_exact_posterior(data):
    exact = _fixed_m2(solver="exact").fit(data)
    low = _fixed_m2(solver="low-rank").fit(data)
    _, closed, _ = _closed_form_posterior(exact, data, QUERIES)
    for est in (exact, low):
        mean, std = est.predict(QUERIES, return_std=True, check_extrapolation=False)
        np.testing.assert_allclose(std, closed, rtol=1e-6, atol=1e-6 * closed.max())
        assert std[0, 0] == 0.0
    # Far from every pivot the subset of regressors' variance vanishes; DTC's keeps the prior's.
    far = np.array([[4.0, 4.0]])
    _, std = low.predict(far, return_std=True, check_extrapolation=False)
    prior = -np.expm1(-np.sum((far / low.input_scale_) ** 2) / low.sigma_**2)
    np.testing.assert_allclose(std[0, 0] ** 2, low.prior_variance_[0] * prior, rtol=1e-6)


def test_m2_std_is_cached_after_the_first_call_and_forgotten_by_the_next_fit(data):
    est = _fixed_m2().fit(data)
    assert not hasattr(est, "_std_cache")
    first = est.predict(QUERIES, return_std=True, check_extrapolation=False)[1]
    assert hasattr(est, "_std_cache")
    np.testing.assert_array_equal(est.predict(QUERIES, return_std=True, check_extrapolation=False)[1], first)
    est.set_params(sigmas=[0.5]).fit(data)
    assert not hasattr(est, "_std_cache")


def _normal_equations_std(est, data, omega, columns, largest=None):
    """s^2 phi^T (Phi^T Phi)^-1 phi on ``columns``, plus the squared gap to the fit on ``largest`` (BIC's bias)."""
    def fitted(cols):
        phi = polynomial_features(data.q / est.input_scale_, est.exponents_)[:, cols]
        x = polynomial_features(np.asarray(omega) / est.input_scale_, est.exponents_)[:, cols]
        return phi, x, np.linalg.solve(phi.T @ phi, phi.T @ data.z)

    phi, x, theta = fitted(columns)
    s2 = np.sum((data.z - phi @ theta) ** 2, axis=0) / (len(phi) - phi.shape[1])
    leverage = np.sum(x * np.linalg.solve(phi.T @ phi, x.T).T, axis=1)
    variance = leverage[:, None] * s2[None, :]
    if largest is not None:
        _, x_all, theta_all = fitted(largest)
        variance = variance + (x @ theta - x_all @ theta_all) ** 2
    return np.sqrt(variance), s2


@pytest.mark.parametrize("kwargs", [{}, {"degree": 3, "selection": None}])
def test_m1_std_is_the_least_squares_prediction_covariance(kwargs):
    # A full 2-D cloud: no orbit identity, so every monomial is independent on the data.
    rng = np.random.default_rng(1)
    omega = rng.uniform(-1.0, 1.0, (200, 2))
    z = (omega[:, :1] - 0.5 * omega[:, 1:] ** 3 + 0.01 * rng.standard_normal((200, 1)))
    data = mm.Dataset(np.arange(200.0), omega, z)
    est = mm.PolynomialMoment(**kwargs).fit(data)
    # With BIC, the gap to the largest candidate (all 20 monomials, independent on a cloud) is its bias.
    largest = np.arange(len(est.exponents_)) if kwargs.get("selection", "bic") else None
    expected, s2 = _normal_equations_std(est, data, QUERIES[:4], est.used_, largest)
    assert (largest is None) == (not est.bias_coef_.any())
    np.testing.assert_allclose(est.noise_variance_, s2, rtol=1e-9)
    mean, std = est.predict(QUERIES[:4], return_std=True, check_extrapolation=False)
    np.testing.assert_array_equal(mean, est.predict(QUERIES[:4], check_extrapolation=False))
    np.testing.assert_allclose(std, expected, rtol=1e-8)
    assert std[0, 0] == 0.0  # every monomial vanishes at 0


def _pseudo_inverse_std(est, data, omega, columns):
    """The same covariance by the SVD: stable where the columns are nearly dependent (an orbit's identities)."""
    phi = polynomial_features(data.q / est.input_scale_, est.exponents_)[:, columns]
    x = polynomial_features(np.asarray(omega) / est.input_scale_, est.exponents_)[:, columns]
    return np.sqrt(np.sum((x @ np.linalg.pinv(phi, rcond=1e-15)) ** 2, axis=1)[:, None] * est.noise_variance_)


def test_m1_as_printed_and_on_an_orbit_uses_the_columns_it_solves_for(data):
    # Backslash's basic solution takes 18 of the 20 monomials on this circle, whose identities hold only
    # up to the integrator's accuracy: off the orbit its band is as wide as its extrapolation is wild.
    printed = mm.PolynomialMoment(selection=None, solver="backslash").fit(data)
    _, std = printed.predict(QUERIES, return_std=True, check_extrapolation=False)
    np.testing.assert_allclose(std, _pseudo_inverse_std(printed, data, QUERIES, printed.used_), rtol=1e-4)
    _, on_orbit = printed.predict(data.omega[:50], return_std=True)
    assert std[-1, 0] > 1e3 * on_orbit.max()
    bic = mm.PolynomialMoment().fit(data)
    kept, _ = graded_independent(polynomial_features(data.q / bic.input_scale_, bic.exponents_))
    expected, _ = _normal_equations_std(bic, data, QUERIES, bic.used_, kept)
    np.testing.assert_allclose(bic.predict(QUERIES, return_std=True, check_extrapolation=False)[1], expected,
                               rtol=1e-6)
    # lstsq's minimum-norm solution on dependent monomials: the covariance Phi^+ Phi^+T.
    lstsq = mm.PolynomialMoment(selection=None).fit(data)
    phi = polynomial_features(data.q / lstsq.input_scale_, lstsq.exponents_)
    x = polynomial_features(QUERIES / lstsq.input_scale_, lstsq.exponents_)
    pinv = np.linalg.pinv(phi, rcond=lstsq.rcond)
    leverage = np.sum((x @ pinv) ** 2, axis=1)
    _, std = lstsq.predict(QUERIES, return_std=True, check_extrapolation=False)
    np.testing.assert_allclose(std[:, 0], np.sqrt(leverage * lstsq.noise_variance_[0]), rtol=1e-6)


@pytest.mark.parametrize("make", [mm.PolynomialMoment, _fixed_m2])
def test_the_std_has_the_means_shape_also_for_one_dimensional_y(make, data):
    est = make().fit(data.omega, data.z[:, 0])
    mean, std = est.predict(QUERIES, return_std=True, check_extrapolation=False)
    assert mean.shape == std.shape == (len(QUERIES),)
    np.testing.assert_array_equal(mean, est.predict(QUERIES, check_extrapolation=False))
    two = mm.Dataset(data.t, data.omega, np.column_stack((data.z[:, 0], 3 * data.z[:, 0])))
    mean, std = make().fit(two).predict(QUERIES, return_std=True, check_extrapolation=False)
    assert mean.shape == std.shape == (len(QUERIES), 2)
    np.testing.assert_allclose(std[:, 1], 3 * std[:, 0], rtol=1e-6)  # the band scales with its output


@pytest.mark.parametrize("make", [mm.PolynomialMoment, _fixed_m2, lambda: _fixed_m2(solver="low-rank")])
def test_save_and_load_keep_what_return_std_needs(make, data, tmp_path):
    est = make().fit(data)
    expected = est.predict(QUERIES, return_std=True, check_extrapolation=False)
    est.save(tmp_path / "model")
    loaded = mm.load(tmp_path / "model")
    for got, want in zip(loaded.predict(QUERIES, return_std=True, check_extrapolation=False), expected):
        np.testing.assert_array_equal(got, want)


def test_a_model_of_format_2_1_predicts_and_asks_for_a_new_fit_for_its_std(data):
    est = mm.PolynomialMoment().fit(data)
    state = est.to_state()
    for name in ("noise_variance_", "covariance_factor_", "bias_coef_"):  # what a 2.1 file lacks
        del state["learned"][name]
    est = mm.PolynomialMoment.from_state(persist.upgraded("PolynomialMoment", state, "2.1"))
    with pytest.raises(mm.ValidationError, match="return_std.*noise_variance_.*fit it again"):
        est.predict(QUERIES, return_std=True, check_extrapolation=False)
    est.predict(QUERIES, check_extrapolation=False)  # the mean needs nothing new


def test_the_reduced_models_steady_state_output_has_the_estimators_band(data):
    est = _fixed_m2().fit(data)
    rom = mm.ReducedModel(GEN, est, np.array([1.0, 0.0]))
    mean, std = rom.steady_state_output(data.omega[:3], return_std=True)
    expected = est.predict(data.omega[:3], return_std=True)
    np.testing.assert_array_equal(mean, expected[0])
    np.testing.assert_array_equal(std, expected[1])
    plain = mm.ReducedModel(GEN, lambda w: w[:, :1], np.array([1.0, 0.0]))
    with pytest.raises(mm.ValidationError, match="return_std.*no standard deviation"):
        plain.steady_state_output(QUERIES, return_std=True)


NETWORK = dict(max_iter=40, seed=2)


def test_m3_std_is_the_calibrated_spread_of_its_members(lti_data, monkeypatch):
    monkeypatch.setattr(bagging, "TWIN_TOLERANCE", np.inf)  # keep every twin of these short trainings
    search = mm.FastSearch(space=mm.SearchSpace(layers=(2,), widths=(8,)), n_trainings=6, n_random=3, splits=3,
                           candidates=1, screen_splits=0)
    est = mm.NeuralMoment(search=search, **NETWORK).fit(lti_data)
    assert len(est.members_) == 3
    omega = lti_data.omega[::40]
    mean, std = est.predict(omega, return_std=True)
    q = omega / est.input_scale_
    outputs = np.array([architecture(name).forward(w, q, est.activation_)
                        for w, name in zip(est.members_, est.member_architectures_)])
    np.testing.assert_array_equal(mean, est.predict(omega))
    np.testing.assert_allclose(std, bagging.SPREAD_FACTOR * outputs.std(axis=0, ddof=1), rtol=1e-12)
    _, at_origin = est.predict(np.zeros((1, 2)), return_std=True, check_extrapolation=False)
    assert at_origin[0, 0] == 0.0  # bias-free networks all give 0 there


def test_m3_with_one_network_says_what_to_set(lti_data):
    search = mm.Fixed(L=2, n1=8, rho=1.0, lam=1e-6, learning_rate=1e-3)
    est = mm.NeuralMoment(search=search, **NETWORK).fit(lti_data)
    with pytest.raises(mm.ValidationError, match="return_std.*one network.*FastSearch.*splits >= 2"):
        est.predict(lti_data.omega[:3], return_std=True)


@pytest.mark.parametrize("solver", ["exact", "low-rank"])
def test_m2s_mean_is_predicts_bit_for_bit_across_chunks_and_outputs(solver, data):
    two = mm.Dataset(data.t, data.omega, np.column_stack((data.z[:, 0], -data.z[:, 0] ** 2)))
    est = _fixed_m2(solver=solver).fit(two)
    omega = np.random.default_rng(3).uniform(-1.2, 1.2, (5000, 2))  # more than one chunk of 2048
    mean, std = est.predict(omega, return_std=True, check_extrapolation=False)
    np.testing.assert_array_equal(mean, est.predict(omega, check_extrapolation=False))
    assert std.shape == mean.shape and np.all(np.isfinite(std)) and np.all(std >= 0)


def test_m2_at_gammas_floor_keeps_a_finite_band_that_opens_away_from_the_data(data):
    est = mm.KernelMoment(sigmas=[0.8], gammas=[1e-12]).fit(data)
    mean, std = est.predict(QUERIES, return_std=True, check_extrapolation=False)
    _, closed, a2 = _closed_form_posterior(est, data, QUERIES)
    assert np.all(np.isfinite(std)) and std[0, 0] == 0.0
    assert a2[0] > 1e4 * est.noise_variance_[0]  # a^2 = s^2 / (N gamma): the prior is wide
    _, on_orbit = est.predict(data.omega[:20], return_std=True)
    assert std[-1, 0] > 100 * on_orbit.max()


def test_a_low_rank_fit_after_an_exact_one_keeps_only_its_own_factors(data):
    est = _fixed_m2(solver="low-rank").fit(data)
    assert est.pivot_factor_.shape == est.posterior_factor_.shape
    est.set_params(solver="exact").fit(data)
    assert not hasattr(est, "pivot_factor_") and not hasattr(est, "posterior_factor_")
    assert "posterior_factor_" not in est.to_state()["learned"]


def test_m1_with_no_degree_of_freedom_left_gives_an_unknown_band_but_zero_at_the_origin():
    omega = np.random.default_rng(2).uniform(-1.0, 1.0, (5, 2))
    est = mm.PolynomialMoment(degree=2, selection=None).fit(omega, omega[:, 0] ** 2)  # 5 monomials, 5 samples
    _, std = est.predict(np.array([[0.0, 0.0], [0.5, 0.1]]), return_std=True, check_extrapolation=False)
    assert std[0] == 0.0 and std[1] == np.inf


def test_m2s_std_is_the_same_in_any_block_of_the_solves(data, monkeypatch):
    from momentmatch.estimators import kernel

    est = _fixed_m2().fit(data)
    omega = np.random.default_rng(4).uniform(-1.2, 1.2, (5000, 2))
    mean, std = est.predict(omega, return_std=True, check_extrapolation=False)
    monkeypatch.setattr(kernel, "_SOLVE_FLOATS", 1)  # one predict chunk a block: three blocks, the last short
    small_mean, small_std = est.predict(omega, return_std=True, check_extrapolation=False)
    np.testing.assert_array_equal(small_mean, mean)
    np.testing.assert_allclose(small_std, std, rtol=1e-9, atol=1e-12)


def test_an_estimator_without_a_std_says_so_in_a_validation_error(data):
    class NoBand(mm.PolynomialMoment):
        _predict_std = mm.MomentEstimator._predict_std

    est = NoBand().fit(data)
    with pytest.raises(mm.ValidationError, match="return_std.*NoBand gives no standard deviation"):
        est.predict(data.omega[:2], return_std=True)
