"""Linear plus network: ``W_hat(q) = C q + N(q)`` (beyond the paper).

``C`` is a bias-free linear map and ``N`` the paper's bias-free network (11) for
what the linear part leaves. Both vanish at 0, so ``W_hat(0) = 0`` exactly. The
trainer starts ``C`` at the least-squares fit of the training data and trains both
together; with ``N = 0`` the model is M1 of degree 1, with ``C = 0`` it is M3.
Prior work fits invariant manifolds with polynomial-plus-network models
(arXiv:2506.13950). The weights are the network's, then ``C`` last.
"""

from __future__ import annotations

from types import ModuleType
from typing import Callable, Sequence

import numpy as np
import scipy.special

from . import network


def forward(weights: Sequence, x, activation: str, xp: ModuleType = np, special: ModuleType = scipy.special,
            phi: Callable | None = None):
    """``x C^T + N(x)``: ``weights[-1]`` is ``C``, of shape ``(d_out, d_q)``; the rest are ``N``'s."""
    return x @ weights[-1].T + network.forward(weights[:-1], x, activation, xp, special, phi)


def start(weights: Sequence[np.ndarray], x: np.ndarray, y: np.ndarray, lam: float) -> list[np.ndarray]:
    """The drawn weights with ``C`` (the last) at :func:`least_squares_map` of the training data."""
    return [*weights[:-1], least_squares_map(x, y)]


def least_squares_map(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``C`` of the least-squares fit ``y ~ x C^T`` (float32, shape ``(d_out, d_q)``): where training starts it."""
    solution, *_ = np.linalg.lstsq(np.asarray(x, np.float64), np.asarray(y, np.float64), rcond=None)
    return solution.T.astype(np.float32)
