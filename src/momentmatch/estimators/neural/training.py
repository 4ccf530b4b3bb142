"""What one training is: its hyperparameters gamma and seed, its state between epochs, and its outcome."""

from __future__ import annotations

from dataclasses import dataclass

import math
import numbers

import numpy as np

from ...errors import ValidationError
from .architectures import PAPER_ARCHITECTURE, architecture


@dataclass(frozen=True)
class TrainingConfig:
    """Hyperparameters gamma = {L, n1, rho, lambda, eps} of one training, its seed, and its architecture.

    ``learning_rate`` is the paper's eps, RMSProp's step size; in code it is not
    called eps, which is also the name of RMSProp's own stabilizing constant.
    ``architecture`` names one of :data:`.architectures.ARCHITECTURES`, the
    paper's network by default.
    """

    L: int
    n1: int
    rho: float
    lam: float
    learning_rate: float
    seed: int
    architecture: str = PAPER_ARCHITECTURE

    def widths(self, d_in: int, d_out: int) -> list[int]:
        return architecture(self.architecture).widths(d_in, d_out, self.L, self.n1, self.rho)

    def weight_shapes(self, d_in: int, d_out: int) -> list[tuple[int, int]]:
        """The shapes of its weight matrices, unpadded."""
        return architecture(self.architecture).weight_shapes(self.widths(d_in, d_out))


def check_ema_decay(ema_decay) -> float:
    """``ema_decay`` (the decay per epoch of the weights' moving average) as a float; a number in [0, 1), else raise.

    Raises
    ------
    ValidationError
        If it is not a real number (a bool is not), or not in [0, 1).
    """
    if (isinstance(ema_decay, (bool, np.bool_)) or not isinstance(ema_decay, numbers.Real)
            or not math.isfinite(ema_decay) or not 0.0 <= ema_decay < 1.0):
        raise ValidationError("ema_decay", f"expected a number in [0, 1) (0: no averaging), got {ema_decay!r}")
    return float(ema_decay)


@dataclass(frozen=True)
class TrainingState:
    """A training stopped after a whole number of epochs: everything it needs to go on.

    The arrays have the padded shapes of the configuration's bucket (``shape``).
    The mini-batches of every epoch are a permutation drawn from the training's
    shuffling stream (a PCG64 generator derived from the configuration's seed);
    ``shuffle_state`` is its position after ``epoch`` epochs.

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
    shuffle_state : dict
        ``numpy.random.PCG64.state`` of the shuffling stream after those epochs.
    average : tuple of ndarray
        The moving average of the weights, which validation sees (empty when the
        trainer does not average: its ``ema_decay`` is 0).
    ema_decay : float
        The decay of that average, the trainer's: a training goes on only with it.
    """

    config: TrainingConfig
    shape: tuple[int, ...]
    weights: tuple[np.ndarray, ...]
    nu: tuple[np.ndarray, ...]
    best_weights: tuple[np.ndarray, ...]
    best_val: float
    best_epoch: int
    epoch: int
    shuffle_state: dict
    average: tuple[np.ndarray, ...] = ()
    ema_decay: float = 0.0

    def shuffles(self, n_train: int, epochs: int) -> tuple[np.ndarray, dict]:
        """The next ``epochs`` permutations of ``range(n_train)``, and the stream's state after them."""
        rng = np.random.Generator(np.random.PCG64())
        rng.bit_generator.state = self.shuffle_state
        orders = np.stack([rng.permutation(n_train) for _ in range(epochs)]).astype(np.int32)
        return orders, rng.bit_generator.state


def shuffle_stream(seed: int) -> dict:
    """Initial state of a training's shuffling stream: its own child of the seed, apart from the weights' draw."""
    return np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(1,))).state


@dataclass
class TrainingResult:
    """Best-validation outcome (15) of one training."""

    config: TrainingConfig
    val_mse: float
    best_epoch: int
    weights: list[np.ndarray]
    #: Iterations the training ran (whole epochs of mini-batches).
    iterations: int = 0
