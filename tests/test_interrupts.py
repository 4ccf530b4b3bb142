"""Ctrl-C and SIGTERM: one way to stop (momentmatch.interrupts)."""

import os
import signal
import time

import pytest

from momentmatch.interrupts import Terminated, exit_status, stops_deferred, stops_ignored, terminate_as_interrupt


def test_sigterm_raises_terminated_and_the_default_comes_back():
    with pytest.raises(Terminated):
        with terminate_as_interrupt():
            os.kill(os.getpid(), signal.SIGTERM)
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL
    assert isinstance(Terminated(), KeyboardInterrupt) and exit_status(Terminated()) == 143


def test_a_handler_of_the_callers_own_is_kept():
    seen = []
    saved = signal.signal(signal.SIGTERM, lambda *_: seen.append(1))
    try:
        with terminate_as_interrupt():
            os.kill(os.getpid(), signal.SIGTERM)
        assert seen == [1]
    finally:
        signal.signal(signal.SIGTERM, saved)


def test_a_stop_held_back_arrives_after_the_block():
    moved = []
    with pytest.raises(Terminated):
        with terminate_as_interrupt():
            with stops_deferred():
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(0.05)  # a signal not held back would stop the block here
                moved.append("all files")
            time.sleep(5.0)  # it arrives as soon as the block ends (in any thread, then here)
            moved.append("never")
    assert moved == ["all files"]


def test_stops_are_ignored_while_a_cluster_starts():
    saved = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with terminate_as_interrupt():
            with stops_ignored():
                os.kill(os.getpid(), signal.SIGTERM)
                os.kill(os.getpid(), signal.SIGINT)
            assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # put back
            assert signal.getsignal(signal.SIGTERM) is not signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, saved)
