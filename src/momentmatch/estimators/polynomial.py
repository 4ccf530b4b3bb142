"""M1: least squares on polynomial features (Scarciotti & Astolfi 2017)."""

from __future__ import annotations

from itertools import combinations_with_replacement

import numpy as np

from .._checks import nonnegative_float, positive_int
from ..errors import ValidationError
from .base import MomentEstimator


def monomial_exponents(d_q: int, degree: int) -> np.ndarray:
    """Exponents of all monomials of ``d_q`` variables with total degree 1..``degree``.

    No constant term, so every feature, and hence ``W_hat``, vanishes at 0.
    For ``d_q = 2`` and degree 5 there are 20.
    """
    rows = []
    for k in range(1, degree + 1):
        for combo in combinations_with_replacement(range(d_q), k):
            rows.append(np.bincount(combo, minlength=d_q))
    return np.array(rows, dtype=int)


def polynomial_features(q: np.ndarray, exponents: np.ndarray) -> np.ndarray:
    """Feature matrix ``Phi[i, j] = prod_k q[i, k] ** exponents[j, k]``."""
    return np.prod(q[:, None, :] ** exponents[None, :, :], axis=2)


#: A monomial whose values on the data lie within this relative distance of the span
#: of the lower ones is dependent on them there (an identity of the orbit) and dropped.
DEPENDENCE_TOL = 1e-7

#: How the degree is chosen from the data.
SELECTIONS = ("bic", None)


def graded_independent(phi: np.ndarray, tol: float = DEPENDENCE_TOL) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormalize the columns of ``phi`` in their order, dropping those dependent on earlier ones.

    Returns the indices of the kept columns and their orthonormal basis ``Q`` (n x k).
    Written out (modified Gram-Schmidt, twice) because the order is the point: a
    pivoted QR would reorder the monomials and mix the degrees.
    """
    basis, kept = [], []
    for j in range(phi.shape[1]):
        v = phi[:, j].astype(float)
        size = np.linalg.norm(v)
        for _ in range(2):
            for b in basis:
                v -= (b @ v) * b
        residual = np.linalg.norm(v)
        if size > 0 and residual > tol * size:
            basis.append(v / residual)
            kept.append(j)
    return np.array(kept, dtype=int), np.array(basis).T.reshape(phi.shape[0], len(kept))


class PolynomialMoment(MomentEstimator):
    """M1: ``W_hat(w) = Theta^T phi(q(w))`` with monomials ``phi`` of degree 1..``degree``.

    ``Theta`` minimizes ``sum_i ||z_i - Theta^T phi(q_i)||^2``. Inputs are scaled,
    never shifted (docs/design.md, "Scale, never shift").

    Generator orbits satisfy polynomial identities (a harmonic generator's orbit is
    an ellipse, so ``w1 (w1^2 + w2^2 - r^2) = 0`` on the data): monomials are
    dependent there, and plain least squares lets the noise through along those
    directions (on an LTI plant, degree 5 erred 50 times more than degree 1). So by
    default (``selection="bic"``) the monomials are orthonormalized on the data in
    order of degree, those dependent on lower ones are dropped, and the degree
    ``d <= degree`` is the one of least BIC ``n log(RSS_d / n) + k_d log n``;
    ``Theta`` is then the least-squares solution on the kept monomials up to ``d``
    (docs/design.md, "M1 on a generator's orbit").

    Parameters
    ----------
    degree : int
        Highest total degree, 5 in the paper.
    selection : {"bic", None}
        ``None``: least squares on every monomial up to ``degree``, singular values
        below ``rcond`` cut (the previous default).
    rcond : float
        With ``selection=None``: singular values of the feature matrix below
        ``rcond`` times the largest count as zero.

    Attributes
    ----------
    exponents_ : ndarray, shape (n_features, d_q)
    coef_ : ndarray, shape (n_features, d_y)
        The coefficients of the monomials of the scaled inputs ``q / input_scale_``;
        zero for the monomials that are not used.
    user_coef_ : ndarray, shape (n_features, d_y)
        The same polynomial in the user's ``q(w)``: ``coef_`` divided by each
        monomial of ``input_scale_``.
    degree_ : int
        The degree chosen (``degree`` with ``selection=None``).
    used_ : ndarray of bool, shape (n_features,)
        The monomials the fit uses.
    best_params_ : dict
        What the fit chose, in plain Python values (JSON-ready):
        ``{"degree": degree_, "terms": [...]}``, the terms being the exponent
        lists of the monomials used, e.g. ``[[1, 0], [0, 1], [3, 0]]``.
        Read-only, computed from the attributes above.
    """

    def __init__(self, degree: int = 5, selection: str | None = "bic", rcond: float = 1e-10):
        self.degree = degree
        self.selection = selection
        self.rcond = rcond

    def _validated(self) -> dict:
        if self.selection not in SELECTIONS:
            raise ValidationError(f"selection: expected 'bic' or None, got {self.selection!r}")
        return {"degree": positive_int("degree", self.degree), "selection": self.selection,
                "rcond": nonnegative_float("rcond", self.rcond)}

    def _min_samples(self, d_q: int, params: dict) -> int:
        return len(monomial_exponents(d_q, params["degree"]))

    def _fit(self, q: np.ndarray, z: np.ndarray, params: dict) -> None:
        self.exponents_ = monomial_exponents(q.shape[1], params["degree"])
        phi = polynomial_features(q, self.exponents_)
        self.coef_ = np.zeros((phi.shape[1], z.shape[1]))
        if params["selection"] is None:
            self.degree_, self.used_ = params["degree"], np.ones(phi.shape[1], bool)
            self.coef_[:], *_ = np.linalg.lstsq(phi, z, rcond=params["rcond"])
            return
        kept, basis = graded_independent(phi)
        degrees = self.exponents_[kept].sum(axis=1)
        n = z.shape[0]
        explained = np.cumsum(np.sum((basis.T @ z) ** 2, axis=1))
        best = None
        for d in np.unique(degrees):
            k = int(np.count_nonzero(degrees <= d))
            rss = max(float(np.sum(z**2) - explained[k - 1]), np.finfo(float).tiny)
            bic = n * np.log(rss / n) + k * np.log(n)
            if best is None or bic < best[0]:
                best = (bic, int(d), kept[:k])
        _, self.degree_, used = best
        self.used_ = np.zeros(phi.shape[1], bool)
        self.used_[used] = True
        self.coef_[used], *_ = np.linalg.lstsq(phi[:, used], z, rcond=None)

    def _predict(self, q: np.ndarray) -> np.ndarray:
        return polynomial_features(q, self.exponents_) @ self.coef_

    @property
    def user_coef_(self) -> np.ndarray:
        """``coef_`` in the user's coordinates: ``W_hat(w) = sum_j user_coef_[j] prod_k q_k ** exponents_[j, k]``.

        ``coef_`` multiplies monomials of the scaled inputs ``q / input_scale_``; this
        divides each by its monomial of the scales, so that, for instance, the
        degree-1 rows of a linear moment are ``C Pi`` itself.
        """
        self.check_fitted()
        return self.coef_ / np.prod(self.input_scale_[None, :] ** self.exponents_, axis=1)[:, None]

    def _best_params(self) -> dict:
        return {"degree": int(self.degree_), "terms": self.exponents_[self.used_].tolist()}
