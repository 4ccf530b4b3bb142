"""The architectures beyond the paper's network: W_hat(0) = 0 bitwise, the trainer's path, the estimator, save/load."""

import jax
import jax.numpy as jnp
import jax.scipy.special
import numpy as np
import pytest

import momentmatch as mm
from momentmatch.estimators.neural import features
from momentmatch.estimators.neural import trainer as T
from momentmatch.estimators.neural.architectures import ARCHITECTURES, architecture
from momentmatch.estimators.neural.features import ridge_output
from momentmatch.estimators.neural.linear_plus import least_squares_map
from momentmatch.estimators.neural.network import ACTIVATIONS, forward, glorot_uniform
from momentmatch.estimators.neural.residual import forward as residual_forward
from momentmatch.estimators.neural.trainer import BatchedTrainer
from momentmatch.estimators.neural.training import TrainingConfig

from test_trainer import split

CONFIG = dict(L=3, n1=20, rho=0.4, lam=1e-4, learning_rate=5e-3, seed=3)


def _weights(name, rng, d_in=2, d_out=1):
    config = TrainingConfig(**CONFIG, architecture=name)
    return [rng.normal(size=shape) for shape in config.weight_shapes(d_in, d_out)]


@pytest.mark.parametrize("activation", sorted(ACTIVATIONS))
@pytest.mark.parametrize("name", sorted(ARCHITECTURES))
def test_every_architecture_maps_zero_to_zero_bitwise(name, activation):
    rng = np.random.default_rng(0)
    weights = _weights(name, rng)
    forward_of = architecture(name).forward
    assert np.all(forward_of(weights, np.zeros((3, 2)), activation) == 0.0)  # NumPy, float64: prediction
    in_jax = forward_of([jnp.asarray(w, jnp.float32) for w in weights], jnp.zeros((3, 2), jnp.float32), activation,
                        jnp, jax.scipy.special)
    assert np.all(np.asarray(in_jax) == 0.0)  # JAX, float32: training
    assert np.all(np.asarray(T.network_forward([jnp.asarray(w, jnp.float32) for w in weights],
                                               jnp.zeros((3, 2), jnp.float32), activation, name)) == 0.0)
    x = rng.normal(size=(5, 2))
    np.testing.assert_allclose(np.asarray(forward_of([jnp.asarray(w) for w in weights], jnp.asarray(x), activation, jnp,
                                                     jax.scipy.special)), forward_of(weights, x, activation), rtol=1e-5)


def test_each_architecture_computes_its_formula():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(4, 2))
    a0, a1, a2, out = (rng.normal(size=s) for s in [(6, 2), (6, 6), (6, 6), (1, 6)])
    h = np.tanh(x @ a0.T)
    h = h + np.tanh(h @ a1.T)
    h = h + np.tanh(h @ a2.T)
    np.testing.assert_array_equal(residual_forward([a0, a1, a2, out], x, "tanh"), h @ out.T)
    np.testing.assert_array_equal(residual_forward([a0, out], x, "tanh"), forward([a0, out], x, "tanh"))  # L = 2
    mlp = glorot_uniform(rng, [2, 6, 1])
    c = rng.normal(size=(1, 2))
    np.testing.assert_array_equal(architecture("linear-plus").forward([*mlp, c], x, "gelu"),
                                  x @ c.T + forward(mlp, x, "gelu"))
    assert TrainingConfig(**CONFIG, architecture="residual").widths(2, 1) == [2, 20, 20, 1]  # rho unused
    f, b_s, b_c = (rng.normal(size=s) for s in [(5, 2), (1, 5), (1, 5)])
    np.testing.assert_array_equal(architecture("features").forward([f, b_s, b_c], x, "gelu"),
                                  np.sin(x @ f.T) @ b_s.T + (np.cos(x @ f.T) - 1) @ b_c.T)
    assert TrainingConfig(**CONFIG, architecture="features").weight_shapes(2, 1) == [(20, 2), (1, 20), (1, 20)]
    g1, g2 = (rng.normal(size=(6, 6)) for _ in range(2))
    h = np.tanh(x @ a0.T)
    for a, g in ((a1, g1), (a2, g2)):
        gate = 1.0 / (1.0 + np.exp(-(h @ g.T)))
        h = gate * np.tanh(h @ a.T) + (1.0 - gate) * h
    np.testing.assert_allclose(architecture("highway").forward([a0, a1, g1, a2, g2, out], x, "tanh"), h @ out.T,
                               rtol=1e-13)


