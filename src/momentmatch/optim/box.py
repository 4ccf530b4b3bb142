"""The search box of a black-box optimizer: bounds, log-scaled coordinates, designs, budgets.

Every optimizer in this package works on the unit box [-1, 1]^n; a
:class:`SearchBox` maps it affinely onto the user's bounds, in log coordinates
for the dimensions that ask for it.
"""

from __future__ import annotations

from typing import Optional, Sequence

import numpy as np

from .._checks import as_float_array, positive_int
from ..errors import ValidationError


def latin_hypercube(dimension: int, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` points of a Latin hypercube design in [-1, 1]^dimension (``scipy.stats.qmc``)."""
    from scipy.stats import qmc  # slow to import: `momentmatch list` needs no design

    return 2.0 * qmc.LatinHypercube(d=dimension, seed=rng).random(n) - 1.0


def check_budget(budget, n_initial, names: tuple[str, str] = ("budget", "n_initial")) -> tuple[int, int]:
    """Return ``(budget, n_initial)`` as ints, raising unless ``1 <= n_initial < budget``; errors use ``names``."""
    total, first = names
    budget = positive_int(total, budget, minimum=2)
    n_initial = positive_int(first, n_initial)
    if n_initial >= budget:
        raise ValidationError(first, f"expected fewer than {total}={budget}, got {n_initial}")
    return budget, n_initial


class SearchBox:
    """A box with some log-scaled coordinates, mapped affinely onto [-1, 1]^n.

    Parameters
    ----------
    lower, upper : array_like, shape (n,)
        Bounds, ``lower < upper``.
    log_scale : sequence of bool, optional
        Dimensions mapped in log coordinates; their bounds must be positive.
    """

    def __init__(self, lower, upper, log_scale: Optional[Sequence[bool]] = None):
        lower, upper = as_float_array("lower", lower, 1), as_float_array("upper", upper, 1)
        if lower.shape != upper.shape or np.any(lower >= upper):
            raise ValidationError("bounds", f"expected lower < upper of equal length, got {lower} and {upper}")
        self.log_scale = np.zeros(lower.size, bool) if log_scale is None else np.asarray(log_scale, bool)
        if self.log_scale.shape != lower.shape:
            raise ValidationError("log_scale", f"expected {lower.size} flags, got {self.log_scale.size}")
        if np.any(self.log_scale & (lower <= 0)):
            raise ValidationError("bounds", "log-scaled dimensions need positive bounds")
        self._lo, self._hi = lower.copy(), upper.copy()
        self._lo[self.log_scale] = np.log(lower[self.log_scale])
        self._hi[self.log_scale] = np.log(upper[self.log_scale])

    @property
    def dimension(self) -> int:
        return int(self._lo.size)

    def to_unit(self, x: np.ndarray) -> np.ndarray:
        """Points in the user's units -> the unit box."""
        x = np.array(x, dtype=float)
        x[..., self.log_scale] = np.log(x[..., self.log_scale])
        return 2.0 * (x - self._lo) / (self._hi - self._lo) - 1.0

    def from_unit(self, u: np.ndarray) -> np.ndarray:
        """Points of the unit box -> the user's units."""
        x = self._lo + (np.asarray(u, float) + 1.0) * (self._hi - self._lo) / 2.0
        return np.where(self.log_scale, np.exp(x), x)
