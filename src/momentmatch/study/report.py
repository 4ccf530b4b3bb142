"""The study's report: Fit table, box plots and time histories, written from the results store.

Everything is drawn from the store, so ``momentmatch report DIR`` rebuilds the
report of any study, finished or not: ``DIR/report/`` holds the figures (PNG,
SVG), the table (Markdown, CSV) and ``index.html``; ``fits.csv`` has one row per run.
The time histories draw a few runs; those whose outputs the store lacks (records
imported from a fits.csv) are computed again from their seeds, and
``recomputed.csv`` says whether each Fit came out the same.
"""

from __future__ import annotations

import hashlib
import html
import json
import os
import shutil
from pathlib import Path
from typing import Sequence

from ..csv_io import write_csv
from ..errors import ValidationError
from ..pages import figure_section, write_page
from .claims import claims_markdown
from .figure_runs import figure_runs
from .figures import plot_boxplots, plot_reliability, plot_time_histories
from .records import COLUMNS, TaskRecord, to_csv
from .store import ResultStore
from .summary import (BandSummary, FitSummary, benchmark_label, best_medians, format_fit, format_share, summarize,
                      summarize_bands)


def print_table(summaries: Sequence[FitSummary], console=None) -> None:
    """Print the median/min/max Fit table with rich; the best median per benchmark in bold."""
    from rich.console import Console
    from rich.table import Table

    console = console or Console()
    table = Table(title="Fit index (17) over the Monte Carlo runs")
    for column in ("benchmark", "method", "median", "min", "max", "runs done", "failed", "ROM attractive",
                   "outside data"):
        table.add_column(column, justify="left" if column in ("benchmark", "method") else "right")
    best = best_medians(summaries)
    for s in summaries:
        table.add_row(benchmark_label(s.benchmark), s.label, format_fit(s.median), format_fit(s.minimum), format_fit(s.maximum),
                      str(s.done), str(s.failed), f"{s.attractive}/{s.done}", format_share(s.outside),
                      style="bold" if s.median == best.get(s.benchmark) else None)
    console.print(table)


def provenance_path(csv_path: str | os.PathLike) -> Path:
    """Where a fits.csv's provenance lies: beside it, named after it (``fits.csv`` -> ``fits.study.json``)."""
    path = Path(os.fspath(csv_path))
    return path.with_name(f"{path.stem}.study.json")


def file_sha256(path: str | os.PathLike) -> str:
    """SHA-256 of a file's bytes, in hex: what a provenance seals its fits.csv with."""
    return hashlib.sha256(Path(os.fspath(path)).read_bytes()).hexdigest()


def _machines(store: ResultStore) -> list:
    """The machines of the store's meta; a store of 0.2 kept only the last one, and its versions apart."""
    if store.meta("machines"):
        return json.loads(store.meta("machines"))
    last = json.loads(store.meta("machine") or "null")
    return [{**last, "versions": json.loads(store.meta("versions") or "{}")}] if last else []


def export_csv(path: str | os.PathLike, store: ResultStore) -> None:
    """The store's records as a fits.csv, with its provenance beside it (:func:`provenance_path`).

    One row per (benchmark, method, run), one column per record field; a failed run
    has its error and no Fit. The provenance holds the configuration and its hash,
    the SHA-256 of the CSV, and every machine and set of versions that ran part of
    the study: what ``import_records`` checks.

    Raises
    ------
    ValidationError
        On ``path`` when the provenance's file exists and momentmatch did not write it.
    """
    target = provenance_path(path)
    if target.exists():
        try:
            ours = "config_hash" in json.loads(target.read_text())
        except (OSError, ValueError, TypeError):
            ours = False
        if not ours:
            raise ValidationError("path", f"{target} exists and is not a study's provenance; writing {path} would "
                                  "replace it: name another CSV, or move that file")
    cells = [to_csv(r) for r in store.rows()]
    write_csv(path, COLUMNS, ([row[c] for c in COLUMNS] for row in cells))
    provenance = {"name": (store.config() or {}).get("name"), "config_hash": store.meta("config_hash"),
                  "config": store.config(), "machines": _machines(store),
                  "fits_sha256": file_sha256(path)}
    tmp = target.with_name(f"{target.name}.tmp")
    tmp.write_text(json.dumps(provenance, indent=2, sort_keys=True) + "\n")
    os.replace(tmp, target)


