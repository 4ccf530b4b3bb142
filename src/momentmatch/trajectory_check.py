"""Is omega a trajectory of the generator? The check a :class:`~momentmatch.Dataset` makes of its omega.

Within each experiment, every step ``(t_i, w_i) -> (t_{i+1}, w_{i+1})`` is integrated
on its own from ``w_i`` with RK4, and the sample it lands on is compared with the next
one (docs/design.md, "omega is checked against the generator"). On failure the message
names the likely cause where a cheap test tells it: a component of omega with the
opposite sign, or a time unit other than the generator's.
"""

from __future__ import annotations

import numpy as np

from .errors import TrajectoryMismatch
from .systems import SignalGenerator

#: Default ``trajectory_rtol`` of :class:`Dataset`: the largest share of a step's length by
#: which a sample may miss the generator's flow from the sample before it. Noise-free
#: generator states miss it by less than 1e-6 (docs/design.md, "omega is checked against
#: the generator"); a flipped sign or a time unit off by ten miss it by more than 0.1.
TRAJECTORY_RTOL = 1e-2

#: A span is as many samples as turn the state by this share of its norm (typically) ...
_SPAN_TURN = 0.025

#: ... integrated in RK4 sub-steps that turn it by at most this share.
_SUBSTEP_TURN = 0.0125

#: At most this many RK4 sub-steps between two samples.
_MAX_SUBSTEPS = 64


def _field_rows(generator: SignalGenerator, omega: np.ndarray) -> np.ndarray:
    """``s(w)`` for each row of ``omega`` (the user's s takes one state)."""
    return np.array([np.asarray(generator.s(w), dtype=float) for w in omega]).reshape(omega.shape)


def step_mismatch(generator: SignalGenerator, t: np.ndarray, omega: np.ndarray,
                  experiment: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """How far each sample misses the generator's flow from a sample a few steps before it.

    Each span ``(t_i, w_i) -> (t_j, w_j)`` within an experiment is integrated on its
    own with RK4, in sub-steps that turn the state by at most 1.25% of its norm, so
    errors do not accumulate along the window and the check is local. A span is
    ``j - i`` samples long, as few as typically turn the state by 2.5% (one, for data
    sampled coarsely): the mismatch ``|w_j - flow(w_i)| / |w_j - w_i|`` then compares
    the data's rounding with a motion large enough to carry it, also for dense data.

    Returns
    -------
    mismatch : ndarray, shape (n_spans,)
    first, last : ndarray of int, shape (n_spans,)
        The indices ``i`` and ``j`` of each span's samples.
    """
    inside = experiment[1:] == experiment[:-1]
    if not inside.any():
        empty = np.zeros(0, dtype=int)
        return np.zeros(0), empty, empty
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        slope = _field_rows(generator, omega)
        rate = np.linalg.norm(slope, axis=1) / np.maximum(np.linalg.norm(omega, axis=1), np.finfo(float).tiny)
        turn = np.diff(t) * rate[:-1]
        typical = float(np.median(turn[inside]))
        span = int(np.clip(np.ceil(_SPAN_TURN / typical), 1, len(t) - 1)) if typical > 0 else 1
        first, last = [], []
        for label in np.unique(experiment):
            rows = np.flatnonzero(experiment == label)
            if rows.size < 2:
                continue
            k = min(span, rows.size - 1)
            first.append(rows[:-k])
            last.append(rows[k:])
        first, last = np.concatenate(first), np.concatenate(last)
        h = t[last] - t[first]
        start, end = omega[first], omega[last]
        substeps = np.clip(np.ceil(np.nan_to_num(h * rate[first], nan=1.0, posinf=1e300) / _SUBSTEP_TURN), 1,
                           _MAX_SUBSTEPS).astype(int)
        dt = (h / substeps)[:, None]
        w = start.copy()
        for k in range(int(substeps.max())):
            live = substeps > k  # each span takes its own number of sub-steps
            x, step = w[live], dt[live]
            k1 = slope[first][live] if k == 0 else _field_rows(generator, x)
            k2 = _field_rows(generator, x + 0.5 * step * k1)
            k3 = _field_rows(generator, x + 0.5 * step * k2)
            k4 = _field_rows(generator, x + step * k3)
            w[live] = x + step / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        length = np.maximum(np.linalg.norm(end - start, axis=1), 1e-9 * float(np.abs(omega).max()))
        mismatch = np.linalg.norm(end - w, axis=1) / np.maximum(length, np.finfo(float).tiny)
    return np.nan_to_num(mismatch, nan=np.inf), first, last


def _follows(generator, t, omega, experiment, rtol: float) -> bool:
    mismatch, _, _ = step_mismatch(generator, t, omega, experiment)
    return bool(mismatch.size == 0 or mismatch.max() <= rtol)


#: Time units a user may have used instead of the generator's, as factors that bring t to it.
_TIME_UNITS = ((1e-3, "milliseconds for seconds"), (1e3, "seconds for milliseconds"), (1e-1, "a tenth"),
               (1e1, "ten times"), (1e-6, "microseconds for seconds"), (60.0, "minutes for seconds"),
               (1.0 / 60.0, "seconds for minutes"), (1e-2, "a hundredth"), (1e2, "a hundred times"))


def check_trajectory(generator: SignalGenerator, t: np.ndarray, omega: np.ndarray, experiment: np.ndarray,
                     rtol: float) -> None:
    """Raise a :class:`~momentmatch.errors.TrajectoryMismatch` unless omega follows ``d omega/dt = s(omega)``.

    On failure the message gives the worst step and the likely cause, where a cheap
    test tells it: one component of omega with the opposite sign, or a time unit
    other than the generator's (each tried in turn); else another generator, or an
    omega measured with noise.
    """
    mismatch, first, last = step_mismatch(generator, t, omega, experiment)
    if mismatch.size == 0 or mismatch.max() <= rtol:
        return
    k = int(np.argmax(mismatch))
    i, j = int(first[k]), int(last[k])
    worst = (f"does not follow the generator (d omega/dt = s(omega)): the step from t={float(t[i])!r} to "
             f"t={float(t[j])!r} misses the flow of s by {mismatch[k]:.3g} of its length, over trajectory_rtol="
             f"{float(rtol)!r}")
    fixed_by = []
    for j in range(omega.shape[1]):
        flipped = omega.copy()
        flipped[:, j] *= -1.0
        if _follows(generator, t, flipped, experiment, rtol):
            fixed_by.append(f"omega_{j + 1}")
    if len(fixed_by) == 1:
        raise TrajectoryMismatch(f"{worst}. {fixed_by[0]} has the opposite sign of the generator's: with it negated the "
                              "data follow s; flip that column (or the generator's convention)")
    if fixed_by:  # a symmetric generator (a harmonic one) cannot tell which
        raise TrajectoryMismatch(f"{worst}. One of {', '.join(fixed_by)} has the opposite sign of the generator's: "
                              "negating any one of them makes the data follow s; check their sign convention")
    for factor, what in _TIME_UNITS:
        if _follows(generator, t * factor, omega, experiment, rtol):
            raise TrajectoryMismatch(f"{worst}. t seems to be in another unit than the generator's time: t x {factor:g} "
                                  f"follows s ({what}?); convert t")
    raise TrajectoryMismatch(f"{worst}. No flipped sign or time unit explains it: the data may come from another "
                             "generator (other s or parameters), or carry noise")
