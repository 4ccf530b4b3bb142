"""Are the data at steady state? The test behind :class:`~momentmatch.SteadyStateWarning`.

At steady state the output depends on the generator's state alone, ``y = W(w)``
(6), so two samples at the same ``w`` on different passes of the orbit have the
same output up to noise. A transient breaks that: the earlier pass still carries
it, the later one less. The test pairs each sample with another pass through the
same state (later in the same experiment, or in another experiment whatever its
clock) and interpolates that pass's output there. A transient is smooth in time
and decays, while noise is neither: so the differences are averaged over blocks of
consecutive pairs, and the blocks' chi-square against the noise, measured from the
data's own second differences in time, is scanned from each experiment's earliest
blocks on (docs/design.md, "The steady-state test").

Each experiment gets its own verdict; the data are "steady" only if every one is.
An experiment whose states no other pass visits (less than one pass of the orbit,
and no other experiment through the same states) cannot tell a transient from the
moment: its verdict is "unknown", and nothing is guessed.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy.spatial import cKDTree
from scipy.special import chdtrc

#: A sample and its partner must be this close, in median steps along the data, to be
#: on the same state (then the partner's pass runs through it).
PAIR_DISTANCE = 0.5

#: ... and the partner's segment must run through the state itself: within SAME_STATE
#: median steps of it (a periodic orbit's passes run through the same states, at offsets of
#: a few thousandths of a step, the chord's sag), or near enough that the offset times the
#: output's slope along the segment stays below OFFSET_NOISE times the noise. A
#: quasi-periodic orbit's passes run beside each other (a third of a step apart on the
#: two-tone Duffing benchmark), and the output changes across that gap: read as a
#: difference between passes, it looked like a transient on steady, lightly noisy data.
SAME_STATE = 0.05
OFFSET_NOISE = 0.1

#: ... and, in one experiment, this far apart along the path in between, in median
#: steps, to be on another pass.
OTHER_PASS_PATH = 20.0

#: Fewer pairs than this, in an experiment, cannot tell.
MIN_PAIRS = 20

#: Consecutive pairs (consecutive samples, with consecutive partners) averaged in one
#: block: noise averages out over a block, a transient, smooth over this many samples, does not.
BLOCK_PAIRS = 16

#: The scan's shortest prefix, in blocks; each further one doubles it, up to all of them.
FIRST_PREFIX = 4

#: An experiment holds a transient when the scan's smallest p-value, times the number
#: of prefixes tried (Bonferroni), is below this ...
FALSE_ALARM = 1e-4

#: ... and the blocks' RMS mean difference exceeds this share of the output's spread
#: (noise-free data have no noise level to compare with).
RELATIVE_SIZE = 1e-3

#: A block whose chi-square exceeds this (three standard deviations) shows the transient:
#: the earliest one gives ``first_time``.
SEEN = 9.0

VERDICTS = ("steady", "transient", "unknown")


@dataclass(frozen=True)
class ExperimentSteadyState:
    """The verdict of :func:`steady_state` on one experiment.

    Attributes
    ----------
    experiment : int
        Its label in ``Dataset.experiment``.
    t_start, t_end : float
        Its time span.
    verdict : {"steady", "transient", "unknown"}
    pairs : int
        Its samples paired with another pass through the same state (a pair with
        another experiment counts in both).
    noise_ratio : float
        The RMS mean difference of its blocks over what noise alone gives (about
        1 at steady state), the largest over the outputs: over all its blocks when
        steady, over the earliest ones that tell most when transient. NaN when unknown.
    relative_size : float
        The RMS mean difference of those blocks over the output's standard deviation.
    p_value : float
        The scan's smallest p-value times the number of prefixes tried, at most 1:
        how often noise alone gives blocks this far apart. NaN when unknown.
    first_time : float
        Earliest time of a block that shows the transient (NaN if none).
    """

    experiment: int
    t_start: float
    t_end: float
    verdict: str
    pairs: int
    noise_ratio: float
    relative_size: float
    p_value: float
    first_time: float

    @property
    def span(self) -> str:
        """``"experiment 1 (t from 0 to 8.5)"``: how messages name it."""
        return f"experiment {self.experiment} (t from {self.t_start!r} to {self.t_end!r})"


@dataclass(frozen=True)
class SteadyState:
    """The verdict of :func:`steady_state` on a dataset, and of each of its experiments.

    Attributes
    ----------
    verdict : {"steady", "transient", "unknown"}
        "steady" only if every experiment is; "transient" if one is; else "unknown".
    pairs : int
        Samples paired with another pass through the same state.
    noise_ratio, relative_size, p_value, first_time : float
        Those of the experiment that decides the verdict (:attr:`deciding`; see
        :class:`ExperimentSteadyState`).
    reason : str
        The verdict in words, naming each experiment that is transient or cannot be judged.
    experiments : tuple of ExperimentSteadyState
        One per experiment, in the order of the data.
    """

    verdict: str
    pairs: int
    reason: str
    experiments: tuple[ExperimentSteadyState, ...]

    @property
    def deciding(self) -> ExperimentSteadyState:
        """The experiment that decides: of those whose verdict is the data's, the one of the largest noise ratio."""
        candidates = [e for e in self.experiments if e.verdict == self.verdict] or list(self.experiments)
        return max(candidates, key=lambda e: np.nan_to_num(e.noise_ratio, nan=-1.0))

    @property
    def noise_ratio(self) -> float:
        return self.deciding.noise_ratio

    @property
    def relative_size(self) -> float:
        return self.deciding.relative_size

    @property
    def p_value(self) -> float:
        return self.deciding.p_value

    @property
    def first_time(self) -> float:
        return self.deciding.first_time

    def to_dict(self) -> dict:
        """Plain JSON-ready values, as an estimator keeps them in ``steady_state_``."""
        def plain(values: dict) -> dict:
            return {k: (float(v) if isinstance(v, (float, np.floating)) else v) for k, v in values.items()}

        out = plain({"verdict": self.verdict, "pairs": self.pairs, "noise_ratio": self.noise_ratio,
                     "relative_size": self.relative_size, "p_value": self.p_value, "first_time": self.first_time,
                     "reason": self.reason})
        out["experiments"] = [plain(asdict(e)) for e in self.experiments]
        return out


