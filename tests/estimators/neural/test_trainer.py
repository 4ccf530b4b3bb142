from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import momentmatch as mm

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


def test_the_trainers_gelu_and_its_derivative_are_the_exact_ones():
    import jax

    p = jnp.linspace(-8.0, 8.0, 3201, dtype=jnp.float32)
    reference = lambda a: jax.nn.gelu(a, approximate=False)  # noqa: E731  (JAX's own, through erfc)
    np.testing.assert_allclose(T.exact_gelu(p), reference(p), rtol=1e-6, atol=1e-6)  # float32: 1 + erf cancels
    np.testing.assert_allclose(T.exact_gelu(p), forward([np.eye(1), np.eye(1)], np.asarray(p, float)[:, None], "gelu")[:, 0],
                               rtol=1e-6, atol=1e-6)
    slope = jax.vmap(jax.grad(T.exact_gelu))(p)
    np.testing.assert_allclose(slope, jax.vmap(jax.grad(reference))(p), rtol=1e-6, atol=2e-7)
    phi = 0.5 * (1 + jax.scipy.special.erf(p / np.sqrt(2)))
    np.testing.assert_allclose(slope, phi + p * jnp.exp(-p * p / 2) / np.sqrt(2 * np.pi), rtol=1e-6, atol=1e-7)
    assert float(T.exact_gelu(jnp.float32(0.0))) == 0.0 and float(jax.grad(T.exact_gelu)(0.0)) == 0.5


@pytest.mark.parametrize("L, n1", [(L, n1) for L in (2, 3, 4, 5) for n1 in (1, 3, 20, 30, 40)])
def test_buckets_hold_the_network_with_aligned_hidden_widths(L, n1):
    for rho in np.linspace(0.1, 1.0, 91):
        config = TrainingConfig(L, n1, float(rho), 1e-4, 1e-3, seed=0)
        true, shape = config.widths(2, 1), T.padded_widths(config, 2, 1)
        assert len(shape) == len(true) and shape[0] == 2 and shape[-1] == 1
        assert all(p >= w for p, w in zip(shape, true))
        assert all(h == T.SMALL_WIDTH or h % T.WIDTH_MULTIPLE == 0 for h in shape[1:-1])
        assert all(T.aligned_width(w) - w < T.WIDTH_MULTIPLE for w in true[1:-1])


def test_padded_masked_network_equals_unpadded():
    rng = np.random.default_rng(1)
    config = TrainingConfig(4, 30, 0.4, 1e-4, 1e-3, seed=3)
    weights = T.initial_weights(config, 2, 1)
    shape = T.padded_widths(config, 2, 1)
    assert shape == (2, 32, 16, 8, 1) and config.widths(2, 1) == [2, 30, 12, 5, 1]
    padded, masks = T.embed(weights, T.bucket_shapes(config, shape))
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
            seen["best_w"], seen["masks"] = [np.asarray(w) for w in out[3]], [np.asarray(m) for m in a[0].masks]
            return out

        return call

    monkeypatch.setattr(T, "compiled_program", spy)
    (padded,) = padded_run.train([config])
    assert T.padded_widths(config, 2, 1) == (2, 24, 16, 1) and config.widths(2, 1) == [2, 20, 6, 1]
    assert any(np.any(m == 0) for m in seen["masks"])  # there is padding
    for w, m in zip(seen["best_w"], seen["masks"]):
        assert np.all(w[m == 0] == 0.0)  # masked weights stayed exactly zero under RMSProp
    monkeypatch.setattr(T, "compiled_program", original)
    for name, value in [("RHO_LEVELS", (config.rho,)), ("WIDTH_MULTIPLE", 1), ("SMALL_WIDTH", 1)]:
        monkeypatch.setattr(T, name, value)  # a bucket of exactly this shape: no padding
    assert T.padded_widths(config, 2, 1) == (2, 20, 6, 1)
    (exact,) = BatchedTrainer(*data, "tanh", max_iter=200).train([config])
    assert exact.best_epoch == padded.best_epoch
    assert exact.val_mse == pytest.approx(padded.val_mse, rel=1e-5)
    for a, b in zip(exact.weights, padded.weights):
        np.testing.assert_allclose(a, b, rtol=1e-4, atol=1e-6)


def test_a_single_configuration_runs_what_vmap_over_one_would(monkeypatch):
    trainer = BatchedTrainer(*split(), "gelu", max_iter=40, batch_size=64, n_threads=1)
    calls = []
    original = T.compiled_program
    monkeypatch.setattr(T, "compiled_program", lambda key, args, *rest: calls.append(args) or original(key, args, *rest))
    trainer.advance(trainer.start([TrainingConfig(3, 20, 0.6, 1e-4, 5e-3, seed=4)]), 3)
    (args,) = calls
    one = partial(T._advance_one, activation="gelu", batch_size=trainer.batch_size, ema_decay=0.0)
    plain = jax.jit(T.over_configurations(one, 1))(*args)
    vmapped = jax.jit(jax.vmap(one, in_axes=T.CONFIGURATION_AXES))(*args)
    assert jax.tree.structure(plain) == jax.tree.structure(vmapped)
    for a, b in zip(jax.tree.leaves(plain), jax.tree.leaves(vmapped)):
        assert a.shape == b.shape and a.shape[0] == 1
        np.testing.assert_array_equal(a, b)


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


