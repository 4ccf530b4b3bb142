"""What one training is: its hyperparameters gamma and seed, and its best-validation outcome."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .network import layer_widths


@dataclass(frozen=True)
class TrainingConfig:
    """Hyperparameters gamma = {L, n1, rho, lambda, eps} of one training, and its seed."""

    L: int
    n1: int
    rho: float
    lam: float
    eps: float
    seed: int

    def widths(self, d_in: int, d_out: int) -> list[int]:
        return layer_widths(d_in, d_out, self.L, self.n1, self.rho)


@dataclass
class TrainingResult:
    """Best-validation outcome (15) of one training."""

    config: TrainingConfig
    val_mse: float
    best_epoch: int
    weights: list[np.ndarray]