def _paths(u: np.ndarray, experiment: np.ndarray) -> tuple[np.ndarray, float]:
    """Path length along the data from each experiment's start, and the median step."""
    steps = np.linalg.norm(np.diff(u, axis=0), axis=1)
    steps[experiment[1:] != experiment[:-1]] = 0.0
    inside = steps[experiment[1:] == experiment[:-1]]
    step = float(np.median(inside)) if inside.size else 0.0
    return np.r_[0.0, np.cumsum(steps)], step


def _partners(u, t, experiment, path, step) -> tuple[np.ndarray, np.ndarray]:
    """Each sample that another pass runs through (index a), and that pass's nearest sample (index b).

    In one experiment the other pass is a later one, far along the path; another
    experiment's pass counts whatever the two clocks say, each pair of experiments
    once (the one of the larger label is the partner).
    """
    n = len(u)
    k = min(n, 32)
    _, index = cKDTree(u).query(u, k=k, distance_upper_bound=2.0 * step)
    a = np.repeat(np.arange(n)[:, None], k, axis=1)
    found = index < n
    b = np.where(found, index, 0)
    same = experiment[b] == experiment[a]
    later_pass = same & (t[b] > t[a]) & (np.abs(path[b] - path[a]) > OTHER_PASS_PATH * step)
    other = found & (later_pass | (~same & (experiment[b] > experiment[a])))
    has = other.any(axis=1)
    first = np.argmax(other, axis=1)  # neighbours come nearest first
    return np.flatnonzero(has), index[has, first[has]]


