"""Where a batch line's time went on its worker: on a core, waiting for one, blocked."""

from __future__ import annotations

import os
import threading
import time

import pytest

from facesynth.batch.linetime import LineTime, Stopwatch, TimeSplit

linux = pytest.mark.skipif(
    not os.path.exists("/proc/thread-self/schedstat"), reason="no scheduler statistics here"
)


@linux
def test_a_sleeping_thread_is_blocked_not_on_a_core():
    watch = Stopwatch()
    time.sleep(0.3)
    spent = watch.stop()
    assert spent.wall_s >= 0.3
    assert spent.on_core_s < 0.1
    assert spent.blocked_s > 0.2


@linux
def test_a_busy_thread_is_on_a_core_or_waiting_for_one_never_blocked():
    watch = Stopwatch()
    end = time.perf_counter() + 0.3
    while time.perf_counter() < end:
        pass
    spent = watch.stop()
    assert spent.on_core_s + spent.waiting_s == pytest.approx(spent.wall_s, abs=0.05)
    assert spent.blocked_s < 0.05


def test_the_process_cpu_counts_every_thread():
    def spin() -> None:
        end = time.thread_time() + 0.2
        while time.thread_time() < end:
            pass

    watch = Stopwatch()
    other = threading.Thread(target=spin)
    other.start()
    other.join()
    spent = watch.stop()
    assert spent.process_cpu_s >= 0.19
    assert spent.on_core_s < 0.1


def test_a_split_sums_the_lines_and_says_so():
    split = TimeSplit.of([LineTime(0.5, 0.3, 0.1, 0.4), LineTime(0.3, 0.2, 0.0, 0.25)])
    assert (split.lines, split.wall_s, split.on_core_s, split.waiting_s) == (2, 0.8, 0.5, 0.1)
    assert split.blocked_s == pytest.approx(0.2)
    assert split.known
    text = split.describe()
    assert "0.400 s on its worker" in text and "0.100 s blocked" in text
    unknown = TimeSplit.of([LineTime(0.5, 0.3, -1.0, 0.4)])
    assert not unknown.known and "blocked" not in unknown.describe()
    assert TimeSplit.of([]).describe() == "no line ran"
