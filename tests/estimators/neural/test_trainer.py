import jax.numpy as jnp
import numpy as np
import pytest

from momentmatch.estimators.neural import trainer as T
from momentmatch.estimators.neural.network import forward
from momentmatch.estimators.neural.trainer import BatchedTrainer
from momentmatch.estimators.neural.training import TrainingConfig


def split(n=200, seed=0, val_scale=1.0):
    """A smooth target on 2-D inputs, 80/20."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(-1.5, 1.5, (n, 2)).astype(np.float32)
    y = (np.sin(x[:, :1]) * x[:, 1:] + 0.3 * x[:, :1] ** 2).astype(np.float32)
    k = int(0.8 * n)
    return x[:k], y[:k], x[k:], val_scale * y[k:]


def test_padded_masked_network_equals_unpadded():
    rng = np.random.default_rng(1)
    config = TrainingConfig(4, 30, 0.4, 1e-4, 1e-3, seed=3)
    weights = T.initial_weights(config, 2, 1)
    shape = T.padded_widths(config, 2, 1)
    assert shape == (2, 30, 15, 8, 1) and config.widths(2, 1) == [2, 30, 12, 5, 1]
    padded, masks = T.embed(weights, shape)
    x = rng.normal(size=(64, 2)).astype(np.float32)
    unpadded = np.asarray(T.network_forward([jnp.asarray(w) for w in weights], jnp.asarray(x), "gelu"))
    embedded = np.asarray(T.network_forward([jnp.asarray(w) for w in padded], jnp.asarray(x), "gelu"))
    np.testing.assert_allclose(embedded, unpadded, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(forward(weights, x, "gelu"), unpadded, rtol=1e-5, atol=1e-6)


def test_padding_stays_zero_and_padded_training_equals_exact_shapes(monkeypatch):
    data = split()
    config = TrainingConfig(3, 20, 0.3, 1e-4, 5e-3, seed=11)
    padded_run = BatchedTrainer(*data, "tanh", max_iter=200)
    seen = {}
    original = T.compiled_program

    def spy(key, args, *rest):
        fn = original(key, args, *rest)

        def call(*a):
            out = fn(*a)
            seen["best_w"], seen["masks"] = [np.asarray(w) for w in out[0]], [np.asarray(m) for m in a[1]]
            return out

        return call

    monkeypatch.setattr(T, "compiled_program", spy)
    (padded,) = padded_run.train([config])
    assert T.padded_widths(config, 2, 1) == (2, 20, 10, 1) and config.widths(2, 1) == [2, 20, 6, 1]
    assert any(np.any(m == 0) for m in seen["masks"])  # there is padding
    for w, m in zip(seen["best_w"], seen["masks"]):
        assert np.all(w[m == 0] == 0.0)  # masked weights stayed exactly zero under RMSProp
    monkeypatch.setattr(T, "compiled_program", original)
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
