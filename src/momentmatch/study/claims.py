"""The paper's claims against a study's records: Fit shares, median differences with bootstrap intervals, costs, radii.

Section 6 of the paper says that M2 and M3 reach a Fit (17) above 90% in most runs,
that they are within 2.5% of each other median-wise, and that M1 and M4 are
noticeably lower. These tables put numbers on each claim from the finished runs.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .records import TaskRecord
from .summary import benchmark_label, fits_of, format_share, method_label, tuner_of

#: The Fit of the paper's "above 90% in most runs".
FIT_THRESHOLD = 0.9

#: Bootstrap resamples and confidence level of a median difference; the seed makes the interval repeat.
N_RESAMPLES, CONFIDENCE, BOOTSTRAP_SEED = 10_000, 0.95, 0


@dataclass(frozen=True)
class MedianDifference:
    """Median Fit of a method minus the reference's, over the runs both finished, with its bootstrap interval."""

    difference: float
    low: float
    high: float
    runs: int


def _done(rows: Sequence[TaskRecord], benchmark: str, method: str) -> dict[int, float]:
    return {r.run: r.fit for r in rows if r.benchmark == benchmark and r.method == method and r.status == "done"}


def share_above(rows: Sequence[TaskRecord], benchmark: str, method: str, threshold: float = FIT_THRESHOLD) -> float:
    """Share of the finished runs of ``(benchmark, method)`` whose Fit exceeds ``threshold`` (NaN: none finished)."""
    fits = fits_of(rows, benchmark, method)
    return float(np.mean(fits > threshold)) if fits.size else float("nan")


def median_difference(rows: Sequence[TaskRecord], benchmark: str, method: str, reference: str) -> MedianDifference:
    """``median(Fit of method) - median(Fit of reference)`` over the runs both finished.

    The interval is scipy's BCa bootstrap, resampling runs in pairs (a run's two fits
    share its data), with :data:`N_RESAMPLES` resamples drawn from :data:`BOOTSTRAP_SEED`.
    """
    mine, theirs = _done(rows, benchmark, method), _done(rows, benchmark, reference)
    runs = sorted(set(mine) & set(theirs))
    if not runs:
        nan = float("nan")
        return MedianDifference(nan, nan, nan, 0)
    a = np.array([mine[r] for r in runs])
    b = np.array([theirs[r] for r in runs])
    difference = float(np.median(a) - np.median(b))
    if len(runs) < 3 or np.all(a - b == a[0] - b[0]):
        # Too few runs to resample, or every resample the same: no interval to speak of.
        return MedianDifference(difference, difference if len(runs) >= 3 else float("nan"),
                                difference if len(runs) >= 3 else float("nan"), len(runs))
    from scipy import stats  # slow to import: a study's workers import this module, and need no bootstrap

    result = stats.bootstrap((a, b), lambda x, y, axis=-1: np.median(x, axis=axis) - np.median(y, axis=axis),
                             paired=True, vectorized=True, n_resamples=N_RESAMPLES, confidence_level=CONFIDENCE,
                             method="BCa", random_state=np.random.default_rng(BOOTSTRAP_SEED))
    return MedianDifference(difference, float(result.confidence_interval.low), float(result.confidence_interval.high),
                            len(runs))


def median_cpu_seconds(rows: Sequence[TaskRecord], benchmark: str, method: str) -> float:
    """Median CPU seconds of a finished run of ``(benchmark, method)``: its data, the fit, the reduced model's score."""
    seconds = [r.cpu_seconds for r in rows if r.benchmark == benchmark and r.method == method
               and r.status == "done" and r.cpu_seconds is not None]
    return float(np.median(seconds)) if seconds else float("nan")


def median_floquet_radii(rows: Sequence[TaskRecord], benchmark: str) -> tuple[float, float]:
    """Median Floquet radii of the error dynamics over a benchmark's finished runs: with its delta, and design_delta's.

    They are computed along the generator's orbit with a constant delta, so they are
    the benchmark's, whatever the method.
    """
    done = [r for r in rows if r.benchmark == benchmark and r.status == "done"]
    out = []
    for name in ("floquet_radius", "designed_floquet_radius"):
        values = [getattr(r, name) for r in done if getattr(r, name) is not None]
        out.append(float(np.median(values)) if values else float("nan"))
    return out[0], out[1]


def _radius(value: float) -> str:
    return f"{value:.3g}" if np.isfinite(value) else "-"


def _signed(value: float) -> str:
    return f"{value:+.4f}" if np.isfinite(value) else "-"


def claims_markdown(rows: Sequence[TaskRecord], benchmarks: Sequence[str], methods: Sequence[str],
                    reference: str = "m2") -> str:
    """Four Markdown tables: the share of runs above :data:`FIT_THRESHOLD`, each method's median
    difference from ``reference`` with its interval (left out when the study has no
    ``reference``), the median CPU seconds of a run, and the median Floquet radii of
    each benchmark's reduced model with both deltas."""
    labels = [method_label(m, tuner_of(rows, benchmarks[0], m) if benchmarks else "") for m in methods]
    header = "| benchmark | " + " | ".join(labels) + " |\n|---|" + "---|" * len(methods) + "\n"
    share = [f"| {benchmark_label(b)} | " + " | ".join(format_share(share_above(rows, b, m)) for m in methods) + " |\n"
             for b in benchmarks]
    others = [m for m in methods if m != reference]
    ref_label = method_label(reference, tuner_of(rows, benchmarks[0], reference) if benchmarks else "")
    differences = ""
    if reference in methods and others:  # a study without the reference has nothing to compare with it
        lines = ["| benchmark | " + " | ".join(l for m, l in zip(methods, labels) if m != reference)
                 + " |\n|---|" + "---|" * len(others) + "\n"]
        for b in benchmarks:
            cells = []
            for m in others:
                d = median_difference(rows, b, m, reference)
                cells.append(f"{_signed(d.difference)} [{_signed(d.low)}, {_signed(d.high)}]" if d.runs else "-")
            lines.append(f"| {benchmark_label(b)} | " + " | ".join(cells) + " |\n")
        differences = (f"\n### Median Fit minus {ref_label}'s, with a {100 * CONFIDENCE:.0f}% bootstrap interval\n\n"
                       + "".join(lines))
    cost = [f"| {benchmark_label(b)} | " + " | ".join(
        f"{c:.2f}" if np.isfinite(c := median_cpu_seconds(rows, b, m)) else "-" for m in methods) + " |\n"
        for b in benchmarks]
    radii = [f"| {benchmark_label(b)} | " + " | ".join(map(_radius, median_floquet_radii(rows, b))) + " |\n"
             for b in benchmarks]
    return (f"### Runs with a Fit above {FIT_THRESHOLD:g}\n\n" + header + "".join(share)
            + differences
            + "\n### Median CPU seconds per run (simulating its data, fitting, and simulating and scoring the reduced model)\n\n"
            + header + "".join(cost)
            + "\n### Floquet radius of the reduced model's error dynamics along the orbit (below 1: attractive)\n\n"
            + "| benchmark | the benchmark's delta | design_delta's |\n|---|---|---|\n" + "".join(radii))
