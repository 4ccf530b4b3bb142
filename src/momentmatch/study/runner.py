"""One Monte Carlo run of one benchmark against every method, and the study's local execution."""

from __future__ import annotations

import json
import multiprocessing
import os
import time
import warnings
import zlib
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Optional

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
_SINGLE_THREAD_ENV = {
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "MOMENTMATCH_THREADS": "1",
    "XLA_FLAGS": SINGLE_THREAD_XLA_FLAGS,
}


def run_seed(study_seed: int, benchmark: str, run: int) -> int:
    """Seed of one Monte Carlo run, derived from the study's seed with SeedSequence.

    It depends only on (study seed, benchmark name, run index), so a run gives the
    same data whatever else the study contains or in which order it runs.
    """
    key = (zlib.crc32(benchmark.encode()), run)
    return int(np.random.SeedSequence(study_seed, spawn_key=key).generate_state(1, dtype=np.uint64)[0])


@dataclass(frozen=True)
class Task:
    """One Monte Carlo run of one benchmark against every method of the study."""

    benchmark: str
    run: int
    seed: int
    methods: Mapping[str, Mapping[str, Any]]


@dataclass
class MethodResult:
    """The outcome of one (benchmark, method, run)."""

    benchmark: str
    method: str
    run: int
    seed: int
    status: str
    fit: Optional[float] = None
    rom_attractive: Optional[bool] = None
    seconds: float = 0.0
    hyperparameters: dict = field(default_factory=dict)
    warnings: str = ""
    error: str = ""
    y_hat: Optional[np.ndarray] = None

    def row(self) -> dict[str, Any]:
        """The CSV row (no arrays)."""
        return {
            "benchmark": self.benchmark,
            "method": self.method,
            "run": self.run,
            "seed": self.seed,
            "status": self.status,
            "fit": "" if self.fit is None else repr(self.fit),
            "rom_attractive": "" if self.rom_attractive is None else str(self.rom_attractive).lower(),
            "seconds": f"{self.seconds:.3f}",
            "hyperparameters": json.dumps(self.hyperparameters, sort_keys=True),
            "warnings": self.warnings,
            "error": self.error,
        }


@dataclass
class TaskResult:
    """All methods' results of one task, with the test-window truth for the figures."""

    task: Task
    methods: list[MethodResult]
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


def run_task(task: Task) -> TaskResult:
    """Simulate one run, fit every method on its data, and score each reduced model.

    Never raises for a failure inside the run: a failed simulation fails every
    method's row, a failed method fails its own row, each with the error message.
    """
    bench = benchmarks.get(task.benchmark)
    rng = np.random.default_rng(task.seed)

    def failed(method: str, message: str, seconds: float = 0.0) -> MethodResult:
        return MethodResult(task.benchmark, method, task.run, task.seed, "failed", seconds=seconds, error=message)

    try:
        x0 = bench.sample_x0(rng)
        times = np.union1d(bench.data_times, bench.test_times)
        trajectory = simulate(bench.system, bench.generator, times, x0, **bench.solver)
        data = Dataset.from_trajectory(
            trajectory.at(np.isin(times, bench.data_times)), bench.noise_variance, rng,
            bench.generator, bench.system.strictly_proper,
        )
        test = trajectory.at(np.isin(times, bench.test_times))
    except MomentMatchError as exc:
        return TaskResult(task, [failed(m, f"simulation: {_describe(exc)}") for m in task.methods])

    # The state equation of (8) does not involve W_hat, so attractivity is the same
    # for every method of this run: check it once.
    attractive: Optional[bool]
    try:
        probe = ReducedModel(bench.generator, lambda w: np.zeros((len(w), 1)), bench.delta)
        attractive = probe.is_attractive(float(bench.test_times[-1]), seed=task.seed)
    except MomentMatchError:
        attractive = None

    results = []
    for method, params in task.methods.items():
        start = time.perf_counter()
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                estimator = build_estimator(method, params, seed=task.seed % 2**32).fit(data)
                rom = ReducedModel(bench.generator, estimator, bench.delta)
                y_hat = rom.steady_state_output(test.omega)
                fit = fit_index(test.y, y_hat)
            except Exception as exc:  # a study never stops for one method's failure
                results.append(failed(method, _describe(exc), time.perf_counter() - start))
                continue
        results.append(MethodResult(
            task.benchmark, method, task.run, task.seed, "ok", fit=fit, rom_attractive=attractive,
            seconds=time.perf_counter() - start, hyperparameters=_learned(estimator),
            warnings=" | ".join(sorted({str(w.message) for w in caught})), y_hat=y_hat,
        ))
    return TaskResult(task, results, t_test=test.t, y_test=test.y)


def plan(config: StudyConfig) -> list[Task]:
    """The study's tasks, one per (benchmark, run)."""
    return [
        Task(name, run, run_seed(config.seed, name, run), config.methods)
        for name in config.benchmarks
        for run in range(config.runs)
    ]


def run_local(
    tasks: list[Task], workers: int | None = None, on_result: Callable[[TaskResult], None] | None = None
) -> list[TaskResult]:
    """Run the tasks on local worker processes; results come back in task order.

    ``on_result`` is called in the parent as each task finishes (to save and report
    progress). With ``workers=1`` the tasks run in this process.
    """
    workers = max(1, min(workers or os.cpu_count() or 1, len(tasks)))
    results: dict[int, TaskResult] = {}
    if workers == 1:
        for i, task in enumerate(tasks):
            results[i] = run_task(task)
            if on_result:
                on_result(results[i])
        return [results[i] for i in range(len(tasks))]
    # Spawned children inherit the environment and read the thread settings at import.
    saved = {k: os.environ.get(k) for k in _SINGLE_THREAD_ENV}
    os.environ.update(_SINGLE_THREAD_ENV)
    try:
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
            pending = {pool.submit(run_task, task): i for i, task in enumerate(tasks)}
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    i = pending.pop(future)
                    try:
                        results[i] = future.result()
                    except Exception as exc:  # the worker died; keep the study going
                        task = tasks[i]
                        results[i] = TaskResult(task, [
                            MethodResult(task.benchmark, m, task.run, task.seed, "failed", error=f"worker: {_describe(exc)}")
                            for m in task.methods
                        ])
                    if on_result:
                        on_result(results[i])
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value
    return [results[i] for i in range(len(tasks))]
