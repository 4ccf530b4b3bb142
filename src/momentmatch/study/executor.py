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
import signal
import subprocess
import threading
import warnings
from collections import Counter
from contextlib import contextmanager, nullcontext
from dataclasses import replace
from typing import Callable, Iterator, Optional, Sequence

from .. import runtime
from ..errors import MomentMatchError, MomentMatchWarning
from .cluster import WATCH_INTERVAL, SlurmSettings, start_slurm
from .runner import Task, TaskResult, run_task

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


def task_key(task: Task) -> str:
    """The Dask key of a task: its benchmark, method, run and seed."""
    return f"{task.benchmark}-{task.method}-{task.run}-{task.seed}"


def run_counted(task: Task) -> TaskResult:
    """:func:`~.runner.run_task` on a Dask worker, reporting its start on :data:`START_TOPIC` first."""
    from distributed import get_worker

    get_worker().log_event(START_TOPIC, task_key(task))
    return run_task(task)


def _queued_jobs() -> Optional[set[str]]:
    """The ids of this user's SLURM jobs that are pending or running; None if squeue does not answer."""
    try:
        done = subprocess.run(["squeue", "--me", "-h", "-o", "%i", "-t", "PENDING,RUNNING,CONFIGURING,SUSPENDED"],
                              capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return set(done.stdout.split()) if done.returncode == 0 else None


class _JobKeeper:
    """Keeps a SLURM cluster at its number of jobs: a job that left the queue is submitted again.

    dask-jobqueue leaves a job that SLURM ended (cancelled, out of wall time) in its
    list, so it would never start another; this thread drops such jobs and scales
    back to ``jobs``, and warns when the cluster stays short of them for longer
    than ``start_timeout``.
    """

    def __init__(self, cluster, settings: SlurmSettings):
        self.cluster, self.settings = cluster, settings
        self.stop = threading.Event()
        self.resubmitted = 0
        self._short_since: Optional[float] = None
        self._warned = False
        self._thread = threading.Thread(target=self._watch, name="momentmatch-slurm-jobs", daemon=True)

    def __enter__(self) -> "_JobKeeper":
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop.set()
        self._thread.join(timeout=2 * WATCH_INTERVAL)

    async def _drop(self, names: list[str]) -> None:
        for name in names:
            job = self.cluster.workers.pop(name, None)
            if job is not None:
                await job.close()

    def _watch(self) -> None:
        import time

        while not self.stop.wait(WATCH_INTERVAL):
            queued = _queued_jobs()
            if queued is None:
                continue
            jobs = dict(self.cluster.workers)
            gone = [name for name, job in jobs.items() if getattr(job, "job_id", None) and job.job_id not in queued]
            if gone and not self.stop.is_set():
                self.cluster.sync(self._drop, gone)
                self.cluster.scale(jobs=self.settings.jobs)
                self.resubmitted += len(gone)
            running = len([job for job in jobs.values() if getattr(job, "job_id", None) in queued])
            if running < self.settings.jobs:
                self._short_since = self._short_since or time.monotonic()
                if not self._warned and time.monotonic() - self._short_since > self.settings.start_timeout:
                    self._warned = True
                    warnings.warn(f"cluster: {running} of {self.settings.jobs} SLURM jobs in the queue for "
                                  f"{self.settings.start_timeout:g} s: submitting them again fails; the study goes "
                                  "on with the workers it has", MomentMatchWarning, stacklevel=1)
            else:
                self._short_since, self._warned = None, False


def _wait_for_a_worker(client, settings: SlurmSettings) -> None:
    try:
        client.wait_for_workers(1, timeout=settings.start_timeout)
    except TimeoutError:
        raise MomentMatchError(f"cluster: no SLURM worker connected within {settings.start_timeout:g} s "
                               "(start_timeout); see squeue for why the jobs do not run", field="cluster") from None


def run_dask(tasks: Sequence[Task], on_result: OnResult, scheduler: Optional[str] = None,
             workers: Optional[int] = None, on_start: Callable[[object], None] | None = None,
             cluster=None) -> None:
    """Run the tasks on Dask: SLURM jobs, a user's cluster, an existing scheduler, else a LocalCluster.

    ``cluster`` is :class:`~.cluster.SlurmSettings` (jobs submitted here and
    cancelled at the end) or a ``distributed`` cluster object the caller owns
    (left running). ``scheduler`` is the address of an existing one. Otherwise a
    LocalCluster of ``workers`` processes (default: one per core) of one thread
    each. Results reach ``on_result`` in the order they finish, each with the
    number of times a worker started its task (``starts``). Ctrl-C hands every
    finished result to ``on_result``, cancels what is still running, closes the
    cluster (SLURM: cancels its jobs) and re-raises ``KeyboardInterrupt``.
    """
    from distributed import Client, LocalCluster, as_completed

    from .workers import RuntimeSetup, shutdown_noise_dropped

    owned, keeper = None, nullcontext()
    with _worker_environment():
        if isinstance(cluster, SlurmSettings):
            owned = start_slurm(cluster)
            client = Client(owned)
            keeper = _JobKeeper(owned, cluster)
        elif cluster is not None:
            client = Client(cluster)
        elif scheduler:
            try:
                client = Client(scheduler, timeout="20s")
            except (OSError, TimeoutError) as exc:
                raise MomentMatchError(f"scheduler: cannot connect to {scheduler}: {exc}") from exc
        else:
            n = max(1, min(workers or os.cpu_count() or 1, len(tasks) or 1))
            with _interrupts_ignored():
                owned = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None)
            client = Client(owned)
    interrupted = False
    starts: Counter = Counter()
    try:
        if isinstance(cluster, SlurmSettings):
            _wait_for_a_worker(client, cluster)
        client.register_plugin(RuntimeSetup(ignore_interrupts=isinstance(owned, LocalCluster)))
        client.subscribe_topic(START_TOPIC, lambda event: starts.update([event[1]]))
        if on_start:
            on_start(client)
        pending = {client.submit(run_counted, task, key=task_key(task), pure=False, priority=len(tasks) - i): task
                   for i, task in enumerate(tasks)}

        def counted(result: TaskResult) -> TaskResult:
            return replace(result, starts=max(1, starts[task_key(result.task)]))

        with keeper:
            try:
                for future in as_completed(list(pending)):
                    task = pending.pop(future)
                    try:
                        result = future.result()
                    except Exception as exc:  # e.g. KilledWorker once Dask's retries are spent
                        result = _lost(task, exc)
                    # Stored results are let go: a worker that dies holding them must not compute them again.
                    future.release()
                    on_result(counted(result))
            except KeyboardInterrupt:
                # Results that finished while the last one was being stored are finished results too.
                for future in [f for f in pending if f.status == "finished"]:
                    on_result(counted(future.result()))
                client.cancel(list(pending))
                interrupted = True
                raise
    finally:
        with shutdown_noise_dropped() if interrupted else nullcontext():
            client.close()
            if owned is not None:
                owned.close()
