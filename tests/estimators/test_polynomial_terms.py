"""PolynomialMoment(terms=...): least squares on given monomials, independent on the data (issue 38's M1)."""

import numpy as np
import pytest

import momentmatch as mm
from momentmatch.estimators.polynomial import monomial_exponents

S = np.array([[0.0, 1.0], [-1.0, 0.0]])
GEN = mm.SignalGenerator(lambda w: S @ w, lambda w: w[:1], [1.0, 0.0])
PLANT = mm.NonlinearSystem(lambda x, u: -x - x**3 + u, lambda x, u: x, 1)


@pytest.fixture(scope="module")
def data():
    return mm.collect_data(PLANT, GEN, (20.0, 40.0), 300, noise_variance=1e-4, rng=0)


def test_a_batch_fits_terms_give_its_coefficients_and_moment(data):
    batch = mm.PolynomialMoment().fit(data)
    fixed = mm.PolynomialMoment(terms=batch.best_params_["terms"]).fit(data)
    np.testing.assert_array_equal(fixed.coef_, batch.coef_[batch.used_])  # the same least squares, bit for bit
    omega = data.omega[::7]
    np.testing.assert_allclose(fixed.predict(omega), batch.predict(omega), rtol=1e-12, atol=1e-14)
    assert fixed.best_params_ == {"degree": batch.degree_, "terms": batch.best_params_["terms"]}
    mean, std = fixed.predict(omega, return_std=True)
    assert np.all(std > 0) and fixed.predict(np.zeros((1, 2)), check_extrapolation=False)[0, 0] == 0.0


def test_terms_dependent_on_the_orbit_are_refused_with_the_identity(data):
    every = monomial_exponents(2, 5).tolist()  # 20 monomials, 11 functions on a circle
    with pytest.raises(mm.ValidationError, match=r"terms.*9 of the 20 terms depend.*span 11 functions.*circle"):
        mm.PolynomialMoment(terms=every).fit(data)


@pytest.mark.parametrize("terms, message", [
    ([[0, 0], [1, 0]], "no constant term"),
    ([[1, -1]], "non-negative exponents"),
    ([[1, 0], [1, 0]], "each monomial once"),
    ([[1, 0], [1]], "one length each"),
    ([], "non-empty"),
    ([[0.5, 1]], "exponent lists"),
])
def test_bad_terms_name_the_field(terms, message):
    with pytest.raises(mm.ValidationError, match=message) as info:
        mm.PolynomialMoment(terms=terms).check_params()
    assert info.value.field == "terms"


def test_terms_of_another_dimension_are_refused_at_fit(data):
    with pytest.raises(mm.ValidationError, match="terms.*3 exponents.*d_q = 2"):
        mm.PolynomialMoment(terms=[[1, 0, 0]]).fit(data)


def test_terms_round_trip_through_save_and_load(data, tmp_path):
    est = mm.PolynomialMoment(terms=[[1, 0], [0, 1], [3, 0]]).fit(data)
    est.save(tmp_path / "m")
    loaded = mm.load(tmp_path / "m")
    assert loaded.get_params()["terms"] == [[1, 0], [0, 1], [3, 0]]
    np.testing.assert_array_equal(loaded.predict(data.omega[:5]), est.predict(data.omega[:5]))
