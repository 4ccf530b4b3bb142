"""Command-line interface: ``momentmatch reproduce | status | export | report | list | fit | predict | follow``."""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time
import warnings
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from . import __version__, benchmarks, interrupts, progress, runtime
from .errors import FolderNotEmpty, MissingExtraError, MomentMatchError, ObjectNeeded, StudyNotFound, ValidationError
from .interrupts import Terminated, exit_status, stop_name
from .methods import METHODS
from .persist import listed
from .study.cluster import SlurmSettings
from .study.config import StudyConfig, load_config, load_preset, preset_names
from .study.report import export_csv, print_table, provenance_path, write_report
from .study.run import StudyPlan, run_study
from .study.runner import TaskResult
from .study.store import DB_NAME, ResultStore
from .study.summary import summarize
from .trajectory_check import TRAJECTORY_RTOL

#: Seconds between plain progress lines when the output is not a terminal.
PLAIN_PROGRESS_EVERY = 5.0


class _FlagError(MomentMatchError):
    """A library error re-worded for the command line: it names the flag."""


#: The keys of a study's [cluster] table that a flag of `reproduce` sets.
_CLUSTER_FLAGS = {"jobs": "--jobs", **{k: f"--slurm-{k}" for k in ("partition", "walltime", "memory", "account",
                                                                   "cores", "processes")}}

#: The one table from a library error's location (``exc.loc``) to what sets it on the command line, by the
#: library call that raised it: a location names that call's parameter. A location not listed keeps its
#: name (a key of a TOML file), and so does every location of an error found in a file (``exc.source``).
_FLAGS: dict[str, dict[tuple, str]] = {
    "load_config": {("path",): "--config"},
    "with_overrides": {("runs",): "--runs", ("seed",): "--seed", ("benchmarks",): "--benchmarks",
                       ("methods",): "--methods"},
    "SlurmSettings": {("cluster", key): flag for key, flag in _CLUSTER_FLAGS.items()},
    "run_study": {("scheduler",): "--scheduler", ("workers",): "--workers", ("out",): "--out", ("folder",): "--out",
                  ("cluster",): "--cluster", ("import_records",): "--import-records",
                  ("records",): "--import-records"},
    "open_existing": {("folder",): "DIR"},
    "export_csv": {("path",): "--csv"},
    "fit_csv": {("generator",): "--generator", ("delta",): "--delta", ("config",): "--config", ("out",): "--out",
                ("methods",): "--method", ("delimiter",): "--delimiter", ("decimal",): "--decimal"},
    "predict_csv": {("generator",): "--generator", ("out",): "--out", ("path",): "MODEL", ("omega",): "--omega",
                    ("delimiter",): "--delimiter", ("decimal",): "--decimal", ("return_std",): "--std"},
    "follow_csv": {("generator",): "--generator", ("config",): "--config", ("out",): "--out", ("data",): "FILE",
                   ("methods",): "--method", ("method",): "--method", ("window",): "--window",
                   ("terms",): "--config", ("selection",): "--config", ("sigmas",): "--config",
                   ("gammas",): "--config",
                   ("period",): "--period", ("idle_timeout",): "--idle-timeout", ("poll",): "--poll",
                   ("delimiter",): "--delimiter", ("decimal",): "--decimal"},
}

#: The exit status of ``momentmatch follow`` that ended after --idle-timeout, before the estimate converged.
FOLLOW_IDLE_STATUS = 3

#: The flag of each setting that an error's advice names (``exc.settings``).
_SETTING_FLAGS = {"delimiter": "--delimiter", "decimal": "--decimal", "trajectory_rtol": "--trajectory-rtol",
                  "new": "--new"}


def _flag_spelling(name: str, value) -> str:
    """A setting as the command line writes it: ``--decimal ','``, ``--trajectory-rtol none``, ``--new``."""
    flag = _SETTING_FLAGS[name]
    return flag if value is True else f"{flag} {'none' if value is None else repr(value)}"


