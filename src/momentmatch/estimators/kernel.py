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
from scipy.linalg import cho_factor, cho_solve, lapack, solve_triangular
from threadpoolctl import threadpool_limits

from .._checks import as_float_array, check_memory, is_real_number, positive_int
from ..errors import GridBoundaryWarning, MomentMatchError, MomentMatchWarning, ValidationError, warn
from ..progress import Step, check_verbose, report
from .base import MomentEstimator
from .window import (CONVERGENCE_PERIODS, CONVERGENCE_TOL, MovingWindow, SlidingCholesky, checked_period,
                     checked_tolerance, checked_window)

#: Default log grid of the Gaussian width, in units of the scaled inputs (each
#: coordinate of q is divided by its standard deviation).
DEFAULT_SIGMAS = np.logspace(-1.0, 1.5, 11)

#: Default log grid of the regularization weight gamma in c = (K + N gamma I)^-1 z.
#: Below 1e-12, N gamma falls to the rounding level of K's eigenvalues (k(a, a) <= 1),
#: so smaller values would not regularize anything.
DEFAULT_GAMMAS = np.logspace(-12.0, 0.0, 25)

_PREDICT_CHUNK = 2048

#: The std's triangular solves take the queries in blocks of whole predict chunks, at most this many,
#: and at most :data:`_SOLVE_FLOATS` kernel values at the pivots (r per query) at once, but never
#: less than one chunk.
_SOLVE_BLOCK = 65536
_SOLVE_FLOATS = 2**23

#: N x N float64 matrices alive at once on the exact path, at its peak inside
#: :func:`vanishing_gaussian_kernel`: the inner products, the squared distances, and
#: three temporaries of its last expression. The rest holds fewer: ``low_rank_factor``
#: the kernel matrix and LAPACK's copy, the final fit the Gram matrix and its Cholesky
#: factor; the cross-validation lets go of each sigma's factor before the next kernel.
EXACT_PATH_MATRICES = 5

#: ``solver="auto"`` takes the low-rank path from this many samples on (``low_rank_from``):
#: there the exact path's N x N matrices pass 1 GiB (docs/design.md, "M2 at large N").
LOW_RANK_FROM = 5000

#: Default ``rank_tol``: the low-rank factor stops when the trace of the residual
#: ``K - F F^T`` falls below this fraction of ``trace K``.
DEFAULT_RANK_TOL = 1e-12

#: Default ``max_rank``: the most columns of the low-rank factor.
DEFAULT_MAX_RANK = 1000

#: N x max_rank float64 matrices counted by the memory check of the low-rank path:
#: the factor, and the held-out rows of a fold and their products (fewer than N rows).
LOW_RANK_PATH_MATRICES = 2

#: Grid extensions per side: a choice on the edge of its grid adds one point beyond it,
#: at the grid's own log spacing there, at most this many times (then it warns).
MAX_EXTENSIONS = 3

#: A sigma whose factor has more columns than this is costly to cross-validate
#: (an eigendecomposition of that size per fold). Sigmas are scored from the widest
#: down; once the mean MSE has turned upward, a costly sigma, and every narrower one,
#: is skipped (docs/design.md, "M2 at higher generator dimension"). The paper's
#: benchmarks stay below it (ranks 12 to 301), so there every sigma is scored.
SCREEN_RANK = 400

#: Smallest gamma an extension reaches (the rounding floor of ``DEFAULT_GAMMAS``).
GAMMA_FLOOR = 1e-12

SOLVERS = ("auto", "exact", "low-rank")


#: Largest ``-a.b / sigma^2`` at which the ``expm1`` form is evaluated: beyond it
#: ``expm1`` overflows (at 709.8), while the difference form has no cancellation there.
_EXPM1_LIMIT = 700.0


def vanishing_gaussian_kernel(a: np.ndarray, b: np.ndarray, sigma: float) -> np.ndarray:
    """Kernel matrix ``k(a_i, b_j)`` of the Gaussian kernel conditioned on the origin.

    Written as ``-exp(-|a-b|^2 / 2 sigma^2) * expm1(-a.b / sigma^2)``: no cancellation,
    and ``k(0, b) = 0`` exactly because ``a.b`` is then exactly 0. Where
    ``-a.b / sigma^2`` passes ``_EXPM1_LIMIT`` (high-dimensional data at a small
    sigma), ``expm1`` would overflow and meet an underflowed Gaussian as ``inf * 0``;
    there the same kernel is evaluated as the difference
    ``exp(-|a-b|^2 / 2 sigma^2) - exp(-(|a|^2 + |b|^2) / 2 sigma^2)``, whose terms
    are far apart, so nothing cancels.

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
    sq_a, sq_b = np.sum(a * a, axis=1)[:, None], np.sum(b * b, axis=1)[None, :]
    sq_dist = sq_a + sq_b - 2.0 * inner
    np.maximum(sq_dist, 0.0, out=sq_dist)
    exponent = inner / -(sigma**2)
    far = exponent > _EXPM1_LIMIT
    if not far.any():
        return -np.exp(sq_dist / (-2.0 * sigma**2)) * np.expm1(exponent)
    np.minimum(exponent, _EXPM1_LIMIT, out=exponent)
    out = -np.exp(sq_dist / (-2.0 * sigma**2)) * np.expm1(exponent)
    rows, cols = np.nonzero(far)
    out[rows, cols] = (np.exp(sq_dist[rows, cols] / (-2.0 * sigma**2))
                       - np.exp((sq_a[rows, 0] + sq_b[0, cols]) / (-2.0 * sigma**2)))
    return out


def low_rank_factor(kernel_matrix: np.ndarray) -> np.ndarray:
    """``F`` with ``K = F F^T`` up to rounding, by pivoted Cholesky (LAPACK ``dpstrf``).

    The factorization stops at the numerical rank (pivots below ``N eps max K_ii``).
    Gaussian kernels on generator orbits have fast-decaying spectra, so the rank is
    far below N and everything built on ``F`` is cheap.
    """
    return pivoted_low_rank_factor(kernel_matrix)[0]


def pivoted_low_rank_factor(kernel_matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`low_rank_factor` and its pivots: ``F[pivots]`` is lower triangular."""
    n = kernel_matrix.shape[0]
    upper, piv, rank, info = lapack.dpstrf(kernel_matrix, lower=0)
    if info < 0:  # pragma: no cover - LAPACK argument error
        raise MomentMatchError(f"dpstrf: illegal argument {-info}")
    factor = np.zeros((n, rank))
    factor[piv[:n] - 1] = np.triu(upper[:rank]).T
    return factor, (piv[:rank] - 1).astype(np.intp)


