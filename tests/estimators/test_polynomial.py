import numpy as np
import pytest

import momentmatch as mm
from closed_forms import make_lti
from momentmatch.estimators.polynomial import monomial_exponents, polynomial_features


def test_m1_degree_1_recovers_the_lti_moment(lti, lti_data):
    """The moment of an LTI system is W(w) = C Pi w with A Pi + B L = Pi S."""
    est = mm.PolynomialMoment(degree=1).fit(lti_data)
    identified = est.predict(np.eye(2)).T  # the linear map, column by column
    np.testing.assert_allclose(identified, lti.moment_matrix, atol=1e-6)


def test_m1_not_strictly_proper_lti():
    case = make_lti(strictly_proper=False)
    data = mm.collect_data(case.system, case.generator, (30.0, 40.0), 300)
    est = mm.PolynomialMoment(degree=1).fit(data)
    np.testing.assert_allclose(est.predict(np.eye(2)).T, case.moment_matrix, atol=1e-6)


def test_m1_has_twenty_features_for_two_inputs():
    exps = monomial_exponents(2, 5)
    assert exps.shape == (20, 2) and exps.sum(1).min() == 1 and exps.sum(1).max() == 5
    q = np.array([[2.0, 3.0]])
    np.testing.assert_array_equal(polynomial_features(q, np.array([[1, 0], [0, 2], [1, 1]])), [[2.0, 9.0, 6.0]])


def test_too_few_samples_names_the_estimator(lti):
    data = mm.collect_data(lti.system, lti.generator, (30.0, 31.0), 15)
    with pytest.raises(mm.ValidationError,
                       match=r"dataset: has 15 samples, but PolynomialMoment\(degree=5, rcond=1e-10\) needs at least 20"):
        mm.PolynomialMoment(5).fit(data)


@pytest.mark.parametrize(
    "kwargs, message",
    [({"degree": 0}, "degree: expected an integer >= 1"), ({"rcond": -1}, "rcond: expected a finite number >= 0")],
)
def test_bad_hyperparameters_raise_at_fit(lti_data, kwargs, message):
    est = mm.PolynomialMoment(**kwargs)  # stored verbatim, checked by fit
    with pytest.raises(mm.ValidationError, match=message):
        est.fit(lti_data)
