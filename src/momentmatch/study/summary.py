"""The study's summary: median, min and max Fit (17) of each (benchmark, method), and their labels."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .. import benchmarks as paper_benchmarks
from .. import methods as registry
from ..errors import MomentMatchError
from .records import TaskRecord


@dataclass(frozen=True)
class FitSummary:
    """Median, min and max Fit of one (benchmark, method) over its finished runs.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from momentmatch.study import StudyConfig, run_study
    >>> config = StudyConfig(name="tiny", runs=2, seed=0, benchmarks=("s2",), methods={"m1": {}})
    >>> folder = tempfile.TemporaryDirectory()
    >>> (summary,) = run_study(config, Path(folder.name) / "tiny", workers=1).summary
    >>> summary.label, summary.done, summary.failed
    ('M1', 2, 0)
    >>> bool(summary.minimum <= summary.median <= summary.maximum)
    True
    >>> folder.cleanup()
    """

    benchmark: str
    method: str
    median: float
    minimum: float
    maximum: float
    done: int
    failed: int
    attractive: int
    #: The tuner(s) of a neural method's runs, e.g. "glisr" or "fast"; empty for M1 and M2.
    tuner: str = ""
    #: Median over the finished runs of the share of test states outside the data region.
    outside: float = float("nan")

    @property
    def label(self) -> str:
        """The method's label with its tuner, e.g. "M3 (fast)"."""
        return method_label(self.method, self.tuner)


def method_label(method: str, tuner: str) -> str:
    """Display label of a method and the tuner its runs used."""
    return f"{registry.label(method)} ({tuner})" if tuner else registry.label(method)


def benchmark_label(key: str) -> str:
    """Display name of a benchmark: its ``Benchmark.name``, also for a ``module:attribute`` key.

    A key that no longer resolves (a store read on another machine) is shown as it is.
    """
    if ":" not in key:
        return key
    try:
        return paper_benchmarks.get(key).name
    except (MomentMatchError, ImportError, AttributeError):
        return key


def tuner_of(rows: Sequence[TaskRecord], benchmark: str, method: str) -> str:
    return "/".join(sorted({r.tuner for r in rows if r.benchmark == benchmark and r.method == method and r.tuner}))


def fits_of(rows: Sequence[TaskRecord], benchmark: str, method: str) -> np.ndarray:
    return np.array([r.fit for r in rows if r.benchmark == benchmark and r.method == method and r.status == "done"],
                    dtype=float)


def _median_outside(rows: Sequence[TaskRecord]) -> float:
    shares = [r.outside_share for r in rows if r.status == "done" and r.outside_share is not None]
    return float(np.median(shares)) if shares else float("nan")


def format_share(share: float) -> str:
    return f"{100 * share:.0f}%" if np.isfinite(share) else "-"


def summarize(rows: Sequence[TaskRecord], benchmarks: Sequence[str], methods: Sequence[str]) -> list[FitSummary]:
    """One :class:`FitSummary` per (benchmark, method), in the study's order."""
    out = []
    for bench in benchmarks:
        for method in methods:
            mine = [r for r in rows if r.benchmark == bench and r.method == method]
            fits = fits_of(rows, bench, method)
            nan = float("nan")
            out.append(FitSummary(
                bench, method,
                float(np.median(fits)) if fits.size else nan,
                float(fits.min()) if fits.size else nan,
                float(fits.max()) if fits.size else nan,
                int(fits.size), sum(r.status == "failed" for r in mine),
                sum(bool(r.rom_attractive) for r in mine if r.status == "done"),
                tuner_of(rows, bench, method),
                _median_outside(mine),
            ))
    return out


def best_medians(summaries: Sequence[FitSummary]) -> dict[str, float]:
    best: dict[str, float] = {}
    for s in summaries:
        if np.isfinite(s.median) and s.median > best.get(s.benchmark, -np.inf):
            best[s.benchmark] = s.median
    return best


def format_fit(value: float) -> str:
    if value is None or not np.isfinite(value):
        return "-"
    return f"{value:.4f}" if abs(value) < 1e4 else f"{value:.3e}"


@dataclass(frozen=True)
class BandSummary:
    """The observed coverage of the nominal 95% bands of one (benchmark, method) over its runs (issue 37).

    ``runs`` counts the finished runs whose estimator gave a standard deviation.
    """

    benchmark: str
    method: str
    runs: int
    #: The share of all the runs' test states inside the 95% band (every run has as many): the mean of the runs'.
    pooled: float
    #: Median and quartiles over the runs of the share of test states inside the 95% band.
    median: float
    lower: float
    upper: float
    #: Median over the runs of each run's median std / |W - W_hat|.
    std_per_error: float
    #: Per nominal level (records.BAND_LEVELS, as text), the observed coverage pooled over the runs.
    reliability: dict
    tuner: str = ""

    @property
    def label(self) -> str:
        return method_label(self.method, self.tuner)


def summarize_bands(rows: Sequence[TaskRecord], benchmarks: Sequence[str], methods: Sequence[str]) -> list[BandSummary]:
    """One :class:`BandSummary` per (benchmark, method) with at least one run that recorded a band."""
    out = []
    for bench in benchmarks:
        for method in methods:
            mine = [r for r in rows if r.benchmark == bench and r.method == method and r.status == "done"
                    and r.band_coverage is not None]
            if not mine:
                continue
            shares = np.array([r.band_coverage for r in mine])
            ratios = np.array([r.std_per_error for r in mine if r.std_per_error is not None], dtype=float)
            levels = sorted({level for r in mine for level in r.band_reliability}, key=float)
            reliability = {level: float(np.mean([r.band_reliability[level] for r in mine
                                                 if level in r.band_reliability])) for level in levels}
            out.append(BandSummary(bench, method, len(mine), float(np.mean(shares)), float(np.median(shares)),
                                   float(np.quantile(shares, 0.25)), float(np.quantile(shares, 0.75)),
                                   float(np.median(ratios)) if ratios.size else float("nan"), reliability,
                                   tuner_of(rows, bench, method)))
    return out