def pivoted_cholesky(q: np.ndarray, sigma: float, rank_tol: float, max_rank: int) -> tuple[np.ndarray, np.ndarray]:
    """``F`` with ``K ~ F F^T`` and its pivots, by pivoted Cholesky from the kernel itself.

    The incomplete Cholesky factorization of the kernel matrix ``K = k(q, q)``
    (Fine and Scheinberg 2001; Bach and Jordan 2002) computed column by column:
    each step takes the row of largest residual diagonal ``d = diag(K - F F^T)`` as
    pivot ``p``, evaluates the one kernel column ``k(q, q_p)`` and appends
    ``(k(q, q_p) - F F_p^T) / sqrt(d_p)``. It stops when ``sum(d)`` falls to
    ``rank_tol * trace K``, or at ``max_rank`` columns. ``K`` itself is never formed:
    memory ``O(N r)``, time ``O(N r^2)``.

    Parameters
    ----------
    q : ndarray, shape (N, d)
    sigma : float
    rank_tol : float
        Relative trace of the residual at which to stop.
    max_rank : int

    Returns
    -------
    factor : ndarray, shape (N, r)
        Fortran order; its rows at the pivots form a lower triangular matrix.
    pivots : ndarray of int, shape (r,)
    """
    n = q.shape[0]
    residual = kernel_diagonal(q, sigma)
    stop = rank_tol * residual.sum()
    factor = np.empty((n, min(n, max_rank)), order="F")  # pages are touched column by column
    pivots: list[int] = []
    while len(pivots) < factor.shape[1] and residual.sum() > stop:
        j, p = len(pivots), int(np.argmax(residual))
        column = vanishing_gaussian_kernel(q, q[p:p + 1], sigma)[:, 0]
        if j:
            column -= factor[:, :j] @ factor[p, :j]
        column /= np.sqrt(residual[p])
        column[pivots] = 0.0  # exactly: the pivots' rows stay lower triangular
        factor[:, j] = column
        residual -= column * column
        residual[p] = 0.0
        np.maximum(residual, 0.0, out=residual)
        pivots.append(p)
    return factor[:, :len(pivots)], np.array(pivots, dtype=np.intp)


def kernel_diagonal(q: np.ndarray, sigma: float) -> np.ndarray:
    """``k(a, a)`` for each row ``a`` of ``q``: ``1 - exp(-|a|^2 / sigma^2)``, 0 at the origin exactly."""
    return -np.expm1(np.einsum("ij,ij->i", q, q) / -(sigma**2))


def _extension(grid: np.ndarray, side: int, floor: float) -> np.ndarray:
    """The points that up to ``MAX_EXTENSIONS`` extensions add beyond one end of ``grid``.

    ``side`` is 0 for the lower end, -1 for the upper; the step is the grid's log
    spacing at that end. A point is not taken below ``floor``: the last step stops at it.
    """
    if grid.size < 2:
        return np.empty(0)
    edge, ratio = (grid[0], grid[0] / grid[1]) if side == 0 else (grid[-1], grid[-1] / grid[-2])
    points = edge * ratio ** np.arange(1, MAX_EXTENSIONS + 1)
    if side != 0:
        return points[points > edge]
    points = np.unique(np.maximum(points, floor))[::-1]  # from the edge down, the floor once
    return points[points < edge]


def _fold_mse(a: np.ndarray, b: np.ndarray, eigval: np.ndarray, lam: np.ndarray, z_val: np.ndarray) -> np.ndarray:
    """Held-out MSE of one fold for each ``lambda = N_S gamma`` (docs/design.md, "The cross-validation fast path")."""
    # pred[v, g, k] for every lambda from the one eigendecomposition.
    pred = np.einsum("vr,rgk->vgk", a, b[:, None, :] / (eigval[:, None, None] + lam[None, :, None]))
    return np.mean((pred - z_val[:, None, :]) ** 2, axis=(0, 2))