@pytest.mark.parametrize("name", [name for name in ARCHITECTURES if name != "mlp"])
def test_each_trains_through_the_batched_trainer_padded_as_unpadded(name):
    data = split()
    config = TrainingConfig(**CONFIG, architecture=name)
    trainer = BatchedTrainer(*data, "gelu", max_iter=60, batch_size=64)
    (state,) = trainer.start([config])
    shape = T.padded_widths(config, 2, 1)
    assert any(p > w for p, w in zip(shape, config.widths(2, 1)))  # there is padding
    x = jnp.asarray(data[2])
    start = [w[:r, :c] for w, (r, c) in zip(state.weights, config.weight_shapes(2, 1))]
    np.testing.assert_allclose(np.asarray(T.network_forward([jnp.asarray(w) for w in state.weights], x, "gelu", name)),
                               np.asarray(T.network_forward([jnp.asarray(w) for w in start], x, "gelu", name)),
                               rtol=1e-6, atol=1e-6)
    if name == "linear-plus":  # C starts at the least-squares fit of the training data
        np.testing.assert_array_equal(start[-1], least_squares_map(data[0], data[1]))
    if name == "features":  # F uniform on +-FREQUENCY_BOUND; B the minimizer of (13) for it
        drawn = T.initial_weights(config, 2, 1)[0]
        np.testing.assert_allclose(start[0], drawn * features.FREQUENCY_BOUND / np.sqrt(6.0 / (20 + 2)), rtol=1e-6)
        assert 0.8 * features.FREQUENCY_BOUND < np.max(np.abs(start[0])) <= features.FREQUENCY_BOUND
        for got, want in zip(start[1:], ridge_output(start[0], data[0], data[1], config.lam)):
            np.testing.assert_array_equal(got, want)
    (result,) = trainer.train([config])
    assert [w.shape for w in result.weights] == config.weight_shapes(2, 1)
    assert np.isfinite(result.val_mse) and result.best_epoch > 0
    assert result.val_mse < float(np.mean((np.asarray(T.network_forward(start, x, "gelu", name)) - data[3]) ** 2))


def test_the_features_closed_form_output_is_the_least_squares_minimizer_of_the_loss():
    rng = np.random.default_rng(4)
    x, y, frequencies = rng.normal(size=(300, 2)), rng.normal(size=(300, 2)), rng.normal(size=(12, 2))
    p = x @ frequencies.T
    design = np.hstack((np.sin(p), np.cos(p) - 1.0))
    unregularized, *_ = np.linalg.lstsq(design, y, rcond=None)
    b_s, b_c = ridge_output(frequencies, x, y, 0.0)
    np.testing.assert_allclose(np.hstack((b_s, b_c)), unregularized.T.astype(np.float32), rtol=1e-6, atol=1e-6)
    lam = 1e-2  # the normal equations of mean |B phi - y|^2 + lam |B|^2
    normal = np.linalg.solve(design.T @ design / len(x) + lam * np.eye(24), design.T @ y / len(x))
    np.testing.assert_allclose(np.hstack(ridge_output(frequencies, x, y, lam)), normal.T, rtol=1e-5, atol=1e-6)


def test_the_trainers_sine_and_cosine_are_numpys_to_float32_with_their_derivatives():
    p = np.linspace(-60.0, 60.0, 20001, dtype=np.float32)
    s, c = (np.asarray(v, np.float64) for v in T.sine_and_cosine_minus_one(jnp.asarray(p)))
    np.testing.assert_allclose(s, np.sin(p.astype(np.float64)), rtol=0, atol=1e-6)
    np.testing.assert_allclose(c, np.cos(p.astype(np.float64)) - 1.0, rtol=0, atol=1e-6)
    small = np.float32(1e-3)  # no cancellation in cos p - 1 near 0
    np.testing.assert_allclose(float(T.sine_and_cosine_minus_one(jnp.float32(small))[1]),
                               np.cos(np.float64(small)) - 1.0, rtol=1e-6)
    assert [float(v) for v in T.sine_and_cosine_minus_one(jnp.float32(0.0))] == [0.0, 0.0]
    grad = jax.grad(lambda q: T.sine_and_cosine_minus_one(q)[0] + 2.0 * T.sine_and_cosine_minus_one(q)[1])
    np.testing.assert_allclose(float(grad(jnp.float32(0.7))), np.cos(0.7) - 2.0 * np.sin(0.7), rtol=1e-6)


def test_the_estimator_fits_saves_and_loads_each_architecture(lti_data, tmp_path):
    fixed = mm.Fixed(L=3, n1=8, rho=1.0, lam=1e-4, learning_rate=1e-2)
    q = lti_data.omega[:20]
    for name in ("residual", "linear-plus", "features", "highway"):
        est = mm.NeuralMoment(architecture=name, search=fixed, max_iter=40).fit(lti_data)
        assert est.architecture_ == name and est.best_params_["architecture"] == name
        assert np.all(est.predict(np.zeros(2)) == 0.0)
        est.save(tmp_path / name)
        back = mm.load(tmp_path / name)
        assert back.architecture == back.architecture_ == name and back.best_params_ == est.best_params_
        np.testing.assert_array_equal(back.predict(q), est.predict(q))
    with pytest.raises(mm.ValidationError, match=r"architecture: expected one of 'mlp', 'residual', 'linear-plus', "
                                                 r"'features', 'highway', got 'resnet'"):
        mm.NeuralMoment(architecture="resnet", search=fixed).fit(lti_data)


def _same_prediction_as_its_members(est, data):
    q = data.q / est.input_scale_
    outputs = [architecture(name).forward(weights, q, est.activation_)
               for weights, name in zip(est.members_, est.member_architectures_)]
    np.testing.assert_allclose(est.predict(data.omega), np.mean(outputs, axis=0), rtol=1e-12, atol=0)


