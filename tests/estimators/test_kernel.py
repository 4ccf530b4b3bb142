import warnings

import numpy as np
import pytest

import momentmatch as mm
from momentmatch.estimators.kernel import DEFAULT_SIGMAS, low_rank_factor, monte_carlo_folds, vanishing_gaussian_kernel
from momentmatch.estimators import kernel as kernel_module


def test_m2_fits_the_lti_moment_on_noise_free_data(lti, lti_data):
    # Without noise the CV wants no regularization: the smallest gamma, with a warning.
    with pytest.warns(mm.GridBoundaryWarning, match="gamma=1e-12, the lower end") as caught:
        est = mm.KernelMoment().fit(lti_data)
    assert caught[0].filename == __file__
    test = mm.simulate(lti.system, lti.generator, np.linspace(50.0, 60.0, 500))
    assert mm.fit_index(test.y, est.predict(test.omega)) >= 0.999
    np.testing.assert_allclose(est.predict(test.omega), test.omega @ lti.moment_matrix.T, atol=1e-3)


def test_vanishing_kernel_is_zero_at_origin_and_positive_semidefinite():
    rng = np.random.default_rng(0)
    a = rng.normal(size=(60, 2))
    k = vanishing_gaussian_kernel(a, a, 0.8)
    assert np.all(vanishing_gaussian_kernel(np.zeros((1, 2)), a, 0.8) == 0.0)
    assert np.linalg.eigvalsh(k).min() > -1e-12
    # It is the Gaussian kernel conditioned on 0: k0(a,b) - k0(a,0) k0(0,b).
    sq = ((a[:, None, :] - a[None, :, :]) ** 2).sum(-1)
    k0 = np.exp(-sq / (2 * 0.8**2))
    k0a = np.exp(-(a**2).sum(1) / (2 * 0.8**2))
    np.testing.assert_allclose(k, k0 - np.outer(k0a, k0a), atol=1e-14)


def test_low_rank_factor_reproduces_the_kernel_matrix():
    a = np.random.default_rng(1).normal(size=(200, 2))
    k = vanishing_gaussian_kernel(a, a, 1.0)
    factor = low_rank_factor(k)
    assert factor.shape[1] < 200
    np.testing.assert_allclose(factor @ factor.T, k, atol=1e-10)


def test_m2_fast_cross_validation_equals_brute_force():
    """The per-(sigma, fold) eigendecomposition path equals solving each fold directly."""
    b = mm.benchmarks.get("s2")
    data = mm.collect_data(b.system, b.generator, (400.0, 420.0), 200, noise_variance=b.noise_variance,
                           x0=b.sample_x0(0), rng=0)
    sigmas, gammas = np.array([0.3, 1.0, 3.0]), np.array([1e-9, 1e-6, 1e-3])
    est = mm.KernelMoment(sigmas=sigmas, gammas=gammas, n_folds=5, n_repeats=2, seed=4)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mm.GridBoundaryWarning)
        est.fit(data)
    q, z = data.q / est.input_scale_, np.asarray(data.z)
    folds = monte_carlo_folds(len(q), 5, 2, 4)
    brute = np.zeros((3, 3))
    for i, sigma in enumerate(sigmas):
        for j, gamma in enumerate(gammas):
            errs = []
            for val in folds:
                train = np.setdiff1d(np.arange(len(q)), val)
                k_tt = vanishing_gaussian_kernel(q[train], q[train], sigma)
                c = np.linalg.solve(k_tt + train.size * gamma * np.eye(train.size), z[train])
                pred = vanishing_gaussian_kernel(q[val], q[train], sigma) @ c
                errs.append(np.mean((pred - z[val]) ** 2))
            brute[i, j] = np.mean(errs)
    cv = est.cv_results_  # the grids, extended where the best lay on an edge
    rows, cols = np.flatnonzero(np.isin(cv["sigma"], sigmas)), np.flatnonzero(np.isin(cv["gamma"], gammas))
    assert rows.size == cols.size == 3
    np.testing.assert_allclose(cv["mean_mse"][np.ix_(rows, cols)], brute, rtol=1e-6)
    i, j = cv["best_index"]
    assert (est.sigma_, est.gamma_) == (cv["sigma"][i], cv["gamma"][j])
    assert cv["mean_mse"].shape == (cv["sigma"].size, cv["gamma"].size) and cv["rank"].shape == cv["sigma"].shape