def _as_flags(exc: MomentMatchError, call: str, hint: str = "") -> _FlagError:
    """``exc``, raised by the library's ``call``, in the flags' words: its location by :data:`_FLAGS`, its settings."""
    flag = None if exc.source else _FLAGS[call].get(exc.loc)
    return _FlagError(exc.message(flag, spelling=_flag_spelling) + hint)


def _names(text: str) -> list[str]:
    names = [part.strip() for part in text.split(",") if part.strip()]
    if not names:
        raise argparse.ArgumentTypeError("expected a comma-separated list of names")
    return names


def _rtol(text: str):
    if text.strip().lower() == "none":
        return None
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number or 'none', got {text!r}") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a positive number or 'none', got {text!r}")
    return value


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="momentmatch",
        description="Data-driven model order reduction by moment matching: the paper's Monte Carlo comparison.",
    )
    parser.add_argument("--version", action="version", version=f"momentmatch {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    rep = sub.add_parser("reproduce", help="run (or resume) a Monte Carlo study, then write its report")
    source = rep.add_mutually_exclusive_group()
    source.add_argument("--preset", default=None, choices=preset_names(), help="study preset (default: quick)")
    source.add_argument("--config", type=Path, default=None, help="a study of your own, in TOML")
    rep.add_argument("--out", type=Path, default=None, help="output folder (default: results/NAME)")
    rep.add_argument("--runs", type=int, default=None, help="number of Monte Carlo runs per benchmark")
    rep.add_argument("--benchmarks", type=_names, default=None,
                     help="comma-separated benchmark names (`momentmatch list` shows them: s1, s2, rl-ladder-1000, ...) or module:attribute")
    rep.add_argument("--methods", type=_names, default=None,
                     help=f"comma-separated method names among {', '.join(METHODS)}")
    rep.add_argument("--seed", type=int, default=None, help="study seed (each run's seed derives from it)")
    rep.add_argument("--workers", type=int, default=None,
                     help="local Dask worker processes (default: one per core; 1 runs in this process)")
    rep.add_argument("--scheduler", default=None, help="address of an existing Dask scheduler, e.g. tcp://HOST:8786")
    rep.add_argument("--cluster", choices=["slurm"], default=None,
                     help="run the workers as SLURM jobs (the slurm extra); excludes --workers and --scheduler")
    rep.add_argument("--jobs", type=int, default=None, help="SLURM jobs kept running (default 1)")
    for key, text in (("partition", "SLURM partition (default: the cluster's)"),
                      ("walltime", "wall time of a job, HH:MM:SS or D-HH:MM:SS (default 00:30:00)"),
                      ("memory", "memory of a job, with its unit (default 2GB)"),
                      ("account", "SLURM account to charge (default: yours)")):
        rep.add_argument(f"--slurm-{key}", default=None, help=text)
    rep.add_argument("--slurm-cores", type=int, default=None, help="cores of a job (default 1)")
    rep.add_argument("--slurm-processes", type=int, default=None,
                     help="worker processes of a job (default: one per core, one thread each)")
    rep.add_argument("--new", action="store_true", help="start over in a folder that holds another study")
    rep.add_argument("--import-records", type=Path, default=None, metavar="FITS_CSV",
                     help="take the finished records of this study's fits.csv written elsewhere (with its "
                          "fits.study.json beside it) before running the rest")

    status = sub.add_parser("status", help="planned, done, failed and running counts of a study")
    status.add_argument("dir", type=Path)
    status.add_argument("--json", action="store_true", help="print one JSON object")

    export = sub.add_parser("export", help="write one CSV row per (benchmark, method, run), and its provenance "
                                           "(NAME.study.json) beside it")
    export.add_argument("dir", type=Path)
    export.add_argument("--csv", type=Path, required=True)

    report = sub.add_parser("report", help="write DIR/report/ (figures, table, index.html) from the store")
    report.add_argument("dir", type=Path)
    report.add_argument("--recompute", action="store_true",
                        help="compute again from their seeds the time histories' runs whose outputs the store lacks "
                             "(records taken by --import-records); a neural one takes as long as its fit")

    sub.add_parser("list", help="list the benchmarks, methods and presets")

    fit = sub.add_parser("fit", help="fit a moment estimator to measured data (a Dataset.to_csv file) and save it")
    fit.add_argument("data", type=Path, nargs="+",
                     help="CSV with columns t, omega_1.., z_1.. (and experiment, for several); several files are "
                          "several experiments of one generator")
    fit.add_argument("--generator", required=True, help="MODULE:ATTR of the SignalGenerator that drove the data")
    fit.add_argument("--method", required=True, choices=list(METHODS),
                     help="the estimator; m3 and m4 use the fast search, unless a --config table names another: "
                          "a [methods.m3] table without a [methods.m3.search] table means the paper's GLIS-r "
                          "protocol, as in a study file, which takes many times longer")
    fit.add_argument("--delta", default=None, help="delta of the reduced model (8): VALUES (comma-separated), "
                     "MODULE:ATTR, or 'design' (design_delta: attractive along the orbit); also writes "
                     "DIR/reduced_model")
    fit.add_argument("--not-strictly-proper", action="store_true", help="the output depends on u: q(w) = (w, l(w))")
    fit.add_argument("--config", type=Path, default=None, help="TOML with a [methods.mX] table of parameters")
    fit.add_argument("--seed", type=int, default=0, help="seed of the neural methods' search")
    fit.add_argument("--trajectory-rtol", type=_rtol, default=TRAJECTORY_RTOL, metavar="RTOL",
                     help=f"how far omega may miss the generator's flow (default {TRAJECTORY_RTOL:g}); 'none' skips "
                          "the check, for an omega measured with noise")
    _csv_format_flags(fit)
    fit.add_argument("--out", type=Path, required=True, help="output folder DIR (new or empty, unless --force)")
    fit.add_argument("--force", action="store_true",
                     help="replace the model files of an existing --out folder (the model, its report and figures, "
                          "DIR/reduced_model); no other file is deleted")

    predict = sub.add_parser("predict", help="evaluate a saved model on the omega_1.. columns of a CSV")
    predict.add_argument("model", type=Path, help="a folder written by `momentmatch fit` or save()")
    predict.add_argument("--omega", type=Path, required=True,
                         help="CSV with the model's columns omega_1..omega_d; an omega_k the model lacks is refused, "
                              "other columns (t, z_1, ...) are ignored")
    predict.add_argument("--out", type=Path, required=True,
                         help="CSV to write: omega_1.., y_hat_1.. (and y_std_1.. with --std)")
    predict.add_argument("--std", action="store_true",
                         help="add a y_std_k column after each y_hat_k: the standard deviation of the estimate "
                              "(mean +- 1.96 std is the nominal 95%% band)")
    predict.add_argument("--generator", default=None, help="MODULE:ATTR, for a model that needs its generator")
    predict.add_argument("--allow-imports", action="store_true",
                         help="import the MODULE:ATTR references saved in the model")
    _csv_format_flags(predict)
    _follow_parser(sub)
    return parser


def _follow_parser(sub) -> None:
    from .follow import FOLLOW_METHODS, IDLE_TIMEOUT, POLL_SECONDS

    follow = sub.add_parser(
        "follow", help="follow a CSV file as an experiment appends to it; write the on-line moment when it converges",
        epilog=f"Exit status: 0 once converged, {FOLLOW_IDLE_STATUS} after --idle-timeout without convergence, 130 "
               "on Ctrl-C, 143 on SIGTERM; each writes the model that the window holds (none before its first "
               "estimate); 2 on an error.")
    follow.add_argument("data", type=Path, metavar="FILE", help="a CSV as Dataset.to_csv writes it, growing")
    follow.add_argument("--generator", required=True, help="MODULE:ATTR of the SignalGenerator that drives it")
    follow.add_argument("--method", required=True, choices=list(FOLLOW_METHODS))
    follow.add_argument("--window", type=int, required=True, help="the samples of the moving window")
    follow.add_argument("--out", type=Path, required=True, help="output folder DIR (new or empty, unless --force)")
    follow.add_argument("--force", action="store_true", help="write the model into a DIR that holds files")
    follow.add_argument("--config", type=Path, default=None,
                        help="TOML with a [methods.mX] table: M1's terms, M2's single-value sigmas and gammas")
    follow.add_argument("--period", type=float, default=None,
                        help="the period at which the change is measured (default: the generator's)")
    follow.add_argument("--idle-timeout", type=float, default=IDLE_TIMEOUT, metavar="SECONDS",
                        help=f"end after this long without a new row (default {IDLE_TIMEOUT:g})")
    follow.add_argument("--poll", type=float, default=POLL_SECONDS, metavar="SECONDS",
                        help=f"seconds between reads of the file (default {POLL_SECONDS:g})")
    follow.add_argument("--not-strictly-proper", action="store_true", help="the output depends on u: q(w) = (w, l(w))")
    follow.add_argument("--trajectory-rtol", type=_rtol, default=TRAJECTORY_RTOL, metavar="RTOL",
                        help="how far omega may miss the generator's flow (default 1e-2; 'none' skips the check)")
    _csv_format_flags(follow)


def _csv_format_flags(command: argparse.ArgumentParser) -> None:
    command.add_argument("--delimiter", default=",", help="the CSV files' separator, e.g. ';' (default ',')")
    command.add_argument("--decimal", default=".", choices=[".", ","],
                         help="the CSV files' decimal mark: ',' for decimal commas, with --delimiter ';' (default '.')")


class _Progress:
    """A rich progress bar on a terminal; elsewhere a plain line every few seconds."""

    def __init__(self, console, total: int, done_before: int):
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

        self.console, self.total, self.done, self.done_before = console, total, done_before, done_before
        self.failed, self.start = 0, time.perf_counter()
        self.bar = Progress(TextColumn("tasks"), BarColumn(), MofNCompleteColumn(),
                            TextColumn("failed {task.fields[failed]}"), TimeElapsedColumn(), TimeRemainingColumn(),
                            console=console, disable=not console.is_terminal)
        self.task = self.bar.add_task("tasks", total=total, completed=done_before, failed=0)
        self._stop = threading.Event()
        self._ticker = None if console.is_terminal else threading.Thread(target=self._tick, daemon=True)

    def __enter__(self):
        self.bar.__enter__()
        if self._ticker:
            self._ticker.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        if self._ticker:
            self._ticker.join()
        self.bar.__exit__(*exc)

    def _line(self) -> None:
        elapsed = time.perf_counter() - self.start
        new = self.done - self.done_before
        eta = f"{elapsed / new * (self.total - self.done):.0f} s" if new else "?"
        print(f"[{self.done}/{self.total}] failed {self.failed}, elapsed {elapsed:.0f} s, ETA {eta}", flush=True)

    def _tick(self) -> None:
        while not self._stop.wait(PLAIN_PROGRESS_EVERY):
            self._line()
        self._line()

    def advance(self, failed: bool) -> None:
        self.done += 1
        self.failed += failed
        self.bar.update(self.task, advance=1, failed=self.failed)


def _cluster(args: argparse.Namespace, config: StudyConfig) -> Optional[SlurmSettings]:
    """The SLURM settings of the study file's [cluster] table and the flags; None to run as --workers says."""
    given = {key: getattr(args, flag[2:].replace("-", "_")) for key, flag in _CLUSTER_FLAGS.items()}
    given = {key: value for key, value in given.items() if value is not None}
    if args.cluster and (args.workers is not None or args.scheduler is not None):
        raise _FlagError("--cluster: excludes --workers and --scheduler; give one of them")
    if not args.cluster and (args.workers is not None or args.scheduler is not None):
        if given:
            raise _FlagError(f"{_CLUSTER_FLAGS[next(iter(given))]}: applies to --cluster slurm, not to "
                             "--workers or --scheduler")
        return None
    if not args.cluster and config.cluster is None:
        if given:
            raise _FlagError(f"{_CLUSTER_FLAGS[next(iter(given))]}: needs --cluster slurm, or a [cluster] table "
                             "in the study file")
        return None
    table = (config.cluster.to_table() if config.cluster else {"kind": "slurm"}) | given
    try:
        return SlurmSettings.from_table(table)
    except ValidationError as exc:
        raise _as_flags(exc, "SlurmSettings") from exc


def _study_config(args: argparse.Namespace) -> StudyConfig:
    try:
        base = load_config(args.config) if args.config else load_preset(args.preset or "quick")
    except ValidationError as exc:
        raise _as_flags(exc, "load_config") from exc
    try:
        return base.with_overrides(runs=args.runs, benchmarks=args.benchmarks, methods=args.methods, seed=args.seed)
    except ValidationError as exc:
        raise _as_flags(exc, "with_overrides") from exc


def _open_study(folder: Path) -> ResultStore:
    try:
        return ResultStore.open_existing(folder)
    except StudyNotFound as exc:
        raise _as_flags(exc, "open_existing", hint="; run `momentmatch reproduce` first") from exc
    except ValidationError as exc:
        raise _as_flags(exc, "open_existing") from exc


def _reproduce(args: argparse.Namespace) -> int:
    from rich.console import Console

    if args.workers is not None and args.workers < 1:
        raise ValidationError(f"--workers: expected an integer >= 1, got {args.workers}")
    config = _study_config(args)
    cluster = _cluster(args, config)
    out = args.out or Path("results") / config.name
    console = Console()
    if not console.is_terminal:
        console = Console(width=120)  # logs and CI: do not squeeze the table to 80 columns
    progress: list[_Progress] = []

    def on_begin(planned: StudyPlan) -> None:
        if planned.backup:
            console.print(f"--new: the previous study is kept as {planned.backup}")
        if args.import_records is not None:
            console.print(f"--import-records: took {planned.imported} record(s) of {args.import_records}")
        console.print(f"[bold]{config.name}[/]: {len(config.benchmarks)} benchmark(s) x {len(config.methods)} "
                      f"method(s) x {config.runs} run(s) = {planned.total} tasks, {planned.done} already done, "
                      f"seed {config.seed} -> {out}")
        progress.append(_Progress(console, planned.total, planned.done).__enter__())

    def on_result(result: TaskResult) -> None:
        progress[0].advance(result.record.status != "done")

    interrupted: Optional[KeyboardInterrupt] = None
    try:
        result = run_study(config, out, workers=args.workers, scheduler=args.scheduler, new=args.new,
                           import_records=args.import_records, on_result=on_result, on_begin=on_begin,
                           cluster=cluster)
    except KeyboardInterrupt as stop:  # Ctrl-C, or SIGTERM (interrupts.Terminated)
        interrupted = stop
    except MomentMatchError as exc:
        raise _as_flags(exc, "run_study") from exc
    finally:
        if progress:
            progress[0].__exit__(None, None, None)
    if interrupted is not None:
        if not (out / DB_NAME).exists():  # stopped before any task finished: the new folder is gone again
            print(f"momentmatch: {stop_name(interrupted)} before any task finished; nothing was stored",
                  file=sys.stderr)
            return exit_status(interrupted)
        with ResultStore.open_existing(out) as store:
            rows = store.rows()
    else:
        rows = result.records
        if result.session is not None:
            stats = result.session
            console.print(f"{stats.tasks} tasks: {stats.task_seconds:.1f} s of task compute in {stats.wall_seconds:.1f} s "
                          f"on {stats.workers} worker(s); orchestration overhead {100 * stats.overhead:.1f}%")
    print_table(summarize(rows, config.benchmarks, list(config.methods)), console)
    for r in [r for r in rows if r.status == "failed"][:10]:
        console.print(f"[red]failed[/] {r.benchmark} {r.method} run {r.run}: {r.error}")
    if interrupted is not None:
        what = stop_name(interrupted) + (" (SIGTERM)" if isinstance(interrupted, Terminated) else "")
        console.print(f"[yellow]{what}[/]: finished tasks are stored; run the same command again to resume")
        return exit_status(interrupted)
    console.print(f"wrote {out / 'fits.csv'} and {result.report}")
    return 0


def _status(args: argparse.Namespace) -> int:
    with _open_study(args.dir) as store:
        counts = store.counts()
        config = store.config() or {}
        config_hash = store.meta("config_hash")
    if args.json:
        print(json.dumps(counts | {"name": config.get("name"), "config_hash": config_hash}))
        return 0
    print(f"study {config.get('name')} in {args.dir}: total {counts['total']}, done {counts['done']}, "
          f"failed {counts['failed']}, running {counts['running']}, pending {counts['pending']} "
          "(failed and pending tasks run at the next `momentmatch reproduce`)")
    return 0


def _export(args: argparse.Namespace) -> int:
    with _open_study(args.dir) as store:
        try:
            export_csv(args.csv, store)
        except ValidationError as exc:
            raise _as_flags(exc, "export_csv") from exc
        rows = store.counts()["total"]
    print(f"wrote {rows} rows to {args.csv}, and {provenance_path(args.csv)}")
    return 0


def _report(args: argparse.Namespace) -> int:
    if args.recompute:
        runtime.configure()  # the trainer's threads and compilation cache, as a study's workers have them
    with _open_study(args.dir) as store:
        out = write_report(args.dir, store, recompute=args.recompute)
    print(f"wrote {out / 'index.html'}")
    return 0


def _list() -> int:
    print("benchmarks:")
    for name in benchmarks.names():
        print(f"  {name:12s} {benchmarks.get(name).description}")
    print("methods:")
    for name, method in METHODS.items():
        print(f"  {name:12s} {method.description}")
    print("presets:")
    for name in preset_names():
        print(f"  {name:12s} {load_preset(name).description}")
    return 0


class _FitProgress:
    """A rich progress bar of a fit's steps (CV folds, trainings) with the best validation MSE so far.

    On a terminal only; elsewhere (logs, CI) a plain line every few seconds and at the end.
    """

    def __init__(self, console):
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

        self.console = console
        self.bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                            TextColumn("best validation MSE {task.fields[best]}"), TimeElapsedColumn(),
                            console=console, disable=not console.is_terminal)
        self.task, self.printed = None, 0.0

    def __enter__(self):
        self.bar.__enter__()
        return self

    def __exit__(self, *exc):
        self.bar.__exit__(*exc)

    def step(self, step) -> None:
        best = "-" if step.best is None else f"{step.best:.4g}"
        description = f"{step.estimator} {step.what}"
        if self.task is None:
            self.task = self.bar.add_task(description, total=step.total, best=best)
        self.bar.update(self.task, description=description, completed=step.done, total=step.total, best=best)
        now = time.monotonic()
        if not self.console.is_terminal and (now - self.printed >= PLAIN_PROGRESS_EVERY or step.done >= step.total):
            self.printed = now
            print(f"{description}: {step.done}/{step.total}, best validation MSE {best}", file=sys.stderr,
                  flush=True)


