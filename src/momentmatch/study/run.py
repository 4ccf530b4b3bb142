"""Running a study from Python: :func:`run_study`, what ``momentmatch reproduce`` runs.

A study is a folder: its results store (``study.sqlite``), ``fits.csv`` with
``fits.study.json`` (the configuration and its hash, the versions and the
machines), and the report. :func:`run_study` plans the study's tasks, skips those the store already
holds, runs the rest (in this process, on a local Dask cluster, on SLURM jobs or on a
remote cluster),
stores each result as it comes, and writes ``fits.csv`` and the report. Stopped by
Ctrl-C, it keeps every finished result; the same call then resumes. The same call
on another machine resumes from a committed ``fits.csv`` (``import_records``).
"""

from __future__ import annotations

import json
import os
import shutil
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable, Mapping, Optional

from .. import interrupts, runtime
from .._checks import positive_int
from ..errors import ValidationError
from ..extras import require_extra
from ..methods import get_method
from .cluster import SlurmSettings
from .config import StudyConfig, load_config, load_preset, preset_names
from .executor import run_dask, run_serial
from .records import TaskRecord, read_fits_csv
from .report import copy_figures, export_csv, file_sha256, provenance_path, write_report
from .runner import TaskResult, plan
from .store import DB_NAME, ResultStore, StudyMismatchError, start_over
from .summary import FitSummary, summarize

#: The study folder's subfolder for SLURM's job logs, unless the [cluster] table names another.
SLURM_LOGS = "slurm-logs"


@dataclass(frozen=True)
class StudyPlan:
    """What a call of :func:`run_study` is about to run, for a progress display.

    Attributes
    ----------
    config : StudyConfig
    out : Path
        The study's folder.
    total : int
        Tasks of the study: benchmarks x methods x runs.
    done : int
        Those the store already holds as done.
    backup : Path or None
        Where ``new=True`` moved the previous database, if there was one.
    imported : int
        The records ``import_records`` took (counted in ``done`` when done).

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from momentmatch.study import StudyConfig, run_study
    >>> config = StudyConfig(name="tiny", runs=2, seed=0, benchmarks=("s2",), methods={"m1": {}})
    >>> folder = tempfile.TemporaryDirectory()
    >>> plans = []
    >>> _ = run_study(config, Path(folder.name) / "tiny", workers=1, on_begin=plans.append)
    >>> plans[0].total, plans[0].done
    (2, 0)
    >>> _ = run_study(config, Path(folder.name) / "tiny", workers=1, on_begin=plans.append)
    >>> plans[1].total, plans[1].done                         # the second call finds both done
    (2, 2)
    >>> folder.cleanup()
    """

    config: StudyConfig
    out: Path
    total: int
    done: int
    backup: Optional[Path] = None
    imported: int = 0


@dataclass(frozen=True)
class SessionStats:
    """The tasks one call ran, their summed compute, its wall time and the workers' share idle.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from momentmatch.study import StudyConfig, run_study
    >>> config = StudyConfig(name="tiny", runs=2, seed=0, benchmarks=("s2",), methods={"m1": {}})
    >>> folder = tempfile.TemporaryDirectory()
    >>> session = run_study(config, Path(folder.name) / "tiny", workers=1).session
    >>> session.tasks, session.workers
    (2, 1)
    >>> bool(session.task_seconds > 0)
    True
    >>> folder.cleanup()
    """

    tasks: int
    task_seconds: float
    wall_seconds: float
    workers: int
    overhead: float


@dataclass(frozen=True)
class StudyResult:
    """What :func:`run_study` returns.

    Attributes
    ----------
    records : list of TaskRecord
        The store's records, one per (benchmark, method, run).
    summary : list of FitSummary
        The rows of the summary table: median, min and max Fit (17) per (benchmark, method).
    report : Path
        The report's ``index.html``.
    store : Path
        The results store, ``study.sqlite``.
    session : SessionStats or None
        The tasks this call ran; None when the store already held them all.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from momentmatch.study import StudyConfig, run_study
    >>> config = StudyConfig(name="tiny", runs=2, seed=0, benchmarks=("s2",), methods={"m1": {}})
    >>> folder = tempfile.TemporaryDirectory()
    >>> result = run_study(config, Path(folder.name) / "tiny", workers=1)
    >>> (s,) = result.summary                                 # one row per (benchmark, method)
    >>> s.done, s.failed, bool(s.median > 0.9)
    (2, 0, True)
    >>> result.failed
    []
    >>> folder.cleanup()
    """

    records: list[TaskRecord]
    summary: list[FitSummary]
    report: Path
    store: Path
    session: Optional[SessionStats] = field(default=None)

    @property
    def failed(self) -> list[TaskRecord]:
        """The records of failed tasks (a later call retries them)."""
        return [r for r in self.records if r.status == "failed"]


