"""Where a sound card's input frames go on the device clock, lost frames found (pure, no I/O).

The ADC thread reads blocks of frames; after each read it knows how many frames were captured
after the block's last one (what waits in PortAudio and the sound server), and so, from the
device clock, the device time of that last frame.  ``observation = that time − the frame's index
in the input`` is the input's offset against the device clock, as one reading sees it.  While
no frame is lost it is constant but for noise: a reading delayed after the count of waiting
frames (a busy host) sees a later clock, and under load a sound server's record fragment (20 ms
through PulseAudio) is counted late or early, either way.  So:

* the offset is the smallest observation of the last ``window_s``, and is moved only when
  that moves by more than ``reanchor_s`` (a late wake-up does not move it; an early one that
  has left the window no longer holds it down);
* **a gap**: frames lost before PortAudio (through PulseAudio under load they are, with no
  overflow flag) make every later observation larger by the frames lost: the input delivered
  fewer frames than the device clock says elapsed.  A run of readings all above the offset by
  more than ``reanchor_s``, for at least ``confirm_s`` and ``confirm_reads`` reads, whose
  smallest is above every reading of the window before it, is that (a loss within the scatter
  of the readings cannot be told from the scatter).  The offset moves up to the smallest of
  the run (the least delayed of its readings) and the frames lost become silence at their
  device times, so what follows is placed where it was captured.  The blocks of a run are held
  back until it is decided (a reading back at the offset, or a run within the scatter, says it
  was noise: they go where the offset put them), so nothing is placed twice and no client
  reads frames from after a gap at the times before it;
* an overflow PortAudio reports is a gap at once (its readings start a new window).

Each move of the offset by more than ``reanchor_s`` is reported as a jump (frames, +: the input
is placed later), for the ``clock_discontinuity`` notice with ``source: "adc"`` (the protocol's
device-time contract marks the output's jumps the same way).
"""

from __future__ import annotations

from collections import deque

import numpy as np

#: Seconds of input observations over which the input offset is the smallest one.
INPUT_WINDOW_S: float = 0.5

#: The input offset is re-anchored when it moves by more than this (seconds).
INPUT_REANCHOR_S: float = 0.001

#: Seconds (and reads) for which every reading must be late before it counts as a gap.
GAP_CONFIRM_S: float = 0.04
GAP_CONFIRM_READS: int = 3


class InputPlacement:
    """The input's offset against the device clock, from one observation per block read."""

    def __init__(
        self,
        rate: int,
        *,
        window_s: float = INPUT_WINDOW_S,
        reanchor_s: float = INPUT_REANCHOR_S,
        confirm_s: float = GAP_CONFIRM_S,
        confirm_reads: int = GAP_CONFIRM_READS,
    ) -> None:
        self.rate = rate
        self.window_ns = round(window_s * 1e9)
        self.threshold = reanchor_s * rate
        self.confirm_ns = round(confirm_s * 1e9)
        self.confirm_reads = confirm_reads
        self.restart()

    def restart(self) -> None:
        """A new input stream: its frames count from 0 and nothing holds of the old one."""
        #: device time of input frame 0 (None before the first block)
        self.offset: int | None = None
        #: times the offset moved by more than the threshold
        self.reanchors = 0
        #: gaps found (runs of late readings that held), and the frames they lost
        self.gaps = 0
        self.frames_lost = 0
        self._read = 0  # input frames read so far
        self._window: deque[tuple[int, int]] = deque()  # (ns, observation)
        self._held: list[tuple[int, np.ndarray]] = []  # (input index of the first frame, block)
        self._run: list[tuple[int, int]] = []  # the late readings of the held blocks
        self._band = 0  # the highest reading of the window before the run

    def place(
        self, block: np.ndarray, now_ns: int, last_time: int, overflowed: bool = False
    ) -> tuple[list[tuple[int, np.ndarray]], int]:
        """Take one block read at ``now_ns`` whose last frame was captured at device time
        ``last_time`` (by this reading).  Returns the blocks to write now, each with the device
        time of its first frame (in order; empty while a run of late readings is held), and
        the jump of the offset this reading made (0: none)."""
        first = self._read
        self._read += block.shape[0]
        obs = last_time - (self._read - 1)
        out: list[tuple[int, np.ndarray]] = []
        if overflowed:  # frames were lost, and PortAudio says so: a new window at once
            out = self._release()
            self._window.clear()
        window = self._window
        window.append((now_ns, obs))
        while window[0][0] < now_ns - self.window_ns:
            window.popleft()
        offset = self.offset
        if offset is None:
            self.offset = obs
            return [(obs + first, block)], 0
        if obs > offset + self.threshold and not overflowed:
            if not self._run:  # the top of the readings' noise before this run
                self._band = max((o for _, o in list(window)[:-1]), default=offset)
            self._held.append((first, block))
            self._run.append((now_ns, obs))
            if len(self._run) < self.confirm_reads or now_ns - self._run[0][0] < self.confirm_ns:
                return out, 0
            later = min(o for _, o in self._run)
            if later <= self._band + self.threshold:  # within the noise seen before: not a gap
                out += self._release()
                # ... but the offset follows the window's least reading, as below: an early
                # reading that has left the window no longer holds it down
                best = min(o for _, o in window)
                if abs(best - offset) <= self.threshold:
                    return out, 0
                self._move(best)  # (nothing is held now)
                return out, best - offset
            # every reading of the run came later than any before it: frames were lost
            window.clear()
            window.extend(self._run)
            self.gaps += 1
            self.frames_lost += later - offset
            return out + self._move(later), later - offset
        out += self._release()  # a reading at the offset: what was held was noise
        best = min(o for _, o in window)
        if abs(best - offset) <= self.threshold:
            out.append((offset + first, block))
            return out, 0
        jump = best - offset
        out += self._move(best)
        out.append((best + first, block))
        if overflowed and jump > 0:  # the frames PortAudio said it lost
            self.gaps += 1
            self.frames_lost += jump
        return out, jump

    def _release(self) -> list[tuple[int, np.ndarray]]:
        """The held blocks, at the offset as it is."""
        offset, held = self.offset, self._held
        self._held, self._run = [], []
        if not held or offset is None:  # (blocks are held only once there is an offset)
            return []
        return [(offset + first, b) for first, b in held]

    def _move(self, offset: int) -> list[tuple[int, np.ndarray]]:
        """Re-anchor at ``offset``; the held blocks at it."""
        self.offset = offset
        self.reanchors += 1
        return self._release()


__all__ = [
    "GAP_CONFIRM_READS",
    "GAP_CONFIRM_S",
    "INPUT_REANCHOR_S",
    "INPUT_WINDOW_S",
    "InputPlacement",
]
