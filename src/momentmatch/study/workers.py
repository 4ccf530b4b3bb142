"""What every Dask worker of a study runs when it starts: the runtime set-up."""

from __future__ import annotations

import logging
import signal
import threading
from contextlib import contextmanager
from typing import Iterator

from distributed.diagnostics.plugin import WorkerPlugin

from .. import runtime
from .runner import TASK_BLAS_THREADS

#: Warnings that Dask logs when a cluster closes while tasks still run, as after Ctrl-C.
#: The work is abandoned on purpose and the finished results are already stored, so
#: they tell the user nothing; distributed has no setting that turns off just these.
SHUTDOWN_NOISE = {
    "distributed.worker.state_machine": "Async instruction for",  # "... ended with CancelledError"
    "distributed.nanny": "Worker process still alive after",
}


class _DropShutdownNoise(logging.Filter):
    def __init__(self, prefix: str):
        super().__init__()
        self.prefix = prefix

    def filter(self, record: logging.LogRecord) -> bool:
        return not record.getMessage().startswith(self.prefix)


@contextmanager
def shutdown_noise_dropped() -> Iterator[None]:
    """Drop :data:`SHUTDOWN_NOISE` from this process's Dask loggers while the block runs."""
    filters = [(logging.getLogger(name), _DropShutdownNoise(prefix)) for name, prefix in SHUTDOWN_NOISE.items()]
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
        Ignore SIGINT, as the workers of the study's own LocalCluster do from the
        start: Ctrl-C is for the client, which closes the cluster. Left off for a
        remote cluster, whose workers belong to the user's own terminal.
    """

    name = "momentmatch-runtime"

    def __init__(self, ignore_interrupts: bool = False):
        self.ignore_interrupts = ignore_interrupts

    def setup(self, worker) -> None:
        runtime.configure(threads=1, blas_threads=TASK_BLAS_THREADS)
        if self.ignore_interrupts and threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGINT, signal.SIG_IGN)  # also in a worker that a nanny restarted
        # A worker logs its cancelled tasks only while it closes (distributed's own comment).
        logger, prefix = "distributed.worker.state_machine", SHUTDOWN_NOISE["distributed.worker.state_machine"]
        logging.getLogger(logger).addFilter(_DropShutdownNoise(prefix))
