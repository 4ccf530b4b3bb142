"""The study's figures: Fit box plots (Fig. 4 style) and time histories (Fig. 5 style), from the store."""

from __future__ import annotations

from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from .. import methods as registry
from ..pages import pyplot
from .figure_runs import FigureRun
from .records import TaskRecord
from .store import ResultStore
from .summary import BandSummary, benchmark_label, fits_of, format_fit, method_label, tuner_of

#: Below this Fit, box plots switch to a symmetric-log axis.
_FIT_FLOOR = -1.0


def plot_boxplots(paths: Sequence[Path], rows: Sequence[TaskRecord], benchmarks: Sequence[str], methods: Sequence[str]) -> None:
    """Fig. 4 style: per benchmark, one box of Fits per method, side by side, the median written on it.

    A benchmark whose Fits fall below -1 (S1 as printed extrapolates) gets a
    symmetric-log axis, so that every run stays visible.
    """
    fig = boxplot_figure(rows, benchmarks, methods)
    for path in paths:
        fig.savefig(path, dpi=130)
    pyplot().close(fig)


def boxplot_figure(rows: Sequence[TaskRecord], benchmarks: Sequence[str], methods: Sequence[str]):
    """The figure of :func:`plot_boxplots`, not yet saved."""
    plt = pyplot()
    # At least 7 inches wide, so that the title fits above a single benchmark.
    fig, axes = plt.subplots(1, len(benchmarks), figsize=(max(4.2 * len(benchmarks), 7.0), 4.2), squeeze=False)
    for ax, bench in zip(axes[0], benchmarks):
        fits = [fits_of(rows, bench, m) for m in methods]
        boxes = ax.boxplot([f if f.size else np.array([np.nan]) for f in fits], patch_artist=True, widths=0.6,
                           medianprops={"color": "black"})
        ax.set_xticks(range(1, len(methods) + 1), [method_label(m, tuner_of(rows, bench, m)) for m in methods])
        for patch, method in zip(boxes["boxes"], methods):
            patch.set_facecolor(registry.colour(method))
            patch.set_alpha(0.55)
        finite = np.concatenate([f for f in fits if f.size] or [np.array([0.0])])
        if finite.min() < _FIT_FLOOR:
            ax.set_yscale("symlog", linthresh=1.0)
            ax.set_ylim(top=2.0)
            ax.set_ylabel("Fit (17), symmetric log scale")
        else:
            span = max(1.0 - finite.min(), 0.02)
            ax.set_ylim(finite.min() - 0.1 * span, 1.0)  # a Fit never exceeds 1
            ax.set_ylabel("Fit (17)")
        for k, f in enumerate(fits, start=1):
            if f.size:
                median = float(np.median(f))
                ax.annotate(format_fit(median), (k, median), xytext=(0, 4), textcoords="offset points", ha="center",
                            va="bottom", fontsize=8, fontweight="bold", bbox={"fc": "white", "alpha": 0.8, "lw": 0})
        ax.set_title(benchmark_label(bench))
        ax.grid(axis="y", alpha=0.3)
    fig.suptitle("Fit over the Monte Carlo runs (median on each box)")
    fig.tight_layout()
    return fig


def plot_reliability(paths: Sequence[Path], bands: Sequence[BandSummary]) -> None:
    """Reliability diagram: per benchmark, the observed coverage of each method's bands against the nominal level."""
    fig = reliability_figure(bands)
    for path in paths:
        fig.savefig(path, dpi=130)
    pyplot().close(fig)


def reliability_figure(bands: Sequence[BandSummary]):
    """The figure of :func:`plot_reliability`, not yet saved: the coverage pooled over the runs at each level."""
    plt = pyplot()
    benchmarks = list(dict.fromkeys(b.benchmark for b in bands))
    fig, axes = plt.subplots(1, len(benchmarks), figsize=(max(3.4 * len(benchmarks), 4.5), 3.6), squeeze=False,
                             sharey=True)
    for ax, bench in zip(axes[0], benchmarks):
        ax.plot([0, 1], [0, 1], color="0.6", lw=0.8, ls="--", label="calibrated")
        for k, b in enumerate(b for b in bands if b.benchmark == bench):
            levels = sorted(b.reliability, key=float)
            # A marker and a dash of its own as well: M1's and M2's colours are near.
            ax.plot([float(level) for level in levels], [b.reliability[level] for level in levels],
                    marker="osD^v"[k % 5], ls=("-", "--", "-.", ":")[k % 4], ms=3.5, color=registry.colour(b.method),
                    label=b.label)
        ax.set_title(benchmark_label(bench))
        ax.set_xlabel("nominal coverage")
        ax.set_xlim(0.4, 1.0)
        ax.set_ylim(0.0, 1.02)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("observed coverage (all runs)")
    axes[0][-1].legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    return fig


#: How each drawn run of Fig. 5 is drawn (figure_runs.ROLES).
_ROLE_STYLES = {"median": {"lw": 1.4, "ls": "-"}, "min": {"lw": 0.9, "ls": ":"}, "max": {"lw": 0.9, "ls": "-."}}


def plot_time_histories(paths: Sequence[Path], store: ResultStore, rows: Sequence[TaskRecord], benchmarks: Sequence[str],
                        methods: Sequence[str], drawn: Mapping[tuple[str, str], Sequence[FigureRun]]) -> None:
    """Fig. 5 style: the true output dashed, and the runs of median, minimum and maximum Fit of each method.

    ``drawn`` are those runs with their outputs (:func:`.figure_runs.figure_runs`).
    """
    plt = pyplot()
    fig, axes = plt.subplots(len(benchmarks), len(methods), figsize=(4.0 * len(methods), 2.8 * len(benchmarks)),
                             squeeze=False, sharex="row")
    for i, bench in enumerate(benchmarks):
        truth = store.truth(bench)
        for j, method in enumerate(methods):
            ax = axes[i][j]
            ax.set_title(f"{benchmark_label(bench)} - {method_label(method, tuner_of(rows, bench, method))}", fontsize=9)
            runs = drawn.get((bench, method), [])
            if truth is None or not runs:
                ax.text(0.5, 0.5, "no finished run", transform=ax.transAxes, ha="center")
                continue
            t, y = truth
            colour = registry.colour(method)
            for run in runs:
                ax.plot(t, run.y_hat, color=colour, label=run.label, **_ROLE_STYLES[run.role])
            ax.plot(t, y, "k--", lw=1.0, label="true y")
            # Keep the truth readable when an extrapolating model leaves its range.
            pad = 0.5 * max(float(np.ptp(y)), 1e-6)
            low, high = float(y.min()) - pad, float(y.max()) + pad
            ax.set_ylim(low, high)
            leaving = [run.role for run in runs if run.y_hat.min() < low or run.y_hat.max() > high]
            if leaving:
                ax.text(0.02, 0.04, f"{', '.join(leaving)} leave this range", transform=ax.transAxes, fontsize=7,
                        color=colour)
            ax.legend(fontsize=6, loc="best")
            if i == len(benchmarks) - 1:
                ax.set_xlabel("t [s]")
    fig.tight_layout()
    for path in paths:
        fig.savefig(path, dpi=120)
    plt.close(fig)
