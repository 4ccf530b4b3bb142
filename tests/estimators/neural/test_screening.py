"""NeuralMoment(candidates=c): the finalists chosen by their mean validation MSE on further splits."""

import numpy as np
import pytest

import momentmatch as mm
from momentmatch import persist
from momentmatch.estimators.neural import bagging
from momentmatch.estimators.neural import estimator as E, tuning as T
from momentmatch.estimators.neural.network import forward
from momentmatch.estimators.neural.training import TrainingResult

SCREENED = dict(tuner="fast", layers=(2, 3), widths=(8, 16), n_trainings=12, n_random=6, max_iter=30, seed=3,
                ensemble=1, splits=4, candidates=3, screen_splits=2)


class Recording(mm.NeuralMoment):
    """Keeps every training of the search and every call for twins, to check what the screening chose."""

    def _choose(self, q, z, results, trainer, params):
        self.kept, self.calls = results, []
        super()._choose(q, z, results, trainer, params)

    def _twins(self, q, z, finalists, trainer, params, first, last):
        twins = super()._twins(q, z, finalists, trainer, params, first, last)
        self.calls.append(([r.config for r in finalists], first, last, twins))
        return twins


@pytest.fixture
def screened(lti_data, monkeypatch):
    # These 30-iteration trainings are far from converged: keep every twin, to see where each goes.
    monkeypatch.setattr(bagging, "TWIN_TOLERANCE", np.inf)
    return Recording(**SCREENED).fit(lti_data)


def _same_weights(a, b):
    assert len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b))


def _result(val_mse):
    return TrainingResult(config=None, val_mse=val_mse, best_epoch=1, weights=[])


def test_screened_order_ranks_by_the_mean_validation_mse_and_puts_a_diverged_twin_last():
    twins = [[_result(3.0), _result(1.0)], [_result(1.0), _result(np.inf)], [_result(1.5), _result(0.5)],
             [_result(2.0), _result(2.0)]]
    # Means 2.0, inf, 1.0, 2.0: the tie keeps the search's order.
    assert bagging.screened_order(twins) == [2, 0, 3, 1]


def test_the_candidates_are_screened_on_the_next_splits_and_the_finalist_is_their_lowest_mean(screened):
    est = screened
    ranked = sorted(est.kept, key=lambda r: r.val_mse)
    (configs, first, last, screen_twins), (rest_configs, rest_first, rest_last, rest_twins) = est.calls
    assert configs == [r.config for r in ranked[:3]] and (first, last) == (2, 3)
    means = [np.mean([t.val_mse for t in its]) for its in screen_twins]
    chosen = int(np.argmin(means))
    assert rest_configs == [ranked[chosen].config] and (rest_first, rest_last) == (4, 4)
    c = ranked[chosen].config
    assert est.hyperparameters_ == {"L": c.L, "n1": c.n1, "rho": c.rho, "lam": c.lam, "eps": c.learning_rate}
    assert est.val_mse_ == ranked[chosen].val_mse and est.n_iter_ == ranked[chosen].iterations
    _same_weights(est.weights_, ranked[chosen].weights)
    # Members: the finalist's search network, its screening twins (splits 2, 3), then split 4.
    assert len(est.members_) == 4
    for member, weights in zip(est.members_, [ranked[chosen].weights, *(t.weights for t in screen_twins[chosen]),
                                              rest_twins[0][0].weights], strict=True):
        _same_weights(member, weights)
    assert (est.candidates_, est.screen_splits_) == (3, 2)
    assert est.best_params_ == {**est.hyperparameters_, "architecture": "mlp", "tuner": "fast", "ensemble": 1, "splits": 4,
                                "candidates": 3, "screen_splits": 2, "ema_decay": T.DEFAULT_EMA_DECAY}


def test_the_finalists_are_those_the_screening_ranks_first_also_when_there_are_several(lti_data, monkeypatch):
    monkeypatch.setattr(bagging, "TWIN_TOLERANCE", np.inf)
    # The search's order reversed: the finalists must follow the screening, not the search.
    monkeypatch.setattr(E, "screened_order", lambda twins: list(range(len(twins)))[::-1])
    est = Recording(**{**SCREENED, "ensemble": 2}).fit(lti_data)
    ranked = sorted(est.kept, key=lambda r: r.val_mse)
    (configs, _, _, screen_twins), (rest_configs, first, last, rest) = est.calls
    assert configs == [r.config for r in ranked[:3]]
    assert rest_configs == [ranked[2].config, ranked[1].config] and (first, last) == (4, 4)
    _same_weights(est.weights_, ranked[2].weights)
    assert est.val_mse_ == ranked[2].val_mse and (est.ensemble_, est.candidates_) == (2, 3)
    expected = [ranked[2].weights, *(t.weights for t in screen_twins[2]), rest[0][0].weights,
                ranked[1].weights, *(t.weights for t in screen_twins[1]), rest[1][0].weights]
    assert len(est.members_) == len(expected) == 8
    for member, weights in zip(est.members_, expected, strict=True):
        _same_weights(member, weights)


def test_the_screened_estimate_is_the_members_mean_and_vanishes_at_the_origin(screened, lti_data):
    q = lti_data.q / screened.input_scale_
    expected = np.mean([forward(w, q, "gelu") for w in screened.members_], axis=0)
    np.testing.assert_allclose(screened.predict(lti_data.omega), expected, rtol=1e-12, atol=0)
    with pytest.warns(mm.ExtrapolationWarning):
        assert np.all(screened.predict(np.zeros(2)) == 0.0)  # W_hat(0) = 0 exactly: every member is bias-free


