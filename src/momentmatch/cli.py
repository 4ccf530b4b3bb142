"""Command-line interface: ``momentmatch reproduce`` and ``momentmatch list``."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Sequence

from . import __version__, benchmarks
from .errors import MomentMatchError
from .study.config import load_preset, preset_names
from .study.methods import METHODS
from .study.report import plot_boxplots, plot_time_histories, print_table, summarize, write_fits_csv
from .study.runner import TaskResult, plan, run_local


def _names(text: str) -> list[str]:
    names = [part.strip() for part in text.split(",") if part.strip()]
    if not names:
        raise argparse.ArgumentTypeError("expected a comma-separated list of names")
    return names


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="momentmatch",
        description="Data-driven model order reduction by moment matching: the paper's Monte Carlo comparison.",
    )
    parser.add_argument("--version", action="version", version=f"momentmatch {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    rep = sub.add_parser("reproduce", help="run a Monte Carlo study and write its table and figures")
    rep.add_argument("--preset", default="quick", choices=preset_names(), help="study preset (default: quick)")
    rep.add_argument("--out", type=Path, default=None, help="output folder (default: results/PRESET)")
    rep.add_argument("--runs", type=int, default=None, help="number of Monte Carlo runs per benchmark")
    rep.add_argument("--benchmarks", type=_names, default=None, help="comma-separated benchmark names, e.g. s1,s2")
    rep.add_argument("--methods", type=_names, default=None, help="comma-separated method names among m1..m4")
    rep.add_argument("--seed", type=int, default=None, help="study seed (each run's seed derives from it)")
    rep.add_argument("--workers", type=int, default=None, help="local worker processes (default: one per core)")

    sub.add_parser("list", help="list the benchmarks, methods and presets")
    return parser


def _reproduce(args: argparse.Namespace) -> int:
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    config = load_preset(args.preset).with_overrides(
        runs=args.runs, benchmarks=args.benchmarks, methods=args.methods, seed=args.seed
    )
    if args.workers is not None and args.workers < 1:
        raise MomentMatchError(f"--workers: expected an integer >= 1, got {args.workers}")
    out = args.out or Path("results") / config.name
    out.mkdir(parents=True, exist_ok=True)
    console = Console()
    if not console.is_terminal:
        console = Console(width=120)  # logs and CI: do not squeeze the table to 80 columns
    tasks = plan(config)
    methods = list(config.methods)
    console.print(
        f"[bold]{config.name}[/]: {len(config.benchmarks)} benchmark(s) x {len(methods)} method(s) x "
        f"{config.runs} run(s), seed {config.seed} -> {out}"
    )
    finished: list[TaskResult] = []
    csv_path = out / "fits.csv"
    start = time.perf_counter()
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TextColumn("failed {task.fields[failed]}"),
               TimeElapsedColumn(), TimeRemainingColumn())
    with Progress(*columns, console=console, transient=False, disable=not console.is_terminal) as progress:
        bar = progress.add_task("runs", total=len(tasks), failed=0)

        def on_result(result: TaskResult) -> None:
            finished.append(result)
            # Rewritten after every run, so a stopped study keeps what finished.
            write_fits_csv(csv_path, [m for r in finished for m in r.methods])
            n_failed = sum(m.status != "ok" for r in finished for m in r.methods)
            progress.update(bar, advance=1, failed=n_failed)
            if not console.is_terminal:
                print(f"[{len(finished)}/{len(tasks)}] {result.task.benchmark} run {result.task.run} done, "
                      f"{n_failed} failed so far, {time.perf_counter() - start:.0f} s", flush=True)

        results = run_local(tasks, workers=args.workers, on_result=on_result)
    rows = [m for r in results for m in r.methods]
    print_table(summarize(rows, config.benchmarks, methods), console)
    plot_boxplots(out / "boxplots.png", rows, config.benchmarks, methods)
    plot_time_histories(out / "time_histories.png", results, config.benchmarks, methods)
    failures = [m for m in rows if m.status != "ok"]
    for m in failures[:10]:
        console.print(f"[red]failed[/] {m.benchmark} {m.method} run {m.run}: {m.error}")
    console.print(f"wrote {csv_path}, {out / 'boxplots.png'}, {out / 'time_histories.png'} "
                  f"in {time.perf_counter() - start:.1f} s")
    return 0


def _list() -> int:
    print("benchmarks:")
    for name in benchmarks.names():
        print(f"  {name:12s} {benchmarks.get(name).description}")
    print("methods:")
    for name, (_, _, text) in METHODS.items():
        print(f"  {name:12s} {text}")
    print("presets:")
    for name in preset_names():
        cfg = load_preset(name)
        print(f"  {name:12s} {cfg.description}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``momentmatch`` command."""
    args = _parser().parse_args(argv)
    try:
        if args.command == "reproduce":
            return _reproduce(args)
        return _list()
    except MomentMatchError as exc:
        print(f"momentmatch: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
