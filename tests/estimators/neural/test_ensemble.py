"""NeuralMoment(ensemble=k): the mean of the k trainings of lowest validation MSE."""

import numpy as np
import pytest

import momentmatch as mm
from momentmatch import persist
from momentmatch.estimators.neural import estimator as E, tuning as T
from momentmatch.estimators.neural.network import forward

FAST = dict(tuner="fast", layers=(2, 3), widths=(8, 16), n_trainings=12, n_random=6, max_iter=30, seed=3, splits=1)
GLISR = dict(tuner="glisr", layers=(2,), widths=(8,), budget=4, n_initial=2, max_iter=30, seed=3)


class Keeping(mm.NeuralMoment):
    """Keeps every training of the search, to check which ones the ensemble took."""

    def _choose(self, q, z, results, trainer, params):
        self.kept = results
        super()._choose(q, z, results, trainer, params)


@pytest.fixture
def fits(lti_data):
    return {k: mm.NeuralMoment(**FAST, ensemble=k).fit(lti_data) for k in (1, 4)}


def _same_weights(a, b):
    assert len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b))


def test_the_members_are_the_k_lowest_validation_mses_best_first(lti_data):
    est = Keeping(**FAST, ensemble=4).fit(lti_data)
    ranked = sorted(est.kept, key=lambda r: r.val_mse)
    assert len(est.members_) == 4
    for member, result in zip(est.members_, ranked[:4], strict=True):
        _same_weights(member, result.weights)
    _same_weights(est.weights_, ranked[0].weights)
    c = ranked[0].config
    assert est.hyperparameters_ == {"L": c.L, "n1": c.n1, "rho": c.rho, "lam": c.lam, "eps": c.learning_rate}
    assert est.val_mse_ == ranked[0].val_mse and est.best_params_["ensemble"] == 4


def test_the_estimate_is_the_members_mean_and_vanishes_at_the_origin(fits, lti_data):
    est = fits[4]
    q = lti_data.q / est.input_scale_
    expected = np.mean([forward(w, q, "gelu") for w in est.members_], axis=0)
    np.testing.assert_allclose(est.predict(lti_data.omega), expected, rtol=1e-12, atol=0)
    with pytest.warns(mm.ExtrapolationWarning):
        assert np.all(est.predict(np.zeros(2)) == 0.0)  # W_hat(0) = 0 exactly: every member is bias-free


def test_without_the_ensemble_the_result_is_the_single_best_network_bitwise(fits, lti_data):
    one, four = fits[1], fits[4]
    # The search does not depend on k: the same trainings, the same best network.
    assert one.trials_ == four.trials_ and one.hyperparameters_ == four.hyperparameters_
    assert one.val_mse_ == four.val_mse_ and one.n_iter_ == four.n_iter_
    _same_weights(one.weights_, four.weights_)
    assert len(one.members_) == 1 and one.members_[0] is one.weights_
    # k = 1 predicts with the best network alone, as the single-best path always did.
    q = lti_data.q / one.input_scale_
    assert np.array_equal(one.predict(lti_data.omega), forward([np.asarray(w, float) for w in one.weights_], q, "gelu"))
    assert one.best_params_["ensemble"] == 1


def test_the_same_seed_gives_the_same_ensemble(fits, lti_data):
    again = mm.NeuralMoment(**FAST, ensemble=4).fit(lti_data)
    assert again.trials_ == fits[4].trials_
    for a, b in zip(again.members_, fits[4].members_, strict=True):
        _same_weights(a, b)
    assert np.array_equal(again.predict(lti_data.omega), fits[4].predict(lti_data.omega))


def test_the_defaults_fast_averages_glisr_keeps_the_papers_single_network():
    fast = mm.NeuralMoment(tuner="fast")._validated()
    assert (fast["ensemble"], fast["splits"]) == (T.DEFAULT_ENSEMBLE, T.DEFAULT_SPLITS)
    glisr = mm.NeuralMoment(tuner="glisr")._validated()
    assert (glisr["ensemble"], glisr["splits"]) == (1, 1)
    hp = {"L": 2, "n1": 8, "rho": 1.0, "lam": 1e-4, "eps": 1e-2}
    fixed = mm.NeuralMoment(tuner="fast", hyperparameters=hp)._validated()
    assert (fixed["ensemble"], fixed["splits"]) == (1, 1)