def _interpolated(u, z, experiment, a, b):
    """The partner pass's output at each state ``u[a]``, linear on the segment next to ``b``.

    Returns the value, the distance of ``u[a]`` to that segment, the segment's other
    end ``c`` and the weight ``p`` of ``z[c]`` (``z[b]`` has ``1 - p``).
    """
    n = len(u)
    distance = np.full(len(a), np.inf)
    value = np.zeros((len(a), z.shape[1]))
    other_end, weight = b.copy(), np.zeros(len(a))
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
        other_end[better], weight[better] = c[better], position[better]
    return value, distance, other_end, weight


def noise_level(z: np.ndarray, experiment: np.ndarray) -> np.ndarray:
    """Standard deviation of the noise per output, from second differences in time (robust: by the MAD).

    For white noise ``z_{k+1} - 2 z_k + z_{k-1}`` has variance ``6 sigma^2``; a smooth
    signal adds little when the sampling is dense, and only makes the estimate larger.
    Where the MAD is 0 (a log rounded to a step ``q``), the rounding's ``q / sqrt(12)``,
    with ``q`` the smallest change between samples.
    """
    inside = (experiment[2:] == experiment[1:-1]) & (experiment[1:-1] == experiment[:-2])
    second = (z[2:] - 2.0 * z[1:-1] + z[:-2])[inside]
    if second.shape[0] == 0:
        return np.zeros(z.shape[1])
    mad = np.median(np.abs(second - np.median(second, axis=0)), axis=0)
    sigma = 1.4826 * mad / np.sqrt(6.0)
    # A log rounded to a step q (a densely sampled one, say) has most second differences 0
    # and a MAD of 0; its rounding alone is noise of q / sqrt(12).
    steps = np.abs(np.diff(z, axis=0))[experiment[1:] == experiment[:-1]]
    for j in np.flatnonzero(sigma == 0):
        positive = steps[:, j][steps[:, j] > 0]
        sigma[j] = float(positive.min()) / np.sqrt(12.0) if positive.size else 0.0
    return sigma


def _blocks(a, b, experiment) -> np.ndarray:
    """The block of each pair (sorted by ``a``): runs of consecutive samples with nearby partners, cut every BLOCK_PAIRS."""
    cut = np.r_[True, (np.diff(a) != 1) | (np.abs(np.diff(b)) > 2) | (experiment[a[1:]] != experiment[a[:-1]])
                | (experiment[b[1:]] != experiment[b[:-1]])]
    run = np.cumsum(cut) - 1
    position = np.arange(len(a)) - np.flatnonzero(cut)[run]
    return np.cumsum(np.r_[True, (run[1:] != run[:-1]) | (position[1:] % BLOCK_PAIRS == 0)]) - 1


@dataclass(frozen=True)
class _Blocks:
    """Each block's chi-square per output, its mean difference, and where it lies in each experiment's clock."""

    chi: np.ndarray        # (n_blocks, d_y): (sum of differences)^2 over its variance under noise alone
    mean: np.ndarray       # (n_blocks, d_y): the mean difference
    experiment_a: np.ndarray
    experiment_b: np.ndarray
    time_a: np.ndarray     # the block's first sample's time
    time_b: np.ndarray     # its partner's time


