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
    layers, hp = [2, 3], dict(ONE_NETWORK)
    est = mm.NeuralMoment(layers=layers, hyperparameters=hp)
    assert est.layers is layers and est.hyperparameters is hp
    assert est.get_params(deep=True) == est.get_params(deep=False)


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
    with pytest.raises(mm.ValidationError, match="dataset: expected one momentmatch.Dataset"):
        est.fit(np.zeros((3, 3)))


def test_get_params():
    assert mm.PolynomialMoment(3).get_params() == {"degree": 3, "selection": "bic", "rcond": 1e-10}
    assert mm.KernelMoment(seed=2).get_params()["seed"] == 2
    assert repr(mm.PolynomialMoment(3)) == "PolynomialMoment(degree=3, selection='bic', rcond=1e-10)"


def test_fit_with_arrays_x_y_is_a_clear_error(lti_data):
    with pytest.raises(mm.ValidationError, match=r"dataset: expected one momentmatch.Dataset, as in fit\(mm.Dataset"):
        mm.PolynomialMoment().fit(lti_data.q, lti_data.z)
    with pytest.raises(mm.ValidationError, match="got ndarray"):
        mm.PolynomialMoment().fit(lti_data.q)
