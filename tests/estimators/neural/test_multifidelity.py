import math
from collections import Counter
from dataclasses import dataclass

import numpy as np
import pytest

import momentmatch as mm
from momentmatch.estimators.neural import multifidelity as MF
from momentmatch.seeds import derive_seed
from momentmatch import FastSearch, SearchSpace
from momentmatch.estimators.neural.multifidelity import DEFAULT_TRAININGS, WAVE_SIZE
from momentmatch.estimators.neural.trainer import BatchedTrainer
from momentmatch.estimators.neural.training import TrainingConfig, TrainingResult


@dataclass(frozen=True)
class FakeState:
    config: TrainingConfig
    epoch: int
    best_val: float


class FakeTrainer:
    """Stands in for BatchedTrainer: a known score that falls with the epochs, minimal at eps = 10^-2.5, rho = 0.4."""

    n_epochs, n_batches = 1000, 5

    def __init__(self, monotone=True):
        self.monotone = monotone
        self.calls = []

    def score(self, config, epoch):
        base = (math.log10(config.learning_rate) + 2.5) ** 2 + (config.rho - 0.4) ** 2 + 0.01 * config.L + 0.001 * config.n1
        return base + (10.0 / epoch if self.monotone else 0.01 * epoch)

    def start(self, configs):
        return [FakeState(c, 0, math.inf) for c in configs]

    def advance(self, states, epochs):
        self.calls.append(sorted(Counter(epochs).items()))
        out = []
        for s, more in zip(states, epochs):
            e = s.epoch + more
            val = self.score(s.config, e)
            out.append(FakeState(s.config, e, min(s.best_val, val) if self.monotone else val))
        return out

    def result(self, state):
        return TrainingResult(state.config, state.best_val, state.epoch, [], state.epoch * self.n_batches)


def test_schedule_and_default_budget():
    assert MF.rung_epochs(1000) == (200, 500, 1000)  # 1000, 2500, 5000 iterations at 5 mini-batches an epoch
    assert [MF.survivors(n) for n in (27, 9, 3, 1)] == [9, 3, 1, 1]
    assert MF.wave_sizes(60) == [27, 27, 6]
    per_wave = 27 * 1000 + 9 * 1500 + 3 * 2500
    assert MF.planned_iterations(27, 1000, 5) == per_wave
    # The default: a wave and two thirds, 80,000 iterations at 5 mini-batches an epoch (the paper's: 6,000,000).
    assert MF.DEFAULT_TRAININGS == 45 and MF.wave_sizes(45) == [27, 18]
    assert MF.planned_iterations(MF.DEFAULT_TRAININGS, 1000, 5) == per_wave + 18 * 1000 + 6 * 1500 + 2 * 2500 == 80_000


def test_halving_keeps_the_best_third_and_counts_every_iteration():
    trainer = FakeTrainer()
    results = MF.fast_search(trainer, SearchSpace(), 60, 10, seed=0)
    assert len(results) == 60
    # Two full waves and one of 6 (27 -> 9 -> 3 and 6 -> 2 -> 1), one rung apart: each call
    # of the trainer takes the first rung of one wave (200 epochs), the second of the one
    # before (300 more) and the last of the one before that (500 more).
    assert trainer.calls == [[(200, 27)], [(200, 27), (300, 9)], [(200, 6), (300, 9), (500, 3)],
                             [(300, 2), (500, 3)], [(500, 1)]]
    iterations = [r.iterations for r in results]
    assert sorted(set(iterations)) == [1000, 2500, 5000]
    assert sum(iterations) == MF.planned_iterations(60, 1000, 5)
    for start in (0, 27):
        wave = results[start:start + 27]
        at_first_rung = sorted(wave, key=lambda r: trainer.score(r.config, 200))
        assert {id(r) for r in at_first_rung[:9]} == {id(r) for r in wave if r.iterations >= 2500}