def resolve_config(config) -> StudyConfig:
    """A :class:`StudyConfig` from itself, a preset name or the path of a TOML file."""
    if isinstance(config, StudyConfig):
        return config
    if isinstance(config, str) and config in preset_names():
        return load_preset(config)
    if isinstance(config, (str, os.PathLike)) and (str(config).endswith(".toml") or Path(config).is_file()):
        return load_config(config)
    raise ValidationError(
        "config", f"expected a StudyConfig, a preset name ({', '.join(preset_names())}) or the path of a TOML "
        f"file, got {config!r}"
    )


def resolve_cluster(cluster, config: StudyConfig, workers: Optional[int], scheduler: Optional[str]):
    """SlurmSettings, a user's cluster object, or None (local or ``scheduler``), from ``run_study``'s arguments."""
    if cluster is None:
        return config.cluster if workers is None and scheduler is None else None
    if workers is not None or scheduler is not None:
        raise ValidationError("cluster", "cannot be combined with workers or scheduler; give one of them")
    if isinstance(cluster, SlurmSettings):
        return cluster
    if isinstance(cluster, Mapping):
        return SlurmSettings.from_table(cluster)
    if hasattr(cluster, "scheduler_address"):
        return cluster
    raise ValidationError("cluster", f"expected SlurmSettings, a [cluster] table or a distributed cluster, got {cluster!r}")


def check_extras(config: StudyConfig, workers: Optional[int], scheduler: Optional[str], cluster) -> None:
    """Refuse, before anything is stored, a study whose methods or workers need an extra that is not installed.

    A method's estimator names its extra (``install_extra``); every way to run
    but one worker (``workers=1``) needs Dask, and SLURM dask-jobqueue too. A
    user's own cluster object comes with ``distributed``.
    """
    for key in config.methods:
        extra = get_method(key).estimator.install_extra
        if extra is not None:
            require_extra(extra, ("methods", key))
    if isinstance(cluster, SlurmSettings):
        require_extra("slurm", "cluster")
    elif cluster is None and scheduler is not None:
        require_extra("study", "scheduler")
    elif cluster is None and workers != 1:
        require_extra("study", "workers")


def write_outputs(out: Path, store: ResultStore, recompute: bool = True) -> Path:
    """``fits.csv`` and its provenance, the report and its figures from the store; returns the report's ``index.html``.

    ``recompute``: as :func:`~.report.write_report`'s.
    """
    export_csv(out / "fits.csv", store)
    report = write_report(out, store, recompute=recompute)
    copy_figures(out)
    return report / "index.html"


def import_fits(store: ResultStore, path, config_hash: str) -> tuple[int, int]:
    """Take the records of ``path`` (a fits.csv with its provenance) into ``store``; see :meth:`ResultStore.import_records`.

    Raises
    ------
    ValidationError
        On ``import_records`` if the provenance beside the file
        (:func:`~.report.provenance_path`) is missing, was written with another
        CSV (or the CSV changed since), or is of a study with another
        configuration hash; on ``records`` for a bad record.
    """
    path = Path(os.fspath(path))
    provenance = provenance_path(path)
    try:
        written = json.loads(provenance.read_text())
        stored_hash, sealed = written.get("config_hash"), written.get("fits_sha256")
    except (OSError, ValueError, AttributeError):
        raise ValidationError("import_records", f"expected {provenance} beside {path} (written with it), naming the "
                              "study its records belong to; it is missing or unreadable") from None
    try:
        same_file = sealed == file_sha256(path)
    except OSError as exc:
        raise ValidationError("import_records", f"cannot read {path}: {exc.strerror}") from None
    if not same_file:
        raise ValidationError("import_records", f"{path} is not the file {provenance} was written with (its SHA-256 "
                              "differs): export the study again to write both")
    if stored_hash != config_hash:
        raise ValidationError("import_records", f"{path} holds records of another study (configuration hash "
                              f"{str(stored_hash)[:12]}), not of this one ({config_hash[:12]}); import them into "
                              "a study with the same configuration")
    return store.import_records(read_fits_csv(path), str(path))


