"""M2's low-rank path against the exact one, its memory, the grid extensions, and its progress reports."""

import warnings

import numpy as np
import pytest

import momentmatch as mm
from momentmatch import progress
from momentmatch.estimators import kernel
from momentmatch.estimators.kernel import (DEFAULT_GAMMAS, EXACT_PATH_MATRICES, GAMMA_FLOOR, MAX_EXTENSIONS,
                                           pivoted_cholesky, vanishing_gaussian_kernel)


@pytest.fixture(scope="module")
def s2_data():
    b = mm.benchmarks.get("s2")
    return mm.collect_data(b.system, b.generator, (400.0, 430.0), 600, noise_variance=b.noise_variance,
                           x0=b.sample_x0(1), rng=1, **b.solver)


def _quiet_fit(est, data):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mm.GridBoundaryWarning)
        return est.fit(data)


# --- the low-rank factor ------------------------------------------------------------

@pytest.mark.parametrize("sigma", [0.3, 1.0, 5.0])
def test_pivoted_cholesky_stops_at_its_trace_tolerance(sigma):
    q = np.random.default_rng(2).normal(size=(400, 2))
    k = vanishing_gaussian_kernel(q, q, sigma)
    factor, pivots = pivoted_cholesky(q, sigma, 1e-10, 1000)
    residual = k - factor @ factor.T
    assert np.trace(residual) <= 1e-10 * np.trace(k) + 1e-12 and factor.shape[1] < 400
    assert np.abs(residual).max() < 1e-6 and np.linalg.eigvalsh(residual).min() > -1e-10
    assert np.array_equal(np.tril(factor[pivots]), factor[pivots]) and factor.flags.f_contiguous
    capped, _ = pivoted_cholesky(q, sigma, 1e-10, 5)
    assert capped.shape[1] == 5


# --- the low-rank path against the exact path -----------------------------------------

def test_the_low_rank_path_agrees_with_the_exact_path(s2_data):
    exact = _quiet_fit(mm.KernelMoment(n_repeats=2, solver="exact"), s2_data)
    low = _quiet_fit(mm.KernelMoment(n_repeats=2, solver="low-rank"), s2_data)
    assert (exact.solver_, low.solver_) == ("exact", "low-rank")
    assert (low.sigma_, low.gamma_) == (exact.sigma_, exact.gamma_)
    np.testing.assert_allclose(low.cv_results_["mean_mse"], exact.cv_results_["mean_mse"], rtol=2e-2)
    b = mm.benchmarks.get("s2")
    test = mm.simulate(b.system, b.generator, np.linspace(440.0, 450.0, 300), b.sample_x0(1), **b.solver)
    y_exact, y_low = exact.predict(test.omega), low.predict(test.omega)
    assert np.max(np.abs(y_low - y_exact)) < 1e-3 * np.max(np.abs(y_exact))
    assert abs(mm.fit_index(test.y, y_low) - mm.fit_index(test.y, y_exact)) < 1e-4
    # The predictor holds the pivots only, and vanishes at the origin exactly.
    assert low.centers_.shape[0] == low.coef_.shape[0] < s2_data.n_samples
    assert np.all(low.predict(np.zeros((3, 2)), check_extrapolation=False) == 0.0)


def test_the_auto_switch_picks_the_path_by_n(s2_data, monkeypatch):
    n = s2_data.n_samples
    seen = []
    monkeypatch.setattr(kernel, "pivoted_cholesky", lambda *a: seen.append("low-rank") or pivoted_cholesky(*a))
    params = dict(sigmas=[1.0, 1.78], gammas=[1e-6, 1e-4, 1e-2], n_repeats=1)
    above = _quiet_fit(mm.KernelMoment(low_rank_from=n, **params), s2_data)
    assert above.solver_ == "low-rank" and seen
    seen.clear()
    below = _quiet_fit(mm.KernelMoment(low_rank_from=n + 1, **params), s2_data)
    exact = _quiet_fit(mm.KernelMoment(solver="exact", low_rank_from=1, **params), s2_data)
    assert below.solver_ == exact.solver_ == "exact" and not seen
    assert np.array_equal(below.coef_, exact.coef_) and np.array_equal(below.centers_, s2_data.q / below.input_scale_)
    assert _quiet_fit(mm.KernelMoment(**params), s2_data).solver_ == "exact"  # the default switch lies above


