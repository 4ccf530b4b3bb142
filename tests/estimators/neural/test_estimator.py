import numpy as np
import pytest

import momentmatch as mm
from momentmatch.estimators.neural.network import layer_widths


@pytest.mark.parametrize("activation", ["relu", "sigmoid", "softplus", "swish"])
def test_invalid_activations_cite_proposition_1(activation):
    with pytest.raises(mm.ValidationError, match="Proposition 1"):
        mm.NeuralMoment(activation=activation).check_params()


@pytest.mark.filterwarnings("ignore::momentmatch.ExtrapolationWarning")  # evaluated off the data on purpose
@pytest.mark.parametrize("activation", ["gelu", "tanh"])
@pytest.mark.parametrize("L", [2, 3, 4, 5])
def test_trained_network_vanishes_at_the_origin(lti_data, activation, L):
    hp = {"L": L, "n1": 20, "rho": 0.5, "lam": 1e-4, "eps": 1e-2}
    est = mm.NeuralMoment(activation=activation, hyperparameters=hp, max_iter=20).fit(lti_data)
    assert np.all(est.predict(np.zeros(2)) == 0.0)
    assert len(est.weights_) == L and [w.shape[0] for w in est.weights_] == layer_widths(2, 1, L, 20, 0.5)[1:]
    assert est.hyperparameters_ == hp and len(est.trials_) == 1


@pytest.mark.slow
def test_m3_recovers_the_lti_moment(lti, lti_data):
    est = mm.NeuralMoment(tuner="glisr", layers=(2,), widths=(20,), budget=6, n_initial=4, max_iter=3000,
                          seed=1).fit(lti_data)
    test = mm.simulate(lti.system, lti.generator, np.linspace(50.0, 60.0, 500))
    assert mm.fit_index(test.y, est.predict(test.omega)) >= 0.99
    assert len(est.trials_) == 6
    assert set(est.trials_[0]) == {"L", "n1", "rho", "lam", "eps", "architecture", "val_mse", "best_epoch", "iterations"}
    assert est.val_mse_ == min(t["val_mse"] for t in est.trials_)
    assert set(est.hyperparameters_) == {"L", "n1", "rho", "lam", "eps"}


def test_trials_count_per_pair(lti_data):
    est = mm.NeuralMoment(tuner="glisr", layers=(2, 3), widths=(20, 30), budget=3, n_initial=2,
                          max_iter=10).fit(lti_data)
    assert len(est.trials_) == 2 * 2 * 3
    assert {(t["L"], t["n1"]) for t in est.trials_} == {(2, 20), (2, 30), (3, 20), (3, 30)}
    for t in est.trials_:
        assert 0.1 <= t["rho"] <= 1.0 and 1e-6 <= t["lam"] <= 1e-1 and 1e-5 <= t["eps"] <= 1e-1


def test_same_seed_same_network(lti_data):
    kwargs = dict(tuner="glisr", layers=(2,), widths=(20,), budget=3, n_initial=2, max_iter=20, seed=4)
    a, b = mm.NeuralMoment(**kwargs).fit(lti_data), mm.NeuralMoment(**kwargs).fit(lti_data)
    assert a.trials_ == b.trials_
    for wa, wb in zip(a.weights_, b.weights_):
        np.testing.assert_array_equal(wa, wb)


def test_defaults_are_the_fast_search_over_the_papers_space():
    params = mm.NeuralMoment().get_params(deep=False)
    expected = dict(activation="gelu", search=mm.FastSearch(), max_iter=5000, batch_size=256, val_fraction=0.2, seed=0,
                    n_threads=None, verbose=0)
    assert {k: params[k] for k in expected} == expected
    assert mm.SearchSpace() == mm.SearchSpace(layers=(2, 3, 4, 5), widths=(20, 30, 40), rho_bounds=(0.1, 1.0),
                                              lambda_bounds=(1e-6, 1e-1), lr_bounds=(1e-5, 1e-1))  # (16b)
    glisr = mm.GLISrSearch()  # the paper's 100 trainings per pair, 50 of them initial
    assert (glisr.budget, glisr.n_initial, glisr.space) == (100, 50, mm.SearchSpace())


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"layers": (1, 2)}, "layers: expected a non-empty tuple of integers >= 2"),
        ({"widths": ()}, "widths: expected a non-empty tuple"),
        ({"rho_bounds": (0.5, 1.5)}, "rho_bounds: expected 0 < low < high <= 1"),
        ({"lambda_bounds": (0.0, 1.0)}, "lambda_bounds: expected 0 < low < high"),
        ({"tuner": "glisr", "budget": 10, "n_initial": 10}, "n_initial: expected fewer than budget=10"),
        ({"val_fraction": 1.0}, r"val_fraction: expected a number in \(0, 1\)"),
        ({"tuner": "bayes"}, "tuner: expected one of glisr, fast, got 'bayes'"),
        ({"hyperparameters": {"L": 2}}, "hyperparameters: expected exactly the keys"),
        ({"hyperparameters": {"L": 2, "n1": 20, "rho": 0.5, "lam": -1.0, "eps": 0.1}}, r"hyperparameters\.lam: expected a positive"),
        ({"max_iter": 0}, "max_iter: expected an integer >= 1"),
    ],
)
def test_bad_parameters_raise_at_fit(lti_data, kwargs, message):
    est = mm.NeuralMoment(**kwargs)  # stored verbatim, checked by fit
    with pytest.raises(mm.ValidationError, match=message):
        est.check_params()
    with pytest.raises(mm.ValidationError, match=message):
        est.fit(lti_data)



def test_best_params_give_the_configuration_the_tuner_and_the_ensemble_size(lti_data):
    import json

    hp = {"L": 2, "n1": 8, "rho": 1.0, "lam": 1e-4, "eps": 1e-2}
    fixed = mm.NeuralMoment(hyperparameters=hp, max_iter=10).fit(lti_data)
    assert fixed.best_params_ == {**hp, "architecture": "mlp", "tuner": None, "ensemble": 1, "splits": 1,
                                  "candidates": 1, "screen_splits": 0, "ema_decay": 0.0}
    tuned = mm.NeuralMoment(layers=(2,), widths=(8,), budget=3, n_initial=2, max_iter=10, tuner="glisr").fit(lti_data)
    params = tuned.best_params_
    assert params == {**tuned.hyperparameters_, "architecture": "mlp", "tuner": "glisr", "ensemble": 1, "splits": 1,
                      "candidates": 1, "screen_splits": 0, "ema_decay": 0.0}
    assert json.loads(json.dumps(params)) == params
    assert type(params["L"]) is int and type(params["n1"]) is int and type(params["rho"]) is float
    assert tuned.n_iter_ == min(tuned.trials_, key=lambda t: t["val_mse"])["iterations"] > 0
