"""The highway network, bias-free (beyond the paper).

A lifting layer ``h_1 = phi(A_0 q)``, then blocks that gate between a new state and
the old: ``h_{l+1} = T_l * phi(A_l h_l) + (1 - T_l) * h_l`` with the gate
``T_l = sigmoid(G_l h_l)``, and the linear output ``W_hat(q) = A_L h_{L-1}``
(Srivastava, Greff and Schmidhuber, "Training very deep networks", NeurIPS 2015).
The gate has no bias either; ``sigmoid(0) = 1/2`` multiplies ``phi(0) = 0`` and
``h = 0``, so every block maps 0 to 0 and ``W_hat(0) = 0`` exactly. The weights are
``A_0``, then ``A_l`` and ``G_l`` of each block, then ``A_L``.
"""

from __future__ import annotations

from types import ModuleType
from typing import Callable, Sequence

import numpy as np
import scipy.special

from .network import ACTIVATIONS


def forward(weights: Sequence, x, activation: str, xp: ModuleType = np, special: ModuleType = scipy.special,
            phi: Callable | None = None):
    """``h_1 = phi(A_0 x)``, ``h_{l+1} = T_l phi(A_l h_l) + (1 - T_l) h_l``, output ``A_L h``."""
    phi = phi or ACTIVATIONS[activation]
    h = phi(x @ weights[0].T, xp, special)
    blocks = weights[1:-1]
    for a, g in zip(blocks[0::2], blocks[1::2]):
        gate = special.expit(h @ g.T)
        h = gate * phi(h @ a.T, xp, special) + (1.0 - gate) * h
    return h @ weights[-1].T


def weight_shapes(widths: Sequence[int]) -> list[tuple[int, int]]:
    """``A_0`` of ``(n1, d_q)``, ``A_l`` and ``G_l`` of ``(n1, n1)`` for each block, ``A_L`` of ``(d_out, n1)``."""
    d_in, *hidden, d_out = (int(w) for w in widths)
    n1 = hidden[0]
    return [(n1, d_in), *[(n1, n1)] * (2 * (len(hidden) - 1)), (d_out, n1)]
