"""M2: regularized kernel regression in an RKHS of functions vanishing at 0.

The kernel of Moreschini, Scandella et al. (2024) is not in our references; we use
the standard construction (docs/design.md, "The M2 kernel") that conditions a
Gaussian kernel on the origin:

    k(a, b) = k0(a, b) - k0(a, 0) k0(0, b) / k0(0, 0)
            = exp(-|a - b|^2 / (2 sigma^2)) * (1 - exp(-a.b / sigma^2)),

so that every function of its RKHS, and the estimate, vanishes at 0.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import cho_factor, cho_solve, lapack
from threadpoolctl import threadpool_limits

from .._checks import as_float_array, check_memory, positive_int
from ..errors import GridBoundaryWarning, MomentMatchError, ValidationError, warn
from .base import MomentEstimator

#: Default log grid of the Gaussian width, in units of the scaled inputs (each
#: coordinate of q is divided by its standard deviation).
DEFAULT_SIGMAS = np.logspace(-1.0, 1.5, 11)

#: Default log grid of the regularization weight gamma in c = (K + N gamma I)^-1 z.
#: Below 1e-12, N gamma falls to the rounding level of K's eigenvalues (k(a, a) <= 1),
#: so smaller values would not regularize anything.
DEFAULT_GAMMAS = np.logspace(-12.0, 0.0, 25)

_PREDICT_CHUNK = 2048

#: N x N float64 matrices alive at once on the exact path, at its peak inside
#: :func:`vanishing_gaussian_kernel`: the inner products, the squared distances, and
#: three temporaries of its last expression. The rest holds fewer: ``low_rank_factor``
#: the kernel matrix and LAPACK's copy, the final fit the Gram matrix and its Cholesky
#: factor; the cross-validation lets go of each sigma's factor before the next kernel.
EXACT_PATH_MATRICES = 5


def vanishing_gaussian_kernel(a: np.ndarray, b: np.ndarray, sigma: float) -> np.ndarray:
    """Kernel matrix ``k(a_i, b_j)`` of the Gaussian kernel conditioned on the origin.

    Written as ``-exp(-|a-b|^2 / 2 sigma^2) * expm1(-a.b / sigma^2)``: no cancellation,
    and ``k(0, b) = 0`` exactly because ``a.b`` is then exactly 0.

    Parameters
    ----------
    a : ndarray, shape (n, d)
    b : ndarray, shape (m, d)
    sigma : float
        Width of the Gaussian kernel ``k0``.

    Returns
    -------
    ndarray, shape (n, m)
    """
    inner = a @ b.T
    sq_dist = np.sum(a * a, axis=1)[:, None] + np.sum(b * b, axis=1)[None, :] - 2.0 * inner
    np.maximum(sq_dist, 0.0, out=sq_dist)
    return -np.exp(sq_dist / (-2.0 * sigma**2)) * np.expm1(inner / (-(sigma**2)))


def low_rank_factor(kernel_matrix: np.ndarray) -> np.ndarray:
    """``F`` with ``K = F F^T`` up to rounding, by pivoted Cholesky (LAPACK ``dpstrf``).

    The factorization stops at the numerical rank (pivots below ``N eps max K_ii``).
    Gaussian kernels on generator orbits have fast-decaying spectra, so the rank is
    far below N and everything built on ``F`` is cheap.
    """
    n = kernel_matrix.shape[0]
    upper, piv, rank, info = lapack.dpstrf(kernel_matrix, lower=0)
    if info < 0:  # pragma: no cover - LAPACK argument error
        raise MomentMatchError(f"dpstrf: illegal argument {-info}")
    factor = np.zeros((n, rank))
    factor[piv[:n] - 1] = np.triu(upper[:rank]).T
    return factor


def monte_carlo_folds(n: int, n_folds: int, n_repeats: int, seed: int) -> list[np.ndarray]:
    """Held-out index sets of Monte Carlo k-fold CV: ``n_repeats`` random partitions into ``n_folds``."""
    rng = np.random.default_rng(seed)
    return [fold for _ in range(n_repeats) for fold in np.array_split(rng.permutation(n), n_folds)]


#: BLAS threads inside a fit (None: leave BLAS as it is).
BLAS_THREADS: int | None = 1


def _check_grid(name: str, values, default: np.ndarray) -> np.ndarray:
    if values is None:
        return default
    grid = as_float_array(name, values, (0, 1)).reshape(-1)
    if grid.size == 0 or np.any(grid <= 0):
        raise ValidationError(f"{name}: expected a non-empty grid of positive values, got {values!r}")
    return np.sort(grid)


class KernelMoment(MomentEstimator):
    """M2: ``W_hat(w) = sum_i c_i k(q(w), q_i)`` with ``c = (K + N gamma I)^-1 z``.

    ``sigma`` and ``gamma`` are chosen by Monte Carlo k-fold cross-validation
    (``n_repeats`` random partitions into ``n_folds`` folds) minimizing the
    held-out MSE over the grids. The CV is exact up to rounding and fast: per
    sigma, one pivoted Cholesky ``K = F F^T``; per (sigma, fold), one
    eigendecomposition of the small matrix ``F_S^T F_S`` serves every gamma
    through ``K_VS (K_SS + lambda I)^-1 z_S = F_V (F_S^T F_S + lambda I)^-1 F_S^T z_S``
    (docs/design.md, "The cross-validation fast path").

    Parameters
    ----------
    sigmas, gammas : array_like, optional
        Candidate grids; default :data:`DEFAULT_SIGMAS` and :data:`DEFAULT_GAMMAS`.
        A single value each skips the cross-validation.
    n_folds, n_repeats : int
        10 folds, 5 repetitions in the paper.
    seed : int
        Seed of the random fold partitions.

    Attributes
    ----------
    sigma_, gamma_ : float
        The chosen hyperparameters.
    best_params_ : dict
        ``{"sigma": sigma_, "gamma": gamma_}`` as Python floats (JSON-ready);
        read-only, computed from them.
    coef_ : ndarray, shape (N, d_y)
    centers_ : ndarray, shape (N, d_q)
        Scaled training inputs.
    cv_results_ : dict
        ``sigma``, ``gamma`` (grids), ``mean_mse`` and ``std_mse`` (shape
        ``(n_sigma, n_gamma)``), ``rank`` (numerical rank of K per sigma),
        ``best_index``; empty when no CV ran.

    Raises
    ------
    ValidationError
        On ``dataset`` when its N x N kernel matrices would not fit in the memory
        available (:data:`EXACT_PATH_MATRICES` of them at once), before any is
        allocated; the message gives the GiB the exact path needs and the largest N
        that fits.

    Warns
    -----
    GridBoundaryWarning
        When a chosen value lies on the edge of its grid.
    """

    def __init__(self, sigmas=None, gammas=None, n_folds: int = 10, n_repeats: int = 5, seed: int = 0):
        self.sigmas = sigmas
        self.gammas = gammas
        self.n_folds = n_folds
        self.n_repeats = n_repeats
        self.seed = seed

    def _validated(self) -> dict:
        return {
            "sigmas": _check_grid("sigmas", self.sigmas, DEFAULT_SIGMAS),
            "gammas": _check_grid("gammas", self.gammas, DEFAULT_GAMMAS),
            "n_folds": positive_int("n_folds", self.n_folds, minimum=2),
            "n_repeats": positive_int("n_repeats", self.n_repeats),
            "seed": positive_int("seed", self.seed, minimum=0),
        }

    def _min_samples(self, d_q: int, params: dict) -> int:
        return params["n_folds"]

    def _check_memory(self, n_samples: int, params: dict) -> None:
        check_memory("dataset", n_samples, lambda n: EXACT_PATH_MATRICES * 8 * n * n,
                     f"KernelMoment's exact path ({EXACT_PATH_MATRICES} N x N kernel matrices)")

    def _fit(self, q: np.ndarray, z: np.ndarray, params: dict) -> None:
        # About 110 small eigh calls: BLAS threads only oversubscribe the cores for
        # them, badly when other processes are busy (bench/m2_fit_time.py).
        # Scoped: the caller's thread settings come back on exit.
        with threadpool_limits(limits=BLAS_THREADS, user_api="blas"):
            self._fit_pinned(q, z, params)

    def _fit_pinned(self, q: np.ndarray, z: np.ndarray, params: dict) -> None:
        sigmas, gammas = params["sigmas"], params["gammas"]
        if sigmas.size == 1 and gammas.size == 1:
            self.cv_results_ = {}
            sigma, gamma = float(sigmas[0]), float(gammas[0])
        else:
            self.cv_results_ = self._cross_validate(q, z, sigmas, gammas, params)
            i, j = self.cv_results_["best_index"]
            sigma, gamma = float(sigmas[i]), float(gammas[j])
            for name, grid, k in (("sigma", sigmas, i), ("gamma", gammas, j)):
                if grid.size > 1 and k in (0, grid.size - 1):
                    edge = "lower" if k == 0 else "upper"
                    warn(
                        f"KernelMoment: cross-validation chose {name}={grid[k]:.3g}, the {edge} end of "
                        f"its grid [{grid[0]:.3g}, {grid[-1]:.3g}]; the optimum may lie outside it",
                        GridBoundaryWarning,
                    )
        n = q.shape[0]
        gram = vanishing_gaussian_kernel(q, q, sigma)
        gram[np.diag_indices(n)] += n * gamma
        self.coef_ = cho_solve(cho_factor(gram, lower=True), z)
        self.centers_ = q
        self.sigma_, self.gamma_ = sigma, gamma

    def _cross_validate(self, q: np.ndarray, z: np.ndarray, sigmas: np.ndarray, gammas: np.ndarray,
                        params: dict) -> dict:
        n = q.shape[0]
        folds = monte_carlo_folds(n, params["n_folds"], params["n_repeats"], params["seed"])
        fold_mse = np.empty((sigmas.size, gammas.size, len(folds)))
        ranks = np.empty(sigmas.size, dtype=int)
        for i, sigma in enumerate(sigmas):
            factor = low_rank_factor(vanishing_gaussian_kernel(q, q, sigma))
            ranks[i] = factor.shape[1]
            gram_all, proj_all = factor.T @ factor, factor.T @ z
            for f, val in enumerate(folds):
                f_val = factor[val]
                # Training-set quantities by removing the held-out rows: O(|V| r^2).
                eigval, eigvec = np.linalg.eigh(gram_all - f_val.T @ f_val)
                np.maximum(eigval, 0.0, out=eigval)
                a = f_val @ eigvec
                b = eigvec.T @ (proj_all - f_val.T @ z[val])
                lam = (n - val.size) * gammas
                # pred[v, g, k] for every gamma from the one eigendecomposition.
                pred = np.einsum("vr,rgk->vgk", a, b[:, None, :] / (eigval[:, None, None] + lam[None, :, None]))
                fold_mse[i, :, f] = np.mean((pred - z[val][:, None, :]) ** 2, axis=(0, 2))
            del factor, gram_all, proj_all  # before the next sigma's kernel (EXACT_PATH_MATRICES)
        mean_mse = fold_mse.mean(axis=2)
        best = np.unravel_index(int(np.argmin(mean_mse)), mean_mse.shape)
        return {
            "sigma": sigmas,
            "gamma": gammas,
            "mean_mse": mean_mse,
            "std_mse": fold_mse.std(axis=2),
            "rank": ranks,
            "best_index": (int(best[0]), int(best[1])),
        }

    def _best_params(self) -> dict:
        return {"sigma": float(self.sigma_), "gamma": float(self.gamma_)}

    def _predict(self, q: np.ndarray) -> np.ndarray:
        out = np.empty((q.shape[0], self.coef_.shape[1]))
        for start in range(0, q.shape[0], _PREDICT_CHUNK):
            rows = slice(start, start + _PREDICT_CHUNK)
            out[rows] = vanishing_gaussian_kernel(q[rows], self.centers_, self.sigma_) @ self.coef_
        return out
