"""GLIS-r: surrogate-based global optimization (Previtali 2024, Ch 5), reconstructed.

No public code of GLIS-r exists; docs/design.md ("GLIS-r") gives the reconstruction
and its two additions beyond the source. Bemporad's GLIS is
the ancestor (radial-basis surrogate plus inverse-distance exploration); GLIS-r
adds the min-max rescaling of both terms and the cycle of exploitation weights.

- The search box is mapped to [-1, 1]^n (log-scaled coordinates where asked).
- Initial design: a Latin hypercube (``scipy.stats.qmc``).
- Surrogate: inverse-quadratic RBF interpolant ``phi(r) = 1 / (1 + (e r)^2)``,
  its shape ``e`` recalibrated at every iteration by leave-one-out
  cross-validation in Rippa's closed form (``e_i = c_i / (A^-1)_ii``). It
  interpolates ``plog(f) = sign(f) log(1 + |f|)`` (Regis & Shoemaker 2013):
  without it, the few huge values of a function such as Branin's squash the
  min-max rescaled surrogate to ~0 everywhere that matters, exploration wins
  every trade-off, and Branin is not solved within 40 evaluations (0/10 seeds,
  against 7/10 with it).
- Exploration: the IDW distance ``z(x) = (2/pi) atan(1 / sum_i 1/|x - x_i|^2)``.
- Acquisition: ``a(x) = delta_k fbar(x) - (1 - delta_k) zbar(x)``, both terms
  min-max rescaled to [0, 1] over a reference set of points, ``delta_k`` cycling
  through (0.95, 0.7, 0.35, 0); minimized globally by differential evolution
  (``evolution.differential_evolution``, one vectorized call per generation).
"""

from __future__ import annotations

import math
from typing import Optional, Sequence

import numpy as np
from scipy.spatial.distance import cdist

from .._checks import as_float_array
from ..errors import ValidationError
from .box import SearchBox, check_budget, latin_hypercube
from .evolution import differential_evolution

DELTA_CYCLE = (0.95, 0.7, 0.35, 0.0)

#: Shape parameters tried by Rippa's leave-one-out selection (box scaled to [-1, 1]).
_SHAPE_GRID = np.logspace(-1.0, 1.5, 26)

#: Size of the random reference set over which fbar and zbar are min-max rescaled.
_REFERENCE_POINTS = 2000


def plog(f: np.ndarray) -> np.ndarray:
    """Signed log transform ``sign(f) log(1 + |f|)``, monotone and defined for any sign."""
    return np.sign(f) * np.log1p(np.abs(f))


def _inverse_quadratic(squared_dist: np.ndarray, shape: float) -> np.ndarray:
    """``phi(r) = 1 / (1 + (e r)^2)`` from ``r^2``: the basis needs no square root."""
    return 1.0 / (1.0 + shape**2 * squared_dist)


def idw_distance(x: np.ndarray, samples: np.ndarray) -> np.ndarray:
    """Exploration term ``z(x) = (2/pi) atan(1 / sum_i |x - x_i|^-2)``; 0 at the samples."""
    # cdist sums the squared differences over the dimensions in order, as the
    # broadcast form would, to the same bits, in less time on GLIS-r's small shapes;
    # differential evolution calls this about a hundred times an acquisition.
    return _idw_from_squared(cdist(x, samples, "sqeuclidean"))


def _idw_from_squared(squared_dist: np.ndarray) -> np.ndarray:
    """:func:`idw_distance` from the squared distances of the points (rows) to the samples (columns)."""
    with np.errstate(divide="ignore"):
        inv = np.sum(1.0 / squared_dist, axis=1)
    return np.where(np.isfinite(inv), (2.0 / math.pi) * np.arctan(1.0 / inv), 0.0)


