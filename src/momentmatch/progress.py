"""Progress of long fits: what ``verbose=1`` prints, and what ``momentmatch fit``'s progress bar draws.

An estimator reports each step of its fit (a cross-validation fold, a training)
with :func:`report`. Inside :func:`listening`, the listener gets every report (the
command line draws a rich progress bar from them); elsewhere an estimator with
``verbose=1`` prints a line to stderr at most once a second, and at the end, and
one with ``verbose=0`` (the default, as in scikit-learn) is silent.
"""

from __future__ import annotations

import sys
import threading
import time
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass
from typing import Callable, Iterator, Optional

from ._checks import positive_int

#: Seconds between the lines that ``verbose=1`` prints.
PRINT_EVERY = 1.0


@dataclass(frozen=True)
class Step:
    """One report: ``done`` of ``total`` steps of a fit, and the best validation MSE so far.

    Attributes
    ----------
    estimator : str
        The estimator's class name.
    what : str
        The steps' name, plural: "folds" (M2's cross-validation), "trainings" (M3/M4).
    done, total : int
    best : float or None
        The best validation MSE so far (the CV mean MSE of the best grid point for
        M2), or None before there is one.
    """

    estimator: str
    what: str
    done: int
    total: int
    best: Optional[float] = None


_listener: ContextVar[Optional[Callable[[Step], None]]] = ContextVar("momentmatch_progress", default=None)
_last_print: ContextVar[float] = ContextVar("momentmatch_progress_printed", default=0.0)


@contextmanager
def listening(callback: Callable[[Step], None]) -> Iterator[None]:
    """Send every :class:`Step` reported inside the block to ``callback``, whatever the estimators' ``verbose``."""
    token = _listener.set(callback)
    try:
        yield
    finally:
        _listener.reset(token)


def report(step: Step, verbose: int, listener: Optional[Callable[[Step], None]] = None) -> None:
    """Report a step: to the listener (``listener``, else the current one), else printed when ``verbose`` >= 1."""
    listener = listener or _listener.get()
    if listener is not None:
        listener(step)
        return
    if verbose and _due(step, _last_print.get()):
        _last_print.set(time.monotonic())
        _print(step)


def _due(step: Step, last: float) -> bool:
    """Whether a line is due: a second after the last one, or at the end."""
    return step.done >= step.total or time.monotonic() - last >= PRINT_EVERY


def _print(step: Step) -> None:
    best = "" if step.best is None else f", best validation MSE {step.best:.4g}"
    print(f"{step.estimator}: {step.done}/{step.total} {step.what}{best}", file=sys.stderr, flush=True)


class Reporter:
    """Reports the steps of one fit, also from the threads it starts.

    Threads do not see the context's listener, so the reporter takes it where it
    is made, in the fit's own thread, and counts the steps, and times its lines,
    under a lock of its own.
    """

    def __init__(self, estimator: str, what: str, total: int, verbose: int):
        self.estimator, self.what, self.total, self.verbose = estimator, what, total, verbose
        self.listener = _listener.get()
        self.done, self.best = 0, None
        self._lock = threading.Lock()
        self._printed = float("-inf")

    def add(self, steps: int, values=()) -> None:
        """``steps`` more steps done, with their validation MSEs ``values`` (the best so far is kept)."""
        with self._lock:
            self._record(self.done + steps, values)

    def update(self, done: int, values=()) -> None:
        """``done`` steps done in all, with validation MSEs ``values`` seen so far."""
        with self._lock:
            self._record(done, values)

    def _record(self, done: int, values) -> None:
        self.done = done
        finite = [float(v) for v in values if v == v and v != float("inf")]
        if finite:
            self.best = min(finite) if self.best is None else min(self.best, min(finite))
        step = Step(self.estimator, self.what, self.done, max(self.total, self.done), self.best)
        if self.listener is not None:
            self.listener(step)
        elif self.verbose and _due(step, self._printed):
            self._printed = time.monotonic()
            _print(step)


def check_verbose(value) -> int:
    """``verbose`` as an int >= 0 (a bool is not a level)."""
    return positive_int("verbose", value, minimum=0)
