"""Driving a study's command in another process: starting it so that it sees Ctrl-C, and watching its store."""

import sys
from pathlib import Path

#: Runs argv[1:] with SIGINT at its default: a shell's background job (CI's, for one) starts with it ignored,
#: and an ignored signal is what a child inherits. exec() resets the handler set here; no fork of this
#: (multithreaded) process is needed, as subprocess's preexec_fn would need.
_RESET = ("import os, signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
          "os.execv(sys.argv[1], sys.argv[1:])")


def interruptible(command: list[str]) -> list[str]:
    """``command`` wrapped so that it starts with Ctrl-C handled by default."""
    return [sys.executable, "-c", _RESET, *command]


def done_tasks(out: Path) -> int:
    """How many tasks the study in ``out`` has done so far; 0 before its store exists."""
    from momentmatch.study.store import ResultStore

    if not (out / "study.sqlite").exists():
        return 0
    try:
        with ResultStore(out) as store:
            return store.counts()["done"]
    except Exception:  # the database is being created
        return 0