def test_a_pruned_training_could_only_win_by_a_validation_mse_that_rises():
    # Survivors are the best of their rung and a real trainer's best-so-far never rises, so the
    # chosen training ran to the last rung. A score that rises with the epochs (no best-so-far)
    # is the one way for a stopped training to hold the lowest validation MSE.
    for seed in range(3):
        results = MF.fast_search(FakeTrainer(), SearchSpace(), 27, 10, seed)
        assert min(results, key=lambda r: r.val_mse).iterations == 5000
    rising = MF.fast_search(FakeTrainer(monotone=False), SearchSpace(), 27, 10, seed=0)
    assert min(rising, key=lambda r: r.val_mse).iterations == 1000


def small_split(n=300, seed=0):
    rng = np.random.default_rng(seed)
    x = rng.uniform(-1.5, 1.5, (n, 2)).astype(np.float32)
    y = (np.sin(x[:, :1]) * x[:, 1:] + 0.3 * x[:, :1] ** 2).astype(np.float32)
    return x[:240], y[:240], x[240:], y[240:]


@pytest.fixture(scope="module")
def real_search():
    trainer = BatchedTrainer(*small_split(), "gelu", max_iter=30, batch_size=120)
    space = SearchSpace(layers=(2, 3), widths=(8, 16))
    return trainer, space, MF.fast_search(trainer, space, 12, 6, seed=3)


def test_a_pruned_training_is_never_chosen_unless_it_was_best_at_its_rung(real_search):
    trainer, _, results = real_search
    rungs = [e * trainer.n_batches for e in MF.rung_epochs(trainer.n_epochs)]
    assert rungs == [6, 16, 30]  # 15 epochs of 2 mini-batches
    chosen = min(results, key=lambda r: r.val_mse)
    at_its_rung = [r.val_mse for r in results if r.iterations == chosen.iterations]
    assert chosen.iterations == rungs[-1] or chosen.val_mse == min(at_its_rung)
    assert chosen.iterations == rungs[-1]  # best-so-far never rises, so the last rung holds the winner


def test_a_resumed_survivor_equals_its_uninterrupted_training(real_search):
    trainer, _, results = real_search
    survivor = next(r for r in results if r.iterations == trainer.iterations)
    (uninterrupted,) = trainer.train([survivor.config])
    assert uninterrupted.val_mse == survivor.val_mse and uninterrupted.best_epoch == survivor.best_epoch
    for a, b in zip(uninterrupted.weights, survivor.weights):
        np.testing.assert_array_equal(a, b)


def test_same_seed_same_trials_and_the_sampler_is_what_differs(real_search):
    trainer, space, results = real_search
    again = MF.fast_search(trainer, space, 12, 6, seed=3)
    assert [(r.config, r.val_mse, r.iterations) for r in again] == [(r.config, r.val_mse, r.iterations) for r in results]
    other = MF.fast_search(FakeTrainer(), space, 12, 6, seed=4)
    assert [r.config for r in other] != [r.config for r in results]
    for r in results:
        assert r.config.L in (2, 3) and r.config.n1 in (8, 16) and 0.1 <= r.config.rho <= 1.0
        assert 1e-6 <= r.config.lam <= 1e-1 and 1e-5 <= r.config.learning_rate <= 1e-1


class SharpTrainer(FakeTrainer):
    """A narrower optimum in all five hyperparameters, where the sampler matters."""

    def score(self, c, epoch):
        return (10 * (math.log10(c.learning_rate) + 2.5) ** 2 + 10 * (c.rho - 0.4) ** 2 + (math.log10(c.lam) + 4) ** 2 / 3
                + 0.05 * abs(c.L - 4) + 0.002 * abs(c.n1 - 30) + 10.0 / epoch)


def random_sampler(seed):
    import optuna

    return optuna.samplers.RandomSampler(seed=seed)


def test_tpe_beats_random_sampling_on_the_same_schedule():
    best = {name: [min(r.val_mse for r in MF.fast_search(SharpTrainer(), SearchSpace(), 336, 27, seed,
                                                          make_sampler=make_sampler))
                   for seed in range(6)] for name, make_sampler in (("tpe", None), ("random", random_sampler))}
    assert np.median(best["tpe"]) < 0.9 * np.median(best["random"])


