"""The study's outputs: the Fit table, fits.csv, and the Fig. 4 and Fig. 5 style figures."""

from __future__ import annotations

import csv
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from .methods import method_label
from .runner import MethodResult, TaskResult

CSV_COLUMNS = [
    "benchmark", "method", "run", "seed", "status", "fit", "rom_attractive",
    "seconds", "hyperparameters", "warnings", "error",
]

#: Fig. 4/5 colours: state-of-the-art methods red, neural ones blue.
_COLOURS = {"m1": "#c0392b", "m2": "#e74c3c", "m3": "#1f4e9c", "m4": "#3f7fd6"}

#: Below this Fit, box plots switch to a symmetric-log axis.
_FIT_FLOOR = -1.0


@dataclass(frozen=True)
class FitSummary:
    """Median, min and max Fit of one (benchmark, method) over its successful runs."""

    benchmark: str
    method: str
    median: float
    minimum: float
    maximum: float
    ok: int
    failed: int
    attractive: int


def summarize(results: Iterable[MethodResult], benchmarks: Sequence[str], methods: Sequence[str]) -> list[FitSummary]:
    """One :class:`FitSummary` per (benchmark, method), in the study's order."""
    results = list(results)
    out = []
    for bench in benchmarks:
        for method in methods:
            rows = [r for r in results if r.benchmark == bench and r.method == method]
            fits = np.array([r.fit for r in rows if r.status == "ok"], dtype=float)
            nan = float("nan")
            out.append(FitSummary(
                bench, method,
                float(np.median(fits)) if fits.size else nan,
                float(fits.min()) if fits.size else nan,
                float(fits.max()) if fits.size else nan,
                int(fits.size), sum(r.status != "ok" for r in rows),
                sum(bool(r.rom_attractive) for r in rows if r.status == "ok"),
            ))
    return out


def write_fits_csv(path: str | os.PathLike, results: Iterable[MethodResult]) -> None:
    """Write ``fits.csv``: one row per (benchmark, method, run), failures with their message."""
    rows = sorted((r.row() for r in results), key=lambda r: (r["benchmark"], r["method"], r["run"]))
    tmp = Path(f"{path}.tmp")
    with open(tmp, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=CSV_COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    os.replace(tmp, path)  # atomic: a reader never sees a half-written file


def print_table(summaries: Sequence[FitSummary], console=None) -> None:
    """Print the median/min/max Fit table with rich; the best median per benchmark in bold."""
    from rich.console import Console
    from rich.table import Table

    console = console or Console()
    table = Table(title="Fit index (17) over the Monte Carlo runs")
    for column in ("benchmark", "method", "median", "min", "max", "runs ok", "failed", "ROM attractive"):
        table.add_column(column, justify="left" if column in ("benchmark", "method") else "right")
    best = {}
    for s in summaries:
        if np.isfinite(s.median) and (s.benchmark not in best or s.median > best[s.benchmark]):
            best[s.benchmark] = s.median
    for s in summaries:
        style = "bold" if np.isfinite(s.median) and s.median == best.get(s.benchmark) else None
        table.add_row(
            s.benchmark, method_label(s.method), _fmt(s.median), _fmt(s.minimum), _fmt(s.maximum),
            str(s.ok), str(s.failed), f"{s.attractive}/{s.ok}", style=style,
        )
    console.print(table)


def _fmt(value: float) -> str:
    if not np.isfinite(value):
        return "-"
    return f"{value:.4f}" if abs(value) < 1e4 else f"{value:.3e}"


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_boxplots(path: str | os.PathLike, results: Sequence[MethodResult], benchmarks: Sequence[str], methods: Sequence[str]) -> None:
    """Fig. 4 style: per benchmark, one box of Fits per method, the median written on it.

    A benchmark whose Fits fall below -1 (S1 as printed extrapolates) gets a
    symmetric-log axis, so that every run stays visible.
    """
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(benchmarks), figsize=(4.2 * len(benchmarks), 4.2), squeeze=False)
    for ax, bench in zip(axes[0], benchmarks):
        fits = [np.array([r.fit for r in results if r.benchmark == bench and r.method == m and r.status == "ok"], dtype=float)
                for m in methods]
        boxes = ax.boxplot([f if f.size else np.array([np.nan]) for f in fits], patch_artist=True, widths=0.6,
                           medianprops={"color": "black"})
        ax.set_xticks(range(1, len(methods) + 1), [method_label(m) for m in methods])
        for patch, method in zip(boxes["boxes"], methods):
            patch.set_facecolor(_COLOURS.get(method, "grey"))
            patch.set_alpha(0.55)
        finite = np.concatenate([f for f in fits if f.size] or [np.array([0.0])])
        if finite.min() < _FIT_FLOOR:
            ax.set_yscale("symlog", linthresh=1.0)
            ax.set_ylim(top=2.0)
            ax.set_ylabel("Fit (17), symmetric log scale")
        else:
            span = max(1.0 - finite.min(), 0.02)
            ax.set_ylim(finite.min() - 0.1 * span, 1.0 + 0.1 * span)
            ax.set_ylabel("Fit (17)")
        for k, f in enumerate(fits, start=1):
            if f.size:
                ax.annotate(_fmt(float(np.median(f))), (k, float(np.median(f))), xytext=(0, 4), textcoords="offset points",
                            ha="center", va="bottom", fontsize=8, fontweight="bold",
                            bbox={"fc": "white", "alpha": 0.8, "lw": 0})
        ax.set_title(bench)
        ax.grid(axis="y", alpha=0.3)
    fig.suptitle("Fit over the Monte Carlo runs (median on each box)")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def plot_time_histories(path: str | os.PathLike, tasks: Sequence[TaskResult], benchmarks: Sequence[str], methods: Sequence[str]) -> None:
    """Fig. 5 style: true output dashed, the median-Fit model solid, the min-max band shaded."""
    plt = _pyplot()
    fig, axes = plt.subplots(len(benchmarks), len(methods), figsize=(4.0 * len(methods), 2.8 * len(benchmarks)),
                             squeeze=False, sharex="row")
    for i, bench in enumerate(benchmarks):
        truth = next((t for t in tasks if t.task.benchmark == bench and t.y_test is not None), None)
        for j, method in enumerate(methods):
            ax = axes[i][j]
            ax.set_title(f"{bench} - {method_label(method)}", fontsize=9)
            if truth is None:
                ax.text(0.5, 0.5, "no successful run", transform=ax.transAxes, ha="center")
                continue
            t, y = truth.t_test, truth.y_test[:, 0]
            runs = [r for task in tasks if task.task.benchmark == bench for r in task.methods
                    if r.method == method and r.status == "ok" and r.y_hat is not None]
            colour = _COLOURS.get(method, "grey")
            if runs:
                stack = np.array([r.y_hat[:, 0] for r in runs])
                ax.fill_between(t, stack.min(axis=0), stack.max(axis=0), color=colour, alpha=0.25, lw=0, label="min-max")
                fits = np.array([r.fit for r in runs])
                median_run = runs[int(np.argmin(np.abs(fits - np.median(fits))))]
                ax.plot(t, median_run.y_hat[:, 0], color=colour, lw=1.4, label=f"median Fit {_fmt(median_run.fit)}")
            ax.plot(t, y, "k--", lw=1.0, label="true y")
            # Keep the truth readable when an extrapolating model leaves its range.
            pad = 0.5 * max(float(np.ptp(y)), 1e-6)
            ax.set_ylim(float(y.min()) - pad, float(y.max()) + pad)
            ax.legend(fontsize=6, loc="best")
            if i == len(benchmarks) - 1:
                ax.set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
