import math
import threading
import time

import numpy as np
import pytest

import momentmatch as mm
from momentmatch.optim import GLISr
from momentmatch.seeds import derive_seed
from momentmatch.estimators.neural.search import LOG_SCALE, SearchSpace, gamma_search, objective, training_seed
from momentmatch.estimators.neural.training import TrainingConfig, TrainingResult


class RecordingTrainer:
    """Stands in for BatchedTrainer: records each call and scores a configuration by a known function.

    With ``n_threads`` above one the search calls it from that many threads; each
    call then sleeps a few milliseconds that depend on its configurations, so that
    the threads finish in an order of their own.
    """

    def __init__(self, n_threads: int = 1):
        self.rounds = []
        self.n_threads = n_threads

    def train(self, configs):
        self.rounds.append(list(configs))
        if self.n_threads > 1:
            time.sleep(0.002 * (configs[0].seed % 5))
        return [TrainingResult(c, (c.rho - 0.5) ** 2 + c.L * 1e-3 + c.learning_rate + 1e-9, 1, []) for c in configs]


class DrawingTuner:
    """GLIS-r's ask/tell interface with no model: ``n_initial`` uniform draws, then one at a time."""

    made = []

    def __init__(self, lower, upper, log_scale, budget, n_initial, seed):
        self.lower, self.upper, self.log_scale = np.asarray(lower), np.asarray(upper), tuple(log_scale)
        self.budget, self.n_initial, self.seed = budget, n_initial, seed
        self.rng = np.random.default_rng(seed)
        self.asked, self.told = 0, []
        DrawingTuner.made.append(self)

    @property
    def done(self):
        return self.asked >= self.budget

    def ask(self):
        k = self.n_initial if self.asked == 0 else 1
        self.asked += k
        return self.lower + self.rng.uniform(size=(k, len(self.lower))) * (self.upper - self.lower)

    def tell(self, x, f):
        self.told.extend(f)


def lockstep_search(trainer, space, budget, n_initial, seed, make_tuner=GLISr):
    """The search as rounds in lockstep: every pair's next points trained together, then told."""
    tuners = [make_tuner(space.lower, space.upper, LOG_SCALE, budget, n_initial, derive_seed(seed, k))
              for k in range(len(space.pairs))]
    counts = [0] * len(tuners)
    results = []
    while not all(t.done for t in tuners):
        batch = [(k, x) for k, t in enumerate(tuners) if not t.done for x in t.ask()]
        configs = []
        for k, x in batch:
            configs.append(TrainingConfig(*space.pairs[k], *map(float, x), training_seed(seed, k, counts[k])))
            counts[k] += 1
        trained = trainer.train(configs)
        for (k, x), result in zip(batch, trained):
            tuners[k].tell(x[None, :], [objective(result.val_mse)])
        results.extend(trained)
    return results


def test_search_space_checks_every_field():
    space = SearchSpace(layers=[2, 3], widths=(20,))
    assert space.layers == (2, 3) and space.pairs == [(2, 20), (3, 20)]
    np.testing.assert_array_equal(space.lower, [0.1, 1e-6, 1e-5])
    with pytest.raises(mm.ValidationError, match=r"rho_bounds: expected 0 < low < high <= 1, got \(0.5, 1.5\)"):
        SearchSpace(rho_bounds=(0.5, 1.5))
    with pytest.raises(mm.ValidationError, match="layers: expected a non-empty tuple of integers >= 2"):
        SearchSpace(layers=(True,))


def test_gamma_search_trains_the_designs_together_then_one_point_per_pair():
    trainer = RecordingTrainer()
    space = SearchSpace(layers=(2, 3), widths=(20, 30))
    DrawingTuner.made = []
    results = gamma_search(trainer, space, budget=5, n_initial=3, seed=1, make_tuner=DrawingTuner)
    # make_tuner builds one optimizer per pair, over (rho, lambda, eps), from the pair's seed.
    assert [t.seed for t in DrawingTuner.made] == [derive_seed(1, k) for k in range(4)]
    assert all(t.log_scale == LOG_SCALE and (t.budget, t.n_initial) == (5, 3) for t in DrawingTuner.made)
    assert all(len(t.told) == 5 for t in DrawingTuner.made)
    assert len(results) == 4 * 5
    assert [len(r) for r in trainer.rounds] == [12] + [1] * 8
    assert {(r.config.L, r.config.n1) for r in results} == set(space.pairs)
    seeds = [r.config.seed for r in results]
    assert len(set(seeds)) == len(seeds)
    assert training_seed(1, 0, 0) in seeds


@pytest.mark.parametrize("n_threads", [1, 3])
def test_gamma_search_on_threads_is_the_lockstep_search(n_threads):
    space = SearchSpace(layers=(2, 3), widths=(20, 30))
    expected = lockstep_search(RecordingTrainer(), space, 8, 4, seed=3)
    trainer = RecordingTrainer(n_threads)
    results = gamma_search(trainer, space, 8, 4, seed=3)
    assert [(r.config, r.val_mse) for r in results] == [(r.config, r.val_mse) for r in expected]
    assert [len(r) for r in trainer.rounds] == [16] + [1] * 16


def test_an_error_in_one_thread_stops_the_search():
    class FailingTrainer(RecordingTrainer):
        """Fails its fourth call, and only that one."""

        calls = 0
        lock = threading.Lock()

        def train(self, configs):
            with self.lock:
                self.calls += 1
                fail = self.calls == 4
            if fail:
                raise RuntimeError("training failed")
            return super().train(configs)

    trainer = FailingTrainer(n_threads=2)
    with pytest.raises(RuntimeError, match="training failed"):
        gamma_search(trainer, SearchSpace(layers=(2, 3), widths=(20, 30)), 20, 4, seed=0,
                     make_tuner=DrawingTuner)
    # Of the 65 calls of the whole search, the other thread made at most one after the failure.
    assert trainer.calls <= 5


def test_same_seed_same_search():
    a = gamma_search(RecordingTrainer(), SearchSpace(layers=(2,), widths=(20,)), 6, 3, seed=2)
    b = gamma_search(RecordingTrainer(), SearchSpace(layers=(2,), widths=(20,)), 6, 3, seed=2)
    assert [r.config for r in a] == [r.config for r in b]


def test_objective_is_log10_and_infinite_for_failures():
    assert objective(1e-3) == pytest.approx(-3.0)
    assert objective(math.inf) == math.inf and objective(0.0) == math.inf
