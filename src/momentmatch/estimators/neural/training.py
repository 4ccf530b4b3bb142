"""What one training is: its hyperparameters gamma and seed, its state between epochs, and its outcome."""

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


@dataclass(frozen=True)
class TrainingState:
    """A training stopped after a whole number of epochs: everything it needs to go on.

    The arrays have the padded shapes of the configuration's bucket (``shape``).
    The random stream is the per-epoch keys of the configuration's seed, split for
    ``stream_epochs`` epochs; ``epoch`` is the position in it.

    Attributes
    ----------
    config : TrainingConfig
    shape : tuple of int
        The bucket's padded widths.
    weights, nu : tuple of ndarray
        Current weights and RMSProp's running mean of squared gradients.
    best_weights : tuple of ndarray
        The weights of the best validation MSE so far (15).
    best_val : float
        That MSE (inf before the first epoch, and while every epoch diverged).
    best_epoch : int
        The epoch that reached it (0: none yet).
    epoch : int
        Epochs run.
    stream_epochs : int
        Length of the random stream: K_max in whole epochs.
    """

    config: TrainingConfig
    shape: tuple[int, ...]
    weights: tuple[np.ndarray, ...]
    nu: tuple[np.ndarray, ...]
    best_weights: tuple[np.ndarray, ...]
    best_val: float
    best_epoch: int
    epoch: int
    stream_epochs: int


@dataclass
class TrainingResult:
    """Best-validation outcome (15) of one training."""

    config: TrainingConfig
    val_mse: float
    best_epoch: int
    weights: list[np.ndarray]
    #: Iterations the training ran (whole epochs of mini-batches).
    iterations: int = 0
