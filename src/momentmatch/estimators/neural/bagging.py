"""The ensemble (beyond the paper): the search's best configurations, trained on further splits, averaged.

The paper keeps the one training of lowest validation MSE (15)-(16). Chosen among
dozens or hundreds, that minimum over-fits the one validation split: a larger
search lowers it and not the test error. The ensemble averages instead

- the ``ensemble`` finalists: the trainings of lowest validation MSE, or, with
  screening (below), of lowest mean validation MSE on further splits, and
- each finalist's configuration trained again on ``splits - 1`` further random
  train/validation splits, each with an initial draw of its own and early-stopped
  (15) on its own validation set.

A twin whose validation MSE is more than :data:`TWIN_TOLERANCE` times its
finalist's failed to train (one in a few dozen did, with a hundred times the
finalist's error) and is left out; a split's noise moves the validation MSE by
far less. Each network is bias-free, so their mean keeps ``W_hat(0) = 0`` exactly. The
networks of different splits have seen different data, which is what makes their
errors less alike than those of networks of one split (docs/design.md, "The
ensemble", has the measurements).

Screening (``candidates`` above ``ensemble``): the ``candidates`` trainings of
lowest validation MSE are first trained on the ``screen_splits`` splits after the
search's, and the ``ensemble`` of lowest mean validation MSE there become the
finalists (:func:`screened_order`); their screening twins are members, and they go
on to the remaining splits.
"""

from __future__ import annotations

import dataclasses
import math
from concurrent.futures import ThreadPoolExecutor
from typing import Sequence

import numpy as np

from ...seeds import derive_seed
from .training import TrainingConfig, TrainingResult


#: A twin is kept when its validation MSE is at most this many times its finalist's.
TWIN_TOLERANCE = 2.0

#: ``NeuralMoment.predict(return_std=True)`` is this times the members' sample spread
#: (docs/design.md, "Uncertainty bands"): the members share the error of their common
#: data, which their spread does not see. Calibrated on the validation runs of study
#: seed 1 (bench/uncertainty_study.py calibrate): the pooled 95% quantile of
#: ``|W - W_hat| / spread`` over 1.96, for the fast search's 9 splits.
SPREAD_FACTOR = 1.64


def validation_split(n: int, val_fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Indices ``(train, validation)`` of ``n`` samples: a permutation drawn from ``seed``, at least 2 in each."""
    order = np.random.default_rng(seed).permutation(n)
    n_val = min(max(2, round(val_fraction * n)), n - 2)
    return order[n_val:], order[:n_val]


def split_seed(seed: int, split: int) -> int:
    """Seed of split number ``split`` (2, 3, ...); split 1 is the search's own, drawn from ``seed`` itself."""
    return derive_seed(seed, split)


def twin(config: TrainingConfig, split: int) -> TrainingConfig:
    """``config`` for split ``split``: the same hyperparameters, its own initial weights and shuffling."""
    return dataclasses.replace(config, seed=derive_seed(config.seed, split))


def train_on_splits(make_trainer, q: np.ndarray, z: np.ndarray, configs: Sequence[TrainingConfig],
                    epochs: Sequence[int], splits: int, val_fraction: float, seed: int,
                    n_threads: int, first: int = 2) -> list[list[TrainingResult]]:
    """Train each configuration for its ``epochs`` on splits ``first`` to ``splits``; per configuration, its results by split.

    ``make_trainer(x_train, y_train, x_val, y_val)`` builds a one-thread trainer on
    one split; ``n_threads`` trainings run at once, each its own compiled call, so
    the results do not depend on how they were scheduled. Each twin keeps its
    best-validation weights (15) of those epochs.
    """
    trainers = {}
    numbers = range(first, splits + 1)
    for split in numbers:
        train, val = validation_split(len(q), val_fraction, split_seed(seed, split))
        trainers[split] = make_trainer(q[train], z[train], q[val], z[val])
    jobs = [(i, split) for i in range(len(configs)) for split in numbers]

    def run(job):
        i, split = job
        trainer = trainers[split]
        return trainer.result(trainer.advance(trainer.start([twin(configs[i], split)]), epochs[i])[0])

    with ThreadPoolExecutor(max(1, n_threads)) as pool:
        done = dict(zip(jobs, pool.map(run, jobs)))
    return [[done[i, split] for split in numbers] for i in range(len(configs))]


def screened_order(twins: Sequence[Sequence[TrainingResult]]) -> list[int]:
    """Indices of the candidates by the mean validation MSE of their ``twins``, lowest first (stable on ties).

    The twins' splits are the same for every candidate and none of them chose it, so
    unlike the search's validation MSE, whose minimum over-fits its split, the mean
    compares the candidates without bias. A twin that failed to train counts in the
    mean (a configuration that fails on one split of few is not chosen), and a
    diverged one makes it infinite.
    """
    means = [float(np.mean([t.val_mse for t in its])) if all(math.isfinite(t.val_mse) for t in its) else math.inf
             for its in twins]
    return sorted(range(len(twins)), key=lambda i: means[i])


def twin_trained(twin_result: TrainingResult, finalist: TrainingResult) -> bool:
    """Whether a twin trained as its finalist did: a finite validation MSE within :data:`TWIN_TOLERANCE` of its."""
    return math.isfinite(twin_result.val_mse) and twin_result.val_mse <= TWIN_TOLERANCE * finalist.val_mse
