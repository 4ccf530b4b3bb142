"""Where a study's workers run when it outgrows one machine: SLURM jobs through dask-jobqueue.

:class:`SlurmSettings` is the ``[cluster]`` table of a study file, the
``--cluster slurm`` flags, and ``run_study(cluster=...)``. Where a study runs does
not change its results, so these settings never enter the configuration's hash: a
study started locally may resume on SLURM, and the other way round.
:func:`start_slurm` submits the jobs, after ``sbatch --test-only`` has checked
their script, so that a bad partition or account is one line naming SLURM's
own message rather than a job that never starts.
"""

from __future__ import annotations

import contextlib
import gc
import getpass
import re
import shlex
import shutil
import signal
import subprocess
import tempfile
import threading
import time
import warnings
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any, Mapping, Optional

from .. import runtime
from .._checks import positive_int
from ..errors import MomentMatchError, MomentMatchWarning, ValidationError
from ..extras import require_extra

#: ``HH:MM:SS`` or ``D-HH:MM:SS`` (hours below 24 after a day count), as SLURM's ``--time`` takes them.
_WALLTIME = re.compile(r"(?:\d+-(?:[01]?\d|2[0-3])|\d+):[0-5]\d:[0-5]\d")
#: A size with its unit, as SLURM and dask read it: ``2GB``, ``2G``, ``500 MiB``.
_MEMORY = re.compile(r"\d+(?:\.\d+)?\s*[kKmMgGtTpP]i?[bB]?")
#: Memory a worker process needs at least: a neural fit's process peaks near 0.5 GiB (bench/estimator_cost.py).
MIN_MEMORY_PER_PROCESS = 512 * 2**20
#: The default memory of a worker process.
DEFAULT_MEMORY_PER_PROCESS_GB = 2

#: How long a study waits for the first SLURM worker by default (seconds).
DEFAULT_START_TIMEOUT = 600.0
#: How often the client checks that the cluster still has its jobs (seconds).
WATCH_INTERVAL = 5.0