def test_the_low_rank_path_never_forms_an_n_by_n_matrix(monkeypatch):
    t = np.linspace(0.0, 100.0, 3000)
    data = mm.Dataset(t, np.column_stack((np.cos(t), np.sin(t))), np.sin(t) + 0.01 * np.cos(7 * t))
    original = kernel.vanishing_gaussian_kernel

    def small_only(a, b, sigma):
        assert min(a.shape[0], b.shape[0]) <= 1000, (a.shape, b.shape)
        return original(a, b, sigma)

    monkeypatch.setattr(kernel, "vanishing_gaussian_kernel", small_only)
    est = _quiet_fit(mm.KernelMoment(n_repeats=1, solver="low-rank"), data)
    assert est.predict(data.omega).shape == (3000, 1)
    with pytest.raises(AssertionError):  # the exact path does form them
        _quiet_fit(mm.KernelMoment(n_repeats=1, sigmas=[1.0], gammas=[1e-3], solver="exact"), data)


def test_the_low_rank_path_holds_far_less_than_one_n_by_n_matrix():
    import tracemalloc

    t = np.linspace(0.0, 200.0, 4000)
    data = mm.Dataset(t, np.column_stack((np.cos(t), np.sin(t))), np.sin(t) + 0.01 * np.cos(7 * t))
    tracemalloc.start()
    try:
        _quiet_fit(mm.KernelMoment(n_repeats=1, solver="low-rank", max_rank=300), data)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak <= 0.25 * 8 * data.n_samples**2, peak / (8 * data.n_samples**2)


def test_the_memory_check_allows_the_low_rank_path_where_the_exact_path_is_refused(lti_data, monkeypatch):
    from momentmatch import _checks

    n = lti_data.n_samples  # 300
    monkeypatch.setattr(_checks, "available_memory", lambda: EXACT_PATH_MATRICES * 8 * 200**2)
    with pytest.raises(mm.ValidationError, match="exact path"):
        mm.KernelMoment(sigmas=[1.0], gammas=[1e-3]).fit(lti_data)
    est = mm.KernelMoment(sigmas=[1.0], gammas=[1e-3], low_rank_from=n).fit(lti_data)
    assert est.solver_ == "low-rank"
    monkeypatch.setattr(_checks, "available_memory", lambda: 8 * n * 100)
    with pytest.raises(mm.ValidationError, match=r"low-rank path \(2 N x max_rank matrices, max_rank=1000\)"):
        mm.KernelMoment(sigmas=[1.0], gammas=[1e-3], solver="low-rank").fit(lti_data)


def test_a_capped_rank_warns(s2_data):
    with pytest.warns(mm.MomentMatchWarning, match="stopped at max_rank=3 before rank_tol"):
        mm.KernelMoment(sigmas=[0.5], gammas=[1e-6], solver="low-rank", max_rank=3).fit(s2_data)


def test_the_cli_config_takes_the_solver(tmp_path):
    from momentmatch.fit_predict import load_fit_config

    path = tmp_path / "fit.toml"
    path.write_text('[methods.m2]\nsolver = "low-rank"\nrank_tol = 1e-10\nverbose = 1\n')
    params = load_fit_config(path, "m2")
    assert params == {"solver": "low-rank", "rank_tol": 1e-10, "verbose": 1}
    path.write_text('[methods.m2]\nsolver = "fast"\n')
    with pytest.raises(mm.ValidationError, match="methods.m2.solver: expected one of 'auto', 'exact', 'low-rank'"):
        load_fit_config(path, "m2")


# --- a grid that follows the data ------------------------------------------------------

def test_extension_points_follow_the_grid_spacing_and_stop_at_the_gamma_floor():
    grid = np.array([1e-8, 1e-6, 1e-4])
    np.testing.assert_allclose(kernel._extension(grid, -1, 0.0), [1e-2, 1.0, 1e2])
    np.testing.assert_allclose(kernel._extension(grid, 0, GAMMA_FLOOR), [1e-10, 1e-12])
    assert kernel._extension(DEFAULT_GAMMAS, 0, GAMMA_FLOOR).size == 0
    assert kernel._extension(np.array([1.0]), 0, 0.0).size == 0
    assert kernel._extension(np.array([0.5, 2.0]), 0, 0.0).size == MAX_EXTENSIONS


