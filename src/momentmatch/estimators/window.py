"""On-line moment estimation: ``partial_fit`` over a moving window (Scarciotti & Astolfi 2017).

At each sample time ``t_k`` the estimate is the batch fit of the last ``window``
samples, the reduced model a family indexed by ``k``. The window is updated, never
refitted:

- M1 keeps the triangular factor ``R`` of the window's rows ``[phi(q_i)^T, z_i^T]``
  in two stacks (:class:`SlidingQR`), so that no row is ever subtracted;
- M2 keeps the Cholesky factor of the window's ``K + w gamma I``
  (:class:`SlidingCholesky`): the oldest sample leaves by an orthogonal
  re-triangularization, the newest enters as a bordered column.

Both are at most one window's worth of updates away from a factor of the raw rows,
so that rounding cannot accumulate (docs/design.md, "On-line estimation").

Samples are buffered and enter the factor in blocks of :data:`BLOCK`, or sooner when
the estimate is read (``predict``, a learned attribute, ``save``, a convergence
check): the estimate is always the one of the samples given so far.

:class:`ChangeMonitor` follows the estimate's relative change per generator period
on a fixed set of orbit points (``history_``), and says when it has converged
(``converged_``).
"""

from __future__ import annotations

import functools
import inspect
import math
import types
import warnings
from typing import Any, Callable, Optional

import numpy as np
from scipy.linalg import cho_solve, cholesky, lapack, solve_triangular
from threadpoolctl import ThreadpoolController

from .._checks import is_real_number, positive_int
from ..data import Dataset, checked_moment_input
from ..errors import MomentMatchWarning, SteadyStateWarning, ValidationError, not_fitted_error, warn
from .base import dense_float_array
from .coverage import data_region

#: Samples buffered before they enter the window's factor (a read of the estimate flushes sooner):
#: M2's removal of the oldest samples costs one LAPACK call per block, far less per sample in a
#: block than one by one (docs/performance.md, "On-line estimation").
BLOCK = 32

#: The orbit points on which the change per period is measured: the first estimate's window
#: states, thinned to at most this many.
MAX_CHANGE_POINTS = 256

#: Default ``convergence_tol``: the significance of the change per period (its size over the size that
#: the noise alone gives, from the bands) below which a period counts as converged; docs/design.md,
#: "On-line estimation", chose it from measurement.
CONVERGENCE_TOL = 2.0

#: Default ``convergence_periods``: how many periods in a row the significance must stay below the tolerance.
CONVERGENCE_PERIODS = 3

#: The columns of ``history_``.
HISTORY_COLUMNS = ("t", "samples", "change", "significance")


@functools.lru_cache(maxsize=1)
def _controller() -> ThreadpoolController:
    return ThreadpoolController()


def one_blas_thread():
    """A context with one BLAS thread, for the window's block updates: with two, their small LAPACK calls
    were at times a hundred times slower, as idle threads woke. Entering it costs more than a read of
    the estimate, so a block of samples shares it and a read does without."""
    return _controller().limit(limits=1, user_api="blas")


def merge_triangular(top: np.ndarray, rows: np.ndarray, triangular_rows: bool = False) -> np.ndarray:
    """``R`` of ``[top; rows]`` for an upper triangular ``top`` (m x m): an orthogonal re-triangularization.

    LAPACK's ``dtpqrt`` (Householder, backward stable), which uses the triangle of
    ``top``, and of ``rows`` when ``triangular_rows`` (an m x m upper triangle); R's
    diagonal may be negative. ``top`` is overwritten when it is Fortran-ordered;
    ``rows`` never is (LAPACK leaves its reflectors there, in a copy).
    """
    if rows.shape[0] == 0:
        return top
    a = np.asfortranarray(top)
    b = np.array(rows, order="F")
    m = a.shape[0]
    lower = min(b.shape[0], m) if triangular_rows else 0
    # The block of columns, measured best at 8 for M1's few columns and at 32 for M2's w: a block
    # of 1 is much slower there, its row-wise access strided (docs/performance.md).
    block = min(8, m) if m < 256 else 32
    a, _, _, info = lapack.dtpqrt(lower, block, a, b, overwrite_a=1, overwrite_b=1)
    if info != 0:  # pragma: no cover - only for invalid arguments, which the callers rule out
        raise RuntimeError(f"LAPACK dtpqrt failed with info={info}")
    return a


