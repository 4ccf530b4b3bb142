"""The paper's hyperparameter search over Gamma (Section 5.2, footnote 5).

GLIS-r handles real variables only, so one GLIS-r run searches (rho, lambda, eps)
for each (L, n1) pair, lambda and eps on a log scale, and the best training of
all pairs is kept. The runs step in lockstep, so that each round's trainings,
one per pair (or a whole initial design each), go to the batched trainer together.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from ..errors import ValidationError
from .glisr import GLISr, SearchBox, latin_hypercube
from .trainer import BatchedTrainer, TrainingConfig, TrainingResult

TUNERS = ("glisr", "random")


@dataclass(frozen=True)
class SearchSpace:
    """Gamma = L x N x P x A x E of (16b)."""

    layers: tuple[int, ...] = (2, 3, 4, 5)
    widths: tuple[int, ...] = (20, 30, 40)
    rho_bounds: tuple[float, float] = (0.1, 1.0)
    lambda_bounds: tuple[float, float] = (1e-6, 1e-1)
    lr_bounds: tuple[float, float] = (1e-5, 1e-1)

    @property
    def pairs(self) -> list[tuple[int, int]]:
        return [(L, n1) for L in self.layers for n1 in self.widths]

    @property
    def lower(self) -> np.ndarray:
        return np.array([self.rho_bounds[0], self.lambda_bounds[0], self.lr_bounds[0]])

    @property
    def upper(self) -> np.ndarray:
        return np.array([self.rho_bounds[1], self.lambda_bounds[1], self.lr_bounds[1]])


LOG_SCALE = (False, True, True)  # rho linear; lambda and eps on a log scale


def training_seed(seed: int, pair: int, trial: int) -> int:
    """Seed of one training (initial weights and shuffling), independent of batching."""
    return int(np.random.SeedSequence(seed, spawn_key=(pair, trial)).generate_state(1)[0])


class RandomSearch:
    """Baseline tuner with GLIS-r's interface: a Latin hypercube, then uniform draws."""

    def __init__(self, lower, upper, log_scale, budget: int, n_initial: int, seed: int):
        self.box = SearchBox(lower, upper, log_scale)
        self._rng = np.random.default_rng(seed)
        self.budget, self._asked = budget, 0
        self._design = latin_hypercube(self.box.dimension, n_initial, self._rng)

    @property
    def done(self) -> bool:
        return self._asked >= self.budget

    def ask(self, n=None) -> np.ndarray:
        if self._asked < len(self._design):
            k = min(len(self._design) - self._asked, n or len(self._design))
            unit = self._design[self._asked:self._asked + k]
        else:
            k = min(n or 1, self.budget - self._asked)
            unit = self._rng.uniform(-1, 1, (k, self.box.dimension))
        self._asked += k
        return self.box.from_unit(unit)

    def tell(self, x, f) -> None:  # random search learns nothing
        return None


def objective(val_mse: float) -> float:
    """What the tuner minimizes: log10 J'' (16c); same minimizer, J'' spans decades."""
    return math.log10(val_mse) if 0 < val_mse < math.inf else math.inf


def gamma_search(trainer: BatchedTrainer, space: SearchSpace, budget: int, n_initial: int, seed: int,
                 tuner: str = "glisr") -> list[TrainingResult]:
    """Run one tuner per (L, n1) pair in lockstep; return every training, in the order run."""
    make = GLISr if tuner == "glisr" else RandomSearch
    tuners = [
        make(space.lower, space.upper, LOG_SCALE, budget, n_initial,
             int(np.random.SeedSequence(seed, spawn_key=(k,)).generate_state(1)[0]))
        for k in range(len(space.pairs))
    ]
    counts = [0] * len(tuners)
    results: list[TrainingResult] = []
    while not all(t.done for t in tuners):
        batch: list[tuple[int, np.ndarray]] = []
        for k, t in enumerate(tuners):
            if not t.done:
                batch.extend((k, x) for x in t.ask())
        configs = []
        for k, x in batch:
            L, n1 = space.pairs[k]
            configs.append(TrainingConfig(L, n1, float(x[0]), float(x[1]), float(x[2]), training_seed(seed, k, counts[k])))
            counts[k] += 1
        trained = trainer.train(configs)
        for (k, x), result in zip(batch, trained):
            tuners[k].tell(x[None, :], [objective(result.val_mse)])
        results.extend(trained)
    return results


def validate_space(space: SearchSpace) -> None:
    """Raise a ValidationError naming the first malformed field of ``space``."""
    for name in ("layers", "widths"):
        values: Sequence = getattr(space, name)
        minimum = 2 if name == "layers" else 1
        if not values or any(isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < minimum for v in values):
            raise ValidationError(f"{name}: expected a non-empty tuple of integers >= {minimum}, got {values!r}")
    for name, lo_min in (("rho_bounds", 0.0), ("lambda_bounds", 0.0), ("lr_bounds", 0.0)):
        bounds = getattr(space, name)
        try:
            lo, hi = (float(v) for v in bounds)
        except (TypeError, ValueError) as exc:
            raise ValidationError(f"{name}: expected (low, high), got {bounds!r}") from exc
        if not (lo_min < lo < hi) or (name == "rho_bounds" and hi > 1.0):
            limit = "0 < low < high <= 1" if name == "rho_bounds" else "0 < low < high"
            raise ValidationError(f"{name}: expected {limit}, got {bounds!r}")
