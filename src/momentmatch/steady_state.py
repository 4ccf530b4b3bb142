"""Are the data at steady state? The test behind :class:`~momentmatch.SteadyStateWarning`.

At steady state the output depends on the generator's state alone, ``y = W(w)``
(6), so two samples at the same ``w`` on different passes of the orbit have the
same output up to noise. A transient breaks that: the earlier pass still carries
it, the later one less. The test pairs each sample with the later pass through
the same state, interpolates the later pass's output there, and compares the
differences with the noise level, measured from the data's own second differences
in time (docs/design.md, "The steady-state test").

Data that never visit a state twice (less than one pass of the orbit, in every
experiment) cannot tell a transient from the moment: the verdict is then
"unknown", and nothing is guessed.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy.spatial import cKDTree

#: A sample and its partner must be this close, in median steps along the data, to be
#: on the same state (then the partner's pass runs through it).
PAIR_DISTANCE = 0.5

#: ... and this far apart along the path in between, in median steps, to be on another pass.
OTHER_PASS_PATH = 20.0

#: Fewer pairs than this cannot tell.
MIN_PAIRS = 20

#: The data hold a transient when the RMS difference between passes exceeds this many
#: times what noise alone gives ...
NOISE_RATIO = 1.5

#: ... and this share of the output's spread (noise-free data have no noise level to
#: compare with).
RELATIVE_SIZE = 1e-3


@dataclass(frozen=True)
class SteadyState:
    """The verdict of :func:`steady_state` on a dataset.

    Attributes
    ----------
    verdict : {"steady", "transient", "unknown"}
    pairs : int
        Samples paired with a later pass through the same state.
    noise_ratio : float
        The RMS difference between passes over what noise alone gives (about 1 at
        steady state); the largest over the outputs. NaN when unknown.
    relative_size : float
        The RMS difference between passes over the output's standard deviation.
    first_time : float
        Earliest time of a sample that differs from its later pass by more than
        three noise levels (NaN if none): where the transient is seen.
    reason : str
        The verdict in words.
    """

    verdict: str
    pairs: int
    noise_ratio: float
    relative_size: float
    first_time: float
    reason: str

    def to_dict(self) -> dict:
        """Plain JSON-ready values, as an estimator keeps them in ``steady_state_``."""
        return {k: (float(v) if isinstance(v, (float, np.floating)) else v) for k, v in asdict(self).items()}


def _paths(u: np.ndarray, experiment: np.ndarray) -> tuple[np.ndarray, float]:
    """Path length along the data from each experiment's start, and the median step."""
    steps = np.linalg.norm(np.diff(u, axis=0), axis=1)
    steps[experiment[1:] != experiment[:-1]] = 0.0
    inside = steps[experiment[1:] == experiment[:-1]]
    step = float(np.median(inside)) if inside.size else 0.0
    return np.r_[0.0, np.cumsum(steps)], step


def _later_pass(u, t, experiment, path, step) -> tuple[np.ndarray, np.ndarray]:
    """Each sample that a later pass runs through (index a), and that pass's nearest sample (index b)."""
    n = len(u)
    k = min(n, 32)
    _, index = cKDTree(u).query(u, k=k, distance_upper_bound=2.0 * step)
    a = np.repeat(np.arange(n)[:, None], k, axis=1)
    found = index < n
    b = np.where(found, index, 0)
    other = found & (t[b] > t[a]) & ((experiment[b] != experiment[a]) |
                                     (np.abs(path[b] - path[a]) > OTHER_PASS_PATH * step))
    has = other.any(axis=1)
    first = np.argmax(other, axis=1)  # neighbours come nearest first
    return np.flatnonzero(has), index[has, first[has]]