class RBFSurrogate:
    """Inverse-quadratic RBF interpolant of ``f`` at ``x``, its shape chosen by Rippa's LOOCV."""

    def __init__(self, x: np.ndarray, f: np.ndarray):
        self.x = x
        self.offset, self.spread = float(np.mean(f)), float(np.std(f)) or 1.0
        target = (f - self.offset) / self.spread
        squared_dist = cdist(x, x, "sqeuclidean")
        best = (math.inf, None, None)
        for shape in _SHAPE_GRID:
            gram = _inverse_quadratic(squared_dist, shape) + 1e-10 * np.eye(len(x))
            try:
                inv = np.linalg.inv(gram)
            except np.linalg.LinAlgError:
                continue
            coef = inv @ target
            loo = np.sum((coef / np.diag(inv)) ** 2)
            if np.isfinite(loo) and loo < best[0]:
                best = (loo, shape, coef)
        if best[1] is None:  # pragma: no cover - every shape singular
            raise ValidationError("GLIS-r: the surrogate could not be fitted (coincident samples?)")
        _, self.shape, self.coef = best

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return self.from_squared_distances(cdist(x, self.x, "sqeuclidean"))

    def from_squared_distances(self, squared_dist: np.ndarray) -> np.ndarray:
        """The interpolant at points given by their squared distances (rows) to the samples ``x`` (columns)."""
        return self.offset + self.spread * (_inverse_quadratic(squared_dist, self.shape) @ self.coef)


