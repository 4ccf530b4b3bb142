"""The contract every estimator keeps: scikit-learn conventions, W_hat(0) = 0, clear errors."""

import warnings

import numpy as np
import pytest
from sklearn.base import clone

import momentmatch as mm
from closed_forms import make_lti
from momentmatch.estimators.base import input_scale

ONE_NETWORK = {"L": 2, "n1": 20, "rho": 0.5, "lam": 1e-4, "eps": 1e-2}

#: Every estimator with parameters that are not the defaults (tuples, dicts, arrays).
NON_DEFAULT = [
    lambda: mm.PolynomialMoment(degree=3, rcond=1e-8),
    lambda: mm.KernelMoment(sigmas=(0.5, 2.0), gammas=np.array([1e-6, 1e-3]), n_folds=4, n_repeats=2, seed=3),
    lambda: mm.NeuralMoment(activation="tanh", layers=(2, 3), widths=(20,), rho_bounds=(0.2, 0.9), budget=4,
                            n_initial=2, max_iter=20, tuner="glisr", seed=5),
    lambda: mm.NeuralMoment(hyperparameters=dict(ONE_NETWORK), max_iter=20, n_threads=1),
]

ESTIMATORS = [
    lambda: mm.PolynomialMoment(degree=5),
    lambda: mm.PolynomialMoment(degree=1),
    lambda: mm.KernelMoment(),
    lambda: mm.KernelMoment(sigmas=[0.5], gammas=[1e-3]),
    lambda: mm.NeuralMoment(activation="gelu", hyperparameters=dict(ONE_NETWORK), max_iter=20),
    lambda: mm.NeuralMoment(activation="tanh", hyperparameters=dict(ONE_NETWORK), max_iter=20),
]


@pytest.mark.parametrize("make", NON_DEFAULT)
def test_sklearn_clone_round_trips(make, lti_data):
    est = make()
    twin = clone(est)
    assert type(twin) is type(est) and twin is not est
    for (name, a), b in zip(est.get_params().items(), twin.get_params().values()):
        if isinstance(a, np.ndarray):
            np.testing.assert_array_equal(a, b)
        else:
            assert a == b, name
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mm.GridBoundaryWarning)
        est.fit(lti_data)
    fitted_twin = clone(est)
    assert not hasattr(fitted_twin, "input_scale_")  # a clone of a fitted estimator is unfitted
    with pytest.raises(mm.NotFittedError):
        fitted_twin.predict(np.zeros(2))


def test_init_stores_its_arguments_verbatim():
    search = mm.FastSearch(n_trainings=10, n_random=5)
    est = mm.NeuralMoment(search=search)
    assert est.search is search
    assert mm.PolynomialMoment().get_params(deep=True) == mm.PolynomialMoment().get_params(deep=False)
    layers = [2, 3]  # 0.2's keywords too, deprecated: kept as given, read at fit
    assert mm.NeuralMoment(layers=layers).layers is layers


def test_set_params_takes_effect_in_fit(lti_data):
    est = mm.PolynomialMoment(degree=5)
    assert est.set_params(degree=1) is est and est.get_params()["degree"] == 1
    est.fit(lti_data)
    assert est.coef_.shape == (2, 1)  # two monomials of degree 1
    net = mm.NeuralMoment(hyperparameters=dict(ONE_NETWORK), max_iter=20)
    net.set_params(hyperparameters=dict(ONE_NETWORK, L=3)).fit(lti_data)
    assert len(net.weights_) == 3 and net.hyperparameters_["L"] == 3


def test_set_params_refuses_unknown_names():
    with pytest.raises(mm.ValidationError, match="degre: not a parameter of PolynomialMoment; expected one of degree, selection, rcond"):
        mm.PolynomialMoment().set_params(degre=2)


def test_not_fitted_error_is_a_validation_error():
    assert issubclass(mm.NotFittedError, mm.ValidationError) and issubclass(mm.NotFittedError, ValueError)
    with pytest.raises(mm.NotFittedError, match="KernelMoment: not fitted yet; call fit"):
        mm.KernelMoment().predict(np.zeros(2))


@pytest.mark.filterwarnings("ignore::momentmatch.ExtrapolationWarning")  # evaluated off the data on purpose
@pytest.mark.parametrize("make", ESTIMATORS)
@pytest.mark.parametrize("strictly_proper", [True, False])
def test_w_hat_vanishes_at_the_origin_exactly(make, strictly_proper):
    case = make_lti(strictly_proper)
    data = mm.collect_data(case.system, case.generator, (30.0, 40.0), 120, noise_variance=0.01, rng=3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mm.GridBoundaryWarning)
        est = make().fit(data)
    assert np.all(est.predict(np.zeros(2)) == 0.0)
    assert np.all(est.predict(np.zeros((3, 2))) == 0.0)