@dataclass(frozen=True)
class SlurmSettings:
    """A study's SLURM jobs: each job runs ``processes`` Dask workers on ``cores`` cores.

    Parameters
    ----------
    jobs : int
        Jobs kept running; a job that is cancelled or reaches its wall time is
        submitted again.
    partition, account : str, optional
        SLURM's ``--partition`` and ``--account``; default: the cluster's own.
    walltime : str, optional
        ``HH:MM:SS`` or ``D-HH:MM:SS``; default dask-jobqueue's (``00:30:00``).
    memory : str, optional
        Memory per job, with its unit (``"2GB"``), shared by its worker
        processes; default 2 GB per process. At least 512 MiB per process.
    cores : int
        Cores per job.
    processes : int, optional
        Worker processes per job, each with ``cores // processes`` threads;
        default ``cores``, one single-threaded worker per core
        (:attr:`worker_processes`).
    prologue : tuple of str
        Shell lines run before the workers start (``module load ...``, activating
        an environment); the one-thread variables of the study's workers are
        always set first.
    start_timeout : float
        Seconds to wait for the first worker before giving up.
    log_directory : str, optional
        Where the jobs write their output; :func:`~momentmatch.study.run_study`
        makes it ``slurm-logs/`` in the study's folder, never the working folder.

    Examples
    --------
    >>> from momentmatch.study import SlurmSettings
    >>> settings = SlurmSettings.from_table({"kind": "slurm", "jobs": 4, "walltime": "02:00:00", "cores": 8})
    >>> settings.jobs, settings.worker_processes, settings.threads_per_worker, settings.job_memory
    (4, 8, 1, '16GB')
    >>> SlurmSettings.from_table({"kind": "slurm", "walltime": "2h"})
    Traceback (most recent call last):
        ...
    momentmatch.errors.ValidationError: cluster.walltime: expected HH:MM:SS or D-HH:MM:SS, longer than 0, got '2h'
    """

    jobs: int = 1
    partition: Optional[str] = None
    walltime: Optional[str] = None
    memory: Optional[str] = None
    account: Optional[str] = None
    cores: int = 1
    processes: Optional[int] = None
    prologue: tuple[str, ...] = field(default=())
    start_timeout: float = DEFAULT_START_TIMEOUT
    log_directory: Optional[str] = None

    def __post_init__(self) -> None:
        positive_int(("cluster", "jobs"), self.jobs)
        positive_int(("cluster", "cores"), self.cores)
        processes = self.worker_processes if self.processes is None else positive_int(("cluster", "processes"),
                                                                                      self.processes)
        if processes > self.cores or self.cores % processes:
            raise ValidationError(("cluster", "processes"), f"expected a divisor of cores={self.cores}, got {processes}")
        for key in ("partition", "account"):
            value = getattr(self, key)
            if value is not None and (not isinstance(value, str) or not re.fullmatch(r"[\w.,-]+", value)):
                raise ValidationError(("cluster", key), f"expected a SLURM {key} name, got {value!r}")
        if self.walltime is not None and (not isinstance(self.walltime, str) or not _WALLTIME.fullmatch(self.walltime)
                                          or not re.search(r"[1-9]", self.walltime)):
            raise ValidationError(("cluster", "walltime"), "expected HH:MM:SS or D-HH:MM:SS, longer than 0, "
                                  f"got {self.walltime!r}")
        if self.memory is not None:
            self._check_memory(processes)
        if isinstance(self.prologue, str) or not all(isinstance(line, str) for line in self.prologue):
            raise ValidationError(("cluster", "prologue"), f"expected a list of shell lines, got {self.prologue!r}")
        object.__setattr__(self, "prologue", tuple(self.prologue))
        if self.log_directory is not None and not isinstance(self.log_directory, str):
            raise ValidationError(("cluster", "log_directory"), f"expected a folder path, got {self.log_directory!r}")
        timeout = self.start_timeout
        if isinstance(timeout, bool) or not isinstance(timeout, (int, float)) or not timeout > 0:
            raise ValidationError(("cluster", "start_timeout"), f"expected a positive number of seconds, got {timeout!r}")

    def _check_memory(self, processes: int) -> None:
        require_extra("slurm", "cluster")  # dask's parser: the settings are of use with the extra only
        from dask.utils import parse_bytes

        text = self.memory.strip() if isinstance(self.memory, str) else None
        try:
            size = parse_bytes(text) if text and _MEMORY.fullmatch(text) else 0
        except ValueError:
            size = 0
        if size <= 0:
            raise ValidationError(("cluster", "memory"), "expected a size with its unit such as '2GB' or '500MiB', "
                                  f"got {self.memory!r}")
        if size / processes < MIN_MEMORY_PER_PROCESS:
            raise ValidationError(("cluster", "memory"), f"{self.memory} for {processes} worker processes is "
                                  f"{size / processes / 2**20:.0f} MiB each; expected at least 512 MiB per process "
                                  "(memory is per job)")

    @property
    def worker_processes(self) -> int:
        """Worker processes per job: ``processes``, else one per core."""
        return self.cores if self.processes is None else self.processes

    @property
    def job_memory(self) -> str:
        """Memory per job: ``memory``, else 2 GB per worker process."""
        return self.memory or f"{DEFAULT_MEMORY_PER_PROCESS_GB * self.worker_processes}GB"

    @property
    def threads_per_worker(self) -> int:
        """Threads of each worker process: ``cores // worker_processes``."""
        return self.cores // self.worker_processes

    @classmethod
    def from_table(cls, table: Mapping[str, Any]) -> "SlurmSettings":
        """From a ``[cluster]`` table (or the same keys as a mapping); ``kind`` must be ``"slurm"``."""
        if not isinstance(table, Mapping):
            raise ValidationError("cluster", f"expected a table, got {table!r}")
        keys = {f.name for f in fields(cls)}
        unknown = set(table) - keys - {"kind"}
        if unknown:
            raise ValidationError("cluster", f"unknown key(s) {sorted(unknown)}; expected kind and {sorted(keys)}")
        if table.get("kind") != "slurm":
            raise ValidationError(("cluster", "kind"), f"expected \"slurm\", got {table.get('kind')!r}")
        return cls(**{k: v for k, v in table.items() if k != "kind"})

    def to_table(self) -> dict[str, Any]:
        """The ``[cluster]`` table of these settings (None left out)."""
        table = {"kind": "slurm", **asdict(self)}
        table["prologue"] = list(self.prologue)
        return {k: v for k, v in table.items() if v is not None}


def _job_script_prologue(settings: SlurmSettings) -> list[str]:
    """The user's lines, then the one-thread variables of the study's workers (a ``module load`` may reset them)."""
    return list(settings.prologue) + [f"export {name}={shlex.quote(value)}"
                                      for name, value in runtime.worker_environment().items()]


