"""What every Dask worker of a study runs when it starts: the runtime set-up."""

from __future__ import annotations

import logging
import os
import sys
from contextlib import contextmanager
from typing import Iterator, Optional

from distributed.diagnostics.plugin import WorkerPlugin

from .. import interrupts, runtime
from .runner import TASK_BLAS_THREADS

#: Warnings that Dask logs when a cluster closes while tasks still run, as after Ctrl-C.
#: The work is abandoned on purpose and the finished results are already stored, so
#: they tell the user nothing; distributed has no setting that turns off just these.
SHUTDOWN_NOISE = {
    "distributed.worker.state_machine": "Async instruction for",  # "... ended with CancelledError"
    "distributed.nanny": "Worker process still alive after",
}


#: What the scheduler (in the client's process) logs, with a traceback, when a worker's
#: connection closes: a SLURM job that ends or is replaced, a worker that a nanny
#: restarts. Dask re-runs the task and the study counts it; the traceback is noise.
CONNECTION_NOISE = {"distributed.batched": "Batched Comm Closed"}

#: ... and what a worker logs, with a traceback, when a heartbeat finds its connection to
#: the scheduler closed (on a loaded machine): it connects again by itself, or dies and its
#: task runs elsewhere.
WORKER_CONNECTION_NOISE = {"distributed.worker": "Failed to communicate with scheduler during heartbeat"}


class _DropShutdownNoise(logging.Filter):
    def __init__(self, prefix: str):
        super().__init__()
        self.prefix = prefix

    def filter(self, record: logging.LogRecord) -> bool:
        return not record.getMessage().startswith(self.prefix)


@contextmanager
def noise_dropped(noise: dict[str, str] = SHUTDOWN_NOISE) -> Iterator[None]:
    """Drop ``noise`` (logger name to message prefix; :data:`SHUTDOWN_NOISE`) from this process's loggers in the block."""
    filters = [(logging.getLogger(name), _DropShutdownNoise(prefix)) for name, prefix in noise.items()]
    for logger, noise in filters:
        logger.addFilter(noise)
    try:
        yield
    finally:
        for logger, noise in filters:
            logger.removeFilter(noise)


class RuntimeSetup(WorkerPlugin):
    """Calls :func:`momentmatch.runtime.configure` with one trainer and one BLAS thread.

    Registered with the client, so that workers a nanny restarts, and those of a
    remote cluster, are set up the same way as the LocalCluster's.

    Parameters
    ----------
    ignore_interrupts
        Ignore SIGINT and SIGTERM, as the workers of the study's own LocalCluster
        do from the start: a stop that reaches the whole process group (Ctrl-C,
        ``timeout``, a scheduler's time limit) is for the client, which closes the
        cluster. Left off for a remote cluster, whose workers belong to the user's
        own terminal.
    working_folder
        The client's working folder, from which the study's ``module:attribute``
        benchmarks were imported: a worker imports from it too (after its own
        working folder), where that folder exists on the worker's machine.
    """

    name = "momentmatch-runtime"

    def __init__(self, ignore_interrupts: bool = False, working_folder: Optional[str] = None):
        self.ignore_interrupts = ignore_interrupts
        self.working_folder = working_folder

    def setup(self, worker) -> None:
        runtime.configure(threads=1, blas_threads=TASK_BLAS_THREADS)
        if self.working_folder and os.path.isdir(self.working_folder) and self.working_folder not in sys.path:
            sys.path.append(self.working_folder)
        if self.ignore_interrupts:
            interrupts.ignore_stops()  # also in a worker that a nanny restarted
        # A worker logs its cancelled tasks only while it closes (distributed's own comment).
        logger, prefix = "distributed.worker.state_machine", SHUTDOWN_NOISE["distributed.worker.state_machine"]
        for name, text in {logger: prefix, **WORKER_CONNECTION_NOISE}.items():
            logging.getLogger(name).addFilter(_DropShutdownNoise(text))
