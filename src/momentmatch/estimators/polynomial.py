"""M1: least squares on polynomial features (Scarciotti & Astolfi 2017)."""

from __future__ import annotations

from itertools import combinations_with_replacement

import numpy as np
from scipy.linalg import lapack, qr, solve_triangular

from .._checks import nonnegative_float, positive_int
from ..errors import MomentMatchWarning, ValidationError, warn
from .base import MomentEstimator
from .window import (CONVERGENCE_PERIODS, CONVERGENCE_TOL, MovingWindow, SlidingQR, checked_period, checked_tolerance,
                     checked_window)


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


def supported_degree(n_samples: int, d_q: int, degree: int) -> int:
    """The highest degree up to ``degree`` whose monomials (degree 1 to it) number at most ``n_samples``.

    Examples
    --------
    >>> from momentmatch.estimators.polynomial import supported_degree
    >>> supported_degree(1500, 2, 5), supported_degree(56, 5, 5)     # 20 monomials; 55 up to degree 3
    (5, 3)
    """
    while degree > 1 and len(monomial_exponents(d_q, degree)) > n_samples:
        degree -= 1
    return degree


def polynomial_features(q: np.ndarray, exponents: np.ndarray) -> np.ndarray:
    """Feature matrix ``Phi[i, j] = prod_k q[i, k] ** exponents[j, k]``."""
    return np.prod(q[:, None, :] ** exponents[None, :, :], axis=2)


#: A monomial whose values on the data lie within this relative distance of the span
#: of the lower ones is dependent on them there (an identity of the orbit) and dropped.
DEPENDENCE_TOL = 1e-7

#: How the degree is chosen from the data.
SELECTIONS = ("bic", None)

#: How ``selection=None`` solves for the coefficients: the minimum-norm solution
#: (numpy's lstsq) or MATLAB's backslash.
SOLVERS = ("lstsq", "backslash")


def backslash(a: np.ndarray, b: np.ndarray, return_columns: bool = False):
    """MATLAB's ``a \\ b`` for a rectangular ``a`` (m x n, m > n) and a 2-D ``b``: the basic solution, and its rank.

    QR with column pivoting (LAPACK's geqp3, which MATLAB calls); the rank ``r`` is
    the number of ``|R_ii|`` above ``max(m, n) eps(|R_11|)``, MATLAB's tolerance. The
    first ``r`` pivoted columns get the triangular solve and the others a zero
    coefficient. Written out because numpy and scipy give the minimum-norm solution
    (``lstsq``), which differs from this one when ``a`` is rank-deficient. (For a
    square ``a`` MATLAB solves by LU instead; for a nonsingular one both give the
    one solution.) ``return_columns`` adds the columns solved for, ``perm[:r]``.
    """
    m, n = a.shape
    q, r, perm = qr(a, mode="economic", pivoting=True)
    diagonal = np.abs(np.diag(r))
    tol = max(m, n) * np.spacing(diagonal[0]) if diagonal.size else 0.0
    rank = int(np.count_nonzero(diagonal > tol))
    x = np.zeros((n, b.shape[1]))
    if rank:
        x[perm[:rank]] = solve_triangular(r[:rank, :rank], q[:, :rank].T @ b)
    return (x, rank, np.sort(perm[:rank])) if return_columns else (x, rank)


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


def _inverse_r_factor(phi: np.ndarray, used: np.ndarray, basis: np.ndarray | None = None) -> np.ndarray:
    """``G`` with ``G G^T = (Phi_u^T Phi_u)^-1`` on the used columns ``u``, zero rows elsewhere.

    ``Phi_u = Q R`` gives ``(Phi_u^T Phi_u)^-1 = R^-1 R^-T``: ``G = R^-1`` on the used rows.
    The used columns are independent (BIC keeps only those; backslash's basic
    solution solves on as many as the rank), so ``R`` is invertible. ``basis``, an
    orthonormal basis of the used columns in their order (BIC's), gives
    ``R = Q^T Phi_u`` without a second factorization.
    """
    factor = np.zeros((phi.shape[1], int(np.count_nonzero(used))))
    if factor.shape[1]:
        r = np.triu(basis.T @ phi[:, used]) if basis is not None else np.linalg.qr(phi[:, used], mode="r")
        # Column by column (trsm), not LAPACK's trtri: as printed, backslash's R can be near singular.
        factor[used] = solve_triangular(r, np.eye(r.shape[0]), check_finite=False)
    return factor


