"""One task of a Monte Carlo study: one run of one benchmark against one method.

A task simulates its run (x0 and noise from the run's seed, so every method of a
run sees the same data), fits the method, and scores the reduced model. It never
raises for a failure inside the run: the failure becomes the record's error text.
"""

from __future__ import annotations

import os
import socket
import sys
import time
import warnings
import zlib
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any, Mapping, Optional

import numpy as np
from scipy.stats import norm

from .. import benchmarks, interrupts
from ..delta import design_delta, floquet_radius
from ..errors import MomentMatchError, MomentMatchWarning, SteadyStateUnknownWarning, ValidationError
from ..estimators.coverage import EXTRAPOLATION_DISTANCE
from ..metrics import fit_index
from ..rom import ReducedModel
from ..seeds import derive_seed
from .config import StudyConfig
from ..methods import METHODS, get_method
from .records import BAND_LEVELS, TaskRecord


def run_seed(study_seed: int, benchmark: str, run: int) -> int:
    """Seed of one Monte Carlo run, derived from the study's seed with SeedSequence.

    It depends only on (study seed, benchmark name, run index), so a run gives the
    same data whatever else the study contains, in which order or on which worker.
    """
    return derive_seed(study_seed, zlib.crc32(benchmark.encode()), run, bits=63)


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

    def record(self, **values) -> TaskRecord:
        """A record of this task with the given outcome fields."""
        return TaskRecord(self.benchmark, self.method, self.run, self.seed, **values)


@dataclass
class TaskResult:
    """A task's record, its test-window output, and the test-window truth for the figures.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from momentmatch.study import StudyConfig, run_study
    >>> config = StudyConfig(name="tiny", runs=2, seed=0, benchmarks=("s2",), methods={"m1": {}})
    >>> folder = tempfile.TemporaryDirectory()
    >>> finished = []
    >>> _ = run_study(config, Path(folder.name) / "tiny", workers=1, on_result=finished.append)
    >>> [(r.record.run, r.record.status) for r in finished]
    [(0, 'done'), (1, 'done')]
    >>> finished[0].y_hat.shape == finished[0].y_test.shape      # the test-window output and truth
    True
    >>> folder.cleanup()
    """

    task: Task
    record: TaskRecord
    y_hat: Optional[np.ndarray] = None
    t_test: Optional[np.ndarray] = None
    y_test: Optional[np.ndarray] = None
    #: How many times a worker started the task in this session: more than 1 when
    #: a worker died, or its job ended, while running it.
    starts: int = 1