RESUME_CONFIGS = [TrainingConfig(3, 20, rho, lam, eps, seed=s)
                  for s, (rho, lam, eps) in enumerate([(0.5, 1e-4, 1e-2), (0.6, 1e-3, 3e-3), (0.9, 1e-5, 1e-3)])]


def _assert_states_equal(a, b, rtol=0.0):
    assert (a.config, a.epoch, a.best_epoch, a.shuffle_state) == (b.config, b.epoch, b.best_epoch, b.shuffle_state)
    if rtol == 0.0:
        assert a.best_val == b.best_val
    else:
        assert a.best_val == pytest.approx(b.best_val, rel=rtol)
    for name in ("weights", "nu", "best_weights"):
        for x, y in zip(getattr(a, name), getattr(b, name)):
            if rtol == 0.0:
                np.testing.assert_array_equal(x, y, err_msg=name)
            else:
                np.testing.assert_allclose(x, y, rtol=rtol, atol=1e-7, err_msg=name)


def test_resumed_training_equals_uninterrupted_bitwise():
    """Stopped after 7 and after 12 epochs, in calls of the same composition: the same bits."""
    trainer = BatchedTrainer(*split(), "gelu", max_iter=60, batch_size=64, n_threads=1, configs_per_call=4)
    assert trainer.n_epochs == 20
    uninterrupted = trainer.advance(trainer.start(RESUME_CONFIGS), 20)
    stopped = trainer.advance(trainer.start(RESUME_CONFIGS), 7)
    assert [s.epoch for s in stopped] == [7, 7, 7]
    resumed = trainer.advance(trainer.advance(stopped, 5), 8)
    for a, b in zip(resumed, uninterrupted):
        _assert_states_equal(a, b)
    assert [r.val_mse for r in trainer.train(RESUME_CONFIGS)] == [trainer.result(s).val_mse for s in uninterrupted]


def test_resumed_in_calls_of_another_size_equals_uninterrupted():
    """Resumed one configuration per call on one thread: equal to 1e-6 relative."""
    data = split()
    batched = BatchedTrainer(*data, "tanh", max_iter=60, batch_size=64, n_threads=2, configs_per_call=4)
    single = BatchedTrainer(*data, "tanh", max_iter=60, batch_size=64, n_threads=1, configs_per_call=1)
    uninterrupted = batched.advance(batched.start(RESUME_CONFIGS), 20)
    resumed = single.advance(batched.advance(batched.start(RESUME_CONFIGS), 9), 11)
    for a, b in zip(resumed, uninterrupted):
        _assert_states_equal(a, b, rtol=1e-6)


def test_iterations_count_whole_epochs():
    trainer = BatchedTrainer(*split(), "tanh", max_iter=33, batch_size=64)  # 160 samples: 3 mini-batches an epoch
    assert (trainer.n_batches, trainer.n_epochs, trainer.iterations) == (3, 11, 33)
    states = trainer.advance(trainer.start(RESUME_CONFIGS[:1]), 4)
    assert trainer.result(states[0]).iterations == 12
    assert trainer.train(RESUME_CONFIGS[:1])[0].iterations == 33


def test_advance_refuses_what_cannot_continue():
    data = split()
    trainer = BatchedTrainer(*data, "tanh", max_iter=60, batch_size=64)
    states = trainer.advance(trainer.start(RESUME_CONFIGS[:1]), 15)
    with pytest.raises(mm.ValidationError, match=r"epochs: 6 more from epoch 15 would pass K_max \(20 epochs\)"):
        trainer.advance(states, 6)
    with pytest.raises(mm.ValidationError, match="epochs: expected an integer >= 1"):
        trainer.advance(states, 0)
    with pytest.raises(mm.ValidationError, match="epochs: expected one count or 1, got 2"):
        trainer.advance(states, [1, 2])


def test_one_epoch_count_per_training_equals_separate_calls():
    trainer = BatchedTrainer(*split(), "tanh", max_iter=60, batch_size=64)
    start = trainer.start(RESUME_CONFIGS[:2])
    together = trainer.advance(start, [3, 7])
    apart = [trainer.advance([start[0]], 3)[0], trainer.advance([start[1]], 7)[0]]
    for a, b in zip(together, apart):
        assert a.epoch == b.epoch and a.best_val == b.best_val
        for wa, wb in zip(a.weights, b.weights):
            np.testing.assert_array_equal(wa, wb)


def test_every_epoch_is_a_fresh_permutation_from_the_trainings_own_stream():
    (state,) = BatchedTrainer(*split(), "tanh", max_iter=60, batch_size=64).start(RESUME_CONFIGS[:1])
    orders, after = state.shuffles(160, 4)
    assert orders.shape == (4, 160) and all(sorted(row) == list(range(160)) for row in orders)
    assert len({tuple(row) for row in orders}) == 4
    again, _ = state.shuffles(160, 4)
    np.testing.assert_array_equal(orders, again)  # the state is a position, not consumed
    assert after != state.shuffle_state
    weights_stream = np.random.default_rng(state.config.seed).permutation(160)
    assert not np.array_equal(orders[0], weights_stream)  # its own stream, apart from the weights' draw