def monte_carlo_folds(n: int, n_folds: int, n_repeats: int, seed: int) -> list[np.ndarray]:
    """Held-out index sets of Monte Carlo k-fold CV: ``n_repeats`` random partitions into ``n_folds``."""
    rng = np.random.default_rng(seed)
    return [fold for _ in range(n_repeats) for fold in np.array_split(rng.permutation(n), n_folds)]


#: BLAS threads inside a fit (None: leave BLAS as it is).
BLAS_THREADS: int | None = 1


def _check_rank_tol(value) -> float:
    if not is_real_number(value) or not 0.0 < value < 1.0:
        raise ValidationError("rank_tol", f"expected a number in (0, 1), got {value!r}")
    return float(value)


def _check_solver(value) -> str:
    if not isinstance(value, str) or value not in SOLVERS:
        raise ValidationError("solver", f"expected one of {', '.join(map(repr, SOLVERS))}, got {value!r}")
    return value


def _check_grid(name: str, values, default: np.ndarray) -> np.ndarray:
    if values is None:
        return default
    grid = as_float_array(name, values, (0, 1)).reshape(-1)
    if grid.size == 0 or np.any(grid <= 0):
        raise ValidationError(name, f"expected a non-empty grid of positive values, got {values!r}")
    return np.sort(grid)


