import numpy as np
import pytest

import momentmatch as mm
from closed_forms import make_lti
from momentmatch.estimators.polynomial import monomial_exponents, polynomial_features


@pytest.mark.filterwarnings("ignore::momentmatch.ExtrapolationWarning")  # evaluated off the data on purpose
def test_m1_degree_1_recovers_the_lti_moment(lti, lti_data):
    """The moment of an LTI system is W(w) = C Pi w with A Pi + B L = Pi S."""
    est = mm.PolynomialMoment(degree=1).fit(lti_data)
    identified = est.predict(np.eye(2)).T  # the linear map, column by column
    np.testing.assert_allclose(identified, lti.moment_matrix, atol=1e-6)


@pytest.mark.filterwarnings("ignore::momentmatch.ExtrapolationWarning")  # evaluated off the data on purpose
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


def test_too_few_samples_names_the_estimator_and_the_parameter(lti):
    """By class and parameter, not by the estimator's whole repr (hundreds of characters for NeuralMoment)."""
    data = mm.collect_data(lti.system, lti.generator, (30.0, 31.0), 15)
    with pytest.raises(mm.ValidationError) as info:
        mm.PolynomialMoment(5, selection=None).fit(data)
    assert str(info.value) == ("dataset: has 15 samples, but PolynomialMoment with degree=5 (20 monomials of d_q = 2) "
                               "needs at least 20")
    with pytest.raises(mm.ValidationError) as info:
        mm.PolynomialMoment(5).fit(mm.Dataset(np.arange(1.0), np.ones((1, 2)), np.ones(1)))
    assert str(info.value) == ("dataset: has 1 samples, but PolynomialMoment with degree=1 (2 monomials of d_q = 2) "
                               "needs at least 2")
    with pytest.raises(mm.ValidationError) as info:
        mm.NeuralMoment().fit(mm.Dataset(np.arange(3.0), np.ones((3, 2)), np.ones(3)))
    assert str(info.value) == "dataset: has 3 samples, but NeuralMoment with val_fraction=0.2 needs at least 10"


def test_bic_lowers_the_degree_cap_to_what_the_data_support(lti):
    """15 samples support the 14 monomials up to degree 4, not the 20 of degree 5: BIC chooses among 1 to 4."""
    data = mm.collect_data(lti.system, lti.generator, (30.0, 31.0), 15)
    with pytest.warns(mm.MomentMatchWarning, match="15 samples support degree 4 at most .degree 5 has 20 monomials"):
        est = mm.PolynomialMoment(5).fit(data)
    assert est.exponents_.sum(axis=1).max() == 4 and est.degree_ <= 4
    assert est.predict(np.zeros((1, 2)), check_extrapolation=False)[0, 0] == 0.0
    # The LTI moment is linear: the capped BIC fit still finds C Pi.
    np.testing.assert_allclose(est.user_coef_[:2, 0], lti.moment_matrix[0], rtol=1e-6)


@pytest.mark.parametrize(
    "kwargs, message",
    [({"degree": 0}, "degree: expected an integer >= 1"), ({"rcond": -1}, "rcond: expected a finite number >= 0"),
     ({"selection": "aic"}, "selection: expected 'bic' or None, got 'aic'"),
     ({"solver": "qr", "selection": None}, "solver: expected 'lstsq' or 'backslash', got 'qr'"),
     ({"solver": "backslash"}, "solver: 'backslash' solves for every monomial, so it needs selection=None")],
)
def test_bad_hyperparameters_raise_at_fit(lti_data, kwargs, message):
    est = mm.PolynomialMoment(**kwargs)  # stored verbatim, checked by fit
    with pytest.raises(mm.ValidationError, match=message):
        est.fit(lti_data)


def _steady_state_error(lti, est):
    """Max |W_hat - C Pi w| on a later window of the same orbit."""
    later = mm.simulate(lti.system, lti.generator, np.linspace(100.0, 130.0, 2000))
    return float(np.max(np.abs(est.predict(later.omega) - later.omega @ lti.moment_matrix.T)))


@pytest.mark.filterwarnings("ignore::momentmatch.ExtrapolationWarning")  # evaluated off the data on purpose
@pytest.mark.parametrize("seed", [0, 1, 6])
def test_default_m1_does_not_amplify_noise_along_the_orbits_identities(lti, seed):
    # On the harmonic generator's ellipse, monomials of degree 3 and 5 are dependent:
    # plain least squares (selection=None) erred 50 times more than degree 1 here.
    data = mm.collect_data(lti.system, lti.generator, (30.0, 60.0), 1000, noise_variance=1e-4, rng=seed)
    linear = _steady_state_error(lti, mm.PolynomialMoment(degree=1).fit(data))
    default = mm.PolynomialMoment().fit(data)
    plain = _steady_state_error(lti, mm.PolynomialMoment(selection=None).fit(data))
    assert _steady_state_error(lti, default) <= 2 * linear < plain
    assert default.degree_ == 1 and default.used_.sum() == 2
    assert np.all(default.coef_[~default.used_] == 0) and np.all(default.predict(np.zeros(2)) == 0.0)


def test_dependent_monomials_are_dropped_on_a_circle():
    from momentmatch.estimators.polynomial import graded_independent, monomial_exponents, polynomial_features

    angle = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    q = np.column_stack((np.cos(angle), np.sin(angle)))  # w1^2 + w2^2 = 1
    exponents = monomial_exponents(2, 3)
    kept, basis = graded_independent(polynomial_features(q, exponents))
    np.testing.assert_allclose(basis.T @ basis, np.eye(len(kept)), atol=1e-12)
    # Of the 4 cubic monomials, w1 (w1^2 + w2^2) = w1 and w2 (w1^2 + w2^2) = w2 leave 2 independent.
    assert [int(exponents[k].sum()) for k in kept] == [1, 1, 2, 2, 2, 3, 3]