def test_glisr_takes_the_ensemble_as_an_option(lti_data):
    est = mm.NeuralMoment(**GLISR, ensemble=3).fit(lti_data)
    assert len(est.members_) == 3 and est.best_params_ == {**est.hyperparameters_, "architecture": "mlp", "tuner": "glisr",
                                                           "ensemble": 3, "splits": 1, "candidates": 3, "screen_splits": 0,
                                                           "ema_decay": 0.0}
    single = mm.NeuralMoment(**GLISR).fit(lti_data)
    _same_weights(single.weights_, est.weights_)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({**FAST, "ensemble": 0}, "ensemble: expected an integer >= 1, got 0"),
        ({**FAST, "ensemble": 13}, r"ensemble: expected at most the 12 trainings of the search \(n_trainings\), got 13"),
        ({**GLISR, "ensemble": 5}, r"ensemble: expected at most the 4 trainings of the search \(budget x \(L, n1\) pairs\)"),
        ({"tuner": "fast", "ensemble": T.DEFAULT_TRAININGS + 1}, f"at most the {T.DEFAULT_TRAININGS} trainings"),
        ({**FAST, "ensemble": 2.0}, "ensemble: expected an integer >= 1, got 2.0"),
        ({**FAST, "ensemble": True}, "ensemble: expected an integer >= 1, got True"),
        ({"hyperparameters": {"L": 2, "n1": 8, "rho": 1.0, "lam": 1e-4, "eps": 1e-2}, "ensemble": 1},
         "ensemble: hyperparameters= trains one network"),
    ],
)
def test_a_bad_ensemble_names_the_field(kwargs, message):
    with pytest.raises(mm.ValidationError, match=message) as info:
        mm.NeuralMoment(**kwargs).check_params()
    assert info.value.loc == ('ensemble',)


class Diverging(Keeping):
    """All but the first three trainings diverged (a non-finite validation MSE, as the trainer reports it)."""

    def _choose(self, q, z, results, trainer, params):
        for r in results[3:]:
            r.val_mse = float("inf")
        super()._choose(q, z, results, trainer, params)


def test_an_ensemble_of_more_than_the_converged_trainings_warns_and_averages_those(lti_data):
    est = Diverging(**FAST, ensemble=5)
    with pytest.warns(mm.MomentMatchWarning, match="ensemble=5, but only 3 of the 12 trainings converged"):
        est.fit(lti_data)
    ranked = sorted(est.kept[:3], key=lambda r: r.val_mse)
    assert len(est.members_) == 3
    for member, result in zip(est.members_, ranked, strict=True):
        _same_weights(member, result.weights)


BAGGED = {**FAST, "ensemble": 2, "splits": 3, "candidates": 2}


def test_each_finalist_is_trained_again_on_further_splits_and_all_are_averaged(lti_data, monkeypatch):
    from momentmatch.estimators.neural import bagging
    from momentmatch.estimators.neural.trainer import BatchedTrainer

    # These 30-iteration trainings are far from converged: keep every twin, to see where each goes.
    monkeypatch.setattr(bagging, "TWIN_TOLERANCE", np.inf)
    est = Keeping(**BAGGED).fit(lti_data)
    ranked = sorted(est.kept, key=lambda r: r.val_mse)
    assert len(est.members_) == 2 * 3 and (est.ensemble_, est.splits_) == (2, 3)
    assert est.best_params_["ensemble"] == 2 and est.best_params_["splits"] == 3
    _same_weights(est.members_[0], ranked[0].weights)
    _same_weights(est.members_[3], ranked[1].weights)
    # The second finalist's twin on split 3, trained here by hand: its own split, its own seed.
    q = lti_data.q / est.input_scale_
    train, val = bagging.validation_split(len(q), est.val_fraction, bagging.split_seed(est.seed, 3))
    trainer = BatchedTrainer(q[train], lti_data.z[train], q[val], lti_data.z[val], "gelu", est.max_iter, est.batch_size,
                             ema_decay=est.ema_decay_)
    twin = trainer.train([bagging.twin(ranked[1].config, 3)])[0]
    _same_weights(est.members_[5], twin.weights)
    assert bagging.twin(ranked[1].config, 3).seed != ranked[1].config.seed
    expected = np.mean([forward(w, q, "gelu") for w in est.members_], axis=0)
    np.testing.assert_allclose(est.predict(lti_data.omega), expected, rtol=1e-12, atol=0)
    with pytest.warns(mm.ExtrapolationWarning):
        assert np.all(est.predict(np.zeros(2)) == 0.0)