def _fit(args: argparse.Namespace) -> int:
    from .fit_predict import REDUCED_MODEL_DIR, fit_csv

    from rich.console import Console

    runtime.configure()
    try:
        with _FitProgress(Console(stderr=True)) as bar, progress.listening(bar.step):
            outcome = fit_csv(args.data, args.generator, args.method, args.out, delta=args.delta,
                              strictly_proper=not args.not_strictly_proper, config=args.config, seed=args.seed,
                              overwrite=args.force, trajectory_rtol=args.trajectory_rtol, delimiter=args.delimiter,
                              decimal=args.decimal)
    except FolderNotEmpty as exc:
        raise _FlagError(f"--out: {exc.folder} exists and is not empty (it holds {listed(exc.entries)}); --force "
                         "replaces the model files in it (no other file is deleted), or name a new folder") from exc
    except (ValidationError, MissingExtraError) as exc:
        raise _as_flags(exc, "fit_csv") from exc
    print(f"wrote {args.out} ({type(outcome.estimator).__name__})"
          + (f" and {args.out / REDUCED_MODEL_DIR}" if outcome.reduced_model is not None else "")
          + f"; report {outcome.report}")
    return 0


def _object_advice(exc: ObjectNeeded) -> str:
    """What `predict` says for a model that needs an object it was not given: its flags, not load()'s keywords."""
    refs = " and ".join(repr(ref) for ref in exc.references)
    role = exc.loc[0]
    if role == "generator":
        if refs:
            return f"--generator: the model refers to {refs}; pass --generator MODULE:ATTR, or --allow-imports to import it"
        return (f"--generator: the model was saved with a {exc.saved_type} made of lambdas or local functions, which "
                "a file cannot hold; pass --generator MODULE:ATTR of a SignalGenerator defined in a module")
    if refs:  # delta: the command line has no flag that passes one
        return f"MODEL: its {role} refers to {refs}; pass --allow-imports to import it"
    return (f"MODEL: its {role} was saved as a {exc.saved_type} made of lambdas or local functions, which a file "
            "cannot hold and the command line cannot pass; save the model with a module-level function instead")