def _pseudo_inverse_factor(phi: np.ndarray, rcond: float) -> np.ndarray:
    """``G`` with ``G G^T = Phi^+ Phi^+T``, the covariance over ``s^2`` of lstsq's minimum-norm solution.

    ``Phi = U S V^T`` truncated where lstsq truncates (``rcond``): ``G = V_r S_r^-1``.
    """
    _, singular, vt = np.linalg.svd(phi, full_matrices=False)
    kept = singular > rcond * (singular[0] if singular.size else 0.0)
    return vt[kept].T / singular[kept]


def _residual_variance(fitted: np.ndarray, z: np.ndarray, rank: int) -> np.ndarray:
    """The noise variance per output from the residuals: ``RSS / (n - rank)``, the unbiased estimate.

    Zero degrees of freedom (as many coefficients as samples) leave no residual to
    estimate it from: then ``inf``, so that no band claims a certainty the data cannot give.
    """
    dof = z.shape[0] - rank
    rss = np.sum((z - fitted) ** 2, axis=0)
    return rss / dof if dof > 0 else np.full(z.shape[1], np.inf)


def _check_terms(terms) -> np.ndarray | None:
    """``terms`` as an (n_terms, d_q) array of exponents, each a non-constant monomial, none twice; None stays None."""
    if terms is None:
        return None
    try:
        array = np.asarray(terms)
    except ValueError:
        array = None
    if (array is None or array.ndim != 2 or array.size == 0 or array.dtype.kind not in "iu"
            and not (array.dtype.kind == "f" and np.all(array == np.round(array)))):
        raise ValidationError("terms", "expected a non-empty list of exponent lists of one length each, such as "
                              f"[[1, 0], [0, 1], [3, 0]] (best_params_['terms']), got {terms!r}")
    array = array.astype(int)
    if np.any(array < 0) or np.any(array.sum(axis=1) == 0):
        raise ValidationError("terms", "expected non-negative exponents and no constant term (every monomial must "
                              f"vanish at 0, so that W_hat(0) = 0), got {array.tolist()}")
    if len(np.unique(array, axis=0)) < len(array):
        raise ValidationError("terms", f"expected each monomial once, got {array.tolist()}")
    return array


def _dependent_terms_error(terms: np.ndarray, kept, field: str = "terms", lead: str = "") -> ValidationError:
    """The error for terms of which only those at ``kept`` are independent on the data, on ``field``."""
    dependent = [terms[j].tolist() for j in sorted(set(range(len(terms))) - set(np.asarray(kept).tolist()))]
    return ValidationError(
        field, f"{lead}{len(dependent)} of the {len(terms)} terms depend on the others on these data (they span "
        f"{len(terms) - len(dependent)} functions): {dependent[:5]}{' ...' if len(dependent) > 5 else ''}. A "
        "generator's orbit satisfies polynomial identities (on a circle the 20 monomials of degree 1 to 5 span only "
        "11 functions), so no window of samples gives such terms full rank; expected independent terms, such as a "
        "batch fit's best_params_['terms']")


def _window_terms(terms: np.ndarray, window: int) -> np.ndarray:
    """``terms``, which a moving window of ``window`` samples must outnumber (its residuals estimate the noise)."""
    if window <= len(terms):
        raise ValidationError("window", f"window={window} does not exceed the {len(terms)} terms it fits; expected "
                              f"at least {len(terms) + 1}, so that the residuals estimate the noise and the band")
    return terms


