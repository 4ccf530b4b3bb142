"""Running a study's tasks: in this process, on a local Dask cluster, on SLURM jobs, or on a remote one.

The client (this process) submits the tasks and hands each finished result to a
callback, which stores it; workers only compute. Dask re-runs the task of a worker
that dies or whose job ends (up to ``distributed.scheduler.allowed-failures``
times); a nanny replaces a dead local worker, and the client submits a SLURM job
again in place of one that left the queue. Every start of a task on a worker is
counted, so that its record's ``attempts`` says how often it ran.
"""

from __future__ import annotations

import os
from collections import Counter
from contextlib import contextmanager, nullcontext
from dataclasses import replace
from typing import Callable, Iterator, Optional, Sequence

from .. import interrupts, runtime
from ..errors import MomentMatchError
from .cluster import DEFAULT_START_TIMEOUT, SlurmSettings, start_slurm
from .runner import TASK_BLAS_THREADS, Task, TaskResult, run_task

#: The Dask event topic on which a worker reports each task it starts.
START_TOPIC = "momentmatch-task-start"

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


def run_serial(tasks: Sequence[Task], on_result: OnResult) -> None:
    """Run the tasks one after the other in this process, each under a worker's thread limits.

    So that a study's results do not depend on where it runs (docs/design.md).
    """
    for task in tasks:
        with runtime.worker_limits(TASK_BLAS_THREADS):
            result = run_task(task)
        on_result(result)


def _lost(task: Task, exc: BaseException) -> TaskResult:
    return TaskResult(task, task.record(status="failed", error=f"worker: {type(exc).__name__}: {exc}"))


def task_key(task: Task) -> str:
    """The Dask key of a task: its benchmark, method, run and seed."""
    return f"{task.benchmark}-{task.method}-{task.run}-{task.seed}"


def run_counted(task: Task) -> TaskResult:
    """:func:`~.runner.run_task` on a Dask worker, reporting its start on :data:`START_TOPIC` first."""
    from distributed import get_worker

    get_worker().log_event(START_TOPIC, task_key(task))
    return run_task(task)


def _wait_for_a_worker(client, timeout: float, what: str) -> None:
    try:
        client.wait_for_workers(1, timeout=timeout)
    except TimeoutError:
        raise MomentMatchError("cluster", f"no worker of {what} connected within {timeout:g} s (start_timeout)") from None


def run_dask(tasks: Sequence[Task], on_result: OnResult, scheduler: Optional[str] = None,
             workers: Optional[int] = None, on_start: Callable[[object], None] | None = None,
             cluster=None) -> int:
    """Run the tasks on Dask: SLURM jobs, a user's cluster, an existing scheduler, else a LocalCluster.

    ``cluster`` is :class:`~.cluster.SlurmSettings` (jobs submitted here, kept at
    their number and cancelled at the end) or a ``distributed`` cluster object the
    caller owns (used, and left running). ``scheduler`` is the address of an
    existing one. Otherwise a LocalCluster of ``workers`` processes (default: one
    per core) of one thread each. Results reach ``on_result`` in the order they
    finish, each with the number of times a worker started its task (``starts``).
    Ctrl-C, or SIGTERM raised as ``interrupts.Terminated``, hands
    every finished result to ``on_result``, cancels what is still running, closes
    the cluster (SLURM: cancels its jobs) and re-raises it. Returns the most worker
    threads the cluster had.
    """
    from .workers import CONNECTION_NOISE, noise_dropped

    with noise_dropped(CONNECTION_NOISE):
        return _run_on_dask(tasks, on_result, scheduler, workers, on_start, cluster)


def _run_on_dask(tasks: Sequence[Task], on_result: OnResult, scheduler: Optional[str], workers: Optional[int],
                 on_start: Callable[[object], None] | None, cluster) -> int:
    from distributed import Client, LocalCluster, as_completed

    from .workers import RuntimeSetup, noise_dropped

    owned, keeper, client = None, nullcontext(), None
    interrupted = False
    starts: Counter = Counter()
    peak = 0
    try:
        with _worker_environment():
            if isinstance(cluster, SlurmSettings):
                owned, keeper = start_slurm(cluster)
                client = Client(owned)
                _wait_for_a_worker(client, cluster.start_timeout, "the SLURM jobs (see squeue and their logs)")
            elif cluster is not None:
                client = Client(cluster)
                _wait_for_a_worker(client, DEFAULT_START_TIMEOUT, "the given cluster")
            elif scheduler:
                try:
                    client = Client(scheduler, timeout="20s")
                except (OSError, TimeoutError) as exc:
                    raise MomentMatchError("scheduler", f"cannot connect to {scheduler}: {exc}") from exc
            else:
                n = max(1, min(workers or os.cpu_count() or 1, len(tasks) or 1))
                with interrupts.stops_ignored():
                    owned = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None)
                client = Client(owned)
        client.register_plugin(RuntimeSetup(ignore_interrupts=isinstance(owned, LocalCluster),
                                            working_folder=os.getcwd()))
        client.subscribe_topic(START_TOPIC, lambda event: starts.update([event[1]]))
        if on_start:
            on_start(client)
        pending = {client.submit(run_counted, task, key=task_key(task), pure=False, priority=len(tasks) - i): task
                   for i, task in enumerate(tasks)}

        def counted(result: TaskResult) -> TaskResult:
            return replace(result, starts=max(1, starts[task_key(result.task)]))

        def threads() -> int:  # the client's cached view of the scheduler: no round trip
            return sum(w.get("nthreads", 0) for w in client.scheduler_info().get("workers", {}).values())

        with keeper:
            try:
                for future in as_completed(list(pending)):
                    peak = max(peak, threads())
                    try:
                        result = future.result()
                    except Exception as exc:  # e.g. KilledWorker once Dask's retries are spent
                        interrupts.raise_if_stopped(exc)
                        result = _lost(pending[future], exc)
                    on_result(counted(result))
                    del pending[future]
                    # Stored results are let go: a worker that dies holding them must not compute them again.
                    future.release()
            except KeyboardInterrupt:
                # Results that finished while the last one was being stored are finished results too.
                for future in [f for f in pending if f.status == "finished"]:
                    on_result(counted(future.result()))
                client.cancel(list(pending))
                interrupted = True
                raise
    finally:
        with noise_dropped() if interrupted else nullcontext(), interrupts.stops_ignored():
            if client is not None:
                if cluster is not None and owned is None:  # the user's cluster: leave it as it was
                    client.unregister_worker_plugin(RuntimeSetup.name)
                client.close()
            if owned is not None:
                owned.close()
    return peak