def check_job_script(script: str) -> None:
    """Run ``sbatch --test-only`` on the job script: SLURM's own check, without submitting.

    Raises
    ------
    MomentMatchError
        (at ``cluster``) naming SLURM's message, e.g. ``sbatch: error: invalid
        partition specified: nosuch``, or that there is no ``sbatch`` at all.
    """
    if shutil.which("sbatch") is None:
        raise MomentMatchError("cluster", "sbatch not found: SLURM is not installed on this machine, or not on PATH")
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "job.sh"
        path.write_text(script)
        try:
            done = subprocess.run(["sbatch", "--test-only", str(path)], capture_output=True, text=True, timeout=60)
        except subprocess.TimeoutExpired:
            raise MomentMatchError("cluster", "sbatch did not answer its test of the job script within 60 s: "
                                   "is slurmctld running?") from None
    if done.returncode != 0:
        message = slurm_message(done.stderr + done.stdout, f"exit status {done.returncode}")
        raise MomentMatchError("cluster", f"SLURM refused the job: {message}")


def slurm_message(text: str, otherwise: str) -> str:
    """The last error line of SLURM's output (``sbatch: error: ...``), else its last line, else ``otherwise``."""
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    errors = [line for line in lines if "error" in line.lower() and not line.startswith("Command")]
    return (errors or lines or [otherwise])[-1]


def _import_slurm_cluster():
    """``dask_jobqueue.SLURMCluster``, with this process's Ctrl-C handler kept.

    dask-jobqueue 0.9.0 replaces the SIGINT handler on import by one that calls
    ``sys.exit()`` (dask/dask-jobqueue#696, fixed after that release), which would
    turn a study's Ctrl-C into a silent exit 0; the handler is put back.
    """
    main = threading.current_thread() is threading.main_thread()
    saved = signal.getsignal(signal.SIGINT) if main else None
    require_extra("slurm", "cluster")
    try:
        from dask_jobqueue import SLURMCluster
    finally:
        if main and saved is not None:
            signal.signal(signal.SIGINT, saved)
    return SLURMCluster


def _sbatch_error(exc: BaseException) -> str:
    """SLURM's own line out of dask-jobqueue's multi-line error of a failed ``sbatch``."""
    return slurm_message(str(exc), type(exc).__name__)