def test_the_same_seed_gives_the_same_screening(screened, lti_data):
    again = Recording(**SCREENED).fit(lti_data)
    assert again.trials_ == screened.trials_ and again.hyperparameters_ == screened.hyperparameters_
    for a, b in zip(again.members_, screened.members_, strict=True):
        _same_weights(a, b)
    assert np.array_equal(again.predict(lti_data.omega), screened.predict(lti_data.omega))


def test_switched_off_the_fit_is_the_search_best_and_its_twins_bitwise(lti_data, monkeypatch):
    monkeypatch.setattr(bagging, "TWIN_TOLERANCE", np.inf)
    off = Recording(**{**SCREENED, "candidates": 1, "screen_splits": None}).fit(lti_data)
    ranked = sorted(off.kept, key=lambda r: r.val_mse)
    # One call: the best of the search on splits 2 to 4, as before screening existed.
    (configs, first, last, twins), = off.calls
    assert configs == [ranked[0].config] and (first, last) == (2, 4)
    _same_weights(off.weights_, ranked[0].weights)
    for member, weights in zip(off.members_, [ranked[0].weights, *(t.weights for t in twins[0])], strict=True):
        _same_weights(member, weights)
    assert (off.candidates_, off.screen_splits_) == (1, 0) and off.n_iter_ == ranked[0].iterations
    # Screening leaves the search alone.
    assert off.trials_ == Recording(**SCREENED).fit(lti_data).trials_


def test_the_save_load_round_trip_keeps_the_screened_fit_bitwise(screened, lti_data, tmp_path):
    screened.save(tmp_path / "screened")
    back = mm.load(tmp_path / "screened")
    assert back.best_params_ == screened.best_params_ and back.n_iter_ == screened.n_iter_
    assert np.array_equal(back.predict(lti_data.omega), screened.predict(lti_data.omega))


def test_the_defaults_fast_screens_glisr_and_fixed_hyperparameters_do_not():
    fast = mm.NeuralMoment(tuner="fast")._validated()
    assert (fast["candidates"], fast["screen_splits"]) == (T.DEFAULT_CANDIDATES, T.DEFAULT_SCREEN_SPLITS)
    assert (mm.NeuralMoment(tuner="glisr")._validated()["candidates"]) == 1
    assert mm.NeuralMoment(tuner="fast", splits=1)._validated()["candidates"] == 1  # no split to screen on
    assert mm.NeuralMoment(tuner="fast", splits=2, screen_splits=1)._validated()["candidates"] == 3  # room for one
    three = mm.NeuralMoment(tuner="fast", ensemble=3)._validated()
    assert (three["candidates"], three["screen_splits"]) == (3 + T.DEFAULT_CANDIDATES - 1, T.DEFAULT_SCREEN_SPLITS)
    hp = {"L": 2, "n1": 8, "rho": 1.0, "lam": 1e-4, "eps": 1e-2}
    assert mm.NeuralMoment(tuner="fast", hyperparameters=hp)._validated()["candidates"] == 1


def test_a_model_saved_before_screening_loads_as_chosen_by_the_search(screened, lti_data):
    state = screened.to_state()
    for key in ("candidates_", "screen_splits_", "n_iter_"):
        del state["learned"][key]
    old = mm.NeuralMoment.from_state(persist.upgraded("NeuralMoment", state, "1.0"))  # a 1.0 file
    assert (old.candidates_, old.screen_splits_) == (1, 0)
    assert old.n_iter_ == min(screened.trials_, key=lambda t: t["val_mse"])["iterations"]
    assert np.array_equal(old.predict(lti_data.omega), screened.predict(lti_data.omega))


@pytest.mark.parametrize(
    "kwargs, field, message",
    [
        ({**SCREENED, "candidates": 0}, "candidates", "candidates: expected an integer >= 1, got 0"),
        ({**SCREENED, "candidates": True}, "candidates", "candidates: expected an integer >= 1, got True"),
        ({**SCREENED, "candidates": 13}, "candidates", "candidates: expected at most the 12 trainings of the search"),
        ({**SCREENED, "ensemble": 3, "candidates": 2}, "candidates", "candidates: expected at least ensemble=3"),
        ({**SCREENED, "screen_splits": 4}, "screen_splits", r"splits=4 leaves 3; expected splits >= 5$"),
        ({**SCREENED, "splits": 1}, "screen_splits", "splits=1 leaves 0; expected splits >= 3"),
        ({"tuner": "glisr", "candidates": 3}, "candidates", r"splits=1 leaves 0; expected splits >= 3 \(or screen"),
        ({**SCREENED, "candidates": 1}, "screen_splits", "nothing is screened with candidates=1 and ensemble=1"),
        ({"tuner": "glisr", "splits": 5, "screen_splits": 2}, "screen_splits", "nothing is screened"),
        ({**SCREENED, "screen_splits": 0}, "screen_splits", "screen_splits: expected an integer >= 1, got 0"),
        ({"hyperparameters": {"L": 2, "n1": 8, "rho": 1.0, "lam": 1e-4, "eps": 1e-2}, "candidates": 1},
         "candidates", "candidates: hyperparameters= trains one network"),
    ],
)
def test_a_bad_screening_names_the_field(kwargs, field, message):
    with pytest.raises(mm.ValidationError, match=message) as info:
        mm.NeuralMoment(**kwargs).check_params()
    assert info.value.loc == (field,)
