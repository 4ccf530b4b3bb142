"""Running a study's tasks: in this process, on a local Dask cluster, or on a remote one.

The client (this process) submits the tasks and hands each finished result to a
callback, which stores it; workers only compute. Dask re-runs the task of a worker
that dies (up to ``distributed.scheduler.allowed-failures`` times), and a nanny
replaces the dead worker.
"""

from __future__ import annotations

import os
import signal
from contextlib import contextmanager, nullcontext
from typing import Callable, Iterator, Optional, Sequence

from .. import runtime
from ..errors import MomentMatchError
from .runner import Task, TaskResult, run_task

OnResult = Callable[[TaskResult], None]


@contextmanager
def _worker_environment() -> Iterator[None]:
    """Spawned worker processes inherit these settings; this process's are restored on exit."""
    settings = runtime.worker_environment()
    saved = {k: os.environ.get(k) for k in settings}
    os.environ.update(settings)
    try:
        yield
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


@contextmanager
def _interrupts_ignored() -> Iterator[None]:
    """Ignore Ctrl-C while the local cluster starts (about a second), then handle it again.

    A terminal sends SIGINT to the workers too, which would die with tracebacks. An
    ignored signal is the one disposition a spawned process inherits, so the workers
    started here never see Ctrl-C: this process alone handles it and closes the cluster.
    """
    saved = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, saved)


def run_serial(tasks: Sequence[Task], on_result: OnResult) -> None:
    """Run the tasks one after the other in this process."""
    for task in tasks:
        on_result(run_task(task))


def _lost(task: Task, exc: BaseException) -> TaskResult:
    return TaskResult(task, task.record(status="failed", error=f"worker: {type(exc).__name__}: {exc}"))


def run_dask(tasks: Sequence[Task], on_result: OnResult, scheduler: Optional[str] = None,
             workers: Optional[int] = None, on_start: Callable[[object], None] | None = None) -> None:
    """Run the tasks on Dask: an existing cluster at ``scheduler``, else a LocalCluster.

    The LocalCluster has ``workers`` processes (default: one per core) of one thread
    each. Results reach ``on_result`` in the order they finish. Ctrl-C hands every
    finished result to ``on_result``, cancels what is still running, closes the
    cluster and re-raises ``KeyboardInterrupt``.
    """
    from distributed import Client, LocalCluster, as_completed

    from .workers import RuntimeSetup, shutdown_noise_dropped

    with _worker_environment():
        if scheduler:
            cluster = None
            try:
                client = Client(scheduler, timeout="20s")
            except (OSError, TimeoutError) as exc:
                raise MomentMatchError(f"scheduler: cannot connect to {scheduler}: {exc}") from exc
        else:
            n = max(1, min(workers or os.cpu_count() or 1, len(tasks) or 1))
            with _interrupts_ignored():
                cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None)
            client = Client(cluster)
    interrupted = False
    try:
        client.register_plugin(RuntimeSetup(ignore_interrupts=cluster is not None))
        if on_start:
            on_start(client)
        futures = {
            client.submit(run_task, task, key=f"{task.benchmark}-{task.method}-{task.run}-{task.seed}",
                          pure=False, priority=len(tasks) - i): task
            for i, task in enumerate(tasks)
        }
        seen = set()
        try:
            for future in as_completed(futures):
                seen.add(future)
                task = futures[future]
                try:
                    result = future.result()
                except Exception as exc:  # e.g. KilledWorker once Dask's retries are spent
                    result = _lost(task, exc)
                on_result(result)
        except KeyboardInterrupt:
            # Results that finished while the last one was being stored are finished results too.
            for future in [f for f in futures if f not in seen and f.status == "finished"]:
                on_result(future.result())
            client.cancel(list(futures))
            interrupted = True
            raise
    finally:
        with shutdown_noise_dropped() if interrupted else nullcontext():
            client.close()
            if cluster is not None:
                cluster.close()