def test_m2_warns_on_a_grid_boundary_and_gammas_floor(lti_data):
    # Noise-free data want no regularization: the grid extends from 1e-8 to the floor, which stays the choice.
    with pytest.warns(mm.GridBoundaryWarning, match=r"gamma=1e-12, the lower end of its grid \[1e-12, 0\.01\], "
                                                    r"extended 2 times, and gamma's rounding floor: the data ask for "
                                                    r"less regularization than the floor allows \(gammas= below 1e-12"):
        est = mm.KernelMoment(sigmas=[0.3, 1.0, 3.0], gammas=[1e-8, 1e-6, 1e-2], n_folds=5, n_repeats=1).fit(lti_data)
    assert est.cv_results_["gamma"][:3].tolist() == [1e-12, 1e-10, 1e-8]


def test_m2_interior_choice_does_not_warn():
    b = mm.benchmarks.get("s2")
    data = mm.collect_data(b.system, b.generator, (400.0, 450.0), 600, noise_variance=b.noise_variance,
                           x0=b.sample_x0(1), rng=1)
    with warnings.catch_warnings():
        warnings.simplefilter("error", mm.GridBoundaryWarning)
        est = mm.KernelMoment().fit(data)
    assert est.sigma_ not in DEFAULT_SIGMAS[[0, -1]]
    assert est.cv_results_["extensions"] == {"sigma": [0, 0], "gamma": [0, 0]}  # s2's choice needs none


def test_m2_single_values_skip_cv(lti_data):
    est = mm.KernelMoment(sigmas=2.0, gammas=1e-6).fit(lti_data)
    assert est.cv_results_ == {} and (est.sigma_, est.gamma_) == (2.0, 1e-6)


def test_a_grid_set_after_construction_is_the_one_fit_uses(lti_data):
    est = mm.KernelMoment()
    est.sigmas = [1.0]
    with pytest.warns(mm.GridBoundaryWarning):
        est.fit(lti_data)
    assert est.sigma_ == 1.0 and est.cv_results_["sigma"].tolist() == [1.0]
    est.set_params(sigmas=[0.5], gammas=[1e-4]).fit(lti_data)
    assert (est.sigma_, est.gamma_) == (0.5, 1e-4)


def test_too_few_samples(lti):
    small = mm.collect_data(lti.system, lti.generator, (30.0, 31.0), 8)
    with pytest.raises(mm.ValidationError, match="needs at least 10"):
        mm.KernelMoment().fit(small)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"sigmas": [-1.0]}, "sigmas: expected a non-empty grid of positive values"),
        ({"gammas": [np.nan]}, "gammas: expected finite values"),
        ({"sigmas": "auto"}, "sigmas: expected an array of numbers, got 'auto'"),
        ({"n_folds": 1}, "n_folds: expected an integer >= 2"),
        ({"n_repeats": 0}, "n_repeats: expected an integer >= 1"),
        ({"seed": -2}, "seed: expected an integer >= 0"),
        ({"solver": "fast"}, "solver: expected one of 'auto', 'exact', 'low-rank', got 'fast'"),
        ({"rank_tol": 0.0}, r"rank_tol: expected a number in \(0, 1\), got 0.0"),
        ({"rank_tol": "1e-9"}, r"rank_tol: expected a number in \(0, 1\), got '1e-9'"),
        ({"max_rank": 0}, "max_rank: expected an integer >= 1"),
        ({"low_rank_from": 2.5}, "low_rank_from: expected an integer >= 1, got 2.5"),
        ({"verbose": -1}, "verbose: expected an integer >= 0"),
        ({"verbose": True}, "verbose: expected an integer >= 0, got True"),
    ],
)
def test_bad_hyperparameters_raise_at_fit(lti_data, kwargs, message):
    est = mm.KernelMoment(**kwargs)
    with pytest.raises(mm.ValidationError, match=message):
        est.check_params()
    with pytest.raises(mm.ValidationError, match=message):
        est.fit(lti_data)


