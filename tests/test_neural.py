import numpy as np
import pytest

import momentmatch as mm
from momentmatch.estimators.network import forward, glorot_uniform, layer_widths
from momentmatch.tuning import trainer as T
from momentmatch.tuning.trainer import BatchedTrainer, TrainingConfig


def split(n=200, seed=0, val_scale=1.0):
    """A smooth target on 2-D inputs, 80/20."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(-1.5, 1.5, (n, 2)).astype(np.float32)
    y = (np.sin(x[:, :1]) * x[:, 1:] + 0.3 * x[:, :1] ** 2).astype(np.float32)
    k = int(0.8 * n)
    return x[:k], y[:k], x[k:], val_scale * y[k:]


def test_layer_widths_follow_rho():
    assert layer_widths(2, 1, 5, 40, 1.0) == [2, 40, 40, 40, 40, 1]
    assert layer_widths(2, 1, 4, 30, 0.5) == [2, 30, 15, 8, 1]
    assert layer_widths(2, 1, 2, 20, 0.1) == [2, 20, 1]
    with pytest.raises(mm.ValidationError, match=r"rho: expected a value in \(0, 1\]"):
        layer_widths(2, 1, 3, 20, 1.5)


def test_glorot_uniform_limits():
    weights = glorot_uniform(np.random.default_rng(0), [2, 40, 30, 1])
    for w, (fan_in, fan_out) in zip(weights, [(2, 40), (40, 30), (30, 1)]):
        assert w.shape == (fan_out, fan_in)
        limit = np.sqrt(6 / (fan_in + fan_out))
        assert np.abs(w).max() <= limit and np.abs(w).max() > 0.8 * limit


@pytest.mark.parametrize("activation", ["relu", "sigmoid", "softplus", "swish"])
def test_invalid_activations_cite_proposition_1(activation):
    with pytest.raises(mm.ValidationError, match="Proposition 1"):
        mm.NeuralMoment(activation=activation)


def test_padded_masked_network_equals_unpadded():
    rng = np.random.default_rng(1)
    config = TrainingConfig(4, 30, 0.4, 1e-4, 1e-3, seed=3)
    weights = T.initial_weights(config, 2, 1)
    shape = T.padded_widths(config, 2, 1)
    assert shape == (2, 30, 15, 8, 1) and config.widths(2, 1) == [2, 30, 12, 5, 1]
    padded, masks = T._embed(weights, shape)
    x = rng.normal(size=(64, 2)).astype(np.float32)
    import jax.numpy as jnp

    unpadded = np.asarray(T.network_forward([jnp.asarray(w) for w in weights], jnp.asarray(x), "gelu"))
    embedded = np.asarray(T.network_forward([jnp.asarray(w) for w in padded], jnp.asarray(x), "gelu"))
    np.testing.assert_allclose(embedded, unpadded, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(forward(weights, x, "gelu"), unpadded, rtol=1e-5, atol=1e-6)


def test_padding_stays_zero_and_padded_training_equals_exact_shapes(monkeypatch):
    data = split()
    config = TrainingConfig(3, 20, 0.3, 1e-4, 5e-3, seed=11)
    padded_run = BatchedTrainer(*data, "tanh", max_iter=200)
    seen = {}
    original = T._compiled

    def spy(key, args, *rest):
        fn = original(key, args, *rest)

        def call(*a):
            out = fn(*a)
            seen["best_w"], seen["masks"] = [np.asarray(w) for w in out[0]], [np.asarray(m) for m in a[1]]
            return out

        return call

    monkeypatch.setattr(T, "_compiled", spy)
    (padded,) = padded_run.train([config])
    assert T.padded_widths(config, 2, 1) == (2, 20, 10, 1) and config.widths(2, 1) == [2, 20, 6, 1]
    assert any(np.any(m == 0) for m in seen["masks"])  # there is padding
    for w, m in zip(seen["best_w"], seen["masks"]):
        assert np.all(w[m == 0] == 0.0)  # masked weights stayed exactly zero under RMSProp
    monkeypatch.setattr(T, "_compiled", original)
    monkeypatch.setattr(T, "RHO_LEVELS", (config.rho,))  # a bucket of exactly this shape: no padding
    (exact,) = BatchedTrainer(*data, "tanh", max_iter=200).train([config])
    assert exact.best_epoch == padded.best_epoch
    assert exact.val_mse == pytest.approx(padded.val_mse, rel=1e-5)
    for a, b in zip(exact.weights, padded.weights):
        np.testing.assert_allclose(a, b, rtol=1e-4, atol=1e-6)


def test_batched_training_equals_one_at_a_time():
    data = split()
    configs = [TrainingConfig(3, 20, rho, lam, eps, seed=s)
               for s, (rho, lam, eps) in enumerate([(0.5, 1e-4, 1e-2), (0.6, 1e-3, 3e-3), (0.9, 1e-5, 1e-3)])]
    batched = BatchedTrainer(*data, "gelu", max_iter=150, n_threads=2, configs_per_call=4).train(configs)
    singles = [BatchedTrainer(*data, "gelu", max_iter=150, n_threads=1, configs_per_call=1).train([c])[0] for c in configs]
    for a, b in zip(batched, singles):
        assert a.config == b.config and a.best_epoch == b.best_epoch
        assert a.val_mse == pytest.approx(b.val_mse, rel=1e-5)
        for wa, wb in zip(a.weights, b.weights):
            np.testing.assert_allclose(wa, wb, rtol=1e-5, atol=1e-6)


def test_early_stopping_returns_the_best_validation_epoch():
    """Validation targets are half the training ones: the fit passes them, then gets worse."""
    data = split(val_scale=0.5)
    config = TrainingConfig(2, 20, 1.0, 0.0 + 1e-8, 2e-2, seed=5)
    trainer = BatchedTrainer(*data, "tanh", max_iter=400)
    (full,) = trainer.train([config])
    assert 1 < full.best_epoch < trainer.n_epochs  # it got worse after the best epoch
    stop = BatchedTrainer(*data, "tanh", max_iter=full.best_epoch * trainer.n_batches)
    (stopped,) = stop.train([config])
    assert stopped.best_epoch == full.best_epoch
    assert stopped.val_mse == pytest.approx(full.val_mse, rel=1e-6)
    for a, b in zip(stopped.weights, full.weights):
        np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-7)
    x_val = data[2]
    val = np.mean(np.sum((forward(full.weights, x_val, "tanh") - data[3]) ** 2, axis=1))
    assert val == pytest.approx(full.val_mse, rel=1e-4)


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
    est = mm.NeuralMoment(layers=(2,), widths=(20,), budget=6, n_initial=4, max_iter=3000, seed=1).fit(lti_data)
    test = mm.simulate(lti.system, lti.generator, np.linspace(50.0, 60.0, 500))
    assert mm.fit_index(test.y, est.predict(test.omega)) >= 0.99
    assert len(est.trials_) == 6
    assert set(est.trials_[0]) == {"L", "n1", "rho", "lam", "eps", "val_mse", "best_epoch"}
    assert est.val_mse_ == min(t["val_mse"] for t in est.trials_)
    assert set(est.hyperparameters_) == {"L", "n1", "rho", "lam", "eps"}


def test_trials_count_per_pair(lti_data):
    est = mm.NeuralMoment(layers=(2, 3), widths=(20, 30), budget=3, n_initial=2, max_iter=10, tuner="random").fit(lti_data)
    assert len(est.trials_) == 2 * 2 * 3
    assert {(t["L"], t["n1"]) for t in est.trials_} == {(2, 20), (2, 30), (3, 20), (3, 30)}
    for t in est.trials_:
        assert 0.1 <= t["rho"] <= 1.0 and 1e-6 <= t["lam"] <= 1e-1 and 1e-5 <= t["eps"] <= 1e-1


def test_same_seed_same_network(lti_data):
    kwargs = dict(layers=(2,), widths=(20,), budget=3, n_initial=2, max_iter=20, seed=4)
    a, b = mm.NeuralMoment(**kwargs).fit(lti_data), mm.NeuralMoment(**kwargs).fit(lti_data)
    assert a.trials_ == b.trials_
    for wa, wb in zip(a.weights_, b.weights_):
        np.testing.assert_array_equal(wa, wb)


def test_defaults_are_the_paper_protocol():
    params = mm.NeuralMoment().get_params()
    expected = dict(activation="gelu", layers=(2, 3, 4, 5), widths=(20, 30, 40), rho_bounds=(0.1, 1.0),
                    lambda_bounds=(1e-6, 1e-1), lr_bounds=(1e-5, 1e-1), budget=100, n_initial=50, max_iter=5000,
                    batch_size=256, val_fraction=0.2, tuner="glisr", hyperparameters=None, seed=0)
    assert {k: params[k] for k in expected} == expected
    assert mm.NeuralMoment(activation="tanh").label == "M4"


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"layers": (1, 2)}, "layers: expected a non-empty tuple of integers >= 2"),
        ({"widths": ()}, "widths: expected a non-empty tuple"),
        ({"rho_bounds": (0.5, 1.5)}, "rho_bounds: expected 0 < low < high <= 1"),
        ({"lambda_bounds": (0.0, 1.0)}, "lambda_bounds: expected 0 < low < high"),
        ({"budget": 10, "n_initial": 10}, "n_initial: expected fewer than budget=10"),
        ({"val_fraction": 1.0}, r"val_fraction: expected a number in \(0, 1\)"),
        ({"tuner": "bayes"}, "tuner: expected one of glisr, random"),
        ({"hyperparameters": {"L": 2}}, "hyperparameters: expected exactly the keys"),
        ({"hyperparameters": {"L": 2, "n1": 20, "rho": 0.5, "lam": -1.0, "eps": 0.1}}, r"hyperparameters\['lam'\]"),
        ({"max_iter": 0}, "max_iter: expected an integer >= 1"),
    ],
)
def test_bad_parameters(kwargs, message):
    with pytest.raises(mm.ValidationError, match=message):
        mm.NeuralMoment(**kwargs)