def _interpolated(u, z, experiment, a, b) -> tuple[np.ndarray, np.ndarray]:
    """The later pass's output at each state ``u[a]``, linear on the segment next to ``b``; and the distance to it."""
    n = len(u)
    distance = np.full(len(a), np.inf)
    value = np.zeros((len(a), z.shape[1]))
    for side in (-1, 1):
        c = np.clip(b + side, 0, n - 1)
        usable = (b + side >= 0) & (b + side < n) & (experiment[c] == experiment[b])
        segment = u[c] - u[b]
        length2 = np.sum(segment * segment, axis=1)
        position = np.sum((u[a] - u[b]) * segment, axis=1) / np.where(length2 > 0, length2, 1.0)
        inside = usable & (position >= 0.0) & (position <= 1.0)  # a state off the pass's end is not on it
        position = np.clip(position, 0.0, 1.0)
        gap = np.linalg.norm(u[b] + position[:, None] * segment - u[a], axis=1)
        better = inside & (gap < distance)
        value[better] = (z[b] + position[:, None] * (z[c] - z[b]))[better]
        distance[better] = gap[better]
    return value, distance


def noise_level(z: np.ndarray, experiment: np.ndarray) -> np.ndarray:
    """Standard deviation of the noise per output, from second differences in time (robust: by the MAD).

    For white noise ``z_{k+1} - 2 z_k + z_{k-1}`` has variance ``6 sigma^2``; a smooth
    signal adds little when the sampling is dense, and only makes the estimate larger.
    """
    inside = (experiment[2:] == experiment[1:-1]) & (experiment[1:-1] == experiment[:-2])
    second = (z[2:] - 2.0 * z[1:-1] + z[:-2])[inside]
    if second.shape[0] == 0:
        return np.zeros(z.shape[1])
    mad = np.median(np.abs(second - np.median(second, axis=0)), axis=0)
    return 1.4826 * mad / np.sqrt(6.0)


def steady_state(t: np.ndarray, omega: np.ndarray, z: np.ndarray, experiment: np.ndarray) -> SteadyState:
    """Test whether the data ``(t, omega, z)`` still hold a transient (module docstring)."""
    nan = float("nan")
    scale = omega.std(axis=0)
    u = omega / np.where(scale > 0, scale, 1.0)
    path, step = _paths(u, experiment)
    unknown = ("cannot tell whether the data are at steady state: no generator state is visited twice (less than "
               "one pass of the orbit in each experiment), so a transient looks like part of the moment; a longer "
               "window, or a second experiment through the same states, makes it testable")
    if len(u) < 3 or step <= 0:
        return SteadyState("unknown", 0, nan, nan, nan, unknown)
    a, b = _later_pass(u, t, experiment, path, step)
    value, distance = _interpolated(u, z, experiment, a, b)
    on_pass = distance <= PAIR_DISTANCE * step
    a, difference = a[on_pass], z[a[on_pass]] - value[on_pass]
    if len(a) < MIN_PAIRS:
        return SteadyState("unknown", int(len(a)), nan, nan, nan, unknown)
    sigma = noise_level(z, experiment)
    rms = np.sqrt(np.mean(difference**2, axis=0))
    # A pair differs by noise twice, less the interpolation's averaging: about sqrt(1.5) sigma.
    expected = np.sqrt(1.5) * sigma
    ratio = np.where(expected > 0, rms / np.where(expected > 0, expected, 1.0), np.inf)
    spread = z.std(axis=0)
    relative = rms / np.where(spread > 0, spread, 1.0)
    transient = (ratio > NOISE_RATIO) & (relative > RELATIVE_SIZE)
    far = np.any(np.abs(difference) > 3.0 * np.maximum(expected, RELATIVE_SIZE * spread), axis=1)
    first_time = float(t[a[far]].min()) if far.any() else nan
    worst = int(np.argmax(np.where(transient, ratio, -np.inf))) if transient.any() else int(np.argmax(ratio))
    size = (f"outputs at the same generator state differ between passes of the orbit by RMS {rms[worst]:.3g} "
            f"({relative[worst]:.1%} of the output's spread), {ratio[worst]:.3g} times what the noise "
            f"(sigma about {sigma[worst]:.3g}) explains, over {len(a)} pairs")
    if transient.any():
        seen = f"; the earliest such sample is at t={first_time:.6g}" if np.isfinite(first_time) else ""
        return SteadyState("transient", int(len(a)), float(ratio.max()), float(relative.max()), first_time,
                           f"the data still hold a transient: {size}{seen}; start the data window later, when the "
                           "transient has decayed")
    return SteadyState("steady", int(len(a)), float(ratio.max()), float(relative.max()), first_time,
                       f"at steady state: {size}")