class KernelMoment(MovingWindow, MomentEstimator):
    """M2: ``W_hat(w) = sum_i c_i k(q(w), q_i)`` with ``c = (K + N gamma I)^-1 z``.

    ``sigma`` and ``gamma`` are chosen by Monte Carlo k-fold cross-validation
    (``n_repeats`` random partitions into ``n_folds`` folds) minimizing the
    held-out MSE over the grids. The CV is fast: per sigma, one pivoted Cholesky
    ``K ~ F F^T``; per (sigma, fold), one eigendecomposition of the small matrix
    ``F_S^T F_S`` serves every gamma through
    ``K_VS (K_SS + lambda I)^-1 z_S = F_V (F_S^T F_S + lambda I)^-1 F_S^T z_S``
    (docs/design.md, "The cross-validation fast path"). A choice on the edge of
    its grid extends the grid beyond that edge, by the grid's own log spacing, at
    most ``MAX_EXTENSIONS`` times per side, and the CV runs again on the
    extended grid; gamma stops at its rounding floor ``GAMMA_FLOOR``.

    Two paths compute it (docs/design.md, "M2 at large N"). The exact path builds
    each N x N kernel matrix, factors it at its numerical rank (LAPACK ``dpstrf``),
    so that the CV is exact up to rounding, and solves ``(K + N gamma I) c = z``.
    The low-rank path never forms it: ``pivoted_cholesky`` computes ``F``
    (N x r) column by column from the kernel, to the relative trace ``rank_tol``,
    and the final fit is the same regression on the features of ``F``: with the
    pivots ``P`` and ``L = F_P`` (lower triangular),

        W_hat(w) = k(q(w), q_P) alpha,  L^T alpha = (F^T F + N gamma I)^-1 F^T z,

    the predictor the CV scored, at ``O(r)`` per query. Both keep ``W_hat(0) = 0``
    exactly, as ``k(0, .) = 0``.

    Parameters
    ----------
    sigmas, gammas : array_like, optional
        Candidate grids; default ``DEFAULT_SIGMAS`` and ``DEFAULT_GAMMAS``.
        A single value each skips the cross-validation; a single value of one
        is kept, not extended.
    n_folds, n_repeats : int
        10 folds, 5 repetitions in the paper.
    seed : int
        Seed of the random fold partitions.
    solver : {"auto", "exact", "low-rank"}
        The path; ``"auto"`` takes the low-rank one from ``low_rank_from`` samples on.
    rank_tol : float
        The low-rank factor stops when the trace of ``K - F F^T`` falls below
        ``rank_tol * trace K``; in (0, 1).
    max_rank : int
        The most columns of the low-rank factor (its memory is N x ``max_rank``).
    low_rank_from : int
        Samples from which ``solver="auto"`` takes the low-rank path.
    verbose : int
        0 (default) is silent; 1 reports each CV fold (``momentmatch.progress``).
    input_scale : array_like, shape (d_q,), optional
        Fixes ``input_scale_`` in place of the data's own, so that fits of
        different data (a moving window and a batch fit, say) share their scaled inputs.
    window : int, optional
        Enables ``partial_fit``: the on-line estimate of the latest ``window``
        samples at fixed ``sigma`` and ``gamma``: single-value grids, or those a
        batch fit of its first full window chose (``estimators.window``;
        docs/design.md, "On-line estimation").
        ``fit`` does not use it.
    period : float, optional
        The period, in the units of ``t``, at which ``partial_fit`` measures the
        estimate's change; default: the Dataset's ``generator.period()``.
    convergence_tol, convergence_periods : float, int
        ``converged_`` holds while the change per period has stayed below
        ``convergence_tol`` times what the noise alone gives (its significance,
        from the bands) for the last ``convergence_periods`` periods.

    Attributes
    ----------
    sigma_, gamma_ : float
        The chosen hyperparameters.
    best_params_ : dict
        ``{"sigma": sigma_, "gamma": gamma_}`` as Python floats (JSON-ready);
        read-only, computed from them.
    solver_ : str
        The path taken: ``"exact"`` or ``"low-rank"``.
    coef_ : ndarray, shape (n_centers, d_y)
        ``c`` on the exact path (N centers), ``alpha`` on the low-rank one (r centers).
    centers_ : ndarray, shape (n_centers, d_q)
        Scaled training inputs: all of them (exact), the pivots (low-rank).
    n_samples_ : int
        N, the samples fitted.
    prior_variance_ : ndarray, shape (d_y,)
        ``a^2`` per output, the marginal-likelihood estimate
        ``z^T (K + N gamma I)^-1 z / N`` of the Gaussian process ``f ~ GP(0, a^2 k)``
        whose posterior mean ``W_hat`` is; ``predict(omega, return_std=True)``
        gives its posterior standard deviation (docs/design.md, "Uncertainty bands").
    noise_variance_ : ndarray, shape (d_y,)
        ``s^2 = a^2 N gamma``, the noise variance the fit implies.
    pivot_factor_, posterior_factor_ : ndarray, shape (n_centers, n_centers)
        Low-rank path only (``n_centers`` is the rank ``r``): ``L = F_P``, the factor's rows at the pivots, and the
        Cholesky factor of ``F^T F + N gamma I``, which the std needs and no later
        call could rebuild without the data.
    cv_results_ : dict
        ``sigma``, ``gamma`` (grids, extensions included), ``mean_mse`` and
        ``std_mse`` (shape ``(n_sigma, n_gamma)``), ``rank`` (of the factor of K
        per sigma), ``best_index``, and ``extensions`` (``{"sigma": [lower,
        upper], "gamma": [lower, upper]}``, the points added per side); empty
        when no CV ran. A moving window keeps those of its first full window.
    history_ : ndarray, shape (n_periods, 4)
        After ``partial_fit``: once a period from the first estimate on, the
        time, the samples seen so far, the relative change of ``W_hat`` on fixed
        orbit points over the period, and its significance: that change over the
        one the noise alone gives (``window.ChangeMonitor``).
    converged_ : bool
        After ``partial_fit``: whether the last ``convergence_periods``
        significances in ``history_`` are all below ``convergence_tol``.

    Raises
    ------
    ValidationError
        On ``dataset`` when the path's matrices would not fit in the memory
        available (``EXACT_PATH_MATRICES`` N x N ones on the exact path,
        ``LOW_RANK_PATH_MATRICES`` N x ``max_rank`` ones on the low-rank path),
        before any is allocated; the message gives the GiB needed and the largest
        N that fits.

    Warns
    -----
    GridBoundaryWarning
        When a chosen value lies on the edge of its grid after the extensions,
        naming ``sigmas=`` or ``gammas=``; for gamma at ``GAMMA_FLOOR``, that
        the data ask for less regularization than the floor allows.
    MomentMatchWarning
        When the low-rank factor of the chosen sigma stops at ``max_rank``
        before ``rank_tol``.

    Examples
    --------
    >>> import numpy as np
    >>> import momentmatch as mm
    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    >>> gen = mm.SignalGenerator(lambda w: S @ w, lambda w: w[:1], [1.0, 0.0])
    >>> plant = mm.NonlinearSystem(lambda x, u: -x - x**3 + u, lambda x, u: x, 1)
    >>> data = mm.collect_data(plant, gen, (20.0, 40.0), 200, noise_variance=1e-6, rng=0)
    >>> est = mm.KernelMoment(n_repeats=1).fit(data)        # sigma and gamma by 10-fold CV
    >>> sorted(est.best_params_)
    ['gamma', 'sigma']
    >>> truth = mm.simulate(plant, gen, np.linspace(40.0, 50.0, 200))
    >>> bool(mm.fit_index(truth.y, est.predict(truth.omega)) > 0.99)
    True
    >>> est.predict(np.zeros((1, 2)), check_extrapolation=False)       # W_hat(0) = 0 exactly
    array([[0.]])
    """

    _window_attributes = ("coef_", "centers_", "prior_variance_")

    def __init__(self, sigmas=None, gammas=None, n_folds: int = 10, n_repeats: int = 5, seed: int = 0,
                 solver: str = "auto", rank_tol: float = DEFAULT_RANK_TOL, max_rank: int = DEFAULT_MAX_RANK,
                 low_rank_from: int = LOW_RANK_FROM, verbose: int = 0, *, input_scale=None, window=None, period=None,
                 convergence_tol=CONVERGENCE_TOL, convergence_periods=CONVERGENCE_PERIODS):
        self.sigmas = sigmas
        self.gammas = gammas
        self.n_folds = n_folds
        self.n_repeats = n_repeats
        self.seed = seed
        self.solver = solver
        self.rank_tol = rank_tol
        self.max_rank = max_rank
        self.low_rank_from = low_rank_from
        self.verbose = verbose
        self.input_scale = input_scale
        self.window = window
        self.period = period
        self.convergence_tol = convergence_tol
        self.convergence_periods = convergence_periods

    def _validated(self) -> dict:
        return {
            "sigmas": _check_grid("sigmas", self.sigmas, DEFAULT_SIGMAS),
            "gammas": _check_grid("gammas", self.gammas, DEFAULT_GAMMAS),
            "n_folds": positive_int("n_folds", self.n_folds, minimum=2),
            "n_repeats": positive_int("n_repeats", self.n_repeats),
            "seed": positive_int("seed", self.seed, minimum=0),
            "solver": _check_solver(self.solver),
            "rank_tol": _check_rank_tol(self.rank_tol),
            "max_rank": positive_int("max_rank", self.max_rank),
            "low_rank_from": positive_int("low_rank_from", self.low_rank_from),
            "verbose": check_verbose(self.verbose),
            "window": checked_window(self.window),
            "period": checked_period(self.period),
            "convergence_tol": checked_tolerance(self.convergence_tol),
            "convergence_periods": positive_int("convergence_periods", self.convergence_periods),
        }

    def _min_samples(self, d_q: int, params: dict) -> tuple[int, str]:
        return params["n_folds"], f"n_folds={params['n_folds']}"

    @staticmethod
    def _low_rank(n_samples: int, params: dict) -> bool:
        """Whether a fit of ``n_samples`` takes the low-rank path."""
        return params["solver"] == "low-rank" or (params["solver"] == "auto" and n_samples >= params["low_rank_from"])

    def _check_memory(self, n_samples: int, params: dict) -> None:
        if params["window"] is not None and n_samples == params["window"]:  # partial_fit's window: exact
            check_memory("window", n_samples, lambda n: EXACT_PATH_MATRICES * 8 * n * n,
                         f"KernelMoment's moving window ({EXACT_PATH_MATRICES} w x w kernel matrices)")
            return
        if self._low_rank(n_samples, params):
            rank = params["max_rank"]
            check_memory("dataset", n_samples, lambda n: LOW_RANK_PATH_MATRICES * 8 * n * min(n, rank),
                         f"KernelMoment's low-rank path ({LOW_RANK_PATH_MATRICES} N x max_rank matrices, "
                         f"max_rank={rank})")
        else:
            check_memory("dataset", n_samples, lambda n: EXACT_PATH_MATRICES * 8 * n * n,
                         f"KernelMoment's exact path ({EXACT_PATH_MATRICES} N x N kernel matrices)")

    def _fit(self, q: np.ndarray, z: np.ndarray, params: dict) -> None:
        # About 110 small eigh calls: BLAS threads only oversubscribe the cores for
        # them, badly when other processes are busy (bench/m2_fit_time.py).
        # Scoped: the caller's thread settings come back on exit.
        with threadpool_limits(limits=BLAS_THREADS, user_api="blas"):
            self._fit_pinned(q, z, params)

    def _fit_pinned(self, q: np.ndarray, z: np.ndarray, params: dict) -> None:
        low_rank = self._low_rank(q.shape[0], params)
        if low_rank:
            def factorize(q: np.ndarray, sigma: float) -> np.ndarray:
                return pivoted_cholesky(q, sigma, params["rank_tol"], params["max_rank"])[0]
        else:
            def factorize(q: np.ndarray, sigma: float) -> np.ndarray:
                return low_rank_factor(vanishing_gaussian_kernel(q, q, sigma))
        sigmas, gammas = params["sigmas"], params["gammas"]
        if sigmas.size == 1 and gammas.size == 1:
            self.cv_results_ = {}
            sigma, gamma = float(sigmas[0]), float(gammas[0])
        else:
            self.cv_results_ = self._cross_validate(q, z, sigmas, gammas, params, factorize)
            i, j = self.cv_results_["best_index"]
            sigma, gamma = float(self.cv_results_["sigma"][i]), float(self.cv_results_["gamma"][j])
            _warn_on_edges(self.cv_results_)
        if low_rank:
            self._fit_low_rank(q, z, sigma, gamma, params)
        else:
            n = q.shape[0]
            gram = vanishing_gaussian_kernel(q, q, sigma)
            gram[np.diag_indices(n)] += n * gamma
            self.coef_ = _solve_regularized(gram, z, n, sigma, gamma)
            self.centers_ = q
            for name in ("pivot_factor_", "posterior_factor_"):  # an earlier low-rank fit's
                self.__dict__.pop(name, None)
            self.prior_variance_ = np.maximum(np.sum(z * self.coef_, axis=0), 0.0) / n  # z^T (K + N gamma I)^-1 z / N
        self.solver_ = "low-rank" if low_rank else "exact"
        self.sigma_, self.gamma_, self.n_samples_ = sigma, gamma, q.shape[0]

    def _fit_low_rank(self, q: np.ndarray, z: np.ndarray, sigma: float, gamma: float, params: dict) -> None:
        """``alpha`` and the pivots of the low-rank predictor (class docstring), in ``O(N r)`` memory."""
        factor, pivots = pivoted_cholesky(q, sigma, params["rank_tol"], params["max_rank"])
        n, rank = factor.shape
        if rank == params["max_rank"] < n:
            warn(f"KernelMoment: the low-rank factor at sigma={sigma:.3g} stopped at max_rank={rank} before "
                 f"rank_tol={params['rank_tol']:g}; pass a larger max_rank= for a closer fit", MomentMatchWarning)
        gram = factor.T @ factor
        gram[np.diag_indices(rank)] += n * gamma
        beta = _solve_regularized(gram, factor.T @ z, n, sigma, gamma) if rank else np.zeros((0, z.shape[1]))
        self.coef_ = solve_triangular(factor[pivots], beta, trans="T", lower=True)
        self.centers_ = q[pivots]
        # What the variance needs and no later call can rebuild without the data (_posterior).
        self.pivot_factor_ = factor[pivots]
        self.posterior_factor_ = np.linalg.cholesky(gram) if rank else np.zeros((0, 0))
        # z^T (F F^T + lambda I)^-1 z = (|r|^2 + lambda |beta|^2) / lambda with r = z - F beta (Woodbury, and
        # F^T r = lambda beta): a sum of non-negative terms, where |z|^2 - (F^T z)^T beta would cancel.
        lam = n * gamma
        residual = z - factor @ beta
        self.prior_variance_ = (np.sum(residual**2, axis=0) + lam * np.sum(beta**2, axis=0)) / (lam * n)

    def _cross_validate(self, q: np.ndarray, z: np.ndarray, sigmas: np.ndarray, gammas: np.ndarray,
                        params: dict, factorize) -> dict:
        """Mean held-out MSE over the grids, extended where the best lies on an edge (class docstring).

        The extension gammas are scored beside the grid's own, from the same
        eigendecompositions, and join the grid one at a time; an extension sigma
        costs its own factor and folds.
        """
        folds = monte_carlo_folds(q.shape[0], params["n_folds"], params["n_repeats"], params["seed"])
        sigma_ext = (_extension(sigmas, 0, 0.0), _extension(sigmas, -1, 0.0))
        gamma_ext = (_extension(gammas, 0, GAMMA_FLOOR), _extension(gammas, -1, 0.0))
        reserve, n_below = np.concatenate(gamma_ext), gamma_ext[0].size
        added = {"sigma": [0, 0], "gamma": [0, 0]}  # extension points taken, per side
        scores: dict[float, tuple[np.ndarray, np.ndarray, int]] = {}
        steps = {"done": 0, "total": 0, "best": None}

        def on_gamma_grid(mse: np.ndarray, extra: np.ndarray) -> np.ndarray:
            """Fold MSE of one sigma on the current gamma grid, shape (n_gamma, n_folds)."""
            g_lo, g_hi = added["gamma"]
            return np.concatenate((extra[:g_lo][::-1], mse, extra[n_below:n_below + g_hi]))

        def tick(mse: np.ndarray, extra: np.ndarray, fold: int) -> None:
            """Report a fold done; the last of a sigma brings its mean MSE into the best so far."""
            if fold == len(folds) - 1:
                best_here = float(on_gamma_grid(mse, extra).mean(axis=1).min())
                steps["best"] = best_here if steps["best"] is None else min(steps["best"], best_here)
            steps["done"] += 1
            report(Step("KernelMoment", "folds", steps["done"], steps["total"], steps["best"]), params["verbose"])

        skipped: set[float] = set()

        def unscored(rank: int) -> tuple[np.ndarray, np.ndarray, int]:
            steps["done"] += len(folds)
            return (np.full((gammas.size, len(folds)), np.nan), np.full((reserve.size, len(folds)), np.nan), rank)

        def best_of(sigma: float) -> float:
            mse, extra, _ = scores[sigma]
            return float(on_gamma_grid(mse, extra).mean(axis=1).min())

        pending = list(sigmas)
        while True:
            steps["total"] += len(pending) * len(folds)
            # Widest first: the factor's rank, and a sigma's cost, grow as sigma shrinks.
            for sigma in sorted(map(float, pending), reverse=True):
                if skipped and sigma < max(skipped):  # narrower than a skipped sigma: costlier still
                    scores[sigma] = unscored(-1)
                    skipped.add(sigma)
                    continue
                factor = factorize(q, sigma)
                scored = [s for s in scores if s not in skipped]
                wider = [s for s in scored if s > sigma]
                if (factor.shape[1] > SCREEN_RANK and wider
                        and best_of(min(wider)) > min(best_of(s) for s in scored)):
                    # The curve has turned at a wider sigma, and this one is costly: skip it.
                    scores[sigma] = unscored(factor.shape[1])
                    skipped.add(sigma)
                else:
                    scores[sigma] = self._score_sigma(q, z, factor, gammas, reserve, folds, tick)
                del factor  # before the next sigma's kernel (EXACT_PATH_MATRICES)
            (s_lo, s_hi), (g_lo, g_hi) = added["sigma"], added["gamma"]
            sigma_grid = np.concatenate((sigma_ext[0][:s_lo][::-1], sigmas, sigma_ext[1][:s_hi]))
            gamma_grid = np.concatenate((gamma_ext[0][:g_lo][::-1], gammas, gamma_ext[1][:g_hi]))
            fold_mse = np.stack([on_gamma_grid(*scores[float(sigma)][:2]) for sigma in sigma_grid])
            mean_mse = fold_mse.mean(axis=2)
            best = np.unravel_index(int(np.nanargmin(mean_mse)), mean_mse.shape)
            pending, grew = [], False
            for name, grid, k, ext in (("sigma", sigma_grid, best[0], sigma_ext),
                                       ("gamma", gamma_grid, best[1], gamma_ext)):
                for side, edge in ((0, 0), (1, grid.size - 1)):
                    if grid.size > 1 and k == edge and added[name][side] < ext[side].size:
                        added[name][side] += 1
                        grew = True
                        if name == "sigma":
                            pending.append(ext[side][added[name][side] - 1])
            if not grew:
                break
        return {
            "sigma": sigma_grid,
            "gamma": gamma_grid,
            "mean_mse": mean_mse,
            "std_mse": fold_mse.std(axis=2),
            "rank": np.array([scores[float(sigma)][2] for sigma in sigma_grid]),
            "best_index": (int(best[0]), int(best[1])),
            "extensions": {name: list(sides) for name, sides in added.items()},
            "skipped": np.array([float(sigma) in skipped for sigma in sigma_grid]),
        }

    @staticmethod
    def _score_sigma(q: np.ndarray, z: np.ndarray, factor: np.ndarray, gammas: np.ndarray, reserve: np.ndarray,
                     folds: list[np.ndarray], tick) -> tuple[np.ndarray, np.ndarray, int]:
        """Fold MSE of one sigma's ``factor`` on ``gammas`` and on the extension gammas ``reserve``, and its rank.

        ``tick(mse, extra, fold)`` is called after each fold, with the arrays filled so far.
        """
        n = q.shape[0]
        gram_all, proj_all = factor.T @ factor, factor.T @ z
        mse, extra = np.empty((gammas.size, len(folds))), np.empty((reserve.size, len(folds)))
        for f, val in enumerate(folds):
            f_val = factor[val]
            # Training-set quantities by removing the held-out rows: O(|V| r^2).
            eigval, eigvec = _eigh(gram_all - f_val.T @ f_val, n)
            np.maximum(eigval, 0.0, out=eigval)
            a = f_val @ eigvec
            b = eigvec.T @ (proj_all - f_val.T @ z[val])
            mse[:, f] = _fold_mse(a, b, eigval, (n - val.size) * gammas, z[val])
            if reserve.size:
                extra[:, f] = _fold_mse(a, b, eigval, (n - val.size) * reserve, z[val])
            tick(mse, extra, f)
        return mse, extra, factor.shape[1]

    def _best_params(self) -> dict:
        return {"sigma": float(self.sigma_), "gamma": float(self.gamma_)}

    def _window_fixed_choices(self, params: dict, d_q: int) -> dict | None:
        fixed = self._fixed_input_scale(d_q)
        cross_validated = params["sigmas"].size != 1 or params["gammas"].size != 1
        if cross_validated and params["window"] < params["n_folds"]:
            raise ValidationError("window", f"window={params['window']} is shorter than n_folds="
                                  f"{params['n_folds']}, which the cross-validation of the first full window needs; "
                                  "expected a longer window, or single-value sigmas and gammas")
        if cross_validated or fixed is None:
            return None
        return {"sigma": float(params["sigmas"][0]), "gamma": float(params["gammas"][0]), "input_scale": fixed,
                "cv_results": {}}

    def _window_batch_choices(self, batch: "KernelMoment", q: np.ndarray) -> dict:
        return {"sigma": batch.sigma_, "gamma": batch.gamma_, "input_scale": batch.input_scale_,
                "cv_results": batch.cv_results_}

    def _window_min_samples(self, choices: dict) -> int:
        # The batch fit of w samples regularizes by w gamma: a shorter window would be another fit.
        return self._stream.window

    def _window_factor(self, q: np.ndarray, z: np.ndarray, choices: dict) -> SlidingCholesky:
        sigma, gamma = choices["sigma"], choices["gamma"]
        self.sigma_, self.gamma_, self.cv_results_ = sigma, gamma, choices["cv_results"]
        self.solver_, self.n_samples_ = "exact", q.shape[0]
        for name in ("pivot_factor_", "posterior_factor_"):
            self.__dict__.pop(name, None)
        factor = SlidingCholesky(lambda a, b: vanishing_gaussian_kernel(a, b, sigma), q.shape[0] * gamma,
                                 refresh_after=q.shape[0])
        factor.reset(np.ascontiguousarray(q))
        return factor

    def _window_update(self, stream, count: int) -> None:
        new = stream.q[-count:] / stream.choices["input_scale"]
        stream.factor.update(new, stream.factor.inputs.shape[0] + count - stream.n_samples)

    def _window_estimate(self, stream, final: bool) -> bool:
        """``c = (K + w gamma I)^-1 z`` from the window's factor: the exact path's fit of the same samples."""
        z = stream.z
        self.centers_ = stream.factor.inputs
        self.coef_ = stream.factor.solve(z)
        self.prior_variance_ = np.maximum(np.sum(z * self.coef_, axis=0), 0.0) / z.shape[0]
        return True

    def _predict(self, q: np.ndarray) -> np.ndarray:
        out = np.empty((q.shape[0], self.coef_.shape[1]))
        for start in range(0, q.shape[0], _PREDICT_CHUNK):
            rows = slice(start, start + _PREDICT_CHUNK)
            # Named, not a temporary: measured faster so (docs/performance.md, "The bands' cost"), same numbers.
            cross = vanishing_gaussian_kernel(q[rows], self.centers_, self.sigma_)
            out[rows] = cross @ self.coef_
        return out

    @property
    def noise_variance_(self) -> np.ndarray:
        """``s^2 = a^2 N gamma`` per output, the noise variance the fit implies (derived, never saved)."""
        self.check_fitted()
        return self.prior_variance_ * (self.n_samples_ * self.gamma_)

    def _std_attributes(self) -> tuple[str, ...]:
        low_rank = getattr(self, "solver_", "exact") == "low-rank"
        return ("n_samples_", "prior_variance_") + (("pivot_factor_", "posterior_factor_") if low_rank else ())

    def _predict_std(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        mean = np.empty((q.shape[0], self.coef_.shape[1]))
        pivots, lower, posterior = self._posterior()
        variance = kernel_diagonal(q, self.sigma_)
        lam = self.n_samples_ * self.gamma_
        # The solves take blocks far larger than the kernel's chunks: each BLAS call has its overhead.
        chunks = max(1, min(_SOLVE_BLOCK, _SOLVE_FLOATS // max(pivots.size, 1)) // _PREDICT_CHUNK)
        for block in range(0, q.shape[0], chunks * _PREDICT_CHUNK):
            end = min(block + chunks * _PREDICT_CHUNK, q.shape[0])
            at_pivots = np.empty((pivots.size, end - block))
            for start in range(block, end, _PREDICT_CHUNK):  # predict's chunks, so the mean is its, bit for bit
                rows = slice(start, min(start + _PREDICT_CHUNK, end))
                cross = vanishing_gaussian_kernel(q[rows], self.centers_, self.sigma_)
                mean[rows] = cross @ self.coef_
                at_pivots[:, start - block:rows.stop - block] = cross[:, pivots].T
            features = solve_triangular(lower, at_pivots, lower=True, check_finite=False)
            shrunk = solve_triangular(posterior, features, lower=True, check_finite=False)
            variance[block:end] += lam * np.sum(shrunk**2, axis=0) - np.sum(features**2, axis=0)
        np.maximum(variance, 0.0, out=variance)
        return mean, np.sqrt(variance[:, None] * self.prior_variance_[None, :])

    def _posterior(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The pivots ``P`` of ``centers_``, ``L = F_P`` and the Cholesky factor of ``F^T F + N gamma I``.

        Computed at the first call that asks for a standard deviation, and cached
        (never saved). On the exact path from the kernel matrix of ``centers_``
        (the training inputs), factored at its numerical rank; on the low-rank
        path ``centers_`` are the pivots and both factors were kept by the fit.
        """
        cached = getattr(self, "_std_cache", None)
        if cached is not None:
            return cached
        if self.solver_ == "exact":
            factor, pivots = pivoted_low_rank_factor(vanishing_gaussian_kernel(self.centers_, self.centers_,
                                                                               self.sigma_))
            gram = factor.T @ factor
            gram[np.diag_indices(gram.shape[0])] += self.n_samples_ * self.gamma_
            cached = (pivots, factor[pivots], np.linalg.cholesky(gram))
        else:
            cached = (np.arange(self.centers_.shape[0]), self.pivot_factor_, self.posterior_factor_)
        self._std_cache = cached
        return cached


def _eigh(matrix: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """``numpy.linalg.eigh``, its LinAlgError turned into a ValidationError that names the data."""
    try:
        return np.linalg.eigh(matrix)
    except np.linalg.LinAlgError as exc:
        raise ValidationError("dataset", f"KernelMoment could not cross-validate these {n} samples: the eigenvalue "
                              f"solver failed on a fold's kernel matrix ({exc}); check the data for non-finite "
                              "or extreme values, or pass sigmas= without the narrowest widths") from None


def _solve_regularized(gram: np.ndarray, rhs: np.ndarray, n: int, sigma: float, gamma: float) -> np.ndarray:
    """``gram^-1 rhs`` by Cholesky, its LinAlgError turned into a ValidationError that names the data."""
    try:
        return cho_solve(cho_factor(gram, lower=True), rhs)
    except np.linalg.LinAlgError as exc:
        raise ValidationError("dataset", f"KernelMoment could not fit these {n} samples at sigma={sigma:.3g}, "
                              f"gamma={gamma:.3g}: the regularized kernel matrix is not positive definite in "
                              f"floating point ({exc}); pass larger gammas=") from None


def _warn_on_edges(cv: dict) -> None:
    """Warn where a chosen value lies on the edge of its grid, extensions included (class docstring)."""
    for axis, name in enumerate(("sigma", "gamma")):
        grid, k = cv[name], cv["best_index"][axis]
        if grid.size < 2 or k not in (0, grid.size - 1):
            continue
        side = 0 if k == 0 else 1
        edge = ("lower", "upper")[side]
        message = (f"KernelMoment: cross-validation chose {name}={grid[k]:.3g}, the {edge} end of its grid "
                   f"[{grid[0]:.3g}, {grid[-1]:.3g}]")
        extended = cv["extensions"][name][side]
        if extended:
            message += f", extended {extended} time{'s' if extended > 1 else ''}"
        if name == "gamma" and side == 0 and grid[0] <= GAMMA_FLOOR:
            message += (f", and gamma's rounding floor: the data ask for less regularization than the floor "
                        f"allows (gammas= below {GAMMA_FLOOR:g} would not regularize anything)")
        else:
            message += f"; the optimum may lie outside it: pass a wider {name}s=..."
        warn(message, GridBoundaryWarning)