def _predict(args: argparse.Namespace) -> int:
    from .fit_predict import predict_csv

    try:
        rows = predict_csv(args.model, args.omega, args.out, generator=args.generator, allow_imports=args.allow_imports,
                           delimiter=args.delimiter, decimal=args.decimal, return_std=args.std)
    except ObjectNeeded as exc:
        raise _FlagError(_object_advice(exc)) from exc
    except ValidationError as exc:
        raise _as_flags(exc, "predict_csv") from exc
    print(f"wrote {rows} rows to {args.out}")
    return 0


class _FollowLine:
    """The live line of ``momentmatch follow``: samples, the change per period, convergence.

    On a terminal one line, rewritten; elsewhere a plain line at each period's
    check, and once the first estimate says what it fixed.
    """

    def __init__(self, console, path: Path, window: int, config: Optional[Path]):
        self.console, self.path, self.window, self.config = console, path, window, config
        self.checks, self.announced, self.width = 0, False, 0

    def __call__(self, estimator, samples: int) -> None:
        if estimator.__sklearn_is_fitted__() and not self.announced:
            self.announced = True
            self._print(self._choices(estimator))
        history = getattr(estimator, "history_", np.zeros((0, 4)))  # none before the first sample
        if not estimator.__sklearn_is_fitted__():
            line = f"{self.path.name}: {samples} samples, {max(self.window - samples, 0)} more to the first full window"
        elif not len(history):
            line = f"{self.path.name}: {samples} samples; first estimate, its first change after one period"
        else:
            t, _, change, significance = history[-1]
            below = 0
            for value in history[::-1, 3]:
                if not value <= estimator.convergence_tol:
                    break
                below += 1
            line = (f"{self.path.name}: {samples} samples, t = {t:g}; change per period {change:.3g} (significance "
                    f"{significance:.2f}, tolerance {estimator.convergence_tol:g}); below it "
                    f"{min(below, estimator.convergence_periods)} of {estimator.convergence_periods} periods")
        if self.console.is_terminal:
            self.console.file.write("\r" + line.ljust(self.width))
            self.console.file.flush()
            self.width = len(line)
        elif not samples:
            print(f"following {self.path}: waiting for rows", file=sys.stderr, flush=True)
        elif len(history) > self.checks:
            self.checks = len(history)
            print(line, file=sys.stderr, flush=True)

    def _print(self, text: str) -> None:
        if self.console.is_terminal and self.width:
            self.console.file.write("\n")
            self.width = 0
        print(text, file=sys.stderr, flush=True)

    def _choices(self, estimator) -> str:
        """What the first estimate fixed, and where from (the issue's "say which it used")."""
        if hasattr(estimator, "sigma_"):
            fixed = f"sigma = {estimator.sigma_:.4g}, gamma = {estimator.gamma_:.4g}"
            source = ("from --config" if not estimator.cv_results_ else
                      "from the cross-validation of the first full window")
        else:
            fixed = f"{len(estimator.exponents_)} terms up to degree {estimator.degree_}"
            source = ("from --config" if estimator.terms is not None else
                      "every monomial independent on the first full window")
        return f"{type(estimator).__name__}: {fixed}, {source}; fixed from now on"

    def close(self) -> None:
        if self.console.is_terminal and self.width:
            self.console.file.write("\n")
            self.console.file.flush()