def test_selection_none_is_plain_least_squares(lti_data):
    from momentmatch.estimators.polynomial import monomial_exponents, polynomial_features

    est = mm.PolynomialMoment(degree=3, selection=None).fit(lti_data)
    phi = polynomial_features(lti_data.q / est.input_scale_, monomial_exponents(2, 3))
    expected, *_ = np.linalg.lstsq(phi, lti_data.z, rcond=1e-10)
    np.testing.assert_array_equal(est.coef_, expected)
    assert est.degree_ == 3 and est.used_.all()


def test_best_params_are_json_ready_and_name_the_terms_used(lti_data, tmp_path):
    import json

    est = mm.PolynomialMoment(degree=3).fit(lti_data)
    params = est.best_params_
    assert json.loads(json.dumps(params)) == params and type(params["degree"]) is int
    assert params == {"degree": est.degree_, "terms": est.exponents_[est.used_].tolist()}
    assert params["degree"] == 1 and params["terms"] == [[1, 0], [0, 1]]  # an LTI moment: linear
    est.save(tmp_path / "m1")
    assert mm.load(tmp_path / "m1").best_params_ == params  # computed, not saved
    with pytest.raises(AttributeError):
        est.best_params_ = {}


def test_user_coefficients_recover_c_pi_on_an_lti_plant(lti, lti_data):
    """issue 22: the degree-1 coefficients in the user's omega are C Pi (the scaled ones are not)."""
    est = mm.PolynomialMoment().fit(lti_data)
    linear = est.exponents_.sum(axis=1) == 1
    np.testing.assert_allclose(est.user_coef_[linear, 0], lti.moment_matrix[0], atol=1e-4)
    assert np.abs(est.coef_[linear, 0] - lti.moment_matrix[0]).max() > 1e-2  # coef_ is in scaled inputs
    omega = lti_data.omega[:50]
    by_hand = np.prod(omega[:, None, :] ** est.exponents_[None], axis=2) @ est.user_coef_
    np.testing.assert_allclose(by_hand, est.predict(omega), rtol=1e-10, atol=1e-12)


def test_backslash_is_the_basic_solution_matlab_gives():
    from momentmatch.estimators.polynomial import backslash

    rng = np.random.default_rng(4)
    a = rng.normal(size=(50, 4))
    b = rng.normal(size=(50, 2))
    x, rank = backslash(a, b)  # full rank: the least-squares solution, unique
    np.testing.assert_allclose(x, np.linalg.lstsq(a, b, rcond=None)[0], rtol=1e-10, atol=1e-12)
    assert rank == 4
    # Column 3 is column 0 again, up to far less than MATLAB's tolerance: rank 3, and a
    # basic solution, zero on one column of the pair, where the minimum-norm one splits it.
    deficient = np.column_stack((a[:, :3], a[:, 0] * (1 + 1e-15)))
    x, rank = backslash(deficient, b)
    assert rank == 3 and np.count_nonzero(np.all(x == 0, axis=1)) == 1 and np.all(x[1:3] != 0)
    least = np.linalg.lstsq(deficient, b, rcond=None)[0]
    assert np.all(least != 0)
    np.testing.assert_allclose(deficient @ x, deficient @ least, rtol=1e-9, atol=1e-12)  # the same fitted values
    assert backslash(np.zeros((5, 2)), b[:5]) == (pytest.approx(np.zeros((2, 2))), 0)


@pytest.mark.parametrize("factor, rank", [(0.5, 2), (2.0, 3)])
def test_backslash_cuts_the_rank_at_matlabs_tolerance(factor, rank):
    from momentmatch.estimators.polynomial import backslash

    # Orthogonal columns of norms 1, 1e-3 and t: |R_ii| are those norms, and MATLAB's
    # tolerance is max(m, n) eps(|R_11|) = 100 eps(1). A column just below it is dropped.
    m = 100
    u, _ = np.linalg.qr(np.random.default_rng(0).normal(size=(m, 3)))
    t = factor * m * np.spacing(1.0)
    a = u * np.array([1.0, 1e-3, t])
    x, found = backslash(a, u @ np.ones((3, 1)))
    assert found == rank
    np.testing.assert_allclose(x[:2, 0], [1.0, 1e3], rtol=1e-9)
    assert (x[2, 0] == 0.0) if rank == 2 else np.isclose(x[2, 0], 1 / t, rtol=1e-6)


def test_m1_as_printed_solves_every_raw_monomial_by_backslash(lti_data):
    from momentmatch.estimators.polynomial import backslash

    est = mm.PolynomialMoment(selection=None, solver="backslash").fit(lti_data)
    exponents = monomial_exponents(2, 5)
    # On the user's q, unscaled (as the fit has it: the scaled inputs times their scales).
    raw = polynomial_features(lti_data.q / est.input_scale_ * est.input_scale_, exponents)
    expected, rank = backslash(raw, lti_data.z)
    np.testing.assert_allclose(est.user_coef_, expected, rtol=1e-9, atol=0)
    np.testing.assert_allclose(est.predict(lti_data.omega), raw @ expected, rtol=1e-9, atol=1e-12)
    # The LTI generator's orbit is an ellipse: the monomials are dependent there, some get no coefficient.
    assert est.rank_ == rank < 20 and est.used_.sum() == rank and est.degree_ == 5
    np.testing.assert_array_equal(est.used_, np.any(expected != 0, axis=1))
    assert est.best_params_["terms"] == exponents[est.used_].tolist()
    with pytest.warns(mm.ExtrapolationWarning):
        assert np.all(est.predict(np.zeros(2)) == 0.0)  # no constant monomial: W_hat(0) = 0 exactly
