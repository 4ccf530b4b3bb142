"""The study's report: Fit table, box plots (Fig. 4 style), time histories (Fig. 5 style).

Everything is drawn from the results store, so ``momentmatch report DIR`` rebuilds
the report of any study, finished or not.
"""

from __future__ import annotations

import csv
import html
import os
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from .. import benchmarks as registry_of_benchmarks
from ..errors import MomentMatchError, ValidationError
from . import methods as registry
from .records import COLUMNS, TaskRecord, to_csv
from .store import ResultStore

#: Below this Fit, box plots switch to a symmetric-log axis.
_FIT_FLOOR = -1.0


@dataclass(frozen=True)
class FitSummary:
    """Median, min and max Fit of one (benchmark, method) over its finished runs."""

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
        return registry_of_benchmarks.get(key).name
    except (MomentMatchError, ImportError, AttributeError):
        return key


def _tuner(rows: Sequence[TaskRecord], benchmark: str, method: str) -> str:
    return "/".join(sorted({r.tuner for r in rows if r.benchmark == benchmark and r.method == method and r.tuner}))


def _fits(rows: Sequence[TaskRecord], benchmark: str, method: str) -> np.ndarray:
    return np.array([r.fit for r in rows if r.benchmark == benchmark and r.method == method and r.status == "done"],
                    dtype=float)


def _median_outside(rows: Sequence[TaskRecord]) -> float:
    shares = [r.outside_share for r in rows if r.status == "done" and r.outside_share is not None]
    return float(np.median(shares)) if shares else float("nan")


def _percent(share: float) -> str:
    return f"{100 * share:.0f}%" if np.isfinite(share) else "-"


def summarize(rows: Sequence[TaskRecord], benchmarks: Sequence[str], methods: Sequence[str]) -> list[FitSummary]:
    """One :class:`FitSummary` per (benchmark, method), in the study's order."""
    out = []
    for bench in benchmarks:
        for method in methods:
            mine = [r for r in rows if r.benchmark == bench and r.method == method]
            fits = _fits(rows, bench, method)
            nan = float("nan")
            out.append(FitSummary(
                bench, method,
                float(np.median(fits)) if fits.size else nan,
                float(fits.min()) if fits.size else nan,
                float(fits.max()) if fits.size else nan,
                int(fits.size), sum(r.status == "failed" for r in mine),
                sum(bool(r.rom_attractive) for r in mine if r.status == "done"),
                _tuner(rows, bench, method),
                _median_outside(mine),
            ))
    return out


def _best(summaries: Sequence[FitSummary]) -> dict[str, float]:
    best: dict[str, float] = {}
    for s in summaries:
        if np.isfinite(s.median) and s.median > best.get(s.benchmark, -np.inf):
            best[s.benchmark] = s.median
    return best


def _fmt(value: float) -> str:
    if value is None or not np.isfinite(value):
        return "-"
    return f"{value:.4f}" if abs(value) < 1e4 else f"{value:.3e}"


def print_table(summaries: Sequence[FitSummary], console=None) -> None:
    """Print the median/min/max Fit table with rich; the best median per benchmark in bold."""
    from rich.console import Console
    from rich.table import Table

    console = console or Console()
    table = Table(title="Fit index (17) over the Monte Carlo runs")
    for column in ("benchmark", "method", "median", "min", "max", "runs done", "failed", "ROM attractive",
                   "outside data"):
        table.add_column(column, justify="left" if column in ("benchmark", "method") else "right")
    best = _best(summaries)
    for s in summaries:
        table.add_row(benchmark_label(s.benchmark), s.label, _fmt(s.median), _fmt(s.minimum), _fmt(s.maximum),
                      str(s.done), str(s.failed), f"{s.attractive}/{s.done}", _percent(s.outside),
                      style="bold" if s.median == best.get(s.benchmark) else None)
    console.print(table)