def test_splits_leave_the_search_alone_and_repeat_with_the_seed(lti_data, fits):
    a, b = mm.NeuralMoment(**BAGGED).fit(lti_data), mm.NeuralMoment(**BAGGED).fit(lti_data)
    assert a.trials_ == b.trials_ == fits[1].trials_
    _same_weights(a.weights_, fits[1].weights_)
    for x, y in zip(a.members_, b.members_, strict=True):
        _same_weights(x, y)
    assert np.array_equal(a.predict(lti_data.omega), b.predict(lti_data.omega))


def test_a_twin_that_failed_to_train_is_left_out(lti_data, monkeypatch):
    from momentmatch.estimators.neural import bagging

    real = E.train_on_splits

    def two_twins_fail(*args, **kwargs):
        twins = real(*args, **kwargs)
        twins[0][0].val_mse = float("inf")  # diverged
        twins[1][1].val_mse *= 1e6  # trained, to an error far above its finalist's
        return twins

    monkeypatch.setattr(E, "train_on_splits", two_twins_fail)
    # These 30-iteration trainings are far from converged; a wide tolerance keeps the others.
    monkeypatch.setattr(bagging, "TWIN_TOLERANCE", 1e2)
    est = Keeping(**BAGGED).fit(lti_data)
    assert len(est.members_) == 4 and (est.ensemble_, est.splits_) == (2, 3)
    ranked = sorted(est.kept, key=lambda r: r.val_mse)
    _same_weights(est.members_[0], ranked[0].weights)
    _same_weights(est.members_[2], ranked[1].weights)
    finalist = ranked[0]
    twin = bagging.TrainingResult(finalist.config, bagging.TWIN_TOLERANCE * finalist.val_mse, 1, finalist.weights)
    assert bagging.twin_trained(twin, finalist)
    twin.val_mse = np.nextafter(twin.val_mse, np.inf)
    assert not bagging.twin_trained(twin, finalist)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({**FAST, "splits": 0}, "splits: expected an integer >= 1, got 0"),
        ({**FAST, "splits": True}, "splits: expected an integer >= 1, got True"),
        ({"hyperparameters": {"L": 2, "n1": 8, "rho": 1.0, "lam": 1e-4, "eps": 1e-2}, "splits": 2},
         "splits: hyperparameters= trains one network"),
    ],
)
def test_bad_splits_name_the_field(kwargs, message):
    with pytest.raises(mm.ValidationError, match=message) as info:
        mm.NeuralMoment(**kwargs).check_params()
    assert info.value.loc == ('splits',)


def test_a_model_saved_before_ensembles_loads_as_its_one_network(fits, lti_data):
    one = fits[1]
    state = one.to_state()
    for key in ("members_", "ensemble_", "splits_"):
        del state["learned"][key]
    back = mm.NeuralMoment.from_state(persist.upgraded("NeuralMoment", state, "1.0"))  # a 1.0 file
    assert back.best_params_ == one.best_params_ and len(back.members_) == 1
    assert np.array_equal(back.predict(lti_data.omega), one.predict(lti_data.omega))