class GLISr:
    """Ask/tell GLIS-r minimizer over a box.

    Parameters
    ----------
    lower, upper : array_like, shape (n,)
        Bounds of the search box.
    log_scale : sequence of bool, optional
        Dimensions searched on a log scale (their bounds must be positive).
    budget : int
        Total number of function evaluations.
    n_initial : int
        Evaluations of the initial Latin hypercube design, ``< budget``.
    seed : int
        Seed of the design, the reference sets and the acquisition search.

    Examples
    --------
    >>> opt = GLISr([0.0, 0.0], [1.0, 1.0], budget=12, n_initial=6, seed=0)
    >>> while not opt.done:
    ...     x = opt.ask()
    ...     opt.tell(x, np.sum((x - 0.3) ** 2, axis=1))
    >>> opt.best_x.shape
    (2,)
    """

    def __init__(self, lower, upper, log_scale: Optional[Sequence[bool]] = None, budget: int = 100,
                 n_initial: int = 50, seed: int = 0, delta_cycle: Sequence[float] = DELTA_CYCLE):
        self.box = SearchBox(lower, upper, log_scale)
        self.budget, self.n_initial = check_budget(budget, n_initial)
        cycle = as_float_array("delta_cycle", delta_cycle, 1)
        if cycle.size == 0:
            raise ValidationError("delta_cycle", "expected at least one exploration weight, got none")
        self.delta_cycle = tuple(float(d) for d in cycle)
        self._rng = np.random.default_rng(seed)
        self._design = list(latin_hypercube(self.box.dimension, self.n_initial, self._rng))
        self._x: list[np.ndarray] = []  # told points, unit box
        self._f: list[float] = []
        self._pending: list[np.ndarray] = []
        self._iteration = 0

    # --- coordinates --------------------------------------------------------------
    def to_unit(self, x: np.ndarray) -> np.ndarray:
        return self.box.to_unit(x)

    def from_unit(self, u: np.ndarray) -> np.ndarray:
        return self.box.from_unit(u)

    # --- state ----------------------------------------------------------------------
    @property
    def n_evaluated(self) -> int:
        return len(self._f)

    @property
    def done(self) -> bool:
        return len(self._f) + len(self._pending) >= self.budget

    @property
    def X(self) -> np.ndarray:
        """Evaluated points, original units, shape (k, n)."""
        return self.from_unit(np.array(self._x)) if self._x else np.empty((0, self.box.dimension))

    @property
    def F(self) -> np.ndarray:
        return np.array(self._f)

    @property
    def best_x(self) -> np.ndarray:
        return self.X[int(np.argmin(self._f))]

    @property
    def best_f(self) -> float:
        return float(np.min(self._f))

    # --- ask / tell -----------------------------------------------------------------
    def ask(self, n: Optional[int] = None) -> np.ndarray:
        """Next points to evaluate, shape ``(k, n_dims)`` in original units.

        During the initial design it returns the remaining design points (at most
        ``n``); afterwards ``n`` (default 1) points from successive acquisitions,
        each later one pushed away from the earlier ones by the exploration term.
        """
        left = self.budget - len(self._f) - len(self._pending)
        if left <= 0:
            raise ValidationError(f"GLIS-r: the budget of {self.budget} evaluations is spent")
        if self._design:
            k = min(len(self._design), left, n or len(self._design))
            points = [self._design.pop(0) for _ in range(k)]
        else:
            if not self._f:
                raise ValidationError("GLIS-r: tell the initial design's values before asking for more")
            k = min(n or 1, left)
            points = []
            surrogate = RBFSurrogate(np.array(self._x), plog(np.array(self._f)))
            for _ in range(k):
                points.append(self._acquire(surrogate, points))
        self._pending.extend(points)
        return self.from_unit(np.array(points))

    def tell(self, x, f) -> None:
        """Report the values ``f`` (k,) at the asked points ``x`` (k, n).

        Non-finite values (a failed evaluation) are stored as the worst value seen,
        so that the surrogate stays finite and the point is avoided.
        """
        x = np.atleast_2d(np.asarray(x, float))
        f = np.atleast_1d(np.asarray(f, float))
        if len(x) != len(f):
            raise ValidationError(f"tell: got {len(x)} points but {len(f)} values")
        for xi, fi in zip(self.to_unit(x), f):
            match = next((j for j, p in enumerate(self._pending) if np.allclose(p, xi, atol=1e-9)), None)
            if match is None:
                raise ValidationError(f"tell: point {self.from_unit(xi)} was not asked for")
            self._x.append(self._pending.pop(match))
            self._f.append(float(fi))
        finite = [v for v in self._f if math.isfinite(v)]
        worst = max(finite) if finite else 0.0
        self._f = [v if math.isfinite(v) else worst for v in self._f]

    def _acquire(self, surrogate: RBFSurrogate, chosen: list[np.ndarray]) -> np.ndarray:
        """Minimize the acquisition; a point that repeats an explored one is replaced by
        the acquisition of the next, more exploring, delta (the cycle ends at 0)."""
        explored = np.array(self._x + self._pending + chosen)
        too_close = 1e-6 * math.sqrt(explored.shape[1])
        for _ in range(len(self.delta_cycle)):
            delta = self.delta_cycle[self._iteration % len(self.delta_cycle)]
            self._iteration += 1
            candidate = self._minimize_acquisition(surrogate, explored, delta)
            if np.min(np.linalg.norm(explored - candidate, axis=1)) > too_close:
                break
        return candidate

    def _minimize_acquisition(self, surrogate: RBFSurrogate, explored: np.ndarray, delta: float) -> np.ndarray:
        n = explored.shape[1]
        reference = np.vstack((self._rng.uniform(-1.0, 1.0, (_REFERENCE_POINTS, n)), explored))
        f_ref, z_ref = surrogate(reference), idw_distance(reference, explored)
        f_lo, f_span = f_ref.min(), max(np.ptp(f_ref), 1e-12)
        z_span = max(z_ref.max(), 1e-12)

        # The surrogate's samples are the first rows of `explored` (see _acquire), so one
        # cdist a generation serves both terms; per pair it gives the bits of a cdist of its own.
        n_samples = len(surrogate.x)
        assert np.array_equal(explored[:n_samples], surrogate.x)

        def acquisition(pts: np.ndarray) -> np.ndarray:
            squared_dist = cdist(pts, explored, "sqeuclidean")
            fbar = (surrogate.from_squared_distances(squared_dist[:, :n_samples]) - f_lo) / f_span
            return delta * fbar - (1.0 - delta) * _idw_from_squared(squared_dist) / z_span

        rng = np.random.default_rng(int(self._rng.integers(2**31)))
        return differential_evolution(acquisition, n, rng, popsize=20, maxiter=150, tol=1e-8)