class PolynomialMoment(MovingWindow, MomentEstimator):
    """M1: ``W_hat(w) = Theta^T phi(q(w))`` with monomials ``phi`` of degree 1..``degree``.

    ``Theta`` minimizes ``sum_i ||z_i - Theta^T phi(q_i)||^2``. Inputs are scaled,
    never shifted (docs/design.md, "Scale, never shift").

    Generator orbits satisfy polynomial identities (a harmonic generator's orbit is
    an ellipse, so ``w1 (w1^2 + w2^2 - r^2) = 0`` on the data): monomials are
    dependent there, and plain least squares lets the noise through along those
    directions (on an LTI plant, degree 5 erred 50 times more than degree 1). So by
    default (``selection="bic"``) the monomials are orthonormalized on the data in
    order of degree, those dependent on lower ones are dropped, and the degree
    ``d <= degree`` is the one of least BIC ``n log(RSS_d / n) + k_d log n``, among the
    degrees whose monomials number at most the samples (a warning says when that
    lowers ``degree``);
    ``Theta`` is then the least-squares solution on the kept monomials up to ``d``
    (docs/design.md, "M1 on a generator's orbit").

    Parameters
    ----------
    degree : int
        Highest total degree, 5 in the paper.
    selection : {"bic", None}
        ``None``: least squares on every monomial up to ``degree``, solved by
        ``solver``.
    rcond : float
        With ``solver="lstsq"``: singular values of the feature matrix below
        ``rcond`` times the largest count as zero.
    solver : {"lstsq", "backslash"}
        With ``selection=None``: ``"lstsq"``, the minimum-norm solution on the
        monomials of the scaled inputs (the previous default); ``"backslash"``, the
        paper's M1 as printed, likely solved in MATLAB: the basic solution of
        MATLAB's backslash (``backslash``) on the monomials of the user's
        ``q(w)``, unscaled. On a generator orbit the monomials are dependent, and
        then the two differ.
    terms : list of list of int, optional
        The monomials to fit, each its exponents of ``q_1..q_dq`` (a batch fit's
        ``best_params_["terms"]``, say): least squares on them, with ``degree``,
        ``selection`` and ``solver`` unused. They must be independent on the data;
        a ValidationError names those that are not. A moving window without them
        keeps every monomial up to ``degree`` that is independent on its first full
        window (with ``selection=None``, every one).
    input_scale : array_like, shape (d_q,), optional
        Fixes ``input_scale_`` in place of the data's own, so that fits of
        different data (a moving window and a batch fit, say) share their scaled inputs.
    window : int, optional
        Enables ``partial_fit``: the on-line estimate of the latest ``window``
        samples (``estimators.window``; docs/design.md, "On-line estimation").
        ``fit`` does not use it, and the window does not use ``solver`` and
        ``rcond``: it solves by its own factor.
    period : float, optional
        The period, in the units of ``t``, at which ``partial_fit`` measures the
        estimate's change; default: the Dataset's ``generator.period()``.
    convergence_tol, convergence_periods : float, int
        ``converged_`` holds while the change per period has stayed below
        ``convergence_tol`` times what the noise alone gives (its significance,
        from the bands) for the last ``convergence_periods`` periods.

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
    rank_ : int or None
        The rank of the feature matrix the solver found (with ``selection="bic"``,
        the monomials kept); None where the model's file did not record it.
    noise_variance_ : ndarray, shape (d_y,)
        The noise variance per output, ``s^2 = RSS / (n - k)`` of the residuals
        with ``k`` coefficients fitted (``rank_``; the monomials used with BIC).
    covariance_factor_ : ndarray, shape (n_features, k)
        ``G`` with the coefficients' covariance ``s^2 G G^T`` (the least-squares
        ``(Phi^T Phi)^-1`` on the monomials used, or the minimum-norm solution's
        ``Phi^+ Phi^+T``): ``predict(omega, return_std=True)`` gives
        ``std(w)^2 = s^2 |phi(q(w))^T G|^2 + (phi(q(w))^T B)^2`` with ``B = bias_coef_``.
    bias_coef_ : ndarray, shape (n_features, d_y)
        With ``selection="bic"``: ``coef_`` minus the coefficients of the least-squares
        fit on every kept monomial up to the largest degree the data support, so
        that ``phi(q)^T bias_coef_`` estimates the bias of BIC's truncation at ``q``
        (zero where BIC chose that degree, and with ``selection=None``): the band
        counts it (docs/design.md, "Uncertainty bands").
    best_params_ : dict
        What the fit chose, in plain Python values (JSON-ready):
        ``{"degree": degree_, "terms": [...]}``, the terms being the exponent
        lists of the monomials used, e.g. ``[[1, 0], [0, 1], [3, 0]]``.
        Read-only, computed from the attributes above.
    history_ : ndarray, shape (n_periods, 4)
        After ``partial_fit``: once a period from the first estimate on, the
        time, the samples seen so far, the relative change of ``W_hat`` on fixed
        orbit points over the period, and its significance: that change over the
        one the noise alone gives (``window.ChangeMonitor``).
    converged_ : bool
        After ``partial_fit``: whether the last ``convergence_periods``
        significances in ``history_`` are all below ``convergence_tol``.

    Examples
    --------
    >>> import numpy as np
    >>> import momentmatch as mm
    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    >>> gen = mm.SignalGenerator(lambda w: S @ w, lambda w: w[:1], [1.0, 0.0])
    >>> plant = mm.NonlinearSystem(lambda x, u: -x - x**3 + u, lambda x, u: x, 1)
    >>> data = mm.collect_data(plant, gen, (20.0, 40.0), 200, noise_variance=1e-6, rng=0)
    >>> est = mm.PolynomialMoment().fit(data)
    >>> est.best_params_["degree"] >= 1
    True
    >>> truth = mm.simulate(plant, gen, np.linspace(40.0, 50.0, 200))
    >>> bool(mm.fit_index(truth.y, est.predict(truth.omega)) > 0.99)
    True
    >>> est.exponents_.shape[1], est.user_coef_.shape[1]      # monomials of q = (w_1, w_2); one output
    (2, 1)
    """

    _window_attributes = ("coef_", "rank_", "noise_variance_", "covariance_factor_", "bias_coef_")

    def __init__(self, degree: int = 5, selection: str | None = "bic", rcond: float = 1e-10, solver: str = "lstsq",
                 terms=None, *, input_scale=None, window=None, period=None, convergence_tol=CONVERGENCE_TOL,
                 convergence_periods=CONVERGENCE_PERIODS):
        self.degree = degree
        self.selection = selection
        self.rcond = rcond
        self.solver = solver
        self.terms = terms
        self.input_scale = input_scale
        self.window = window
        self.period = period
        self.convergence_tol = convergence_tol
        self.convergence_periods = convergence_periods

    def _validated(self) -> dict:
        if self.selection not in SELECTIONS:
            raise ValidationError("selection", f"expected 'bic' or None, got {self.selection!r}")
        if not isinstance(self.solver, str) or self.solver not in SOLVERS:
            raise ValidationError("solver", f"expected 'lstsq' or 'backslash', got {self.solver!r}")
        if self.solver == "backslash" and self.selection is not None:
            raise ValidationError("solver", "'backslash' solves for every monomial, so it needs selection=None, "
                                  f"got selection={self.selection!r}")
        return {"degree": positive_int("degree", self.degree), "selection": self.selection,
                "rcond": nonnegative_float("rcond", self.rcond), "solver": self.solver,
                "terms": _check_terms(self.terms), "window": checked_window(self.window),
                "period": checked_period(self.period), "convergence_tol": checked_tolerance(self.convergence_tol),
                "convergence_periods": positive_int("convergence_periods", self.convergence_periods)}

    def _min_samples(self, d_q: int, params: dict) -> tuple[int, str]:
        if params["terms"] is not None:
            return len(params["terms"]), f"terms= ({len(params['terms'])} monomials)"
        # With BIC the data need only support degree 1; _fit lowers the cap to what they support.
        degree = params["degree"] if params["selection"] is None else 1
        terms = len(monomial_exponents(d_q, degree))
        return terms, f"degree={degree} ({terms} monomials of d_q = {d_q})"

    def _fit(self, q: np.ndarray, z: np.ndarray, params: dict) -> None:
        if params["terms"] is not None:
            self._fit_terms(q, z, params["terms"])
            return
        degree = params["degree"]
        if params["selection"] is not None:
            degree = supported_degree(q.shape[0], q.shape[1], degree)
            if degree < params["degree"]:
                terms = len(monomial_exponents(q.shape[1], params["degree"]))
                warn(f"PolynomialMoment: {q.shape[0]} samples support degree {degree} at most (degree "
                     f"{params['degree']} has {terms} monomials of d_q = {q.shape[1]}); BIC chose among degrees "
                     f"1 to {degree}", MomentMatchWarning)
        self.exponents_ = monomial_exponents(q.shape[1], degree)
        phi = polynomial_features(q, self.exponents_)
        self.coef_ = np.zeros((phi.shape[1], z.shape[1]))
        if params["selection"] is None:
            self.degree_ = params["degree"]
            if params["solver"] == "backslash":
                # On the monomials of the unscaled q, as printed; coef_ is for those of the scaled q.
                monomial_scales = np.prod(self.input_scale_[None, :] ** self.exponents_, axis=1)
                raw, self.rank_, solved = backslash(polynomial_features(q * self.input_scale_, self.exponents_), z,
                                                    return_columns=True)
                self.coef_[:] = raw * monomial_scales[:, None]
                self.used_ = np.any(raw != 0, axis=1)
                # The basic solution is least squares on the columns it solves for: their own covariance.
                self.covariance_factor_ = _inverse_r_factor(phi, np.isin(np.arange(phi.shape[1]), solved))
            else:
                self.coef_[:], _, self.rank_, _ = np.linalg.lstsq(phi, z, rcond=params["rcond"])
                self.rank_, self.used_ = int(self.rank_), np.ones(phi.shape[1], bool)
                self.covariance_factor_ = _pseudo_inverse_factor(phi, params["rcond"])
            self.noise_variance_ = _residual_variance(phi @ self.coef_, z, self.rank_)
            self.bias_coef_ = np.zeros_like(self.coef_)  # no degree was chosen: no selection's bias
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
        self.rank_ = len(kept)
        self.used_ = np.zeros(phi.shape[1], bool)
        self.used_[used] = True
        self.coef_[used], *_ = np.linalg.lstsq(phi[:, used], z, rcond=None)
        self.covariance_factor_ = _inverse_r_factor(phi, self.used_, basis[:, :len(used)])
        self.noise_variance_ = _residual_variance(phi @ self.coef_, z, len(used))
        # BIC's truncation bias, against the largest candidate (every kept monomial): zero where BIC chose it.
        largest = np.zeros_like(self.coef_)
        if len(used) < len(kept):
            largest[kept], *_ = np.linalg.lstsq(phi[:, kept], z, rcond=None)
            self.bias_coef_ = self.coef_ - largest
        else:
            self.bias_coef_ = largest

    def _predict(self, q: np.ndarray) -> np.ndarray:
        return polynomial_features(q, self.exponents_) @ self.coef_

    def _fit_terms(self, q: np.ndarray, z: np.ndarray, terms: np.ndarray) -> None:
        """Least squares on the given monomials, which must be independent on the data."""
        if terms.shape[1] != q.shape[1]:
            raise ValidationError("terms", f"each term has {terms.shape[1]} exponents, but the data's q(w) has "
                                  f"d_q = {q.shape[1]} columns; expected {q.shape[1]} exponents a term")
        self.exponents_ = terms
        phi = polynomial_features(q, terms)
        kept, _ = graded_independent(phi)
        if kept.size < len(terms):
            raise _dependent_terms_error(terms, kept)
        self.coef_, *_ = np.linalg.lstsq(phi, z, rcond=None)
        self.degree_ = int(terms.sum(axis=1).max())
        self.rank_, self.used_ = len(terms), np.ones(len(terms), bool)
        self.covariance_factor_ = _inverse_r_factor(phi, self.used_)
        self.noise_variance_ = _residual_variance(phi @ self.coef_, z, len(terms))
        self.bias_coef_ = np.zeros_like(self.coef_)  # no degree was chosen: no selection's bias

    def _std_attributes(self) -> tuple[str, ...]:
        return ("noise_variance_", "covariance_factor_", "bias_coef_")

    def _window_fixed_choices(self, params: dict, d_q: int) -> dict | None:
        fixed = self._fixed_input_scale(d_q)
        if params["terms"] is None or fixed is None:
            return None
        if params["terms"].shape[1] != d_q:
            raise ValidationError("terms", f"each term has {params['terms'].shape[1]} exponents, but the samples' "
                                  f"q(w) has d_q = {d_q} columns; expected {d_q} exponents a term")
        return {"terms": _window_terms(params["terms"], params["window"]), "input_scale": fixed}

    def _window_batch_choices(self, batch: "PolynomialMoment", q: np.ndarray) -> dict:
        """Every monomial up to ``degree`` that is independent on the first full window (BIC's candidates).

        Not BIC's choice: a stream that starts in a transient would fix the degree
        that the transient supports, too low for the steady state (docs/design.md,
        "On-line estimation", measured it on S2). Independence is the orbit's, which
        the transient does not change. With ``selection=None`` every monomial, whose independence
        the window's factor checks.
        """
        if batch.terms is not None or batch.selection is None:  # the terms given, or every monomial
            return {"terms": _window_terms(batch.exponents_, q.shape[0]), "input_scale": batch.input_scale_}
        exponents = monomial_exponents(q.shape[1], supported_degree(q.shape[0] - 1, q.shape[1], batch.degree))
        kept, _ = graded_independent(polynomial_features(q, exponents))
        return {"terms": _window_terms(exponents[kept], q.shape[0]), "input_scale": batch.input_scale_}

    def _window_min_samples(self, choices: dict) -> int:
        return len(choices["terms"])

    def _window_factor(self, q: np.ndarray, z: np.ndarray, choices: dict) -> SlidingQR:
        terms = choices["terms"]
        self.exponents_, self.used_ = terms, np.ones(len(terms), bool)
        self.degree_ = int(terms.sum(axis=1).max())
        factor = SlidingQR(len(terms) + z.shape[1])
        factor.append(np.hstack([polynomial_features(q, terms), z]))
        return factor

    def _window_update(self, stream, count: int) -> None:
        q = stream.q[-count:] / stream.choices["input_scale"]
        stream.factor.append(np.hstack([polynomial_features(q, self.exponents_), stream.z[-count:]]))
        stream.factor.remove_oldest(stream.factor.n_rows - stream.n_samples)

    def _window_estimate(self, stream, final: bool) -> bool:
        """Least squares on the terms from the window's ``R`` of ``[Phi Z]`` (``_fit_terms`` on the same samples)."""
        k = len(self.exponents_)
        r = stream.factor.factor()  # upper triangular: merge_triangular leaves the zeros below
        upper = r[:k, :k]
        # |R_jj| over the column's norm: the relative residual of monomial j on the earlier ones, graded_independent's test.
        kept = np.abs(np.diag(upper)) > DEPENDENCE_TOL * np.linalg.norm(upper, axis=0)
        if not np.all(kept):
            if final:
                if self.terms is not None:
                    raise _dependent_terms_error(self.exponents_, np.flatnonzero(kept))
                # Every monomial up to degree, as selection=None asks: that is the setting to change.
                raise _dependent_terms_error(self.exponents_, np.flatnonzero(kept), "selection",
                                             f"selection=None keeps every monomial up to degree={self.degree}, and "
                                             "selection='bic' (the default) keeps the independent ones: ")
            return False
        # LAPACK directly: scipy's checking wrappers cost more than these k x k solves.
        self.coef_, _ = lapack.dtrtrs(upper, r[:k, k:])
        self.covariance_factor_, _ = lapack.dtrtri(upper)
        dof = stream.n_samples - k
        rss = np.sum(r[k:, k:] ** 2, axis=0)
        self.noise_variance_ = rss / dof if dof > 0 else np.full(rss.size, np.inf)
        self.rank_ = k
        self.bias_coef_ = np.zeros_like(self.coef_)  # no degree was chosen: no selection's bias
        return True

    def _predict_std(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        phi = polynomial_features(q, self.exponents_)
        # var(x) = s^2 phi(x)^T G G^T phi(x), G G^T the coefficients' covariance over s^2.
        leverage = np.sum((phi @ self.covariance_factor_) ** 2, axis=1)[:, None]
        # Where every used monomial vanishes (the origin) the std is 0, even at an unknown (inf) noise.
        variance = np.zeros((phi.shape[0], self.noise_variance_.size))
        np.multiply(leverage, self.noise_variance_[None, :], out=variance, where=leverage != 0)  # NaN stays NaN
        return phi @ self.coef_, np.sqrt(variance + (phi @ self.bias_coef_) ** 2)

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