def _follow(args: argparse.Namespace) -> int:
    from .follow import follow_csv

    from rich.console import Console

    runtime.configure()
    line = _FollowLine(Console(stderr=True), args.data, args.window, args.config)
    try:
        outcome = follow_csv(args.data, args.generator, args.method, args.window, args.out, config=args.config,
                             period=args.period, idle_timeout=args.idle_timeout, poll=args.poll,
                             strictly_proper=not args.not_strictly_proper, trajectory_rtol=args.trajectory_rtol,
                             overwrite=args.force, delimiter=args.delimiter, decimal=args.decimal, on_rows=line)
    except FolderNotEmpty as exc:
        raise _FlagError(f"--out: {exc.folder} exists and is not empty (it holds {listed(exc.entries)}); --force "
                         "replaces the model files in it (no other file is deleted), or name a new folder") from exc
    except (ValidationError, MissingExtraError) as exc:
        raise _as_flags(exc, "follow_csv") from exc
    finally:
        line.close()
    what = {"converged": "converged", "idle": f"no new row for {args.idle_timeout:g} s, before convergence",
            "interrupted": "interrupted", "terminated": "terminated"}[outcome.reason]
    wrote = (f"wrote {args.out}" if outcome.written else
             f"no estimate yet ({outcome.samples} of --window {args.window} samples): nothing written")
    print(f"{what} after {outcome.samples} samples; {wrote}", file=sys.stderr if outcome.reason != "converged"
          else sys.stdout)
    return {"converged": 0, "idle": FOLLOW_IDLE_STATUS, "interrupted": 130, "terminated": 143}[outcome.reason]


def _one_line_warning(message, category, filename, lineno, file=None, line=None) -> str:
    return f"momentmatch: warning: {message}\n"


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``momentmatch`` command."""
    args = _parser().parse_args(argv)
    commands = {"reproduce": _reproduce, "status": _status, "export": _export, "report": _report, "fit": _fit,
                "predict": _predict, "follow": _follow}
    saved_format, warnings.formatwarning = warnings.formatwarning, _one_line_warning  # warnings for a user, one line
    try:
        with interrupts.terminate_as_interrupt():  # SIGTERM stops a command as Ctrl-C does
            return commands[args.command](args) if args.command in commands else _list()
    except KeyboardInterrupt as stop:  # before a study runs, or a fit: nothing to store, no traceback
        print(f"momentmatch: {stop_name(stop)}", file=sys.stderr)
        return exit_status(stop)
    except MomentMatchError as exc:
        print(f"momentmatch: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # a file or folder the user named: one line, no traceback
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"momentmatch: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    finally:
        warnings.formatwarning = saved_format


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