def test_input_scale_scales_and_never_shifts():
    q = np.array([[1.0, 5.0], [3.0, 5.0], [5.0, 5.0]])
    scale = input_scale(q)
    np.testing.assert_allclose(scale, [q[:, 0].std(), 5.0])  # a constant column falls back to its RMS
    assert np.all(input_scale(np.zeros((4, 2))) == 1.0)


def test_predict_validation(lti_data):
    est = mm.PolynomialMoment(2).fit(lti_data)
    with pytest.raises(mm.ValidationError, match="omega: expected 2 columns"):
        est.predict(np.zeros((4, 3)))
    with pytest.raises(mm.ValidationError, match="omega: expected finite values"):
        est.predict([[np.nan, 0.0]])
    with pytest.raises(mm.ValidationError, match="y: PolynomialMoment requires y to be passed"):
        est.fit(np.zeros((3, 3)))


def test_get_params():
    on_line = {"input_scale": None, "window": None, "period": None, "convergence_tol": 2.0, "convergence_periods": 3}
    assert mm.PolynomialMoment(3).get_params() == {"degree": 3, "selection": "bic", "rcond": 1e-10, "solver": "lstsq",
                                                   "terms": None, **on_line}
    assert mm.KernelMoment(seed=2).get_params()["seed"] == 2
    assert mm.NeuralMoment().get_params()["input_scale"] is None
    assert repr(mm.PolynomialMoment(3)) == ("PolynomialMoment(degree=3, selection='bic', rcond=1e-10, solver='lstsq', "
                                            "terms=None, input_scale=None, window=None, period=None, "
                                            "convergence_tol=2.0, convergence_periods=3)")


def test_fit_with_arrays_x_y_fits_a_strictly_proper_dataset_of_them(lti_data):
    from_arrays = mm.PolynomialMoment().fit(lti_data.omega, lti_data.z[:, 0])
    from_dataset = mm.PolynomialMoment().fit(mm.Dataset(np.arange(lti_data.n_samples), lti_data.omega, lti_data.z))
    assert from_arrays.n_features_in_ == 2 and from_arrays.best_params_ == from_dataset.best_params_
    assert np.array_equal(from_arrays.coef_, from_dataset.coef_)
    # A 1-D y predicts 1-D, as scikit-learn's regressors; a Dataset or a 2-D y predicts (n, d_y).
    assert np.array_equal(from_arrays.predict(lti_data.omega), from_dataset.predict(lti_data.omega)[:, 0])
    assert mm.PolynomialMoment().fit(lti_data.omega, lti_data.z).predict(lti_data.omega).shape == (300, 1)
    assert from_arrays.score(lti_data.omega, lti_data.z[:, 0]) > 0.999


def test_fit_refuses_a_dataset_with_y_and_arrays_without_y(lti_data):
    with pytest.raises(mm.ValidationError, match=r"y: expected None with a momentmatch.Dataset"):
        mm.PolynomialMoment().fit(lti_data, lti_data.z)
    with pytest.raises(mm.ValidationError, match=r"y: PolynomialMoment requires y to be passed, .* as in "
                                                 r"fit\(mm.Dataset\(t, omega, z\)\).*got ndarray"):
        mm.PolynomialMoment().fit(lti_data.q)
    with pytest.raises(mm.ValidationError, match=r"y: expected 300 rows \(one per row of X\), got 299"):
        mm.PolynomialMoment().fit(lti_data.omega, lti_data.z[1:])
    with pytest.raises(mm.ValidationError, match=r"X: expected a 2-D array"):
        mm.PolynomialMoment().fit(lti_data.omega[:, 0], lti_data.z)


def test_score_is_r2_averaged_uniformly_over_the_outputs(lti_data):
    sklearn_metrics = pytest.importorskip("sklearn.metrics")
    rng = np.random.default_rng(0)
    y = np.column_stack((lti_data.z[:, 0], -lti_data.z[:, 0])) + 0.1 * rng.standard_normal((300, 2))
    est = mm.PolynomialMoment(degree=1).fit(lti_data.omega, y)
    assert est.score(lti_data.omega, y) == pytest.approx(
        sklearn_metrics.r2_score(y, est.predict(lti_data.omega)), rel=1e-12)
    constant = np.zeros(300)  # zero variance: 1 when predicted exactly, as scikit-learn scores it
    assert mm.PolynomialMoment(degree=1).fit(lti_data.omega, constant).score(lti_data.omega, constant) == 1.0


def test_n_features_in_and_best_params_are_absent_before_fit():
    est = mm.PolynomialMoment()
    assert not hasattr(est, "n_features_in_") and not hasattr(est, "best_params_")
    with pytest.raises(mm.NotFittedError, match="PolynomialMoment: not fitted yet"):
        est.best_params_
