"""scikit-learn compatibility: its estimator checks on M1, M2 and M3, and GridSearchCV on M2.

scikit-learn is optional for users (the ``test`` extra has it): the file is skipped
without it.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("sklearn")

from sklearn.model_selection import GridSearchCV, KFold  # noqa: E402
from sklearn.utils.estimator_checks import parametrize_with_checks  # noqa: E402

import momentmatch as mm  # noqa: E402

M3 = mm.Fixed(L=2, n1=8, rho=1.0, lam=1e-6, learning_rate=1e-2)

#: M1 with its defaults: degree 5 with BIC lowers its cap to the degrees the checks'
#: 10 to 56 samples support (tests/estimators/test_polynomial.py).
ESTIMATORS = [
    mm.PolynomialMoment(),
    mm.KernelMoment(sigmas=[0.5, 2.0], gammas=[1e-6, 1e-3], n_folds=3, n_repeats=1),
    mm.NeuralMoment(search=M3, max_iter=100),
]

#: The checks that fail by design, the same for every estimator.
EXPECTED_FAILED = {
    "check_fit2d_predict1d": "predict(omega) reads a 1-D omega as one generator state (d_omega,), "
                             "by design, where scikit-learn wants an error",
    "check_dtype_object": "an object array holding a dict raises momentmatch.ValidationError, a ValueError "
                          "as for all bad input, where scikit-learn wants a TypeError",
}


#: NeuralMoment's default search, FastSearch(), is a frozen (immutable) dataclass: scikit-learn allows only
#: plain values, classes and callables as defaults. Its clone, get_params and set_params work (test_tuning.py).
NEURAL_EXPECTED_FAILED = {"check_parameters_default_constructible": "search=FastSearch() is an immutable object"}


@pytest.mark.filterwarnings("ignore::momentmatch.ExtrapolationWarning")  # the checks' data are random points
@pytest.mark.filterwarnings("ignore::momentmatch.GridBoundaryWarning")  # a 2 x 2 grid
@pytest.mark.filterwarnings("ignore:PolynomialMoment. .* samples support degree")  # the checks' few samples
@parametrize_with_checks(ESTIMATORS, expected_failed_checks=lambda estimator: EXPECTED_FAILED | (
    NEURAL_EXPECTED_FAILED if isinstance(estimator, mm.NeuralMoment) else {}))
def test_sklearn_estimator_checks(estimator, check):
    check(estimator)


def test_grid_search_cv_picks_the_sigma_of_least_cv_error(lti):
    data = mm.collect_data(lti.system, lti.generator, (30.0, 60.0), 600, noise_variance=1e-4, rng=0)
    X, y = data.omega, data.z[:, 0]  # three periods of the harmonic generator in each third
    sigmas = [[0.5], [1.0], [2.0]]
    search = GridSearchCV(mm.KernelMoment(gammas=[1e-6]), {"sigmas": sigmas}, cv=3).fit(X, y)
    cv_error = []
    for sigma in sigmas:
        errors = []
        for train, test in KFold(3).split(X):
            est = mm.KernelMoment(sigmas=sigma, gammas=[1e-6]).fit(X[train], y[train])
            errors.append(np.mean((est.predict(X[test]) - y[test]) ** 2))
        cv_error.append(np.mean(errors))
    assert search.best_params_ == {"sigmas": sigmas[int(np.argmin(cv_error))]}
    best = search.best_estimator_
    assert best.best_params_ == {"sigma": sigmas[int(np.argmin(cv_error))][0], "gamma": 1e-6}
    test = mm.simulate(lti.system, lti.generator, np.linspace(60.0, 70.0, 200))
    assert best.predict(test.omega).shape == (200,) and best.score(test.omega, test.y[:, 0]) > 0.99


@pytest.mark.filterwarnings("ignore::momentmatch.MomentMatchWarning")  # the blobs have no period, nor steady state
@pytest.mark.parametrize("estimator", [mm.PolynomialMoment(window=20),
                                       mm.KernelMoment(sigmas=[1.0], gammas=[1e-3], window=20)])
def test_partial_fit_checks_of_scikit_learn(estimator):
    from sklearn.utils.estimator_checks import check_estimators_partial_fit_n_features

    # The check returns at once where partial_fit is missing: window= makes it exist.
    assert hasattr(estimator, "partial_fit")
    check_estimators_partial_fit_n_features(type(estimator).__name__, estimator)
