"""Features that vanish at 0: ``W_hat(q) = B_s sin(F q) + B_c (cos(F q) - 1)`` (beyond the paper).

A random-feature counterpart of M2's kernel that vanishes at 0: ``sin(0) = 0`` and
``cos(0) - 1 = 0`` exactly, so ``W_hat(0) = 0`` bitwise. The frequencies ``F``
(``n1`` of them) start at the trainer's Glorot-uniform draw and are learned with
``B``, as in the Fourier-feature networks of Tancik et al., "Fourier features let
networks learn high frequency functions in low dimensional domains", NeurIPS 2020;
``L``, ``rho`` and the activation are not used. ``B`` is kept as its sine and
cosine halves, ``B_s`` and ``B_c``, so that the trainer pads each as one matrix.
"""

from __future__ import annotations

from types import ModuleType
from typing import Callable, Sequence

import numpy as np
import scipy.special


def forward(weights: Sequence, x, activation: str, xp: ModuleType = np, special: ModuleType = scipy.special,
            phi: Callable | None = None):
    """``sin(x F^T) B_s^T + (cos(x F^T) - 1) B_c^T``; ``weights`` are ``F, B_s, B_c``."""
    frequencies, sine, cosine = weights
    p = x @ frequencies.T
    return xp.sin(p) @ sine.T + (xp.cos(p) - 1.0) @ cosine.T


def weight_shapes(widths: Sequence[int]) -> list[tuple[int, int]]:
    """``F`` of ``(n1, d_q)``, ``B_s`` and ``B_c`` of ``(d_out, n1)``, for widths ``[d_q, n1, d_out]``."""
    d_in, n1, d_out = (int(w) for w in widths)
    return [(n1, d_in), (d_out, n1), (d_out, n1)]
