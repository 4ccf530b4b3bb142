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

import re
import shutil
import signal
import subprocess
import tempfile
import threading
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any, Mapping, Optional

from .. import runtime
from .._checks import positive_int
from ..errors import MomentMatchError, ValidationError

#: ``HH:MM:SS`` or ``D-HH:MM:SS`` (hours below 24 after a day count), as SLURM's ``--time`` takes them.
_WALLTIME = re.compile(r"(?:\d+-(?:[01]?\d|2[0-3])|\d+):[0-5]\d:[0-5]\d")
#: A size with its unit, as dask parses it: ``2GB``, ``500 MiB``.
_MEMORY = re.compile(r"\d+(?:\.\d+)?\s*(?:[kKMGTP]i?B)")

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
    memory : str
        Memory per job, with its unit (``"2GB"``).
    cores : int
        Cores per job.
    processes : int, optional
        Worker processes per job, each with ``cores // processes`` threads;
        default ``cores``, one single-threaded worker per core.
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
    >>> settings.jobs, settings.processes, settings.threads_per_worker
    (4, 8, 1)
    >>> SlurmSettings.from_table({"kind": "slurm", "walltime": "2h"})
    Traceback (most recent call last):
        ...
    momentmatch.errors.ValidationError: cluster.walltime: expected HH:MM:SS or D-HH:MM:SS, got '2h'
    """

    jobs: int = 1
    partition: Optional[str] = None
    walltime: Optional[str] = None
    memory: str = "2GB"
    account: Optional[str] = None
    cores: int = 1
    processes: Optional[int] = None
    prologue: tuple[str, ...] = field(default=())
    start_timeout: float = DEFAULT_START_TIMEOUT
    log_directory: Optional[str] = None

    def __post_init__(self) -> None:
        positive_int("cluster.jobs", self.jobs)
        positive_int("cluster.cores", self.cores)
        processes = self.cores if self.processes is None else positive_int("cluster.processes", self.processes)
        if processes > self.cores or self.cores % processes:
            raise ValidationError(f"cluster.processes: expected a divisor of cores={self.cores}, got {processes}")
        object.__setattr__(self, "processes", processes)
        for key in ("partition", "account"):
            value = getattr(self, key)
            if value is not None and (not isinstance(value, str) or not re.fullmatch(r"[\w.-]+", value)):
                raise ValidationError(f"cluster.{key}: expected a SLURM {key} name, got {value!r}")
        if self.walltime is not None and (not isinstance(self.walltime, str)
                                          or not _WALLTIME.fullmatch(self.walltime)):
            raise ValidationError(f"cluster.walltime: expected HH:MM:SS or D-HH:MM:SS, got {self.walltime!r}")
        if not isinstance(self.memory, str) or not _MEMORY.fullmatch(self.memory.strip()) \
                or float(re.match(r"[\d.]+", self.memory.strip()).group()) <= 0:
            raise ValidationError(f"cluster.memory: expected a size with its unit such as '2GB' or '500MiB', "
                                  f"got {self.memory!r}")
        if isinstance(self.prologue, str) or not all(isinstance(line, str) for line in self.prologue):
            raise ValidationError(f"cluster.prologue: expected a list of shell lines, got {self.prologue!r}")
        object.__setattr__(self, "prologue", tuple(self.prologue))
        if self.log_directory is not None and not isinstance(self.log_directory, str):
            raise ValidationError(f"cluster.log_directory: expected a folder path, got {self.log_directory!r}")
        timeout = self.start_timeout
        if isinstance(timeout, bool) or not isinstance(timeout, (int, float)) or not timeout > 0:
            raise ValidationError(f"cluster.start_timeout: expected a positive number of seconds, got {timeout!r}")

    @property
    def threads_per_worker(self) -> int:
        return self.cores // self.processes

    @classmethod
    def from_table(cls, table: Mapping[str, Any]) -> "SlurmSettings":
        """From a ``[cluster]`` table (or the same keys as a mapping); ``kind`` must be ``"slurm"``."""
        if not isinstance(table, Mapping):
            raise ValidationError(f"cluster: expected a table, got {table!r}")
        keys = {f.name for f in fields(cls)}
        unknown = set(table) - keys - {"kind"}
        if unknown:
            raise ValidationError(f"cluster: unknown key(s) {sorted(unknown)}; expected kind and {sorted(keys)}")
        if table.get("kind") != "slurm":
            raise ValidationError(f"cluster.kind: expected \"slurm\", got {table.get('kind')!r}")
        return cls(**{k: v for k, v in table.items() if k != "kind"})

    def to_table(self) -> dict[str, Any]:
        """The ``[cluster]`` table of these settings (None left out)."""
        table = {"kind": "slurm", **asdict(self)}
        table["prologue"] = list(self.prologue)
        return {k: v for k, v in table.items() if v is not None}


def _job_script_prologue(settings: SlurmSettings) -> list[str]:
    """The one-thread variables of the study's workers, then the user's lines."""
    return [f"export {name}={value!r}" for name, value in runtime.worker_environment().items()] + \
        list(settings.prologue)


def check_job_script(script: str) -> None:
    """Run ``sbatch --test-only`` on the job script: SLURM's own check, without submitting.

    Raises
    ------
    MomentMatchError
        (field ``cluster``) naming SLURM's message, e.g. ``sbatch: error: invalid
        partition specified: nosuch``, or that there is no ``sbatch`` at all.
    """
    if shutil.which("sbatch") is None:
        raise MomentMatchError("cluster: sbatch not found: SLURM is not installed on this machine, or not on PATH",
                               field="cluster")
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "job.sh"
        path.write_text(script)
        try:
            done = subprocess.run(["sbatch", "--test-only", str(path)], capture_output=True, text=True, timeout=60)
        except subprocess.TimeoutExpired:
            raise MomentMatchError("cluster: sbatch did not answer its test of the job script within 60 s: "
                                   "is slurmctld running?", field="cluster") from None
    if done.returncode != 0:
        lines = [line.strip() for line in (done.stderr + done.stdout).splitlines() if line.strip()]
        errors = [line for line in lines if "error" in line.lower()] or lines or [f"exit status {done.returncode}"]
        raise MomentMatchError(f"cluster: SLURM refused the job: {errors[-1]}", field="cluster")


def _import_slurm_cluster():
    """``dask_jobqueue.SLURMCluster``, with this process's Ctrl-C handler kept.

    dask-jobqueue 0.9.0 replaces the SIGINT handler on import by one that calls
    ``sys.exit()`` (dask/dask-jobqueue#696, fixed after that release), which would
    turn a study's Ctrl-C into a silent exit 0; the handler is put back.
    """
    main = threading.current_thread() is threading.main_thread()
    saved = signal.getsignal(signal.SIGINT) if main else None
    try:
        from dask_jobqueue import SLURMCluster
    except ImportError:
        raise MomentMatchError("cluster: dask-jobqueue is not installed: pip install 'momentmatch[slurm]'",
                               field="cluster") from None
    finally:
        if main and saved is not None:
            signal.signal(signal.SIGINT, saved)
    return SLURMCluster


def start_slurm(settings: SlurmSettings):
    """A ``dask_jobqueue.SLURMCluster`` of these settings, its job script checked, scaled to ``jobs``.

    Raises
    ------
    MomentMatchError
        Without dask-jobqueue (the ``slurm`` extra) or SLURM, or when SLURM
        refuses the job script.
    """
    SLURMCluster = _import_slurm_cluster()
    options = {"queue": settings.partition, "account": settings.account, "walltime": settings.walltime,
               "log_directory": settings.log_directory}
    cluster = SLURMCluster(
        cores=settings.cores, processes=settings.processes, memory=settings.memory,
        job_script_prologue=_job_script_prologue(settings), scheduler_options={"dashboard": False},
        **{k: v for k, v in options.items() if v is not None},
    )
    try:
        check_job_script(cluster.job_script())
        cluster.scale(jobs=settings.jobs)
    except BaseException:
        cluster.close()
        raise
    return cluster
