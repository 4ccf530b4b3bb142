"""Ctrl-C and SIGTERM: one way to stop (momentmatch.interrupts)."""

import os
import signal
import time

import pytest

from momentmatch.interrupts import (Terminated, exit_status, raise_if_stopped, stops_deferred, stops_ignored,
                                    terminate_as_interrupt)

from stops import reworded_stop


def test_sigterm_raises_terminated_and_the_default_comes_back():
    with pytest.raises(Terminated):
        with terminate_as_interrupt():
            os.kill(os.getpid(), signal.SIGTERM)
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL
    assert isinstance(Terminated(), KeyboardInterrupt) and exit_status(Terminated()) == 143


@pytest.mark.parametrize("signum, stop", [(signal.SIGTERM, Terminated), (signal.SIGINT, KeyboardInterrupt)])
def test_a_stop_that_a_library_rewords_leaves_the_block_as_the_stop(signum, stop):
    saved = signal.signal(signal.SIGINT, signal.default_int_handler)  # Python's own, whatever the runner set
    try:
        with pytest.raises(stop) as caught:
            with terminate_as_interrupt():
                reworded_stop(signum)
        assert isinstance(caught.value.__cause__, TypeError)
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
        with pytest.raises(TypeError):  # the next block starts with no stop noted
            with terminate_as_interrupt():
                raise TypeError("a real failure")
    finally:
        signal.signal(signal.SIGINT, saved)


def test_a_handler_that_records_failures_gives_a_stop_back():
    with pytest.raises(Terminated):
        with terminate_as_interrupt():
            try:
                reworded_stop(signal.SIGTERM)
            except TypeError as exc:  # a study's "this method failed"
                raise_if_stopped(exc)
            raise AssertionError("the stop was recorded as a failure")
    raise_if_stopped(TypeError("no stop arrived"))  # returns: nothing to give back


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
            before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
            with stops_ignored():
                os.kill(os.getpid(), signal.SIGTERM)
                os.kill(os.getpid(), signal.SIGINT)
            assert {s: signal.getsignal(s) for s in before} == before  # put back
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    finally:
        signal.signal(signal.SIGINT, saved)