class SlidingQR:
    """The triangular factor ``R`` of a window's rows under appends and removals of the oldest.

    Two stacks: the newer rows' ``R`` (the back) absorbs each block of new rows;
    the older rows (the front) hold ``R`` of their suffixes from each block of
    :data:`BLOCK` rows on, computed once when the back's rows move to the front.
    The window's ``R`` merges the front's current suffix, its rows up to the next
    block, and the back's ``R``. Every factor is an orthogonal re-triangularization
    of the very rows it covers, and rows leave by dropping a factor, never by a
    downdate, which loses accuracy (a hyperbolic rotation can amplify rounding
    without bound); each row enters at most two factors between reads. Written out
    because no maintained library keeps a sliding window's QR.
    """

    def __init__(self, n_columns: int):
        self.m = n_columns
        self._back = np.zeros((n_columns, n_columns), order="F")
        self._back_rows: list[np.ndarray] = []
        self._front_rows = np.zeros((0, n_columns))
        self._suffix = np.zeros((n_columns, n_columns, 1), order="F")  # [:, :, j]: R of front rows j*BLOCK..
        self._top = 0
        self.n_rows = 0

    def append(self, rows: np.ndarray) -> None:
        """Add rows (p x m) as the newest."""
        self._back = merge_triangular(self._back, rows)
        self._back_rows.append(rows)
        self.n_rows += rows.shape[0]

    def remove_oldest(self, count: int) -> None:
        """Drop the ``count`` oldest rows."""
        while count > 0:
            left = self._front_rows.shape[0] - self._top
            if left == 0:
                self._move_back_to_front()
                left = self._front_rows.shape[0]
            step = min(count, left)
            self._top += step
            self.n_rows -= step
            count -= step

    def _move_back_to_front(self) -> None:
        if not self._back_rows:
            raise ValueError("no rows left to remove")
        rows = np.concatenate(self._back_rows)
        blocks = -(-rows.shape[0] // BLOCK)
        suffix = np.zeros((self.m, self.m, blocks + 1), order="F")
        for j in range(blocks - 1, -1, -1):
            suffix[:, :, j] = merge_triangular(suffix[:, :, j + 1].copy(order="F"), rows[j * BLOCK:(j + 1) * BLOCK])
        self._front_rows, self._suffix, self._top = rows, suffix, 0
        self._back = np.zeros((self.m, self.m), order="F")
        self._back_rows = []

    def factor(self) -> np.ndarray:
        """``R`` (m x m, upper triangular) of the window's rows: ``R^T R = A^T A`` for the rows ``A``."""
        if self._top == self._front_rows.shape[0]:
            return self._back.copy(order="F")
        block = -(-self._top // BLOCK)
        rows = self._front_rows[self._top:block * BLOCK]
        if self._back_rows:  # one call: the front's rows up to its next suffix, and the back's R, as rows
            rows = np.concatenate([rows, self._back])
        return merge_triangular(self._suffix[:, :, block].copy(order="F"), rows)


class Recent:
    """The latest ``keep`` rows of a stream, appended in place into a buffer of twice that (amortized O(1) a row).

    Its extent is one tuple, ``(start, end, total)``, replaced by one assignment
    after the rows are written: a Ctrl-C between any two statements leaves the rows
    either in or out, never half in.
    """

    def __init__(self, keep: int, width: int):
        self.keep = keep
        self._buffer = np.empty((2 * keep, width))
        self.extent = (0, 0, 0)  # the rows buffer[start:end]; total, the rows ever appended

    def append(self, rows: np.ndarray) -> None:
        start, end, total = self.extent
        count = rows.shape[0]
        if count >= self.keep:
            self._buffer[:self.keep] = rows[-self.keep:]
            self.extent = (0, self.keep, total + count)
            return
        if end + count > self._buffer.shape[0]:  # move the rows kept to the front: into the free half
            kept = min(end - start, self.keep - count)
            moved = self._buffer[end - kept:end].copy()
            self.extent = (0, 0, total)  # nothing, for a moment, rather than rows half moved
            self._buffer[:kept] = moved
            start, end = 0, kept
        self._buffer[end:end + count] = rows
        self.extent = (max(start, end + count - self.keep), end + count, total + count)

    @property
    def rows(self) -> np.ndarray:
        """The rows, oldest first (a view: valid until the next ``append``)."""
        start, end, _ = self.extent
        return self._buffer[start:end]

    @property
    def total(self) -> int:
        return self.extent[2]


class SlidingCholesky:
    """The upper Cholesky factor ``R`` of ``k(Q, Q) + lam I`` over a window's inputs ``Q``, in time order.

    Removing the ``b`` oldest inputs leaves ``R22^T R22 + R12^T R12`` for the rest,
    whose factor is the ``R`` of ``[R22; R12]``: an orthogonal re-triangularization
    (:func:`merge_triangular`), which unlike a downdate is backward stable. New
    inputs border it: ``R^T X = k(Q, Q_new)`` and ``S^T S = k(Q_new, Q_new) + lam I -
    X^T X``. After a window's worth of removals the factor is computed afresh from
    ``Q``, which bounds the rounding that updates accumulate. Written out because no
    maintained library updates a Cholesky factor (LINPACK's ``dchud``/``dchdd`` are
    not in LAPACK).
    """

    def __init__(self, kernel: Callable[[np.ndarray, np.ndarray], np.ndarray], lam: float, refresh_after: int):
        self.kernel, self.lam, self.refresh_after = kernel, lam, refresh_after
        self.inputs = np.zeros((0, 0))
        self.factor = np.zeros((0, 0), order="F")
        self._removed = 0

    def reset(self, inputs: np.ndarray) -> None:
        """The factor of ``inputs`` computed afresh."""
        gram = self.kernel(inputs, inputs)
        gram[np.diag_indices(inputs.shape[0])] += self.lam
        try:
            self.factor = np.asfortranarray(cholesky(gram, lower=False, check_finite=False))
        except np.linalg.LinAlgError as exc:  # as the batch fit says it (kernel._solve_regularized)
            raise ValidationError("window", f"KernelMoment could not factor the window's {inputs.shape[0]} samples: "
                                  f"its regularized kernel matrix is not positive definite in floating point "
                                  f"({exc}); pass larger gammas=") from None
        self.inputs, self._removed = inputs, 0

    def update(self, new_inputs: np.ndarray, remove: int) -> None:
        """Remove the ``remove`` oldest inputs, then add ``new_inputs`` as the newest."""
        kept = self.inputs.shape[0] - remove
        if kept <= 0 or self._removed + remove >= self.refresh_after:
            self.reset(np.concatenate([self.inputs[remove:], new_inputs]))
            return
        factor = self.factor
        if remove:
            factor = merge_triangular(np.asfortranarray(factor[remove:, remove:]),
                                      np.asfortranarray(factor[:remove, remove:]))
        old = self.inputs[remove:]
        cross = solve_triangular(factor, self.kernel(old, new_inputs), trans="T", check_finite=False)
        corner = self.kernel(new_inputs, new_inputs) - cross.T @ cross
        corner[np.diag_indices(new_inputs.shape[0])] += self.lam
        try:
            border = cholesky(corner, lower=False, check_finite=False)
        except np.linalg.LinAlgError:  # rounding at a tiny lam: start again from the inputs
            self.reset(np.concatenate([old, new_inputs]))
            return
        grown = np.zeros((kept + new_inputs.shape[0],) * 2, order="F")
        grown[:kept, :kept] = factor
        grown[:kept, kept:] = cross
        grown[kept:, kept:] = border
        self.factor, self.inputs = grown, np.concatenate([old, new_inputs])
        self._removed += remove

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """``(k(Q, Q) + lam I)^-1 rhs``."""
        return cho_solve((self.factor, False), rhs, check_finite=False)


class ChangeMonitor:
    """The estimate's change per period on fixed orbit points, its significance, and whether it has converged.

    At the first estimate the window's states (thinned to :data:`MAX_CHANGE_POINTS`)
    become the points; then, once a period, it records the relative change
    ``|W_k - W_{k-1}|_F / |W_k|_F`` over them, and its significance: the RMS over the
    points of ``|W_k - W_{k-1}| / sqrt(std_k^2 + std_{k-1}^2)``, the change in units
    of what the noise alone would give, from the two estimates' bands (about 1 or
    less at a steady state, where the windows overlap; large while a transient
    leaves the data). ``converged`` holds while the last ``periods``
    significances are all below ``tol``; NaN, where a band is unknown, never is.
    """

    def __init__(self, period: float, tol: float, periods: int):
        self.period, self.tol, self.periods = period, tol, periods
        self.points: Optional[np.ndarray] = None
        self.values: Optional[tuple[np.ndarray, np.ndarray]] = None
        self.next_check = np.inf
        self.rows: list[tuple[float, int, float, float]] = []

    def start(self, points: np.ndarray, values: tuple[np.ndarray, np.ndarray], t: float) -> None:
        self.points, self.values, self.next_check = points, values, t + self.period

    def record(self, values: tuple[np.ndarray, np.ndarray], t: float, samples: int) -> None:
        (mean, std), (before, std_before) = values, self.values
        step = mean - before
        size = np.linalg.norm(mean)
        change = float(np.linalg.norm(step) / size) if size > 0 else float("inf")
        noise = std**2 + std_before**2
        judged = noise > 0  # not at the origin, where W_hat and its std vanish
        significance = (float(np.sqrt(np.mean(step[judged] ** 2 / noise[judged])))
                        if np.any(judged) and np.all(np.isfinite(noise)) else float("nan"))
        self.rows.append((t, samples, change, significance))
        self.values = values
        if self.next_check + self.period == self.next_check:
            raise ValidationError("period", f"{self.period:g} is below the resolution of the sample times "
                                  f"(t = {t:g}); expected a period longer than that")
        # The next period's end after t, in one step: a gap of many periods costs no loop.
        self.next_check += (np.floor((t - self.next_check) / self.period) + 1) * self.period

    @property
    def history(self) -> np.ndarray:
        return np.array(self.rows, dtype=float).reshape(-1, len(HISTORY_COLUMNS))

    @property
    def converged(self) -> bool:
        recent = [row[3] for row in self.rows[-self.periods:]]
        return len(recent) == self.periods and all(value < self.tol for value in recent)


def checked_window(value) -> Optional[int]:
    """``window``: None or an int of at least 2."""
    return None if value is None else positive_int("window", value, minimum=2)


def checked_period(value) -> Optional[float]:
    """``period``: None or a positive number, in the units of ``t``."""
    if value is None:
        return None
    if not is_real_number(value) or not np.isfinite(value) or value <= 0:
        raise ValidationError("period", f"expected None or a positive number of the units of t, got {value!r}")
    return float(value)


def checked_tolerance(value) -> float:
    """``convergence_tol``: a positive number (a significance: 1 is the noise's own size)."""
    if not is_real_number(value) or not np.isfinite(value) or value <= 0:
        raise ValidationError("convergence_tol", f"expected a positive number, the significance below which a "
                              f"period's change counts as noise (1 is the noise's size), got {value!r}")
    return float(value)


def _samples(name: str, value, ndim: tuple[int, ...]) -> np.ndarray:
    """``dense_float_array``, with a lean path for what a stream passes most: float64 arrays and numbers."""
    if type(value) is float or type(value) is np.float64:
        if math.isfinite(value):
            return np.array([value]) if 0 not in ndim else np.array(value)
    elif type(value) is np.ndarray and value.dtype == np.float64:
        # A sample's few numbers: checked as Python floats, which costs less than numpy's isfinite on them.
        if value.ndim in ndim and (all(map(math.isfinite, value.ravel().tolist())) if value.size <= 16
                                   else np.isfinite(value).all()):
            return value
    return dense_float_array(name, value, ndim)  # the other inputs, and every error in its words


class _WithWindow:
    """A method that exists only where ``window`` is set, so that ``hasattr(est, "partial_fit")`` tells.

    scikit-learn's ``available_if`` does the same, and its checks of ``partial_fit``
    run only where it exists; written here because scikit-learn is optional.
    """

    def __init__(self, method):
        self.method = method
        functools.update_wrapper(self, method)

    def __get__(self, obj, owner=None):
        if obj is None:
            return self.method
        if getattr(obj, "window", None) is None:  # getattr: an estimator pickled before it had one
            raise AttributeError(f"{type(obj).__name__} has no partial_fit without a moving window: pass window=w, "
                                 "the number of latest samples that the on-line estimate fits")
        return types.MethodType(self.method, obj)


class Stream:
    """A moving window's samples, its factor, and its change monitor (:class:`MovingWindow`'s state).

    The samples are one buffer of the columns ``[omega, q, z, t]``, so that they
    enter together. The factor covers the first ``factored`` of the ``total`` samples
    ever appended; ``factor_ok`` is False while it is being updated, so that one
    interrupted by Ctrl-C is rebuilt from the samples at its next use.
    """

    def __init__(self, params: dict, period: Optional[float], d_omega: int, d_q: int, d_y: int):
        self.params, self.window = params, params["window"]
        self._columns = np.cumsum([0, d_omega, d_q, d_y, 1])
        self.d_omega, self.d_y = d_omega, d_y
        self._samples = Recent(self.window, int(self._columns[-1]))
        self.factored = 0
        self.factor: Any = None
        self.factor_ok = True
        self.choices: Optional[dict] = None
        self.has_estimate = False
        self.current = False  # whether the learned attributes are the estimate of the samples given
        self.explicit_time: Optional[bool] = None
        self.monitor = ChangeMonitor(period, params["convergence_tol"],
                                     params["convergence_periods"]) if period else None

    def append(self, omega: np.ndarray, q: np.ndarray, z: np.ndarray, t: np.ndarray) -> None:
        self._samples.append(np.concatenate((omega, q, z, t[:, None]), axis=1))

    def _part(self, k: int) -> np.ndarray:
        return self._samples.rows[:, self._columns[k]:self._columns[k + 1]]

    @property
    def omega(self) -> np.ndarray:
        return self._part(0)

    @property
    def q(self) -> np.ndarray:
        """The unscaled ``q(w)`` of the window's samples."""
        return self._part(1)

    @property
    def z(self) -> np.ndarray:
        return self._part(2)

    @property
    def t(self) -> np.ndarray:
        return self._samples.rows[:, -1]

    @property
    def n_samples(self) -> int:
        start, end, _ = self._samples.extent
        return end - start

    @property
    def seen(self) -> int:
        return self._samples.total

    @property
    def pending(self) -> int:
        """The newest samples that are not yet in the factor (at most the window)."""
        return min(self._samples.total - self.factored, self.window)

    @property
    def last_time(self) -> Optional[float]:
        start, end, _ = self._samples.extent
        return float(self._samples._buffer[end - 1, -1]) if end > start else None


class MovingWindow:
    """``partial_fit`` over a moving window of the latest samples: the mixin of M1 and M2.

    A subclass's ``_validated`` gives ``window``, ``period``, ``convergence_tol`` and
    ``convergence_periods``, and it implements ``_window_fixed_choices`` (what the
    hyperparameters fix up front, or None), ``_window_batch_choices`` (what a batch
    fit of the first full window fixes, given it and the window's scaled inputs),
    ``_window_min_samples``,
    ``_window_factor``, ``_window_update`` and ``_window_estimate`` (which
    returns False where the window's samples do not yet give an estimate, and
    raises with ``final``);
    ``_window_attributes`` lists the learned attributes that the estimate sets.
    """

    _window_attributes: tuple[str, ...] = ()

    @_WithWindow
    def partial_fit(self, X, y=None, *, t=None):
        """Add samples, in time order, to the moving window; the estimate is the batch fit of its last ``window``.

        At the first full window a batch fit of it fixes what the window keeps from
        then on, unless the hyperparameters fix it up front: the input scale
        (``input_scale``), M1's terms and M2's ``sigma`` and ``gamma``. Every later
        sample updates the window's factor, and the estimate equals the batch fit of
        the same last ``window`` samples with those choices. ``fit`` ends the stream;
        ``partial_fit`` after ``fit`` (or ``load``) starts a new one, and forgets that
        fit.

        Parameters
        ----------
        X : Dataset or array_like, shape (n, d_omega) or (d_omega,)
            A :class:`Dataset` (its times, and its generator's period unless
            ``period`` is given), or generator states ``w_i``: one sample, 1-D, or a batch.
        y : None or array_like, shape (n,), (n, d_y) or (d_y,)
            The outputs with states ``X``; None with a Dataset.
        t : None or array_like, shape (n,)
            The sample times with states ``X``, increasing across calls. Without
            them the samples are numbered 0, 1, 2, ..., and ``period`` counts samples.

        Returns
        -------
        MomentEstimator
            The estimator itself.

        Raises
        ------
        ValidationError
            On bad samples, on times that do not increase, or on shapes that differ
            from the stream's first call.

        Warns
        -----
        MomentMatchWarning
            At the stream's start when no period is known (no ``period``, and no
            generator with one): ``history_`` then stays empty and ``converged_`` False.
        """
        stream = self.__dict__.get("_stream")
        if isinstance(X, Dataset):
            if y is not None or t is not None:
                raise ValidationError("y" if y is not None else "t", "expected None with a momentmatch.Dataset, "
                                      "which carries its outputs and times")
            omega, z, times, explicit = X.omega, X.z, X.t, True
            generator, strictly_proper = X.generator, X.strictly_proper
        else:
            omega, z, times = self._stream_arrays(X, y, t)
            generator, strictly_proper, explicit = None, True, t is not None
        if stream is not None:
            generator, strictly_proper = self.generator_, stream.params["strictly_proper"]
            self._check_stream_samples(stream, omega, z, times, explicit)
        q = omega if strictly_proper else checked_moment_input(omega, generator, False)
        if stream is None:  # checked in full before it replaces an earlier fit
            stream = self._new_stream(omega.shape[1], q.shape[1], z.shape[1], generator)
            self._check_stream_samples(stream, omega, z, times, explicit)
            self._start_stream(stream, generator, strictly_proper)
        if times is None:
            last = stream.last_time
            times = (0.0 if last is None else last + 1.0) + np.arange(omega.shape[0], dtype=float)
        self._add_samples(stream, omega, q, z, times)
        return self

    @staticmethod
    def _stream_arrays(X, y, t):
        """Samples given as arrays: ``(omega (n, d), z (n, d_y), t (n,) or None)``, checked."""
        omega = _samples("X", X, (1, 2))
        if omega.ndim == 1:
            omega = omega[None, :]  # one generator state, as predict reads it
        if y is None:
            raise ValidationError("y", "partial_fit requires y, the outputs, with states X")
        one_state = np.ndim(X) == 1
        z = _samples("y", y, (0, 1, 2))
        if z.ndim == 0 or (z.ndim == 1 and (one_state or z.size == omega.shape[0])):
            z = z.reshape(omega.shape[0], -1)  # one output per sample, or one sample's outputs
        if z.ndim != 2 or z.shape[0] != omega.shape[0]:
            raise ValidationError("y", f"expected {omega.shape[0]} rows of outputs, one per row of X, got shape "
                                  f"{np.shape(y)}")
        times = None
        if t is not None:
            times = _samples("t", t, (0, 1)).reshape(-1)
            if times.size != omega.shape[0]:
                raise ValidationError("t", f"expected {omega.shape[0]} times, one per row of X, got {times.size}")
        return omega, z, times

    def _new_stream(self, d_omega: int, d_q: int, d_y: int, generator) -> Stream:
        """A stream for samples of these shapes, its hyperparameters checked; the estimator is not changed yet."""
        params = {**self._validated(), "strictly_proper": True}
        self._check_memory(params["window"], params)
        period = params["period"]
        if period is None and generator is not None:
            try:
                period = generator.period()
            except ValidationError as exc:
                warn(f"{type(self).__name__}.partial_fit: the generator has no period ({exc}); pass period= for "
                     "history_ and converged_", MomentMatchWarning)
        elif period is None:
            warn(f"{type(self).__name__}.partial_fit: no period is known; pass period= (in the units of t), or a "
                 "Dataset whose generator has one, for history_ and converged_", MomentMatchWarning)
        stream = Stream(params, period, d_omega, d_q, d_y)
        stream.choices = self._window_fixed_choices(params, d_q)
        return stream

    def _start_stream(self, stream: Stream, generator, strictly_proper: bool) -> None:
        """Make ``stream`` the estimator's, forgetting an earlier fit's or stream's learned state."""
        for name in list(vars(self)):
            if name.endswith("_") and not name.startswith("_"):
                delattr(self, name)
        self.__dict__.pop("_std_cache", None)
        stream.params["strictly_proper"] = strictly_proper
        self.generator_, self.strictly_proper_ = generator, strictly_proper
        self.d_omega_, self.n_outputs_, self.y_ndim_ = stream.omega.shape[1], stream.z.shape[1], 2
        self.history_, self.converged_ = np.zeros((0, len(HISTORY_COLUMNS))), False
        self._stream = stream

    @staticmethod
    def _check_stream_samples(stream: Stream, omega, z, times, explicit: bool) -> None:
        if omega.shape[1] != stream.d_omega:
            raise ValidationError("X", f"expected {stream.d_omega} columns, as in the stream's first call, "
                                  f"got shape {omega.shape}")
        if z.shape[1] != stream.d_y:
            raise ValidationError("y", f"expected {stream.d_y} outputs a sample, as in the stream's first "
                                  f"call, got shape {z.shape}")
        if stream.explicit_time is None:
            stream.explicit_time = explicit
        elif stream.explicit_time != explicit:
            raise ValidationError("t", "expected sample times in every call of the stream or in none, as in its "
                                  "first call")
        last = stream.last_time
        if times is not None and ((last is not None and times[0] <= last)
                                  or (times.size > 1 and np.any(np.diff(times) <= 0))):
            raise ValidationError("t", "expected increasing sample times, later than the stream's last one "
                                  f"({'none yet' if last is None else last}); got {times[:5].tolist()}")

    def _needed(self, stream: Stream) -> int:
        """Samples still needed before the first estimate (at least 1 while there is none)."""
        if stream.has_estimate:
            return 0
        if stream.choices is None:
            return max(stream.window - stream.n_samples, 1)
        return max(self._window_min_samples(stream.choices) - stream.n_samples, 1)

    def _add_samples(self, stream: Stream, omega, q, z, times) -> None:
        """Append in segments that end at the first estimate and at each convergence check."""
        start = 0
        while start < omega.shape[0]:
            stop = omega.shape[0]
            if not stream.has_estimate:
                stop = min(stop, start + self._needed(stream))
            elif stream.monitor is not None and stop - start > 1:
                due = int(np.searchsorted(times[start:], stream.monitor.next_check, side="left"))
                stop = min(stop, start + due + 1)
            self._append(stream, omega[start:stop], q[start:stop], z[start:stop], times[start:stop])
            start = stop
            if not stream.has_estimate:
                self._try_first_estimate(stream)
            elif stream.monitor is not None and stream.last_time >= stream.monitor.next_check:
                stream.monitor.record(self._band_at(stream.monitor.points), stream.last_time, stream.seen)
                self.history_, self.converged_ = stream.monitor.history, stream.monitor.converged

    def _append(self, stream: Stream, omega, q, z, times) -> None:
        stream.append(omega, q, z, times)
        if stream.current:
            self._forget_estimate()
        if stream.factor is not None and stream.pending >= BLOCK:
            with one_blas_thread():
                self._update_factor(stream)

    def _window_dataset(self, stream: Stream) -> Dataset:
        # trajectory_rtol=None: the caller's Dataset, or its own check, judged these samples already.
        return Dataset(stream.t, stream.omega, stream.z, generator=self.generator_,
                       strictly_proper=self.strictly_proper_, trajectory_rtol=None)

    def _try_first_estimate(self, stream: Stream) -> None:
        """At the first full window (or, with every choice fixed up front, once the samples suffice)."""
        if stream.choices is None:
            if stream.n_samples < stream.window:
                return
            batch = type(self)(**{**self.get_params(deep=False), "window": None})
            with warnings.catch_warnings():
                # The verdict on one window says nothing of the stream; the change per period does.
                warnings.simplefilter("ignore", SteadyStateWarning)
                batch.fit(self._window_dataset(stream))
            stream.choices = self._window_batch_choices(batch, stream.q / batch.input_scale_)
        if stream.n_samples < self._window_min_samples(stream.choices):
            return
        if stream.factor is None:
            stream.factor_ok = False  # built from the samples at the update below
        with one_blas_thread():
            self._update_factor(stream)
            estimated = self._window_estimate(stream, final=stream.n_samples >= stream.window)
        if not estimated:
            self._forget_estimate()  # rank-deficient so far: wait for more samples
            return
        self.input_scale_ = stream.choices["input_scale"]  # fitted from now on, and not before
        stream.has_estimate = stream.current = True
        if stream.monitor is not None:
            step = max(1, -(-stream.n_samples // MAX_CHANGE_POINTS))
            points = np.ascontiguousarray(stream.q[::step] / self.input_scale_)
            stream.monitor.start(points, self._band_at(points), stream.last_time)

    def _band_at(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The current estimate and its std at the (scaled) points."""
        self._flush()
        return self._predict_std(points)

    def _update_factor(self, stream: Stream) -> None:
        """Bring the factor up to the samples given; one that an interrupt left half updated is rebuilt."""
        count, total = stream.pending, stream.seen
        if not count and stream.factor_ok:
            return
        rebuild = not stream.factor_ok or count >= stream.window
        stream.factor_ok = False
        if rebuild:
            stream.factor = self._window_factor(stream.q / stream.choices["input_scale"], stream.z, stream.choices)
        else:
            self._window_update(stream, count)
        stream.factored = total
        stream.factor_ok = True

    def _flush(self) -> None:
        """Bring the factor and the estimate up to the samples given."""
        stream = self.__dict__.get("_stream")
        if stream is None or not stream.has_estimate:
            return
        if stream.pending or not stream.current:  # unpinned: entering one_blas_thread costs more than a read
            self._update_factor(stream)
            if not stream.current:
                self._window_estimate(stream, final=True)
            stream.current = True

    def _forget_estimate(self) -> None:
        for name in self._window_attributes + ("data_points_", "data_spacings_", "_std_cache"):
            self.__dict__.pop(name, None)
        stream = self.__dict__.get("_stream")
        if stream is not None:
            stream.current = False

    def __getattr__(self, name: str):
        # Only for attributes not found: a learned one that the latest samples made stale is computed now.
        stream = self.__dict__.get("_stream")
        if stream is not None and stream.has_estimate:
            if name in self._window_attributes:
                self._flush()
            elif name in ("data_points_", "data_spacings_"):  # for coverage and the extrapolation check only
                self.data_points_, self.data_spacings_ = data_region(stream.q / self.input_scale_)
            if name in self.__dict__:
                return self.__dict__[name]
        declared = inspect.getattr_static(type(self), name, None)
        if isinstance(declared, (property, _WithWindow)):  # it raised AttributeError (NotFittedError is one): again
            return declared.__get__(self, type(self))
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def check_fitted(self) -> None:
        """Raise :class:`NotFittedError` unless ``fit`` has run or the moving window holds an estimate."""
        stream = self.__dict__.get("_stream")
        if stream is not None and not stream.has_estimate:
            needed = self._needed(stream)
            why = ("; its first full window fixes the input scale and the fit's choices (input_scale= and fixed "
                   "choices estimate sooner)" if stream.choices is None else "")
            raise not_fitted_error(
                f"{type(self).__name__}: the moving window needs {needed} more sample{'s' if needed != 1 else ''} "
                f"before its first estimate ({stream.n_samples} so far, window={stream.window}{why})")
        if stream is None and getattr(self, "window", None) is not None and not hasattr(self, "input_scale_"):
            raise not_fitted_error(f"{type(self).__name__}: not fitted yet; call partial_fit(omega, z, t=t) with "
                                   "the samples as they arrive, or fit(dataset)")
        self._flush()
        super().check_fitted()

    def __sklearn_is_fitted__(self) -> bool:
        stream = self.__dict__.get("_stream")
        return stream.has_estimate if stream is not None else super().__sklearn_is_fitted__()

    def to_state(self) -> dict:
        """As :meth:`MomentEstimator.to_state`; a stream with no estimate yet is saved as an unfitted estimator."""
        if not self.__sklearn_is_fitted__():
            return {"params": self.get_params(deep=False), "learned": {}}
        self._flush()
        self.data_points_  # noqa: B018 - computed when read: a saved model needs it for coverage
        return super().to_state()

    def __getstate__(self):
        # A pickle or deep copy keeps the estimate, not the stream (its buffers and factor); without an
        # estimate yet, the hyperparameters alone.
        if not self.__sklearn_is_fitted__():
            return {key: value for key, value in self.__dict__.items() if not key.endswith("_") and key != "_stream"}
        self._flush()
        self.data_points_  # noqa: B018
        return {key: value for key, value in self.__dict__.items() if key != "_stream"}
