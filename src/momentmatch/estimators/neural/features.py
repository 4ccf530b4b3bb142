"""Features that vanish at 0: ``W_hat(q) = B_s sin(F q) + B_c (cos(F q) - 1)`` (beyond the paper).

A random-feature counterpart of M2's kernel that vanishes at 0: ``sin(0) = 0`` and
``cos(0) - 1 = 0`` exactly, so ``W_hat(0) = 0`` bitwise. The frequencies ``F``
(``n1`` of them) start uniform on [-:data:`FREQUENCY_BOUND`, +:data:`FREQUENCY_BOUND`]
(the trainer's Glorot-uniform draw, stretched): Glorot's bound, about 0.5 for 20
frequencies of a 2-D ``q``, gives features close to a quadratic of the scaled
input, which has unit standard deviation. ``B`` starts in closed form, the minimizer
of the loss (13) for the drawn ``F`` (:func:`ridge_output`), a random-feature
regression. Both are then learned, as in the Fourier-feature networks
of Tancik et al., "Fourier features let networks learn high frequency functions in
low dimensional domains", NeurIPS 2020; ``L``, ``rho`` and the activation are not
used. ``B`` is kept as its sine and cosine halves, ``B_s`` and ``B_c``, so that the
trainer pads each as one matrix.
"""

from __future__ import annotations

import math
from types import ModuleType
from typing import Callable, Sequence

import numpy as np
import scipy.special

#: The bound of the frequencies' uniform start, per unit of the scaled input. Chosen on
#: study seed 1, s2 runs 0 to 2, among Glorot's bound times 1, 2, 4, 8, 16 and 32 (8
#: times, about 4, was best: Fit 0.93 to 0.95 against 0.80 to 0.81 at Glorot's).
FREQUENCY_BOUND = 4.0


def forward(weights: Sequence, x, activation: str, xp: ModuleType = np, special: ModuleType = scipy.special,
            phi: Callable | None = None):
    """``sin(x F^T) B_s^T + (cos(x F^T) - 1) B_c^T``; ``weights`` are ``F, B_s, B_c``.

    ``phi``, where given, maps ``p`` to ``(sin p, cos p - 1)`` in place of ``xp``'s
    sine and cosine (the trainer's :func:`~.trainer.sine_and_cosine_minus_one`).
    """
    frequencies, sine, cosine = weights
    p = x @ frequencies.T
    s, c = (xp.sin(p), xp.cos(p) - 1.0) if phi is None else phi(p)
    return s @ sine.T + c @ cosine.T


def ridge_output(frequencies: np.ndarray, x: np.ndarray, y: np.ndarray, lam: float) -> tuple[np.ndarray, np.ndarray]:
    """``B_s, B_c`` minimizing the loss (13) over ``B`` for fixed frequencies ``F`` (float32).

    The loss is ``mean_i |B phi(q_i) - y_i|^2 + lam |B|^2`` plus ``F``'s own term, with
    ``phi(q) = [sin(F q), cos(F q) - 1]``: a ridge regression, solved as the least
    squares of ``[Phi; sqrt(N lam) I] B^T = [Y; 0]`` in float64.
    """
    x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
    p = x @ np.asarray(frequencies, np.float64).T
    design = np.hstack((np.sin(p), np.cos(p) - 1.0))
    n_features = design.shape[1]
    stacked = np.vstack((design, math.sqrt(len(x) * float(lam)) * np.eye(n_features)))
    target = np.vstack((y, np.zeros((n_features, y.shape[1]))))
    solution, *_ = np.linalg.lstsq(stacked, target, rcond=None)
    b = solution.T.astype(np.float32)
    return b[:, : n_features // 2], b[:, n_features // 2:]


def start(weights: Sequence[np.ndarray], x: np.ndarray, y: np.ndarray, lam: float) -> list[np.ndarray]:
    """``F`` stretched from Glorot's bound to :data:`FREQUENCY_BOUND`, and ``B_s, B_c`` at :func:`ridge_output`."""
    n1, d_q = weights[0].shape
    frequencies = (weights[0] * np.float32(FREQUENCY_BOUND / math.sqrt(6.0 / (n1 + d_q)))).astype(np.float32)
    return [frequencies, *ridge_output(frequencies, x, y, lam)]


def weight_shapes(widths: Sequence[int]) -> list[tuple[int, int]]:
    """``F`` of ``(n1, d_q)``, ``B_s`` and ``B_c`` of ``(d_out, n1)``, for widths ``[d_q, n1, d_out]``."""
    d_in, n1, d_out = (int(w) for w in widths)
    return [(n1, d_in), (d_out, n1), (d_out, n1)]