@pytest.mark.filterwarnings("ignore::momentmatch.ExtrapolationWarning")  # the zero state is off the orbit
def test_the_fast_search_chooses_the_architecture_as_one_more_dimension(lti_data, tmp_path):
    names = ("mlp", "linear-plus", "highway")
    search = mm.FastSearch(space=mm.SearchSpace(layers=(2, 3), widths=(8,)), n_trainings=12, n_random=6, ensemble=2,
                           splits=1, candidates=2, screen_splits=0, ema_decay=0.0)
    est = mm.NeuralMoment(architecture=names, search=search, max_iter=30, seed=2).fit(lti_data)
    assert {t["architecture"] for t in est.trials_} == set(names)
    # highway ignores rho: not suggested for it, so that the sampler models nothing dead
    assert {t["rho"] for t in est.trials_ if t["architecture"] == "highway"} == {1.0}
    assert len({t["rho"] for t in est.trials_ if t["architecture"] != "highway"}) > 1
    best = min(est.trials_, key=lambda t: t["val_mse"])
    assert est.architecture_ == best["architecture"] == est.best_params_["architecture"]
    assert len(est.member_architectures_) == len(est.members_) == 2
    q = lti_data.omega[:20]
    _same_prediction_as_its_members(est, lti_data)
    assert np.all(est.predict(np.zeros(2)) == 0.0)
    est.save(tmp_path / "m")
    back = mm.load(tmp_path / "m")
    assert back.member_architectures_ == est.member_architectures_ and back.trials_ == est.trials_
    np.testing.assert_array_equal(back.predict(q), est.predict(q))


def test_the_fast_search_suggests_the_features_neither_depth_nor_rho(lti_data):
    search = mm.FastSearch(space=mm.SearchSpace(layers=(3, 4), widths=(4, 8)), n_trainings=6, n_random=5, ensemble=1,
                           splits=1, candidates=1, screen_splits=0, ema_decay=0.0)
    est = mm.NeuralMoment(architecture="features", search=search, max_iter=20, seed=1).fit(lti_data)
    assert {(t["L"], t["rho"]) for t in est.trials_} == {(2, 1.0)}
    assert len({t["n1"] for t in est.trials_}) == 2 and len({t["lam"] for t in est.trials_}) == 6


def test_glisr_runs_each_architecture_and_the_first_as_it_runs_alone(lti_data):
    search = mm.GLISrSearch(space=mm.SearchSpace(layers=(2,), widths=(4,)), budget=3, n_initial=2)
    both = mm.NeuralMoment(architecture=("mlp", "linear-plus"), search=search, max_iter=20).fit(lti_data)
    alone = mm.NeuralMoment(search=search, max_iter=20).fit(lti_data)
    assert [t["architecture"] for t in both.trials_] == ["mlp"] * 2 + ["linear-plus"] * 2 + ["mlp", "linear-plus"]
    mlp_trials = [t for t in both.trials_ if t["architecture"] == "mlp"]
    assert mlp_trials == alone.trials_
    fixed = mm.Fixed(L=2, n1=4, rho=1.0, lam=1e-4, learning_rate=1e-2)
    with pytest.raises(mm.ValidationError, match="architecture: Fixed.* trains one configuration; give one architecture"):
        mm.NeuralMoment(architecture=("mlp", "residual"), search=fixed).fit(lti_data)


@pytest.mark.parametrize("value, problem", [({"mlp", "residual"}, "a non-empty list or tuple"), ([], "a non-empty list"),
                                            (("mlp", "mlp"), "distinct names"), ([["mlp"]], "expected one of")])
def test_architectures_are_a_name_or_a_list_or_tuple_of_distinct_names(value, problem, lti_data):
    with pytest.raises(mm.ValidationError, match=f"architecture: .*{problem}"):
        mm.NeuralMoment(architecture=value).fit(lti_data)


def test_glisr_runs_the_features_once_per_width_whatever_l():
    from momentmatch.estimators.neural.search import search_runs

    space = mm.SearchSpace(layers=(2, 3, 4), widths=(8, 16))
    assert search_runs(space, ("mlp",)) == [("mlp", L, n1) for L, n1 in space.pairs]
    assert search_runs(space, ("features", "mlp"))[:2] == [("features", 2, 8), ("features", 2, 16)]
    assert len(search_runs(space, ("features", "mlp"))) == 2 + 6


def test_a_model_saved_before_architectures_loads_as_the_papers_network():
    from saved_models.make_fixtures import OMEGA
    from test_persist_migrations import FIXTURES

    folder = FIXTURES / "before-architecture"
    model = mm.load(folder / "m3")
    assert model.architecture == "mlp" and model.architecture_ == "mlp"
    assert model.member_architectures_ == ["mlp"] * len(model.members_)
    assert {t["architecture"] for t in model.trials_} == {"mlp"} and model.best_params_["architecture"] == "mlp"
    np.testing.assert_array_equal(model.predict(OMEGA), np.load(folder / "predictions.npz")["m3"])