class JobKeeper:
    """Submits a SLURM cluster's jobs, and keeps them at ``jobs``: a job that left the queue is replaced.

    It drives the cluster through the public scaling interface of
    ``distributed.SpecCluster`` only: ``new_worker_spec()`` and ``worker_spec``
    to plan a job, ``scale_down`` to drop one, and ``await cluster`` to submit
    the plan, so that a failing ``sbatch`` raises here, in one line, rather
    than as a traceback in the cluster's event loop.

    dask-jobqueue's documented recipe, ``adapt(minimum_jobs=N, maximum_jobs=N)``,
    is not enough (dask/dask-jobqueue#611): it replaces neither a job of several
    worker processes (the cluster never maps those workers back to their job)
    nor a job cancelled while it was pending (it has no worker), and a failing
    ``sbatch`` leaves a traceback and a job that is never submitted again
    (docs/design.md, "Keeping a study's SLURM jobs"). So a thread asks
    ``squeue`` which jobs are still queued, drops the others, and plans new
    jobs under new names, so that distributed's clean-up of an old worker never
    cancels a new job.
    """

    def __init__(self, cluster, settings: SlurmSettings):
        self.cluster, self.settings = cluster, settings
        self.names = set(cluster.worker_spec)
        self.stop = threading.Event()
        self._warned: set[str] = set()
        self._short_since: Optional[float] = None
        self._thread = threading.Thread(target=self._watch, name="momentmatch-slurm-jobs", daemon=True)

    def _plan_job(self) -> None:
        """Plan one more job under a name never used before.

        ``new_worker_spec`` proposes the name it handed out last unless that one is
        planned now, so it may be a job's just dropped; its number is then moved
        on past every name used.
        """
        name, spec = next(iter(self.cluster.new_worker_spec().items()))
        prefix, index = re.sub(r"\d+$", "", str(name)), len(self.names)
        while name in self.names:
            name, index = f"{prefix}{index}", index + 1
        self.names.add(name)
        self.cluster.worker_spec[name] = spec

    def _gone(self, queued: Optional[set[str]]) -> list[str]:
        """The planned jobs that are not running: never submitted, or not in ``queued`` (None: all are)."""
        cluster = self.cluster
        gone = [name for name, job in cluster.workers.items()
                if getattr(job, "job_id", None) is None or (queued is not None and job.job_id not in queued)]
        # A job the cluster let go itself (its workers left the scheduler): submitted again under its old
        # name, it could be cancelled by that clean-up, so it goes too and a new name takes its place.
        return gone + [name for name in cluster.worker_spec if name not in cluster.workers]

    async def _reconcile(self, queued: Optional[set[str]]) -> None:
        """In the cluster's loop: drop the jobs not in ``queued`` (None: drop none), submit the missing ones."""
        cluster = self.cluster
        if gone := self._gone(queued):
            await cluster.scale_down(gone)  # scancel: a no-op for a job that ended
        while len(cluster.worker_spec) < self.settings.jobs:
            self._plan_job()
        try:
            await cluster  # submits the planned jobs that are not running
            return
        except Exception as exc:  # a failed sbatch: its job never started, so it goes, and the next round retries
            message = _sbatch_error(exc)
        # The failed jobs leave the plan, so that the next round submits them again; should that fail
        # too, the next round drops them first, and the error below is what the user needs to read.
        with contextlib.suppress(Exception):
            await cluster.scale_down(self._gone(None))
        # The cluster's close asserts that every job it still holds (weakly) was closed, and a failed job
        # never was: it goes once its traceback, a reference cycle, is collected, and the error below is
        # raised outside the handler so that it does not hold that traceback as its context.
        gc.collect()
        raise MomentMatchError("cluster", f"sbatch failed: {message}")

    def submit(self) -> None:
        """Submit the jobs now; a failing ``sbatch`` raises :class:`MomentMatchError` naming SLURM's message."""
        self.cluster.sync(self._reconcile, None)

    def __enter__(self) -> "JobKeeper":
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop.set()
        self._thread.join(timeout=WATCH_INTERVAL + 15)

    def _warn_once(self, text: str) -> None:
        if text not in self._warned:
            self._warned.add(text)
            warnings.warn(text, MomentMatchWarning, stacklevel=1)

    def _watch(self) -> None:
        while not self.stop.wait(WATCH_INTERVAL):
            try:
                queued = queued_jobs()
                if queued is None or self.stop.is_set():
                    continue
                self.cluster.sync(self._reconcile, queued)
                running = sum(getattr(job, "job_id", None) in queued for job in list(self.cluster.workers.values()))
            except MomentMatchError as exc:
                self._warn_once(f"{exc}; trying again every {WATCH_INTERVAL:g} s")
                running = 0
            except Exception as exc:  # the cluster is closing, or its loop has gone
                if not self.stop.is_set():
                    self._warn_once(f"cluster: cannot keep the SLURM jobs: {type(exc).__name__}: {exc}")
                continue
            if running >= self.settings.jobs:
                self._short_since = None
            elif self._short_since is None:
                self._short_since = time.monotonic()
            elif time.monotonic() - self._short_since > self.settings.start_timeout:
                self._warn_once(f"cluster: {running} of {self.settings.jobs} SLURM jobs in the queue for "
                                f"{self.settings.start_timeout:g} s; the study goes on with the workers it has")


def queued_jobs() -> Optional[set[str]]:
    """The ids of this user's SLURM jobs that are pending or running; None if squeue does not answer."""
    try:
        done = subprocess.run(["squeue", f"--user={getpass.getuser()}", "-h", "-o", "%i",
                               "-t", "PENDING,RUNNING,CONFIGURING,SUSPENDED"], capture_output=True, text=True,
                              timeout=10)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return set(done.stdout.split()) if done.returncode == 0 else None


def start_slurm(settings: SlurmSettings):
    """A ``dask_jobqueue.SLURMCluster`` of these settings, its job script checked and its jobs submitted.

    Returns the cluster and its :class:`JobKeeper` (not yet watching).

    Raises
    ------
    MomentMatchError
        Without dask-jobqueue (the ``slurm`` extra) or SLURM, or when SLURM
        refuses the job script or its submission.
    """
    SLURMCluster = _import_slurm_cluster()
    options = {"queue": settings.partition, "account": settings.account, "walltime": settings.walltime,
               "log_directory": settings.log_directory}
    cluster = SLURMCluster(
        cores=settings.cores, processes=settings.worker_processes, memory=settings.job_memory,
        job_script_prologue=_job_script_prologue(settings), scheduler_options={"dashboard": False},
        **{k: v for k, v in options.items() if v is not None},
    )
    try:
        check_job_script(cluster.job_script())
        keeper = JobKeeper(cluster, settings)
        keeper.submit()
    except BaseException:
        cluster.close()
        raise
    return cluster, keeper
