"""The residual network: a bias-free MLP with identity skips (beyond the paper).

A lifting layer ``h_1 = phi(A_0 q)``, then blocks ``h_{l+1} = h_l + phi(A_l h_l)``
of one width ``n1``, and the linear output ``W_hat(q) = A_L h_{L-1}``. Each block
vanishes at 0, as ``phi(0) = 0`` and nothing has a bias, so ``W_hat(0) = 0``
exactly (Proposition 1). The skips carry the lifted state through the depth, so
that a deep network starts near a shallow one (He et al., "Deep residual learning
for image recognition", CVPR 2016).
"""

from __future__ import annotations

from types import ModuleType
from typing import Callable, Sequence

import numpy as np
import scipy.special

from .network import ACTIVATIONS


def forward(weights: Sequence, x, activation: str, xp: ModuleType = np, special: ModuleType = scipy.special,
            phi: Callable | None = None):
    """``h_1 = phi(A_0 x)``, ``h_{l+1} = h_l + phi(A_l h_l)``, output ``A_L h``; ``x`` of shape ``(n, d_q)``.

    With two layers (no block) it is the paper's network (11).
    """
    phi = phi or ACTIVATIONS[activation]
    h = phi(x @ weights[0].T, xp, special)
    for w in weights[1:-1]:
        h = h + phi(h @ w.T, xp, special)
    return h @ weights[-1].T
