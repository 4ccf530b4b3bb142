"""Starting a command that must see Ctrl-C as a terminal's would."""

import sys

#: Runs argv[1:] with SIGINT at its default: a shell's background job (CI's, for one) starts with it ignored,
#: and an ignored signal is what a child inherits. exec() resets the handler set here; no fork of this
#: (multithreaded) process is needed, as subprocess's preexec_fn would need.
_RESET = ("import os, signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
          "os.execv(sys.argv[1], sys.argv[1:])")


def interruptible(command: list[str]) -> list[str]:
    """``command`` wrapped so that it starts with Ctrl-C handled by default."""
    return [sys.executable, "-c", _RESET, *command]
