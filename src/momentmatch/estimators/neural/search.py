"""The paper's hyperparameter search over Gamma (Section 5.2, footnote 5).

GLIS-r handles real variables only, so one GLIS-r run searches (rho, lambda, eps)
for each (L, n1) pair, lambda and eps on a log scale, and the best training of
all pairs is kept. The runs step in lockstep, so that each round's trainings,
one per pair (or a whole initial design each), go to the batched trainer together.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...errors import ValidationError
from ...optim import GLISr, RandomSearch
from .training import TrainingConfig, TrainingResult

#: Tuner name -> ask/tell optimizer over (rho, lambda, eps).
TUNERS = {"glisr": GLISr, "random": RandomSearch}

#: The paper's protocol: 100 trainings per (L, n1) pair, 50 of them a Latin hypercube.
PAPER_BUDGET, PAPER_N_INITIAL = 100, 50

#: rho linear; lambda and eps on a log scale.
LOG_SCALE = (False, True, True)


def _check_levels(name: str, values, minimum: int) -> tuple[int, ...]:
    try:
        levels = tuple(values)
    except TypeError:
        levels = ()
    if not levels or any(isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < minimum for v in levels):
        raise ValidationError(f"{name}: expected a non-empty tuple of integers >= {minimum}, got {values!r}")
    return tuple(int(v) for v in levels)


def _check_interval(name: str, bounds, upper_limit: float = math.inf) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in bounds)
    except (TypeError, ValueError) as exc:
        raise ValidationError(f"{name}: expected (low, high), got {bounds!r}") from exc
    if not (0.0 < lo < hi <= upper_limit):
        limit = f"0 < low < high <= {upper_limit:g}" if math.isfinite(upper_limit) else "0 < low < high"
        raise ValidationError(f"{name}: expected {limit}, got {bounds!r}")
    return lo, hi


@dataclass(frozen=True)
class SearchSpace:
    """Gamma = L x N x P x A x E of (16b); construction checks every field."""

    layers: tuple[int, ...] = (2, 3, 4, 5)
    widths: tuple[int, ...] = (20, 30, 40)
    rho_bounds: tuple[float, float] = (0.1, 1.0)
    lambda_bounds: tuple[float, float] = (1e-6, 1e-1)
    lr_bounds: tuple[float, float] = (1e-5, 1e-1)

    def __post_init__(self) -> None:
        object.__setattr__(self, "layers", _check_levels("layers", self.layers, 2))
        object.__setattr__(self, "widths", _check_levels("widths", self.widths, 1))
        object.__setattr__(self, "rho_bounds", _check_interval("rho_bounds", self.rho_bounds, 1.0))
        object.__setattr__(self, "lambda_bounds", _check_interval("lambda_bounds", self.lambda_bounds))
        object.__setattr__(self, "lr_bounds", _check_interval("lr_bounds", self.lr_bounds))

    @property
    def pairs(self) -> list[tuple[int, int]]:
        return [(L, n1) for L in self.layers for n1 in self.widths]

    @property
    def lower(self) -> np.ndarray:
        return np.array([self.rho_bounds[0], self.lambda_bounds[0], self.lr_bounds[0]])

    @property
    def upper(self) -> np.ndarray:
        return np.array([self.rho_bounds[1], self.lambda_bounds[1], self.lr_bounds[1]])


def training_seed(seed: int, pair: int, trial: int) -> int:
    """Seed of one training (initial weights and shuffling), independent of batching."""
    return int(np.random.SeedSequence(seed, spawn_key=(pair, trial)).generate_state(1)[0])


def objective(val_mse: float) -> float:
    """What the tuner minimizes: log10 J'' (16c); same minimizer, J'' spans decades."""
    return math.log10(val_mse) if 0 < val_mse < math.inf else math.inf


def gamma_search(trainer, space: SearchSpace, budget: int, n_initial: int, seed: int,
                 tuner: str = "glisr") -> list[TrainingResult]:
    """Run one tuner per (L, n1) pair in lockstep; return every training, in the order run.

    ``trainer`` is a :class:`~.trainer.BatchedTrainer`, or anything whose
    ``train(configs)`` returns one :class:`TrainingResult` per configuration.
    """
    make = TUNERS[tuner]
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
