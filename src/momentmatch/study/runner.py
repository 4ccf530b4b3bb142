"""One task of a Monte Carlo study: one run of one benchmark against one method.

A task simulates its run (x0 and noise from the run's seed, so every method of a
run sees the same data), fits the method, and scores the reduced model. It never
raises for a failure inside the run: the failure becomes the row's error text.
"""

from __future__ import annotations

import os
import socket
import time
import warnings
import zlib
from dataclasses import dataclass, field
from typing import Any, Mapping, Optional

import numpy as np

from .. import benchmarks
from ..data import Dataset
from ..errors import MomentMatchError
from ..metrics import fit_index
from ..rom import ReducedModel
from ..simulate import simulate
from ..tuning.trainer import SINGLE_THREAD_XLA_FLAGS
from .config import StudyConfig
from .methods import build_estimator

#: Worker processes get one BLAS thread, one XLA thread and one trainer thread each:
#: one process per core is faster than threads fighting over the cores.
SINGLE_THREAD_ENV = {
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "MOMENTMATCH_THREADS": "1",
    "XLA_FLAGS": SINGLE_THREAD_XLA_FLAGS,
}

#: Relative cost of the methods, to start the long tasks first (less idle tail).
_COST = {"m1": 1, "m2": 10, "m3": 100, "m4": 100}


def run_seed(study_seed: int, benchmark: str, run: int) -> int:
    """Seed of one Monte Carlo run, derived from the study's seed with SeedSequence.

    It depends only on (study seed, benchmark name, run index), so a run gives the
    same data whatever else the study contains, in which order or on which worker.
    """
    key = (zlib.crc32(benchmark.encode()), run)
    # 63 bits, so that the seed is a signed 64-bit integer in SQLite and CSV readers.
    return int(np.random.SeedSequence(study_seed, spawn_key=key).generate_state(1, dtype=np.uint64)[0] >> 1)


@dataclass(frozen=True)
class Task:
    """One (benchmark, method, run) of a study."""

    benchmark: str
    method: str
    run: int
    seed: int
    params: Mapping[str, Any] = field(default_factory=dict)

    @property
    def key(self) -> tuple[str, str, int]:
        return (self.benchmark, self.method, self.run)


@dataclass
class MethodResult:
    """The outcome of one task."""

    benchmark: str
    method: str
    run: int
    seed: int
    status: str
    fit: Optional[float] = None
    rom_attractive: Optional[bool] = None
    seconds: float = 0.0
    cpu_seconds: float = 0.0
    hyperparameters: dict = field(default_factory=dict)
    warnings: str = ""
    error: str = ""
    worker: str = ""
    y_hat: Optional[np.ndarray] = None


@dataclass
class TaskResult:
    """A task's result, with the test-window truth for the time-history figure."""

    task: Task
    result: MethodResult
    t_test: Optional[np.ndarray] = None
    y_test: Optional[np.ndarray] = None


def _describe(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"


def _learned(estimator) -> dict:
    """The chosen hyperparameters of a fitted estimator, JSON-ready."""
    out = {}
    for key in ("sigma_", "gamma_", "degree", "hyperparameters_", "val_mse_"):
        if hasattr(estimator, key):
            value = getattr(estimator, key)
            out[key.rstrip("_")] = value.item() if isinstance(value, np.generic) else value
    return out


def _worker_name() -> str:
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return f"{socket.gethostname()}:{os.getpid()}"


def run_task(task: Task) -> TaskResult:
    """Simulate the task's run, fit its method, and score the reduced model (8) by (17)."""
    start_wall, start_cpu = time.perf_counter(), time.process_time()
    result = MethodResult(task.benchmark, task.method, task.run, task.seed, "failed", worker=_worker_name())

    def finish(out: TaskResult) -> TaskResult:
        out.result.seconds = time.perf_counter() - start_wall
        out.result.cpu_seconds = time.process_time() - start_cpu
        return out

    try:
        bench = benchmarks.get(task.benchmark)
        rng = np.random.default_rng(task.seed)
        x0 = bench.sample_x0(rng)
        times = np.union1d(bench.data_times, bench.test_times)
        trajectory = simulate(bench.system, bench.generator, times, x0, **bench.solver)
        data = Dataset.from_trajectory(
            trajectory.at(np.isin(times, bench.data_times)), bench.noise_variance, rng,
            bench.generator, bench.system.strictly_proper,
        )
        test = trajectory.at(np.isin(times, bench.test_times))
    except MomentMatchError as exc:
        result.error = f"simulation: {_describe(exc)}"
        return finish(TaskResult(task, result))

    out = TaskResult(task, result, t_test=test.t, y_test=test.y)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            estimator = build_estimator(task.method, task.params, seed=task.seed % 2**32).fit(data)
            rom = ReducedModel(bench.generator, estimator, bench.delta)
            y_hat = rom.steady_state_output(test.omega)
            result.fit = fit_index(test.y, y_hat)
            result.rom_attractive = rom.is_attractive(float(bench.test_times[-1]), seed=task.seed)
        except Exception as exc:  # a study never stops for one method's failure
            result.error = _describe(exc)
            result.fit = None
            return finish(out)
    result.status, result.y_hat = "ok", y_hat
    result.hyperparameters = _learned(estimator)
    result.warnings = " | ".join(sorted({str(w.message) for w in caught}))
    return finish(out)


def plan(config: StudyConfig) -> list[Task]:
    """Every (benchmark, method, run) of the study, the most expensive methods first."""
    tasks = [
        Task(bench, method, run, run_seed(config.seed, bench, run), config.methods[method])
        for bench in config.benchmarks
        for method in config.methods
        for run in range(config.runs)
    ]
    return sorted(tasks, key=lambda t: -_COST.get(t.method, 1))
