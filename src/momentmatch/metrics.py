"""Performance index of the paper."""

from __future__ import annotations

import numpy as np

from ._checks import as_float_array
from .errors import ValidationError


def fit_index(y, y_hat) -> float:
    """Fit index, eq. (17).

    ``Fit = 1 - sum_i ||y_i - y_hat_i|| / sum_i ||y_i - mean_j y_j||`` with the plain
    Euclidean norm of each sample (not squared). 1 is a perfect match; 0 is no
    better than the mean of ``y``; it is unbounded below.

    Parameters
    ----------
    y : array_like, shape (n,) or (n, d_y)
        Noise-free output of the full model.
    y_hat : array_like, same shape as ``y``
        Output of the reduced model.

    Raises
    ------
    ValidationError
        If the shapes differ, a value is not finite, or ``y`` is constant.

    Examples
    --------
    >>> import numpy as np
    >>> import momentmatch as mm
    >>> y = np.sin(np.linspace(0.0, 6.0, 50))
    >>> mm.fit_index(y, y)
    1.0
    >>> mm.fit_index(y, np.full_like(y, y.mean()))     # no better than the mean
    0.0
    >>> round(mm.fit_index(y, 0.9 * y), 3)
    0.9
    """
    y = as_float_array("y", y, (1, 2))
    y_hat = as_float_array("y_hat", y_hat, (1, 2))
    if y.ndim == 1:
        y = y[:, None]
    if y_hat.ndim == 1:
        y_hat = y_hat[:, None]
    if y.shape != y_hat.shape:
        raise ValidationError("y_hat", f"expected the shape of y {y.shape}, got {y_hat.shape}")
    if y.shape[0] == 0:
        raise ValidationError("y", "expected at least one sample, got none")
    spread = np.sum(np.linalg.norm(y - y.mean(axis=0), axis=1))
    if spread == 0:
        raise ValidationError("y", "is constant, so the Fit index (17) is undefined")
    return float(1.0 - np.sum(np.linalg.norm(y - y_hat, axis=1)) / spread)
