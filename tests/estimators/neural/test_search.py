import math

import numpy as np
import pytest

import momentmatch as mm
from momentmatch.estimators.neural.search import SearchSpace, gamma_search, objective, training_seed
from momentmatch.estimators.neural.training import TrainingResult


class RecordingTrainer:
    """Stands in for BatchedTrainer: records each round and scores a configuration by a known function."""

    def __init__(self):
        self.rounds = []

    def train(self, configs):
        self.rounds.append(list(configs))
        return [TrainingResult(c, (c.rho - 0.5) ** 2 + c.L * 1e-3 + 1e-9, 1, []) for c in configs]


def test_search_space_checks_every_field():
    space = SearchSpace(layers=[2, 3], widths=(20,))
    assert space.layers == (2, 3) and space.pairs == [(2, 20), (3, 20)]
    np.testing.assert_array_equal(space.lower, [0.1, 1e-6, 1e-5])
    with pytest.raises(mm.ValidationError, match=r"rho_bounds: expected 0 < low < high <= 1, got \(0.5, 1.5\)"):
        SearchSpace(rho_bounds=(0.5, 1.5))
    with pytest.raises(mm.ValidationError, match="layers: expected a non-empty tuple of integers >= 2"):
        SearchSpace(layers=(True,))


def test_gamma_search_runs_one_tuner_per_pair_in_lockstep():
    trainer = RecordingTrainer()
    space = SearchSpace(layers=(2, 3), widths=(20, 30))
    results = gamma_search(trainer, space, budget=5, n_initial=3, seed=1, tuner="random")
    assert len(results) == 4 * 5
    assert [len(r) for r in trainer.rounds] == [12, 4, 4]  # the designs together, then one point per pair
    assert {(r.config.L, r.config.n1) for r in results} == set(space.pairs)
    seeds = [r.config.seed for r in results]
    assert len(set(seeds)) == len(seeds)
    assert training_seed(1, 0, 0) in seeds


def test_same_seed_same_search():
    a = gamma_search(RecordingTrainer(), SearchSpace(layers=(2,), widths=(20,)), 6, 3, seed=2)
    b = gamma_search(RecordingTrainer(), SearchSpace(layers=(2,), widths=(20,)), 6, 3, seed=2)
    assert [r.config for r in a] == [r.config for r in b]


def test_objective_is_log10_and_infinite_for_failures():
    assert objective(1e-3) == pytest.approx(-3.0)
    assert objective(math.inf) == math.inf and objective(0.0) == math.inf