def test_make_sampler_gets_the_seed_tpe_would_and_runs_the_same_schedule():
    seeds = []

    def make_sampler(seed):
        seeds.append(seed)
        return random_sampler(seed)

    space = SearchSpace(layers=(2, 3), widths=(8, 16))
    results = MF.fast_search(FakeTrainer(), space, 30, 6, seed=5, make_sampler=make_sampler)
    assert seeds == [derive_seed(5)]
    tpe = MF.fast_search(FakeTrainer(), space, 30, 6, seed=5)
    assert sorted(r.iterations for r in results) == sorted(r.iterations for r in tpe)
    assert [r.config for r in results] != [r.config for r in tpe]


@pytest.mark.filterwarnings("ignore::momentmatch.ExtrapolationWarning")  # evaluated off the data on purpose
def test_fast_tuner_through_the_estimator(lti_data):
    est = mm.NeuralMoment(tuner="fast", layers=(2, 3), widths=(20,), n_trainings=12, n_random=6, max_iter=30, seed=2,
                          splits=1)
    est.fit(lti_data)
    assert len(est.trials_) == 12
    iterations = [t["iterations"] for t in est.trials_]
    assert sum(iterations) == MF.planned_iterations(12, 30, 1) and min(iterations) < est.iterations_
    # Selection (15)-(16): the lowest validation MSE of every training, stopped early or not.
    assert est.val_mse_ == min(t["val_mse"] for t in est.trials_)
    assert est.hyperparameters_["L"] in (2, 3) and est.hyperparameters_["n1"] == 20
    assert np.all(est.predict(np.zeros(2)) == 0.0)


def test_the_default_budget_runs_on_a_small_gamma(lti_data):
    est = mm.NeuralMoment(tuner="fast", layers=(2,), widths=(8,), max_iter=10, seed=1, splits=1).fit(lti_data)
    assert len(est.trials_) == MF.DEFAULT_TRAININGS
    assert sum(t["iterations"] for t in est.trials_) == MF.planned_iterations(MF.DEFAULT_TRAININGS, 10, 1)


def test_fast_tuner_defaults_and_bad_budgets():
    search = FastSearch()
    assert (search.n_trainings, search.n_random) == (DEFAULT_TRAININGS, WAVE_SIZE)  # in its own signature
    with pytest.raises(mm.ValidationError, match="n_random: expected fewer than n_trainings=10, got 10"):
        FastSearch(n_trainings=10, n_random=10)
    with pytest.raises(mm.ValidationError, match="n_trainings: expected an integer >= 2"):
        FastSearch(n_trainings=1)


@pytest.mark.parametrize("old, new", [("budget", "n_trainings"), ("n_initial", "n_random")])
def test_the_per_pair_names_with_the_fast_tuner_are_gone_and_the_error_names_the_new_spelling(old, new):
    with pytest.raises(mm.ValidationError, match=rf"^{old}: with tuner='fast' it was removed in 0.3.0; use "
                                                 rf"search=FastSearch\({new}=5\)"):
        mm.NeuralMoment(tuner="fast", **{old: 5}).check_params()


def test_the_old_keywords_give_the_trials_of_the_search_they_name(lti_data):
    with pytest.warns(DeprecationWarning, match="tuner, layers, widths, n_trainings, n_random are deprecated"):
        old = mm.NeuralMoment(tuner="fast", layers=(2, 3), widths=(8,), n_trainings=12, n_random=6, max_iter=20,
                              seed=4).fit(lti_data)
    search = FastSearch(space=SearchSpace(layers=(2, 3), widths=(8,)), n_trainings=12, n_random=6)
    new = mm.NeuralMoment(search=search, max_iter=20, seed=4).fit(lti_data)
    assert len(new.trials_) == 12 and old.trials_ == new.trials_


@pytest.mark.parametrize("name", ["n_trainings", "n_random"])
def test_the_fast_totals_are_only_for_the_fast_tuner(name):
    with pytest.raises(mm.ValidationError, match=f"{name}: only tuner='fast' takes it"):
        mm.NeuralMoment(tuner="glisr", **{name: 8}).check_params()
