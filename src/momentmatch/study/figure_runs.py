"""The runs that Fig. 5 draws, with their outputs: the median, minimum and maximum Fit of each method.

A study's store holds the test-window output of every task it ran. A study resumed
from a committed ``fits.csv`` (``import_records``) has records without outputs: the
few tasks the figure draws are then run again from their seeds, and their outputs
stored. Whether the Fit of a recomputed run equals its record is part of the
report: bit for bit for M1 and M2, which are deterministic given the seed.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Optional, Sequence

import numpy as np

from .records import TaskRecord
from .runner import Task, run_task
from .store import ResultStore

#: The runs drawn per (benchmark, method), in drawing order.
ROLES = ("median", "min", "max")


@dataclass(frozen=True)
class FigureRun:
    """One drawn run: its role, its record, its output, and the Fit it had when computed again (None: stored)."""

    role: str
    record: TaskRecord
    y_hat: np.ndarray
    recomputed_fit: Optional[float] = None

    @property
    def identical(self) -> Optional[bool]:
        """Whether the recomputed Fit equals the recorded one bit for bit (None: not recomputed)."""
        return None if self.recomputed_fit is None else self.recomputed_fit == self.record.fit


def chosen_runs(done: Sequence[TaskRecord]) -> list[tuple[str, TaskRecord]]:
    """The median, minimum and maximum Fit of ``done`` (the first of equals); the median run is nearest the median."""
    if not done:
        return []
    fits = np.array([r.fit for r in done])
    picks = {"median": int(np.argmin(np.abs(fits - np.median(fits)))), "min": int(np.argmin(fits)),
             "max": int(np.argmax(fits))}
    return [(role, done[picks[role]]) for role in ROLES]


def figure_runs(store: ResultStore, rows: Sequence[TaskRecord], benchmarks: Sequence[str], methods: Sequence[str],
                params: Mapping[str, Mapping], recompute: bool = True) -> dict[tuple[str, str], list[FigureRun]]:
    """The drawn runs of each (benchmark, method), computing again from its seed each output the store lacks.

    ``params`` are the study's method parameters (its configuration's ``methods``).
    With ``recompute`` False, a run without a stored output is left out. A run
    whose recomputation fails is left out too.
    """
    out = {}
    for bench in benchmarks:
        for method in methods:
            done = [r for r in rows if r.benchmark == bench and r.method == method and r.status == "done"]
            drawn = []
            for role, record in chosen_runs(done):
                y_hat = store.output(bench, method, record.run)
                recomputed = None
                if y_hat is None and recompute:
                    result = run_task(Task(bench, method, record.run, record.seed, params.get(method, {})))
                    if result.y_hat is not None:
                        store.add_output(record.key, result.y_hat, result.t_test, result.y_test)
                        y_hat, recomputed = result.y_hat[:, 0], result.record.fit
                if y_hat is not None:
                    drawn.append(FigureRun(role, record, y_hat, recomputed))
            out[bench, method] = drawn
    return out