def run_study(config, out, *, workers: Optional[int] = None, scheduler: Optional[str] = None, new: bool = False,
              import_records=None, on_result: Optional[Callable[[TaskResult], None]] = None,
              on_begin: Optional[Callable[[StudyPlan], None]] = None, cluster=None) -> StudyResult:
    """Run, or resume, the Monte Carlo study ``config`` in the folder ``out``.

    Parameters
    ----------
    config : StudyConfig, str or path-like
        The study, a preset name (``"quick"``, ``"paper"``...) or a TOML file.
    out : path-like
        The study's folder; created if needed. A folder that holds this study
        resumes it: only the tasks not yet done (planned, failed, or left running
        by a killed session) run.
    workers : int, optional
        Local Dask worker processes, one per core by default; 1 runs the tasks in
        this process, one after another.
    scheduler : str, optional
        Address of an existing Dask scheduler (``tcp://HOST:8786``); ``workers``
        is then not used.
    cluster : SlurmSettings, mapping or object, optional
        Where the workers run instead: SLURM jobs (:class:`SlurmSettings`, or a
        mapping of the keys of a study file's ``[cluster]`` table), submitted
        here and cancelled at the end; or any ``distributed`` cluster object
        (``SLURMCluster``, ``LocalCluster``...) that the caller built, and closes.
        Default: the ``[cluster]`` table of ``config``, unless ``workers`` or
        ``scheduler`` is given. It excludes ``workers`` and ``scheduler``, and
        never changes the results: the store and the hash stay the same.
    new : bool
        Start over in a folder that holds another study; its database is kept as
        a backup (``StudyPlan.backup``).
    import_records : path-like, optional
        A ``fits.csv`` of this study written elsewhere, with its provenance
        beside it (``fits.study.json``): its done and failed records become this study's before any task
        runs, so that only the rest runs (a task already done here keeps its own).
    on_result : callable, optional
        Called with each :class:`TaskResult` once it is stored.
    on_begin : callable, optional
        Called with the :class:`StudyPlan` before any task runs.

    Returns
    -------
    StudyResult

    Raises
    ------
    ValidationError
        On a bad ``config``, ``workers``, ``cluster`` or ``out``; :class:`StudyMismatchError`
        when ``out`` holds another study and ``new`` is False.
    MomentMatchError
        When the SLURM jobs cannot start (no SLURM, a script SLURM refuses, no
        worker within ``start_timeout``).
    KeyboardInterrupt
        Re-raised after Ctrl-C, once every finished result is stored, the running
        tasks are released (SLURM jobs cancelled) and ``fits.csv`` and the report
        are written; SIGTERM does the same and raises
        ``interrupts.Terminated``, a ``KeyboardInterrupt``.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from momentmatch.study import StudyConfig, run_study
    >>> config = StudyConfig(name="tiny", runs=2, seed=0, benchmarks=("s2",), methods={"m1": {}})
    >>> folder = tempfile.TemporaryDirectory()
    >>> result = run_study(config, Path(folder.name) / "tiny", workers=1)
    >>> [(r.method, r.run, r.status) for r in result.records]
    [('m1', 0, 'done'), ('m1', 1, 'done')]
    >>> result.report.name
    'index.html'
    >>> run_study(config, Path(folder.name) / "tiny", workers=1).session is None     # resumed: nothing to run
    True
    >>> folder.cleanup()
    """
    if workers is not None:
        workers = positive_int("workers", workers)
    if not isinstance(new, bool):
        raise ValidationError("new", f"expected True or False, got {new!r}")
    config = resolve_config(config)
    cluster = resolve_cluster(cluster, config, workers, scheduler)
    check_extras(config, workers, scheduler, cluster)
    if not isinstance(out, (str, os.PathLike)) or not os.fspath(out):
        raise ValidationError("out", f"expected a folder path, got {out!r}")
    out = Path(os.fspath(out))
    if isinstance(cluster, SlurmSettings) and cluster.log_directory is None:
        cluster = replace(cluster, log_directory=str(out / SLURM_LOGS))
    runtime.configure()  # XLA flags, trainer threads and the on-disk JAX cache, for this process
    backup = start_over(out) if new else None
    tasks = plan(config)
    created, empty = not out.exists(), False
    try:
        with ResultStore(out) as store:
            try:
                store.begin_study(config.to_dict(), config.hash,
                                  [(t.benchmark, t.method, t.run, t.seed) for t in tasks])
            except StudyMismatchError as exc:
                raise StudyMismatchError(exc.folder, exc.stored_hash, exc.new_hash, loc="out", settings={"new": True},
                                         advice="; {new} starts over, keeping the old database as a backup") from None
            try:
                imported = 0 if import_records is None else import_fits(store, import_records, config.hash)[0]
                pending = set(store.pending())
                todo = [t for t in tasks if (t.benchmark, t.method, t.run, t.seed) in pending]
                if on_begin is not None:
                    on_begin(StudyPlan(config, out, len(tasks), len(tasks) - len(todo), backup, imported))
                session = _run(store, todo, workers, scheduler, on_result, cluster) if todo else None
            except BaseException:
                counts = store.counts()
                empty = created and counts["done"] == counts["failed"] == 0
                raise
            report = write_outputs(out, store)
            rows = store.rows()
    finally:
        if empty:
            remove_new_study(out)
    return StudyResult(rows, summarize(rows, config.benchmarks, list(config.methods)), report, out / DB_NAME, session)


