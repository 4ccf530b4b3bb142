"""Ctrl-C and SIGTERM: the two ways a user, a scheduler or a CI runner stops the package.

A terminal sends SIGINT (Ctrl-C); a scheduler's time limit (SLURM), a CI timeout,
``timeout`` and ``kill`` send SIGTERM, often to the whole process group. Python
turns SIGINT into ``KeyboardInterrupt``, which unwinds the stack and lets every
``finally`` store what finished; SIGTERM, left to its default, kills the process
at once. :func:`terminate_as_interrupt` makes SIGTERM raise :class:`Terminated`, a
``KeyboardInterrupt``, so that every path that handles Ctrl-C handles it too, and
the exit status tells them apart (130 and 143, as a shell reports them).

A handler's exception can be caught inside a library and turned into another
error: numpy, comparing structured arrays, reports any failure as a
``TypeError``. So the handlers also note which stop arrived, and
:func:`terminate_as_interrupt` and :func:`raise_if_stopped` give the stop back in
place of that error: a stop never reads as a failed computation.
"""

from __future__ import annotations

import signal
import threading
from contextlib import contextmanager
from typing import Iterator

#: The signals that stop a run.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Terminated(KeyboardInterrupt):
    """SIGTERM arrived: raised where Ctrl-C's ``KeyboardInterrupt`` would be.

    Examples
    --------
    >>> from momentmatch.interrupts import Terminated, exit_status
    >>> issubclass(Terminated, KeyboardInterrupt), exit_status(Terminated()), exit_status(KeyboardInterrupt())
    (True, 143, 130)
    """


def stop_name(stop: KeyboardInterrupt) -> str:
    """How messages name a stop: ``"terminated"`` for SIGTERM, ``"interrupted"`` for Ctrl-C."""
    return "terminated" if isinstance(stop, Terminated) else "interrupted"


def exit_status(stop: KeyboardInterrupt) -> int:
    """The status a shell gives a process stopped by that signal: 143 for SIGTERM, 130 for Ctrl-C."""
    return 128 + (signal.SIGTERM if isinstance(stop, Terminated) else signal.SIGINT)


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


#: The stops that arrived while :func:`terminate_as_interrupt` was in place, first first.
_arrived: list[KeyboardInterrupt] = []


def _raise_stop(signum, _frame) -> None:
    stop = Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()
    _arrived.append(stop)
    raise stop


def raise_if_stopped(exc: BaseException) -> None:
    """Raise the stop that arrived, from ``exc``, if one did: ``exc`` may be a library's rewording of it.

    For a handler of ``Exception`` that would otherwise record the error and go on
    (a study's failed method) while a Ctrl-C or a SIGTERM is what happened.

    Examples
    --------
    >>> import os, signal
    >>> from momentmatch.interrupts import Terminated, raise_if_stopped, terminate_as_interrupt
    >>> try:
    ...     with terminate_as_interrupt():
    ...         try:
    ...             try:
    ...                 os.kill(os.getpid(), signal.SIGTERM)
    ...             except Terminated:
    ...                 raise TypeError("as numpy rewords it")
    ...         except TypeError as exc:
    ...             raise_if_stopped(exc)
    ... except Terminated:
    ...     print("stopped, not failed")
    stopped, not failed
    """
    if _arrived:
        raise _arrived[0] from exc


def _restore(signum: int, handler) -> None:
    """Put a saved handler back; one installed from C (``getsignal`` gives None) cannot be, so the default is."""
    signal.signal(signum, signal.SIG_DFL if handler is None else handler)


@contextmanager
def terminate_as_interrupt() -> Iterator[None]:
    """While the block runs, SIGTERM raises :class:`Terminated` in the main thread.

    Only where SIGTERM has its default disposition (a handler of the caller's own
    is kept), and only in the main thread, the one Python delivers signals to. The
    previous disposition comes back on exit. Ctrl-C keeps raising
    ``KeyboardInterrupt``; where its handler is Python's default, it is replaced by
    one that also notes the stop. An error other than a stop that leaves the block
    after a stop arrived is that stop, reworded by a library: the stop is raised
    in its place, also by a block nested in another.

    Examples
    --------
    >>> import os, signal
    >>> from momentmatch.interrupts import Terminated, terminate_as_interrupt
    >>> try:
    ...     with terminate_as_interrupt():
    ...         os.kill(os.getpid(), signal.SIGTERM)
    ... except Terminated:
    ...     print("stopped as by Ctrl-C")
    stopped as by Ctrl-C
    """
    if not _main_thread() or signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL:
        try:
            yield
        except Exception as exc:  # nested in a block of its own, which noted the stop: still given back here
            raise_if_stopped(exc)
            raise
        return
    ctrl_c = signal.getsignal(signal.SIGINT) is signal.default_int_handler
    _arrived.clear()
    signal.signal(signal.SIGTERM, _raise_stop)
    if ctrl_c:
        signal.signal(signal.SIGINT, _raise_stop)
    try:
        yield
    except Exception as exc:
        raise_if_stopped(exc)
        raise
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        if ctrl_c:
            signal.signal(signal.SIGINT, signal.default_int_handler)
        _arrived.clear()


@contextmanager
def stops_ignored() -> Iterator[None]:
    """Ignore SIGINT and SIGTERM while the block runs (the start or the close of a cluster, about a second).

    An ignored signal is the one disposition a spawned process inherits, so worker
    processes started in the block never see a stop that reaches the whole process
    group: the client alone handles it, and closes the cluster. Closing, a second
    stop would leave SLURM jobs running. A stop in the block is lost: noting it, as
    :func:`stops_deferred` does, would leave the workers to the default, which ends
    them. Only in the main thread.
    """
    if not _main_thread():
        yield
        return
    saved = {s: signal.signal(s, signal.SIG_IGN) for s in STOP_SIGNALS}
    try:
        yield
    finally:
        for s, handler in saved.items():
            _restore(s, handler)


def ignore_stops() -> None:
    """Ignore SIGINT and SIGTERM for good, in a worker process that the client stops (main thread only)."""
    if _main_thread():
        for s in STOP_SIGNALS:
            signal.signal(s, signal.SIG_IGN)


@contextmanager
def stops_deferred() -> Iterator[None]:
    """Hold SIGINT and SIGTERM back while the block runs, and act on them after it.

    For a few renames that must all happen or none (a fit's files moved into
    place). A stop that arrives is noted, and once the block is done the handler
    that was in place runs: Ctrl-C's ``KeyboardInterrupt``, or :class:`Terminated`.
    Handlers, not the signal mask: Python runs them in the main thread whichever
    thread the signal reached, and a mask holds back only the thread that sets it.
    Only in the main thread; elsewhere signals are not handled anyway.
    """
    if not _main_thread():
        yield
        return
    caught: list[int] = []
    saved = {s: signal.signal(s, lambda signum, _frame: caught.append(signum)) for s in STOP_SIGNALS}
    try:
        yield
    finally:
        for s, handler in saved.items():
            _restore(s, handler)
        if caught:
            handler = saved[caught[0]]
            if callable(handler):
                handler(caught[0], None)
            elif handler == signal.SIG_DFL:
                signal.raise_signal(caught[0])
