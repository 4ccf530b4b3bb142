"""The bias-free feed-forward network (11)-(12) of the neural moment estimator.

Pure functions on plain arrays: layer widths from the hyperparameters,
Glorot-uniform initialization, and the forward pass. There are no biases
anywhere (Proposition 1, C3): they are never created, so they cannot be trained.

One activation table and one forward pass serve NumPy (prediction) and JAX
(training): each takes the array namespace ``xp`` and the matching module of
special functions, ``numpy`` with ``scipy.special`` or ``jax.numpy`` with
``jax.scipy.special``. Adding an activation is one entry of :data:`ACTIVATIONS`.
"""

from __future__ import annotations

import math
from types import ModuleType
from typing import Callable, Sequence

import numpy as np
import scipy.special

from ...errors import ValidationError

_SQRT_HALF = math.sqrt(0.5)


def gaussian_cdf(p, xp: ModuleType = np, special: ModuleType = scipy.special):
    """``Phi(p) = (1 + erf(p / sqrt 2)) / 2``, the standard normal CDF of the exact GeLU."""
    return 0.5 * (1.0 + special.erf(p * _SQRT_HALF))


def gelu(p, xp: ModuleType = np, special: ModuleType = scipy.special):
    """Exact GeLU ``p Phi(p)`` (Table 1), with ``Phi`` from :func:`gaussian_cdf`.

    ``erf``, not ``erfc``: XLA's CPU ``erfc`` evaluates two branches and an
    exponential, ``erf`` one rational polynomial, so training with it is faster
    (docs/design.md, "Exact GeLU"). In float32 it is within
    1.2e-6 of the float64 value on [-10, 10], the rounding of p near 10 (below
    p = -5, where ``1 + erf`` cancels, within 9e-7).
    """
    return p * gaussian_cdf(p, xp, special)


def tanh(p, xp: ModuleType = np, special: ModuleType = scipy.special):
    """Hyperbolic tangent (Table 1)."""
    return xp.tanh(p)


#: Activations that satisfy Proposition 1 (phi(0) = 0 and smooth): name -> phi(p, xp, special).
ACTIVATIONS: dict[str, Callable] = {"gelu": gelu, "tanh": tanh}

#: Table 1 activations that violate Proposition 1, with the condition they break.
_REJECTED = {
    "relu": "it is not smooth at 0 (condition C2)",
    "sigmoid": "sigmoid(0) = 1/2, not 0 (condition C1)",
    "softplus": "softplus(0) = log 2, not 0 (condition C1)",
    "elu": "it is not smooth at 0 (condition C2)",
    "leaky_relu": "it is not smooth at 0 (condition C2)",
}


def check_activation(activation) -> str:
    """Return ``activation`` if it yields a valid moment, else raise citing Proposition 1."""
    if isinstance(activation, str) and activation in ACTIVATIONS:
        return activation
    reason = _REJECTED.get(activation, "it is not one of the supported smooth activations with phi(0) = 0")
    raise ValidationError(
        "activation", f"{activation!r} cannot give a valid moment by Proposition 1: {reason}; "
        f"expected one of {', '.join(ACTIVATIONS)}"
    )


def layer_widths(d_in: int, d_out: int, n_layers: int, n1: int, rho: float) -> list[int]:
    """Widths ``[n_0, ..., n_L]``: ``n_0 = d_q``, ``n_1``, ``n_l = ceil(rho n_{l-1})``, ``n_L = d_y``.

    ``n_layers`` is L: L - 1 hidden layers and the linear output layer (Section 5.2).
    """
    if n_layers < 2:
        raise ValidationError("L", f"expected at least 2 layers (one hidden layer and the output), got {n_layers}")
    if n1 < 1:
        raise ValidationError("n1", f"expected at least 1 unit, got {n1}")
    if not 0.0 < rho <= 1.0:
        raise ValidationError("rho", f"expected a value in (0, 1], got {rho}")
    hidden = [int(n1)]
    for _ in range(n_layers - 2):
        # The epsilon keeps e.g. ceil(0.5 * 30) at 15 despite rounding of rho.
        hidden.append(max(1, math.ceil(rho * hidden[-1] - 1e-9)))
    return [int(d_in), *hidden, int(d_out)]


def glorot_uniform(rng: np.random.Generator, widths: Sequence[int]) -> list[np.ndarray]:
    """Weights ``Xi_l`` of shape ``(n_l, n_{l-1})``, uniform in ``+-sqrt(6 / (n_{l-1} + n_l))``.

    The MATLAB default that the paper implies (docs/design.md, "Weight initialization").
    """
    return glorot_matrices(rng, [(fan_out, fan_in) for fan_in, fan_out in zip(widths[:-1], widths[1:])])


def glorot_matrices(rng: np.random.Generator, shapes: Sequence[tuple[int, int]]) -> list[np.ndarray]:
    """Matrices of the given ``(rows, columns)`` shapes, in turn, uniform in ``+-sqrt(6 / (rows + columns))``."""
    weights = []
    for rows, cols in shapes:
        limit = math.sqrt(6.0 / (rows + cols))
        weights.append(rng.uniform(-limit, limit, size=(rows, cols)).astype(np.float32))
    return weights


def forward(weights: Sequence, x, activation: str, xp: ModuleType = np, special: ModuleType = scipy.special,
            phi: Callable | None = None):
    """The network (11): ``zeta_l = phi(Xi_l zeta_{l-1})`` for hidden layers, linear output.

    ``x`` has shape ``(n, n_0)``; returns ``(n, n_L)``. With no biases and
    ``phi(0) = 0``, an input of 0 gives exactly 0. Pass ``xp=jax.numpy`` and
    ``special=jax.scipy.special`` to trace it in JAX; ``phi`` replaces the
    table's activation with the same function written otherwise (the trainer's
    GeLU with its own derivative).
    """
    phi = phi or ACTIVATIONS[activation]
    h = x
    for w in weights[:-1]:
        h = phi(h @ w.T, xp, special)
    return h @ weights[-1].T