@pytest.mark.filterwarnings("ignore::momentmatch.GridBoundaryWarning")  # a 2 x 2 grid: only the threads count
def test_blas_is_pinned_to_one_thread_inside_the_fit_and_restored(lti_data, monkeypatch):
    from threadpoolctl import threadpool_info, threadpool_limits

    from momentmatch.estimators import kernel

    seen = []
    original = kernel.KernelMoment._cross_validate

    def spy(self, *args):
        seen.extend(p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas")
        return original(self, *args)

    monkeypatch.setattr(kernel.KernelMoment, "_cross_validate", spy)
    with threadpool_limits(limits=2, user_api="blas"):
        before = [p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"]
        mm.KernelMoment(sigmas=[0.5, 1.0], gammas=[1e-4, 1e-3], n_folds=3, n_repeats=1).fit(lti_data)
        after = [p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"]
    assert seen and set(seen) == {1}
    assert after == before


def test_best_params_are_the_chosen_sigma_and_gamma_as_floats(lti_data):
    import json

    est = mm.KernelMoment(sigmas=[0.5, 1.0, 2.0], gammas=[1e-8, 1e-6, 1e-4], n_folds=3, n_repeats=1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mm.GridBoundaryWarning)
        est.fit(lti_data)
    assert est.best_params_ == {"sigma": est.sigma_, "gamma": est.gamma_}
    assert json.loads(json.dumps(est.best_params_)) == est.best_params_
    assert all(type(v) is float for v in est.best_params_.values())
    with pytest.raises(mm.NotFittedError):
        mm.KernelMoment().best_params_


def test_the_kernel_does_not_overflow_where_a_dot_b_is_far_below_minus_sigma_squared():
    """10-D scaled data at sigma = 0.1: -a.b / sigma^2 reaches thousands, where expm1 overflowed and inf * 0 gave NaN."""
    rng = np.random.default_rng(0)
    a = 3.0 * rng.standard_normal((40, 10))
    b = np.vstack((-a[:20] + 0.01 * rng.standard_normal((20, 10)), np.zeros((1, 10)), a[20:]))
    sigma = 0.1
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no overflow warning: nothing overflows
        K = vanishing_gaussian_kernel(a, b, sigma)
    assert np.all(np.isfinite(K)) and np.all(K[:, 20] == 0.0)  # k(a, 0) = 0 exactly
    inner = a @ b.T
    assert (inner / sigma**2 < -709).any()
    # The definition k0(a, b) - k0(a, 0) k0(0, b) / k0(0, 0), in long double, where it does not cancel.
    la, lb = a.astype(np.longdouble), b.astype(np.longdouble)
    sq = ((la[:, None, :] - lb[None, :, :]) ** 2).sum(axis=2)
    direct = np.exp(-sq / (2 * sigma**2)) - np.exp(-((la**2).sum(1)[:, None] + (lb**2).sum(1)[None, :]) / (2 * sigma**2))
    far = inner / sigma**2 < -1.0
    np.testing.assert_allclose(K[far], direct[far].astype(float), rtol=1e-10, atol=1e-300)


def test_defaults_fit_ten_dimensional_data(monkeypatch):
    """scikit-learn's regression dataset (200 x 10): today's main raised numpy's LinAlgError inside eigh."""
    sklearn_checks = pytest.importorskip("sklearn.utils.estimator_checks")
    X, y = sklearn_checks._regression_dataset()
    est = mm.KernelMoment().fit(X, y)
    pred = est.predict(X)
    assert np.all(np.isfinite(pred)) and np.mean((pred - y) ** 2) < np.var(y)
    assert est.predict(np.zeros((1, 10)))[0] == 0.0


def test_a_failing_eigensolver_is_a_clear_error_that_names_the_data(monkeypatch, lti_data):
    def broken(_matrix):
        raise np.linalg.LinAlgError("Eigenvalues did not converge")

    monkeypatch.setattr(np.linalg, "eigh", broken)
    with pytest.raises(mm.ValidationError, match=r"dataset: KernelMoment could not cross-validate these \d+ samples: "
                                                 "the eigenvalue solver failed"):
        mm.KernelMoment(n_repeats=1).fit(lti_data)


def test_costly_narrow_sigmas_are_skipped_once_the_cv_curve_has_turned(monkeypatch):
    """On a 4-D quasi-periodic orbit the narrow sigmas reach full rank; skipping them keeps the choice."""
    from dataclasses import replace

    bench = replace(mm.benchmarks.get("duffing-two-tone"), n_samples=600)
    data = bench.sample_run(0).data
    screened = mm.KernelMoment(n_repeats=1).fit(data)
    skipped = screened.cv_results_["skipped"]
    assert skipped[0] and not skipped[-1]
    assert np.all(np.isnan(screened.cv_results_["mean_mse"][skipped]))
    assert np.all(screened.cv_results_["rank"][~skipped] <= data.n_samples)
    monkeypatch.setattr(kernel_module, "SCREEN_RANK", data.n_samples)  # every sigma scored
    full = mm.KernelMoment(n_repeats=1).fit(data)
    assert not full.cv_results_["skipped"].any()
    assert full.best_params_ == screened.best_params_
    np.testing.assert_array_equal(full.predict(data.omega), screened.predict(data.omega))
    best = np.nanmin(full.cv_results_["mean_mse"][skipped])
    assert best > np.nanmin(full.cv_results_["mean_mse"])  # what was skipped would not have won