def remove_new_study(out: Path) -> None:
    """Remove what a study that this call created, and that stored no result, wrote: a failed start leaves nothing.

    Only the study's own files go (the store, ``fits.csv`` and its provenance, the
    report, an empty folder for SLURM's job logs); the folder goes too if that
    empties it. Job logs are kept: the error of jobs that never connected points
    to them.
    """
    for name in (DB_NAME, f"{DB_NAME}-wal", f"{DB_NAME}-shm", "fits.csv", provenance_path(out / "fits.csv").name):
        (out / name).unlink(missing_ok=True)
    shutil.rmtree(out / "report", ignore_errors=True)
    for folder in (out / SLURM_LOGS, out):
        try:
            folder.rmdir()
        except OSError:  # it holds something else, or is not there
            pass


def _run(store: ResultStore, todo, workers: Optional[int], scheduler: Optional[str],
         on_result: Optional[Callable[[TaskResult], None]], cluster=None) -> SessionStats:
    """Run ``todo`` and store each result as it comes; on Ctrl-C, release the rest and write the outputs."""
    compute, timing = [0.0], {"workers": 1, "start": time.perf_counter()}
    unfinished = {t.key for t in todo}

    def on_start(client) -> None:
        # Only once a cluster is there: an unreachable scheduler leaves no task "running".
        store.mark_running(sorted(unfinished))
        if client is not None:
            timing["workers"] = sum(client.nthreads().values())
        timing["start"] = time.perf_counter()

    def stored(result: TaskResult) -> None:
        store.record(result.record, result.y_hat, result.t_test, result.y_test, restarts=result.starts - 1)
        unfinished.discard(result.record.key)
        compute[0] += result.record.wall_seconds or 0.0
        if on_result is not None:
            on_result(result)

    interrupted = False
    try:
        with interrupts.terminate_as_interrupt():  # SIGTERM (a scheduler's time limit, kill) as Ctrl-C
            if scheduler is None and cluster is None and workers == 1:
                on_start(None)
                run_serial(todo, stored)
            else:
                peak = run_dask(todo, stored, scheduler=scheduler, workers=workers, on_start=on_start,
                                cluster=cluster)
                timing["workers"] = max(timing["workers"], peak)  # SLURM workers may join after the start
    except KeyboardInterrupt:
        interrupted = True
        raise
    finally:
        store.release(sorted(unfinished))  # on any exit: no task stays "running"
        if interrupted:
            write_outputs(store.folder, store, recompute=False)  # quick: no task runs after Ctrl-C
    wall = time.perf_counter() - timing["start"]
    capacity = wall * timing["workers"]
    stats = SessionStats(len(todo), compute[0], wall, timing["workers"],
                         1.0 - compute[0] / capacity if capacity > 0 else 0.0)
    store.set_meta("last_session", json.dumps({"tasks": stats.tasks, "task_seconds": stats.task_seconds,
                                               "wall_seconds": stats.wall_seconds, "workers": stats.workers,
                                               "overhead": stats.overhead}))
    return stats
