"""NeuralMoment(ema_decay=beta): every training validates and keeps a moving average of its weights."""

import jax.numpy as jnp
import numpy as np
import pytest

import momentmatch as mm
from momentmatch import persist
from momentmatch.estimators.neural import tuning
from momentmatch.estimators.neural import trainer as T
from momentmatch.estimators.neural.bagging import validation_split
from momentmatch.estimators.neural.multifidelity import fast_search
from momentmatch.estimators.neural.network import forward
from momentmatch.estimators.neural.search import SearchSpace
from momentmatch.estimators.neural.trainer import BatchedTrainer
from momentmatch.estimators.neural.training import TrainingConfig

from test_trainer import split

CONFIG = TrainingConfig(3, 20, 0.6, 1e-4, 1e-2, seed=5)
FAST = dict(tuner="fast", layers=(2, 3), widths=(8, 16), n_trainings=12, n_random=6, max_iter=30, seed=3,
            ensemble=1, splits=1)


def _same(a, b):
    assert len(a) == len(b) and all(np.array_equal(np.asarray(x), np.asarray(y)) for x, y in zip(a, b))


def test_the_average_is_the_moving_average_of_the_plain_trainings_epochs():
    data = split()
    decay, epochs = 0.8, 12
    plain = BatchedTrainer(*data, "gelu", max_iter=400, batch_size=64, n_threads=1)
    averaging = BatchedTrainer(*data, "gelu", max_iter=400, batch_size=64, n_threads=1, ema_decay=decay)
    # The reference: the plain training's weights after each epoch, averaged here in float32.
    state = plain.start([CONFIG])[0]
    average = [np.asarray(w, np.float32) for w in state.weights]
    x_val, y_val = (jnp.asarray(a) for a in data[2:])
    history = []
    for _ in range(epochs):
        state = plain.advance([state], 1)[0]
        average = [np.float32(1 - decay) * w + np.float32(decay) * a for w, a in zip(state.weights, average)]
        val = float(jnp.mean(jnp.sum((T.network_forward([jnp.asarray(a) for a in average], x_val, "gelu") - y_val) ** 2,
                                     axis=1)))
        history.append((val, [a.copy() for a in average]))
    ours = averaging.advance(averaging.start([CONFIG]), epochs)[0]
    # The average does not feed back: the iterates are the plain training's, bit for bit.
    _same(ours.weights, state.weights)
    _same(ours.nu, state.nu)
    for a, b in zip(ours.average, average):
        np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-7)
    best = int(np.argmin([v for v, _ in history]))
    assert ours.best_epoch == best + 1
    assert ours.best_val == pytest.approx(history[best][0], rel=1e-4)
    for a, b in zip(ours.best_weights, history[best][1]):
        np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-7)
    assert state.average == () and state.ema_decay == 0.0  # the plain training holds no average
    assert ours.best_epoch != 0


def test_an_averaging_training_goes_on_where_it_stopped():
    trainer = BatchedTrainer(*split(), "tanh", max_iter=400, batch_size=64, n_threads=1, ema_decay=0.9)
    start = trainer.start([CONFIG])
    whole = trainer.advance(start, 9)[0]
    parts = trainer.advance(trainer.advance(start, 4), 5)[0]
    for name in ("weights", "nu", "average", "best_weights"):
        _same(getattr(parts, name), getattr(whole, name))
    assert (parts.best_val, parts.best_epoch, parts.epoch) == (whole.best_val, whole.best_epoch, 9)


def test_a_state_goes_on_only_with_a_trainer_that_averages_as_it_did():
    plain = BatchedTrainer(*split(), "gelu", max_iter=400, batch_size=64, n_threads=1)
    averaging = BatchedTrainer(*split(), "gelu", max_iter=400, batch_size=64, n_threads=1, ema_decay=0.9)
    other = BatchedTrainer(*split(), "gelu", max_iter=400, batch_size=64, n_threads=1, ema_decay=np.float32(0.5))
    with pytest.raises(mm.ValidationError, match="states: a training started with ema_decay=0.0, .* ema_decay=0.9"):
        averaging.advance(plain.start([CONFIG]), 1)
    with pytest.raises(mm.ValidationError, match="states: a training started with ema_decay=0.9, .* ema_decay=0.0"):
        plain.advance(averaging.start([CONFIG]), 1)
    with pytest.raises(mm.ValidationError, match="states: a training started with ema_decay=0.9, .* ema_decay=0.5"):
        other.advance(averaging.start([CONFIG]), 1)


