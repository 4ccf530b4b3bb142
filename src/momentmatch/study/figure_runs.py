"""The runs that Fig. 5 draws, with their outputs: the median, minimum and maximum Fit of each method.

A study's store holds the test-window output of every task it ran. A study resumed
from a committed ``fits.csv`` (``import_records``) has records without outputs: the
few tasks the figure draws are then run again from their seeds (on request: they
may take minutes), and their outputs stored, with the BLAS threads of a study's
worker. Whether the Fit of a recomputed run equals its record is kept in the store
and is part of every later report: every step of a task is seeded, so M1 and M2
must match bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Optional, Sequence

import numpy as np

from .. import runtime
from .records import TaskRecord
from .runner import TASK_BLAS_THREADS, Task, run_task
from .store import ResultStore
from .summary import format_fit

#: The runs drawn per (benchmark, method), in drawing order.
ROLES = ("median", "min", "max")


@dataclass(frozen=True)
class FigureRun:
    """One drawn run: its role, its record, its output, and the Fit it had when computed again (None: not)."""

    role: str
    record: TaskRecord
    y_hat: np.ndarray
    recomputed_fit: Optional[float] = None

    @property
    def label(self) -> str:
        """The legend's text: the role and the recorded Fit, and the recomputed one where it differs."""
        text = f"{self.role} Fit {format_fit(self.record.fit)}"
        if self.recomputed_fit is not None and self.recomputed_fit != self.record.fit:
            text += f" (recomputed {format_fit(self.recomputed_fit)})"
        return text


def chosen_runs(done: Sequence[TaskRecord]) -> list[tuple[str, TaskRecord]]:
    """The median, minimum and maximum Fit of ``done`` (the first of equals); the median run is nearest the median."""
    if not done:
        return []
    fits = np.array([r.fit for r in done])
    picks = {"median": int(np.argmin(np.abs(fits - np.median(fits)))), "min": int(np.argmin(fits)),
             "max": int(np.argmax(fits))}
    return [(role, done[picks[role]]) for role in ROLES]


def figure_runs(store: ResultStore, rows: Sequence[TaskRecord], benchmarks: Sequence[str], methods: Sequence[str],
                params: Mapping[str, Mapping], recompute: bool = False) -> dict[tuple[str, str], list[FigureRun]]:
    """The drawn runs of each (benchmark, method); with ``recompute``, each output the store lacks is computed again.

    ``params`` are the study's method parameters (its configuration's ``methods``).
    A recomputation's verdict, whether its Fit equals the record's bit for bit, or
    its error, is kept in the store (:meth:`~.store.ResultStore.add_recomputed`).
    A run without an output (not recomputed, or failed again) is left out.
    """
    verdicts = store.recomputed()
    out = {}
    for bench in benchmarks:
        for method in methods:
            done = [r for r in rows if r.benchmark == bench and r.method == method and r.status == "done"]
            drawn = []
            for role, record in chosen_runs(done):
                y_hat = store.output(bench, method, record.run)
                if y_hat is None and recompute and record.key not in verdicts:
                    with runtime.worker_limits(TASK_BLAS_THREADS):  # as the task ran on its worker
                        result = run_task(Task(bench, method, record.run, record.seed, params.get(method, {})))
                    verdict = {"role": role, "recorded_fit": record.fit, "recomputed_fit": result.record.fit,
                               "identical": result.record.fit == record.fit, "error": result.record.error}
                    store.add_recomputed(record.key, verdict, result.y_hat, result.t_test, result.y_test)
                    verdicts[record.key] = verdict
                    y_hat = None if result.y_hat is None else result.y_hat[:, 0]
                if y_hat is not None:
                    drawn.append(FigureRun(role, record, y_hat, verdicts.get(record.key, {}).get("recomputed_fit")))
            out[bench, method] = drawn
    return out
