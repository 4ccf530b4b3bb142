"""M1: least squares on polynomial features (Scarciotti & Astolfi 2017)."""

from __future__ import annotations

from itertools import combinations_with_replacement

import numpy as np

from .._checks import nonnegative_float, positive_int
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


class PolynomialMoment(MomentEstimator):
    """M1: ``W_hat(w) = Theta^T phi(q(w))`` with monomials ``phi`` of degree 1..``degree``.

    ``Theta`` minimizes ``sum_i ||z_i - Theta^T phi(q_i)||^2``: the minimum-norm
    least-squares solution, by SVD. Inputs are scaled, never shifted
    (docs/design.md, "Scale, never shift").

    Parameters
    ----------
    degree : int
        Highest total degree, 5 in the paper.
    rcond : float
        Singular values of the feature matrix below ``rcond`` times the largest
        count as zero. Generator orbits often satisfy polynomial identities (the
        S1 orbit is a circle, so ``w1^3 + w1 w2^2 - r^2 w1 = 0`` on the data), which
        make monomials dependent up to the simulation's accuracy; numpy's default
        cutoff (~1e-13) keeps those directions and their huge coefficients, and on
        ``s1-periodic`` the Fit drops from 0.99 to -1.7.

    Attributes
    ----------
    exponents_ : ndarray, shape (n_features, d_q)
    coef_ : ndarray, shape (n_features, d_y)
    """

    def __init__(self, degree: int = 5, rcond: float = 1e-10):
        self.degree = degree
        self.rcond = rcond

    def _validated(self) -> dict:
        return {"degree": positive_int("degree", self.degree), "rcond": nonnegative_float("rcond", self.rcond)}

    def _min_samples(self, d_q: int, params: dict) -> int:
        return len(monomial_exponents(d_q, params["degree"]))

    def _fit(self, q: np.ndarray, z: np.ndarray, params: dict) -> None:
        self.exponents_ = monomial_exponents(q.shape[1], params["degree"])
        phi = polynomial_features(q, self.exponents_)
        self.coef_, *_ = np.linalg.lstsq(phi, z, rcond=params["rcond"])

    def _predict(self, q: np.ndarray) -> np.ndarray:
        return polynomial_features(q, self.exponents_) @ self.coef_