def test_an_edge_choice_is_cross_validated_again_on_the_extended_grid(s2_data):
    # s2's optimum lies near sigma = 2.4: the grid grows by its ratio 2 until 2.0 is inside it.
    est = mm.KernelMoment(sigmas=[0.25, 0.5], n_repeats=1)
    with warnings.catch_warnings():
        warnings.simplefilter("error", mm.GridBoundaryWarning)
        est.fit(s2_data)
    cv = est.cv_results_
    assert cv["extensions"] == {"sigma": [0, 3], "gamma": [0, 0]}
    assert cv["sigma"].tolist() == [0.25, 0.5, 1.0, 2.0, 4.0] and est.sigma_ == 2.0
    assert cv["mean_mse"].shape == (5, DEFAULT_GAMMAS.size) and cv["rank"].shape == (5,)
    # The same numbers as a cross-validation on the extended grid from the start.
    again = mm.KernelMoment(sigmas=cv["sigma"], n_repeats=1).fit(s2_data)
    np.testing.assert_allclose(again.cv_results_["mean_mse"], cv["mean_mse"], rtol=1e-12)
    assert again.cv_results_["extensions"] == {"sigma": [0, 0], "gamma": [0, 0]}


def test_gamma_extends_upwards_from_the_same_eigendecompositions(s2_data):
    est = mm.KernelMoment(sigmas=[0.42], gammas=[1e-5, 10**-4.5], n_repeats=1)
    with warnings.catch_warnings():
        warnings.simplefilter("error", mm.GridBoundaryWarning)
        est.fit(s2_data)
    cv = est.cv_results_
    assert cv["extensions"] == {"sigma": [0, 0], "gamma": [0, 3]} and 1 < cv["best_index"][1] < 4
    np.testing.assert_allclose(cv["gamma"], np.logspace(-5.0, -3.0, 5), rtol=1e-12)
    again = mm.KernelMoment(sigmas=[0.42], gammas=cv["gamma"], n_repeats=1).fit(s2_data)
    np.testing.assert_allclose(again.cv_results_["mean_mse"], cv["mean_mse"], rtol=1e-12)


def test_still_on_the_edge_after_the_extensions_warns_naming_the_argument(s2_data):
    with pytest.warns(mm.GridBoundaryWarning, match=r"sigma=0\.01, the upper end of its grid \[0\.00683, 0\.01\], "
                                                    r"extended 3 times; .* pass a wider sigmas="):
        est = mm.KernelMoment(sigmas=[0.01 / 1.1**4, 0.01 / 1.1**3], gammas=[1e-3, 1e-2], n_repeats=1).fit(s2_data)
    assert est.cv_results_["extensions"]["sigma"] == [0, MAX_EXTENSIONS]


# --- progress -----------------------------------------------------------------------

def test_verbose_prints_the_folds_to_stderr_and_zero_is_silent(lti_data, capsys):
    params = dict(sigmas=[0.5, 1.0], gammas=[1e-4, 1e-3], n_folds=3, n_repeats=1)
    _quiet_fit(mm.KernelMoment(**params), lti_data)
    assert capsys.readouterr() == ("", "")
    _quiet_fit(mm.KernelMoment(verbose=1, **params), lti_data)
    out, err = capsys.readouterr()
    assert out == "" and err.splitlines()[-1].startswith("KernelMoment: ")
    assert " folds, best validation MSE " in err.splitlines()[-1]


def test_a_listener_receives_every_fold(s2_data):
    steps = []
    est = mm.KernelMoment(sigmas=[1.0, 2.0, 4.0], gammas=[1e-12, 1e-10, 1e-8], n_folds=3, n_repeats=2)
    with progress.listening(steps.append):
        _quiet_fit(est, s2_data)
    n_sigmas = est.cv_results_["sigma"].size
    assert [s.done for s in steps] == list(range(1, 6 * n_sigmas + 1))
    assert {(s.estimator, s.what) for s in steps} == {("KernelMoment", "folds")}
    assert steps[-1].total == steps[-1].done and [s.best for s in steps[:5]] == [None] * 5
    best = [s.best for s in steps[5:]]
    assert best == sorted(best, reverse=True) and best[-1] == est.cv_results_["mean_mse"].min()