def _describe(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"


@lru_cache(maxsize=None)
def floquet_radii(benchmark: str) -> tuple[Optional[float], Optional[float]]:
    """Floquet radii of a benchmark's reduced model: with its own delta, and with design_delta's.

    Computed once per benchmark and process, before a task's clock starts; None
    where they cannot be computed (a user's generator without a period, a delta
    that fails): a radius is a diagnostic, and never costs a task its Fit.
    """
    bench = benchmarks.get(benchmark)
    radii = []
    for radius in (lambda: floquet_radius(bench.generator, bench.delta),
                   lambda: design_delta(bench.generator).floquet_radius):
        try:
            radii.append(radius())
        except Exception as exc:  # noqa: BLE001 - a user's generator or delta: any failure means "no radius"
            interrupts.raise_if_stopped(exc)
            radii.append(None)
    return radii[0], radii[1]


#: BLAS threads of a task, on the study's workers and when Fig. 5 runs one again: the
#: thread count changes BLAS's order of summation, and so the last bits of M2's Fit.
TASK_BLAS_THREADS = 1


def _worker_name() -> str:
    """The Dask worker's address, or host:pid where the task runs in this process."""
    # A Dask worker has imported distributed: a serial study need not import it (half a second) to ask.
    if "distributed" in sys.modules:
        from distributed import get_worker

        try:
            return get_worker().address
        except ValueError:
            pass
    return f"{socket.gethostname()}:{os.getpid()}"


def run_task(task: Task) -> TaskResult:
    """Simulate the task's run, fit its method, and score the reduced model (8) by (17)."""
    try:
        radii = floquet_radii(task.benchmark)
    except MomentMatchError as exc:  # an unknown benchmark: the simulation below reports it
        interrupts.raise_if_stopped(exc)
        radii = (None, None)
    start_wall, start_cpu = time.perf_counter(), time.process_time()
    record = task.record(status="failed", worker=_worker_name())

    def finish(out: TaskResult) -> TaskResult:
        out.record.wall_seconds = time.perf_counter() - start_wall
        out.record.cpu_seconds = time.process_time() - start_cpu
        out.record.finished_at = time.time()
        return out

    try:
        bench = benchmarks.get(task.benchmark)
        data, test, _ = bench.sample_run(task.seed)
    except MomentMatchError as exc:
        interrupts.raise_if_stopped(exc)
        record.error = f"simulation: {_describe(exc)}"
        return finish(TaskResult(task, record))

    out = TaskResult(task, record, t_test=test.t, y_test=test.y)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        if bench.steady_data:  # its window is known to be steady: "cannot tell" says nothing
            warnings.simplefilter("ignore", SteadyStateUnknownWarning)
        try:
            estimator = get_method(task.method).build(task.params, seed=task.seed % 2**32)
            # The tuner asked for, so that a failed fit's record still names it; a fit's
            # best_params_ then says which one chose (None for a fixed configuration).
            kind = getattr(getattr(estimator, "search", None), "kind", "")
            record.tuner = "" if kind == "fixed" else kind  # as best_params_ says: None for Fixed
            estimator.fit(data)
            rom = ReducedModel(bench.generator, estimator, bench.delta)
            try:  # the mean is the same, bit for bit, with or without the std
                y_hat, std = rom.steady_state_output(test.omega, return_std=True)
            except ValidationError:  # one network: no spread, and no band to record
                y_hat, std = rom.steady_state_output(test.omega), None
            if std is not None and not np.all(np.isfinite(std)):
                warnings.warn(f"{task.method}: the estimate's std is not finite at every test state; no band "
                              "recorded", MomentMatchWarning)
            elif std is not None:
                _record_band(record, np.asarray(test.y, dtype=float).reshape(y_hat.shape), y_hat, std)
            record.outside_share = float(np.mean(estimator.coverage(test.omega) > EXTRAPOLATION_DISTANCE))
            record.fit = fit_index(test.y, y_hat)
            record.rom_attractive = rom.is_attractive(float(bench.test_times[-1]), seed=task.seed)
            record.floquet_radius, record.designed_floquet_radius = radii
        except Exception as exc:  # a study never stops for one method's failure, but does for a stop
            interrupts.raise_if_stopped(exc)
            record.error = _describe(exc)
            record.fit = None
            return finish(out)
    record.status, out.y_hat = "done", y_hat
    record.hyperparameters = estimator.best_params_
    if "tuner" in record.hyperparameters:
        record.tuner = str(record.hyperparameters["tuner"] or "")
    record.warnings = " | ".join(sorted({str(w.message) for w in caught}))
    return finish(out)


def _record_band(record: TaskRecord, y: np.ndarray, y_hat: np.ndarray, std: np.ndarray) -> None:
    """The observed coverage of the estimate's bands on the noise-free test output ``y``."""
    error = np.abs(y - y_hat)
    record.band_coverage = float(np.mean(error <= 1.96 * std))
    record.band_reliability = {f"{level:g}": float(np.mean(error <= norm.ppf(0.5 + level / 2) * std))
                               for level in BAND_LEVELS}
    wrong = error > 0  # an exact estimate has no ratio to give
    record.std_per_error = float(np.median(std[wrong] / error[wrong])) if wrong.any() else None


def plan(config: StudyConfig) -> list[Task]:
    """Every (benchmark, method, run) of the study, the most expensive methods first."""
    tasks = [
        Task(bench, method, run, run_seed(config.seed, bench, run), config.methods[method])
        for bench in config.benchmarks
        for method in config.methods
        for run in range(config.runs)
    ]
    return sorted(tasks, key=lambda t: -METHODS[t.method].cost)