def test_switched_off_the_fit_is_todays_search_bitwise(lti_data):
    off = mm.NeuralMoment(**FAST, ema_decay=0.0).fit(lti_data)
    # Today's path, by hand: the search with a trainer that knows nothing of averaging.
    q = lti_data.q / off.input_scale_
    train, val = validation_split(len(q), off.val_fraction, off.seed)
    trainer = BatchedTrainer(q[train], lti_data.z[train], q[val], lti_data.z[val], "gelu", off.max_iter, off.batch_size)
    results = fast_search(trainer, SearchSpace((2, 3), (8, 16), (0.1, 1.0), (1e-6, 1e-1), (1e-5, 1e-1)), 12, 6, 3)
    best = min(results, key=lambda r: r.val_mse)
    assert [t["val_mse"] for t in off.trials_] == [r.val_mse for r in results]
    _same(off.weights_, best.weights)
    assert off.ema_decay_ == 0.0 and off.best_params_["ema_decay"] == 0.0
    on = mm.NeuralMoment(**FAST, ema_decay=0.9).fit(lti_data)
    assert [t["val_mse"] for t in on.trials_] != [t["val_mse"] for t in off.trials_]


def test_the_averaged_estimate_vanishes_at_the_origin_and_repeats_with_the_seed(lti_data):
    a = mm.NeuralMoment(**FAST, ema_decay=0.9).fit(lti_data)
    b = mm.NeuralMoment(**FAST, ema_decay=0.9).fit(lti_data)
    assert a.trials_ == b.trials_ and a.best_params_["ema_decay"] == 0.9
    _same(a.weights_, b.weights_)
    q = lti_data.q / a.input_scale_
    assert np.array_equal(a.predict(lti_data.omega), forward([np.asarray(w, float) for w in a.weights_], q, "gelu"))
    with pytest.warns(mm.ExtrapolationWarning):
        assert np.all(a.predict(np.zeros(2)) == 0.0)  # the average of bias-free weights is bias-free


def test_the_defaults_fast_averages_glisr_keeps_the_last_iterate():
    assert mm.FastSearch().ema_decay == tuning.DEFAULT_EMA_DECAY
    assert mm.GLISrSearch().ema_decay == 0.0
    assert mm.Fixed(L=2, n1=8, rho=1.0, lam=1e-4, learning_rate=1e-2).ema_decay == 0.0
    assert mm.NeuralMoment(search=mm.GLISrSearch(ema_decay=0.5))._validated()["ema_decay"] == 0.5
    with pytest.warns(DeprecationWarning):  # 0.2's keywords, as 0.2 read them
        assert mm.NeuralMoment(tuner="glisr", ema_decay=0.5)._validated()["ema_decay"] == 0.5


@pytest.mark.parametrize("value", [-0.1, 1.0, 1.5, float("nan"), True, "0.9", [0.9]])
def test_a_bad_ema_decay_names_the_field(value):
    with pytest.raises(mm.ValidationError, match=r"ema_decay: expected a number in \[0, 1\)") as info:
        mm.NeuralMoment(ema_decay=value).check_params()
    assert info.value.loc == ('ema_decay',)
    with pytest.raises(mm.ValidationError, match="ema_decay"):
        BatchedTrainer(*split(), "gelu", ema_decay=value)


def test_a_model_saved_before_the_average_existed_loads_as_trained_without_it(lti_data):
    est = mm.NeuralMoment(**FAST).fit(lti_data)
    state = est.to_state()
    del state["learned"]["ema_decay_"]
    state["params"] = {**state["params"], "search": {**state["params"]["search"]}}
    state["params"]["search"].pop("ema_decay")
    old = mm.NeuralMoment.from_state(persist.upgraded("NeuralMoment", state, "1.0"))  # a 1.0 file
    assert old.ema_decay_ == 0.0 and old.best_params_["ema_decay"] == 0.0
    assert np.array_equal(old.predict(lti_data.omega), est.predict(lti_data.omega))