def _block_statistics(t, experiment, a, b, c, p, difference, sigma) -> _Blocks:
    n = len(t)
    block = _blocks(a, b, experiment)
    count = np.bincount(block)
    sums = np.zeros((len(count), difference.shape[1]))
    np.add.at(sums, block, difference)
    # Under noise alone a block's sum has variance sigma^2 (k + sum_j W_j^2): its k own samples,
    # and each partner sample j with its total interpolation weight W_j in the block.
    keys, where = np.unique(np.r_[block * n + b, block * n + c], return_inverse=True)
    total = np.bincount(where, weights=np.r_[1.0 - p, p])
    variance = count + np.bincount(keys // n, weights=total**2, minlength=len(count))
    expected = variance[:, None] * sigma[None, :] ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        chi = np.where(expected > 0, sums**2 / np.where(expected > 0, expected, 1.0),
                       np.where(sums != 0, np.inf, 0.0))
    first = np.r_[0, np.cumsum(count)[:-1]]
    return _Blocks(chi, sums / count[:, None], experiment[a[first]], experiment[b[first]], t[a[first]], t[b[first]])


def _scan(chi: np.ndarray) -> tuple[float, int]:
    """The prefix scan over time-ordered blocks: (corrected p-value, the prefix's length).

    A transient decays, so the earliest blocks carry most of it: each prefix of
    all the blocks, half of them, a quarter... down to FIRST_PREFIX is tested, per
    output, against the chi-square distribution that noise alone gives, and the
    smallest p-value is corrected for the number of prefixes and outputs tried
    (Bonferroni).
    """
    n = len(chi)
    lengths = [n]
    while lengths[0] > FIRST_PREFIX:
        lengths.insert(0, max(FIRST_PREFIX, lengths[0] // 2))
    totals = np.cumsum(chi, axis=0)
    best = (np.inf, n)
    for m in lengths:
        # chi2.sf(x, df=m), as scipy.stats computes it; scipy.stats itself is slow to import.
        p = float(np.min(chdtrc(m, totals[m - 1])))  # the most telling output
        if p < best[0]:
            best = (p, m)
    return min(1.0, best[0] * len(lengths) * chi.shape[1]), best[1]


def _sizes(chi: np.ndarray, mean: np.ndarray, spread: np.ndarray) -> tuple[float, float]:
    """The noise ratio and relative size of some blocks, the largest over the outputs."""
    ratio = np.sqrt(chi.mean(axis=0))
    relative = np.sqrt(np.mean(mean**2, axis=0)) / np.where(spread > 0, spread, np.inf)
    return float(ratio.max()), float(relative.max())


def _experiment_verdict(label, t_span, blocks: _Blocks, pairs: int, spread) -> ExperimentSteadyState:
    nan = float("nan")
    if pairs < MIN_PAIRS:
        return ExperimentSteadyState(label, *t_span, "unknown", pairs, nan, nan, nan, nan)
    own_a, own_b = blocks.experiment_a == label, (blocks.experiment_b == label) & (blocks.experiment_a != label)
    times = np.where(own_a, blocks.time_a, blocks.time_b)  # in this experiment's clock
    rows = np.flatnonzero(own_a | own_b)
    rows = rows[np.argsort(times[rows], kind="stable")]
    p, m = _scan(blocks.chi[rows])
    ratio, relative = _sizes(blocks.chi[rows[:m]], blocks.mean[rows[:m]], spread)
    if not (p < FALSE_ALARM and relative > RELATIVE_SIZE):  # steady: the sizes over all its blocks
        ratio, relative = _sizes(blocks.chi[rows], blocks.mean[rows], spread)
        return ExperimentSteadyState(label, *t_span, "steady", pairs, ratio, relative, p, nan)
    shown = rows[:m][np.any(blocks.chi[rows[:m]] > SEEN, axis=1)]
    first = float(times[shown].min()) if shown.size else float(times[rows[0]])
    return ExperimentSteadyState(label, *t_span, "transient", pairs, ratio, relative, p, first)


_UNKNOWN = (f"fewer than {MIN_PAIRS} of its samples lie on a generator state that another pass visits too (less "
            "than about one pass of a periodic orbit, or the passes of a quasi-periodic one never meet: they run beside "
            "each other, where the output differs by more than the noise hides; and no other "
            "experiment runs through the same states), so a transient looks like part of the moment; a longer window, "
            "or a second experiment through the same states, makes it testable")


def _size(e: ExperimentSteadyState, sigma: np.ndarray) -> str:
    p = f"p = {e.p_value:.2g}" if e.p_value > 0 else "p < 1e-300"
    return (f"outputs at the same generator state differ between passes of the orbit by {e.noise_ratio:.3g} times "
            f"what the noise (sigma about {float(sigma.max()):.3g}) explains, in blocks of {BLOCK_PAIRS} pairs "
            f"({e.relative_size:.1%} of the output's spread; {p}), over {e.pairs} pairs")


def _reason(verdict: str, experiments: list[ExperimentSteadyState], sigma: np.ndarray) -> str:
    """The verdict in words: what the deciding experiment shows, and each experiment that is not steady."""
    several = len(experiments) > 1
    by = {v: [e for e in experiments if e.verdict == v] for v in VERDICTS}
    names = {v: ", ".join(e.span for e in by[v]) for v in VERDICTS}
    verb = "is" if len(by["unknown"]) == 1 else "are"
    cannot = f"cannot tell whether {names['unknown']} {verb} at steady state: {_UNKNOWN}"
    if verdict == "steady":
        worst = max(by["steady"], key=lambda e: e.noise_ratio)
        return f"at steady state{f' in each of the {len(experiments)} experiments' if several else ''}: " \
               f"{_size(worst, sigma)}"
    if verdict == "unknown":
        if not several:
            return f"cannot tell whether the data are at steady state: {_UNKNOWN}"
        steady = f"; {names['steady']} {'is' if len(by['steady']) == 1 else 'are'} at steady state" \
            if by["steady"] else ""
        return f"{cannot}{steady}"
    worst = max(by["transient"], key=lambda e: e.noise_ratio)
    where = f" in {names['transient']}" if several else ""
    seen = (f"; the earliest such sample is at t={worst.first_time!r}{f' of experiment {worst.experiment}' if several else ''}"
            if np.isfinite(worst.first_time) else "")
    return (f"the data still hold a transient{where}: {_size(worst, sigma)}{seen}; start the data window later, "
            f"when the transient has decayed{'; ' + cannot if by['unknown'] else ''}")


def steady_state(t: np.ndarray, omega: np.ndarray, z: np.ndarray, experiment: np.ndarray) -> SteadyState:
    """Test whether the data ``(t, omega, z)`` still hold a transient, per experiment and overall (module docstring)."""
    nan = float("nan")
    labels, starts = np.unique(experiment, return_index=True)
    labels = labels[np.argsort(starts)]
    spans = {int(e): (float(t[experiment == e][0]), float(t[experiment == e][-1])) for e in labels}
    scale = omega.std(axis=0)
    u = omega / np.where(scale > 0, scale, 1.0)
    path, step = _paths(u, experiment)
    sigma = noise_level(z, experiment)
    if len(u) < 3 or step <= 0:
        a = np.zeros(0, dtype=int)
    else:
        a, b = _partners(u, t, experiment, path, step)
        value, distance, c, p = _interpolated(u, z, experiment, a, b)
        slope = np.abs(z[c] - z[b]) / np.maximum(np.linalg.norm(u[c] - u[b], axis=1), np.finfo(float).tiny)[:, None]
        offset = np.minimum(distance, step)[:, None]  # finite: only offsets below PAIR_DISTANCE steps count
        hidden = np.all(offset * slope <= OFFSET_NOISE * sigma[None, :], axis=1)
        on_pass = (distance <= PAIR_DISTANCE * step) & ((distance <= SAME_STATE * step) | hidden)
        a, b, c, p, difference = a[on_pass], b[on_pass], c[on_pass], p[on_pass], z[a[on_pass]] - value[on_pass]
    spread = z.std(axis=0)
    if len(a):
        blocks = _block_statistics(t, experiment, a, b, c, p, difference, sigma)
        counted = {int(e): int(np.sum(experiment[a] == e) + np.sum((experiment[b] == e) & (experiment[a] != e)))
                   for e in labels}
    else:
        blocks, counted = None, {int(e): 0 for e in labels}
    experiments = [
        _experiment_verdict(int(e), spans[int(e)], blocks, counted[int(e)], spread) if blocks is not None
        else ExperimentSteadyState(int(e), *spans[int(e)], "unknown", 0, nan, nan, nan, nan)
        for e in labels
    ]
    verdicts = {e.verdict for e in experiments}
    verdict = "transient" if "transient" in verdicts else "unknown" if "unknown" in verdicts else "steady"
    return SteadyState(verdict, int(len(a)), _reason(verdict, experiments, sigma), tuple(experiments))
