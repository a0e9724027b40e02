"""Where a line's time went on its worker: on a core, waiting for one, or blocked.

A line's wall time on a worker splits, for the thread that runs it, into the time it ran on a
core, the time it was ready to run but every core was busy (the machine's other work, or the
other workers), and the rest, when it could not run at all: blocked on a lock, on I/O, or on
another thread (an encoder's own threads, the interpreter lock).  Linux's scheduler counts
the first two per thread (``/proc/thread-self/schedstat``: nanoseconds on a core, nanoseconds
on a run queue); elsewhere only the CPU time is known and the wait is not told from the
blocked time.  The worker process's CPU time over the line (all its threads) is measured too.

A batch whose workers' lines are blocked for a large part of their time has something serial
in it that more workers will not overcome; one whose lines wait for a core is short of cores.
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from dataclasses import dataclass

SCHEDSTAT = "/proc/thread-self/schedstat"


def _thread_sched() -> tuple[float, float] | None:
    """(seconds on a core, seconds waiting for one) of the calling thread so far, or None
    where the kernel does not say."""
    try:
        with open(SCHEDSTAT, encoding="ascii") as f:
            on_core, waiting = f.read().split()[:2]
        return int(on_core) / 1e9, int(waiting) / 1e9
    except (OSError, ValueError):
        return None


@dataclass(frozen=True)
class LineTime:
    """One line's seconds on its worker: ``wall_s`` in all; of it, the running thread's
    ``on_core_s`` and ``waiting_s`` (-1: unknown), and the CPU seconds of the whole worker
    process (``process_cpu_s``: the thread, the encoder's threads, the worker's own)."""

    wall_s: float
    on_core_s: float
    waiting_s: float
    process_cpu_s: float

    @property
    def blocked_s(self) -> float:
        """Seconds the thread could not run (0 where the wait for a core is unknown)."""
        if self.waiting_s < 0:
            return 0.0
        return max(0.0, self.wall_s - self.on_core_s - self.waiting_s)


class Stopwatch:
    """Started on creation in the thread that will run the line; :meth:`stop` in the same
    thread gives the :class:`LineTime` since."""

    def __init__(self) -> None:
        self._wall = time.perf_counter()
        self._process = time.process_time()
        self._thread = time.thread_time()
        self._sched = _thread_sched()

    def stop(self) -> LineTime:
        """The time since this stopwatch was started."""
        wall = time.perf_counter() - self._wall
        process = time.process_time() - self._process
        sched = _thread_sched()
        if self._sched is None or sched is None:
            return LineTime(wall, time.thread_time() - self._thread, -1.0, process)
        return LineTime(wall, sched[0] - self._sched[0], sched[1] - self._sched[1], process)


@dataclass(frozen=True)
class TimeSplit:
    """Many lines' :class:`LineTime`, summed."""

    lines: int
    wall_s: float
    on_core_s: float
    waiting_s: float
    blocked_s: float
    process_cpu_s: float
    #: whether the wait for a core was known for every line
    known: bool

    @classmethod
    def of(cls, times: Iterable[LineTime]) -> TimeSplit:
        """The sum of ``times``."""
        ts = list(times)
        return cls(
            len(ts),
            sum(t.wall_s for t in ts),
            sum(t.on_core_s for t in ts),
            sum(max(t.waiting_s, 0.0) for t in ts),
            sum(t.blocked_s for t in ts),
            sum(t.process_cpu_s for t in ts),
            all(t.waiting_s >= 0 for t in ts),
        )

    def describe(self) -> str:
        """One line for a person: the seconds per line and where they went."""
        if not self.lines:
            return "no line ran"
        n = self.lines
        text = (
            f"a line took {self.wall_s / n:.3f} s on its worker: "
            f"{self.on_core_s / n:.3f} s on a core"
        )
        if self.known:
            text += (
                f", {self.waiting_s / n:.3f} s waiting for a core, "
                f"{self.blocked_s / n:.3f} s blocked"
            )
        return text + f"; the worker used {self.process_cpu_s / n:.3f} CPU s per line"
