"""A Ctrl-C during a batch lands after the line being written has its row, whichever thread
the process-wide signal reaches (the cluster client runs an event loop in its own thread)."""

from __future__ import annotations

import os
import signal
import threading

import pytest

from facesynth.batch.run import _ctrl_c_deferred
from facesynth.cli_batch import _interrupt


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_from_another_thread_waits_for_the_block(signum):
    # the handlers decface batch runs under: Python's own for SIGINT, its own for SIGTERM
    handler = signal.default_int_handler if signum == signal.SIGINT else _interrupt
    previous = signal.signal(signum, handler)
    go, sent = threading.Event(), threading.Event()

    def send() -> None:  # a thread started before the block, as the cluster client's is
        go.wait()
        os.kill(os.getpid(), signum)
        sent.set()

    sender = threading.Thread(target=send)
    sender.start()
    steps: list[str] = []
    raised = False
    try:
        with _ctrl_c_deferred():
            go.set()
            sent.wait()
            for _ in range(100_000):  # bytecodes on which Python would raise the signal
                steps.append("")
            steps.append("recorded")
    except KeyboardInterrupt:
        raised = True
    finally:
        sender.join()
        signal.signal(signum, previous)
    assert raised, "the signal was lost"
    assert steps and steps[-1] == "recorded", f"raised after {len(steps)} steps of the block"


def test_no_signal_no_interrupt():
    before = signal.getsignal(signal.SIGINT)
    with _ctrl_c_deferred():
        pass
    assert signal.getsignal(signal.SIGINT) is before