def export_csv(path: str | os.PathLike, rows: Sequence[TaskRecord]) -> None:
    """One row per (benchmark, method, run), one column per record field; a failed run has its error and no Fit."""
    folder = Path(path).parent
    if not folder.is_dir():
        raise ValidationError(f"path: the folder {folder} of {path} does not exist; create it or name another file")
    tmp = Path(f"{path}.tmp")
    with open(tmp, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(to_csv(r) for r in rows)
    os.replace(tmp, path)  # atomic: a reader never sees a half-written file


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_boxplots(paths: Sequence[Path], rows: Sequence[TaskRecord], benchmarks: Sequence[str], methods: Sequence[str]) -> None:
    """Fig. 4 style: per benchmark, one box of Fits per method, side by side, the median written on it.

    A benchmark whose Fits fall below -1 (S1 as printed extrapolates) gets a
    symmetric-log axis, so that every run stays visible.
    """
    fig = boxplot_figure(rows, benchmarks, methods)
    for path in paths:
        fig.savefig(path, dpi=130)
    _pyplot().close(fig)


def boxplot_figure(rows: Sequence[TaskRecord], benchmarks: Sequence[str], methods: Sequence[str]):
    """The figure of :func:`plot_boxplots`, not yet saved."""
    plt = _pyplot()
    # At least 7 inches wide, so that the title fits above a single benchmark.
    fig, axes = plt.subplots(1, len(benchmarks), figsize=(max(4.2 * len(benchmarks), 7.0), 4.2), squeeze=False)
    for ax, bench in zip(axes[0], benchmarks):
        fits = [_fits(rows, bench, m) for m in methods]
        boxes = ax.boxplot([f if f.size else np.array([np.nan]) for f in fits], patch_artist=True, widths=0.6,
                           medianprops={"color": "black"})
        ax.set_xticks(range(1, len(methods) + 1), [method_label(m, _tuner(rows, bench, m)) for m in methods])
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
                ax.annotate(_fmt(median), (k, median), xytext=(0, 4), textcoords="offset points", ha="center",
                            va="bottom", fontsize=8, fontweight="bold", bbox={"fc": "white", "alpha": 0.8, "lw": 0})
        ax.set_title(benchmark_label(bench))
        ax.grid(axis="y", alpha=0.3)
    fig.suptitle("Fit over the Monte Carlo runs (median on each box)")
    fig.tight_layout()
    return fig


def plot_time_histories(paths: Sequence[Path], store: ResultStore, rows: Sequence[TaskRecord], benchmarks: Sequence[str],
                        methods: Sequence[str]) -> None:
    """Fig. 5 style: true output dashed, the median-Fit model solid, the min-max band shaded."""
    plt = _pyplot()
    fig, axes = plt.subplots(len(benchmarks), len(methods), figsize=(4.0 * len(methods), 2.8 * len(benchmarks)),
                             squeeze=False, sharex="row")
    for i, bench in enumerate(benchmarks):
        truth = store.truth(bench)
        for j, method in enumerate(methods):
            ax = axes[i][j]
            ax.set_title(f"{benchmark_label(bench)} - {method_label(method, _tuner(rows, bench, method))}", fontsize=9)
            if truth is None:
                ax.text(0.5, 0.5, "no finished run", transform=ax.transAxes, ha="center")
                continue
            t, y = truth
            done = [r for r in rows if r.benchmark == bench and r.method == method and r.status == "done"]
            outputs = [(r, store.output(bench, method, r.run)) for r in done]
            outputs = [(r, o) for r, o in outputs if o is not None]
            colour = registry.colour(method)
            median_out = None
            if outputs:
                stack = np.array([o for _, o in outputs])
                ax.fill_between(t, stack.min(axis=0), stack.max(axis=0), color=colour, alpha=0.25, lw=0, label="min-max")
                fits = np.array([r.fit for r, _ in outputs])
                median_row, median_out = outputs[int(np.argmin(np.abs(fits - np.median(fits))))]
                ax.plot(t, median_out, color=colour, lw=1.4, label=f"median Fit {_fmt(median_row.fit)}")
            ax.plot(t, y, "k--", lw=1.0, label="true y")
            # Keep the truth readable when an extrapolating model leaves its range.
            pad = 0.5 * max(float(np.ptp(y)), 1e-6)
            low, high = float(y.min()) - pad, float(y.max()) + pad
            ax.set_ylim(low, high)
            if median_out is not None and (median_out.min() < low or median_out.max() > high):
                ax.text(0.02, 0.04, "median model leaves this range", transform=ax.transAxes, fontsize=7, color=colour)
            ax.legend(fontsize=6, loc="best")
            if i == len(benchmarks) - 1:
                ax.set_xlabel("t [s]")
    fig.tight_layout()
    for path in paths:
        fig.savefig(path, dpi=120)
    plt.close(fig)


def _markdown_table(summaries: Sequence[FitSummary]) -> str:
    best = _best(summaries)
    lines = ["| benchmark | method | median | min | max | runs done | failed | ROM attractive | outside data |",
             "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for s in summaries:
        median = _fmt(s.median)
        if s.median == best.get(s.benchmark):
            median = f"**{median}**"
        lines.append(f"| {benchmark_label(s.benchmark)} | {s.label} | {median} | {_fmt(s.minimum)} | {_fmt(s.maximum)} "
                     f"| {s.done} | {s.failed} | {s.attractive}/{s.done} | {_percent(s.outside)} |")
    return "\n".join(lines) + "\n"


def _write_table_csv(path: Path, summaries: Sequence[FitSummary]) -> None:
    best = _best(summaries)
    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(["benchmark", "method", "tuner", "median", "min", "max", "runs_done", "failed", "rom_attractive",
                         "outside_share", "best"])
        for s in summaries:
            writer.writerow([s.benchmark, s.method, s.tuner, repr(s.median), repr(s.minimum), repr(s.maximum), s.done, s.failed,
                             s.attractive, repr(s.outside), str(s.median == best.get(s.benchmark)).lower()])


def _attractivity(rows: Sequence[TaskRecord], benchmarks: Sequence[str]) -> list[tuple[str, int, int]]:
    out = []
    for bench in benchmarks:
        checked = [r for r in rows if r.benchmark == bench and r.rom_attractive is not None]
        out.append((bench, sum(r.rom_attractive for r in checked), len(checked)))
    return out


def write_report(folder: str | os.PathLike, store: ResultStore) -> Path:
    """Write ``folder/report/``: figures (PNG, SVG), the table (Markdown, CSV), index.html."""
    config = store.config() or {}
    rows = store.rows()
    benchmarks = list(config.get("benchmarks") or dict.fromkeys(r.benchmark for r in rows))
    methods = list(config.get("methods") or dict.fromkeys(r.method for r in rows))
    out = Path(folder) / "report"
    out.mkdir(parents=True, exist_ok=True)
    summaries = summarize(rows, benchmarks, methods)
    plot_boxplots([out / "boxplots.png", out / "boxplots.svg"], rows, benchmarks, methods)
    plot_time_histories([out / "time_histories.png", out / "time_histories.svg"], store, rows, benchmarks, methods)
    table = _markdown_table(summaries)
    failed = [r for r in rows if r.status == "failed"]
    attract = _attractivity(rows, benchmarks)
    md = [f"# Study {config.get('name', '')}\n", table, "\n## ROM attractivity\n"]
    md += [f"- {b}: {a}/{n} runs attractive\n" for b, a, n in attract]
    md.append("\n## Failed runs\n")
    md += [f"- {r.benchmark} {r.method} run {r.run}: {r.error}\n" for r in failed] or ["- none\n"]
    (out / "fit_table.md").write_text(table)
    _write_table_csv(out / "fit_table.csv", summaries)
    (out / "report.md").write_text("".join(md))
    (out / "index.html").write_text(_html(config, summaries, attract, failed))
    return out


def _study_line(config: dict) -> str:
    """The study's description (when it has one), its runs and its seed, HTML-escaped."""
    description = str(config.get("description") or "").strip()
    lead = f"{html.escape(description)} &mdash; " if description else ""
    return f"{lead}{config.get('runs', '?')} runs, seed {config.get('seed', '?')}"


def _html(config: dict, summaries: Sequence[FitSummary], attract, failed: Sequence[TaskRecord]) -> str:
    best = _best(summaries)
    esc = html.escape
    body = []
    for s in summaries:
        cell = _fmt(s.median)
        cell = f"<b>{cell}</b>" if s.median == best.get(s.benchmark) else cell
        body.append(f"<tr><td>{esc(benchmark_label(s.benchmark))}</td><td>{esc(s.label)}</td><td>{cell}</td>"
                    f"<td>{_fmt(s.minimum)}</td><td>{_fmt(s.maximum)}</td><td>{s.done}</td><td>{s.failed}</td>"
                    f"<td>{s.attractive}/{s.done}</td><td>{_percent(s.outside)}</td></tr>")
    attract_items = "".join(f"<li>{esc(b)}: {a}/{n} runs attractive</li>" for b, a, n in attract)
    failed_items = "".join(f"<li>{esc(r.benchmark)} {esc(r.method)} run {r.run}: {esc(r.error or '')}</li>"
                           for r in failed) or "<li>none</li>"
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>momentmatch study {esc(str(config.get('name', '')))}</title>
<style>body{{font-family:sans-serif;margin:2em;max-width:1400px}}table{{border-collapse:collapse}}
td,th{{border:1px solid #ccc;padding:4px 8px;text-align:right}}td:first-child,td:nth-child(2){{text-align:left}}
img{{max-width:100%;border:1px solid #eee}}</style></head>
<body>
<h1>Study {esc(str(config.get('name', '')))}</h1>
<p>{_study_line(config)}.
Fit index (17): median, min and max over the finished runs; the best median per benchmark in bold.
"Outside data": the median share of test-window states farther than 3 data spacings from the
data the moment was fitted on, where it is extrapolated.</p>
<table><tr><th>benchmark</th><th>method</th><th>median</th><th>min</th><th>max</th><th>runs done</th><th>failed</th>
<th>ROM attractive</th><th>outside data</th></tr>
{''.join(body)}
</table>
<h2>Box plots</h2><img src="boxplots.png" alt="Fit box plots">
<h2>Time histories</h2><img src="time_histories.png" alt="time histories">
<h2>ROM attractivity</h2><ul>{attract_items}</ul>
<h2>Failed runs</h2><ul>{failed_items}</ul>
<script>
window.addEventListener("load", function () {{
  var imgs = Array.from(document.images);
  var ok = imgs.filter(function (i) {{ return i.complete && i.naturalWidth > 0; }}).length;
  document.body.setAttribute("data-images-loaded", ok + "/" + imgs.length);
}});
</script>
</body></html>
"""


def copy_figures(folder: str | os.PathLike) -> None:
    """Also put the PNG figures at the top of the output folder, next to fits.csv."""
    report = Path(folder) / "report"
    for name in ("boxplots.png", "time_histories.png"):
        shutil.copyfile(report / name, Path(folder) / name)