def fit_table_markdown(summaries: Sequence[FitSummary]) -> str:
    """The Fit table in Markdown: median (the best of each benchmark in bold), min, max, runs, attractivity."""
    best = best_medians(summaries)
    lines = ["| benchmark | method | median | min | max | runs done | failed | ROM attractive | outside data |",
             "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for s in summaries:
        median = format_fit(s.median)
        if s.median == best.get(s.benchmark):
            median = f"**{median}**"
        lines.append(f"| {benchmark_label(s.benchmark)} | {s.label} | {median} | {format_fit(s.minimum)} | {format_fit(s.maximum)} "
                     f"| {s.done} | {s.failed} | {s.attractive}/{s.done} | {format_share(s.outside)} |")
    return "\n".join(lines) + "\n"


def band_table_markdown(bands: Sequence[BandSummary]) -> str:
    """The bands' table in Markdown: the observed coverage of the nominal 95% band, pooled and per run."""
    lines = ["| benchmark | method | runs | 95% band coverage | per run, median [IQR] | median std / abs error |",
             "| --- | --- | ---: | ---: | --- | ---: |"]
    for b in bands:
        lines.append(f"| {benchmark_label(b.benchmark)} | {b.label} | {b.runs} | {b.pooled:.3f} | {b.median:.3f} "
                     f"[{b.lower:.3f}, {b.upper:.3f}] | {b.std_per_error:.2f} |")
    return "\n".join(lines) + "\n"


def _write_table_csv(path: Path, summaries: Sequence[FitSummary]) -> None:
    best = best_medians(summaries)
    header = ["benchmark", "method", "tuner", "median", "min", "max", "runs_done", "failed", "rom_attractive",
              "outside_share", "best"]
    write_csv(path, header, ([s.benchmark, s.method, s.tuner, s.median, s.minimum, s.maximum, s.done, s.failed,
                              s.attractive, s.outside, str(s.median == best.get(s.benchmark)).lower()]
                             for s in summaries))


def _attractivity(rows: Sequence[TaskRecord], benchmarks: Sequence[str]) -> list[tuple[str, int, int]]:
    out = []
    for bench in benchmarks:
        checked = [r for r in rows if r.benchmark == bench and r.rom_attractive is not None]
        out.append((bench, sum(r.rom_attractive for r in checked), len(checked)))
    return out


#: The columns of report/recomputed.csv: the drawn runs computed again, against their records.
RECOMPUTED_COLUMNS = ("benchmark", "method", "run", "role", "recorded_fit", "recomputed_fit", "identical", "error")


def write_report(folder: str | os.PathLike, store: ResultStore, recompute: bool = False) -> Path:
    """Write ``folder/report/``: figures (PNG, SVG), the table (Markdown, CSV), the claims (:mod:`.claims`), index.html.

    With ``recompute``, a drawn run of the time histories whose output the store
    lacks is computed again from its seed (:mod:`.figure_runs`); by default it is
    left out of the figure. ``recomputed.csv`` lists every run computed again so
    far, and whether its Fit came out identical.
    """
    config = store.config() or {}
    rows = store.rows()
    benchmarks = list(config.get("benchmarks") or dict.fromkeys(r.benchmark for r in rows))
    methods = list(config.get("methods") or dict.fromkeys(r.method for r in rows))
    out = Path(folder) / "report"
    out.mkdir(parents=True, exist_ok=True)
    summaries = summarize(rows, benchmarks, methods)
    plot_boxplots([out / "boxplots.png", out / "boxplots.svg"], rows, benchmarks, methods)
    drawn = figure_runs(store, rows, benchmarks, methods, config.get("methods") or {}, recompute=recompute)
    plot_time_histories([out / "time_histories.png", out / "time_histories.svg"], store, rows, benchmarks, methods, drawn)
    recomputed = sorted(store.recomputed().items())
    write_csv(out / "recomputed.csv", RECOMPUTED_COLUMNS,
              ([*key, v["role"], v["recorded_fit"], "" if v["recomputed_fit"] is None else v["recomputed_fit"],
                str(v["identical"]).lower(), v["error"]] for key, v in recomputed))
    table = fit_table_markdown(summaries)
    claims = claims_markdown(rows, benchmarks, methods)
    failed = [r for r in rows if r.status == "failed"]
    attract = _attractivity(rows, benchmarks)
    md = [f"# Study {config.get('name', '')}\n", table, "\n## The paper's claims\n\n", claims,
          "\n## ROM attractivity\n"]
    md += [f"- {b}: {a}/{n} runs attractive\n" for b, a, n in attract]
    bands = summarize_bands(rows, benchmarks, methods)
    if bands:
        plot_reliability([out / "reliability.png", out / "reliability.svg"], bands)
        md += ["\n## Uncertainty bands\n\nThe share of the test states where the noise-free output lies in the "
               "estimate's nominal 95% band, W_hat +- 1.96 std (`predict(omega, return_std=True)`); "
               "reliability.png has every nominal level.\n\n", band_table_markdown(bands)]
    md.append("\n## Time histories computed again\n")
    md += [f"- {b} {m} run {run} ({v['role']}): recorded Fit {v['recorded_fit']!r}, "
           + (f"failed when run again: {v['error']}" if v["recomputed_fit"] is None else
              f"now {v['recomputed_fit']!r}, {'identical' if v['identical'] else 'different'}") + "\n"
           for (b, m, run), v in recomputed] or ["- none: every drawn run's output was stored\n"]
    md.append("\n## Failed runs\n")
    md += [f"- {r.benchmark} {r.method} run {r.run}: {r.error}\n" for r in failed] or ["- none\n"]
    (out / "fit_table.md").write_text(table)
    (out / "claims.md").write_text(claims)
    _write_table_csv(out / "fit_table.csv", summaries)
    (out / "report.md").write_text("".join(md))
    write_page(out / "index.html", f"momentmatch study {config.get('name', '')}", _html(config, summaries, attract, failed))
    return out


def _study_line(config: dict) -> str:
    """The study's description (when it has one), its runs and its seed, HTML-escaped."""
    description = str(config.get("description") or "").strip()
    lead = f"{html.escape(description)} &mdash; " if description else ""
    return f"{lead}{config.get('runs', '?')} runs, seed {config.get('seed', '?')}"


def _html(config: dict, summaries: Sequence[FitSummary], attract, failed: Sequence[TaskRecord]) -> str:
    best = best_medians(summaries)
    esc = html.escape
    body = []
    for s in summaries:
        cell = format_fit(s.median)
        cell = f"<b>{cell}</b>" if s.median == best.get(s.benchmark) else cell
        body.append(f"<tr><td>{esc(benchmark_label(s.benchmark))}</td><td>{esc(s.label)}</td><td>{cell}</td>"
                    f"<td>{format_fit(s.minimum)}</td><td>{format_fit(s.maximum)}</td><td>{s.done}</td><td>{s.failed}</td>"
                    f"<td>{s.attractive}/{s.done}</td><td>{format_share(s.outside)}</td></tr>")
    attract_items = "".join(f"<li>{esc(b)}: {a}/{n} runs attractive</li>" for b, a, n in attract)
    failed_items = "".join(f"<li>{esc(r.benchmark)} {esc(r.method)} run {r.run}: {esc(r.error or '')}</li>"
                           for r in failed) or "<li>none</li>"
    return f"""<h1>Study {esc(str(config.get('name', '')))}</h1>
<p>{_study_line(config)}.
Fit index (17): median, min and max over the finished runs; the best median per benchmark in bold.
"Outside data": the median share of test-window states farther than 3 data spacings from the
data the moment was fitted on, where it is extrapolated.</p>
<table><tr><th>benchmark</th><th>method</th><th>median</th><th>min</th><th>max</th><th>runs done</th><th>failed</th>
<th>ROM attractive</th><th>outside data</th></tr>
{''.join(body)}
</table>
{figure_section("boxplots.png", "Box plots")}
{figure_section("time_histories.png", "Time histories")}
<h2>ROM attractivity</h2><ul>{attract_items}</ul>
<h2>Failed runs</h2><ul>{failed_items}</ul>"""


def copy_figures(folder: str | os.PathLike) -> None:
    """Also put the PNG figures at the top of the output folder, next to fits.csv."""
    report = Path(folder) / "report"
    for name in ("boxplots.png", "time_histories.png", "reliability.png"):
        if (report / name).exists():  # the reliability diagram only where a method gave a band
            shutil.copyfile(report / name, Path(folder) / name)
