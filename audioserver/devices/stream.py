"""The stream device: a DAC at the far end of a connection (a web page's AudioContext).

The device's owner — the client that opened it — takes the device's mixed samples a bounded
``lead`` ahead of its device time (:meth:`StreamDevice.take`) and plays them on its own output;
it reports back, now and then, which frame is at its output (:meth:`StreamDevice.report`).  The
device time is the frame being heard (paper §3.2: the one time base is the clock of the device
that makes the sound), built from those reports by :class:`~audioserver.dacclock.DacClock`, the
sound card's own heard-frame clock: smooth (it runs at the nominal rate between reports, small
errors slewed), robust to late reports (a report delayed by the network only makes the device
look behind, so the largest recent offset wins), bounded (never past the frames taken: an owner
that stops taking means a device that runs dry) and monotonic (a large error is a
``clock_discontinuity``, forward at once, backward by holding).

The owner's jitter is absorbed ahead of its output, by the lead it takes samples with, never by
moving the clock; the owner may change the lead as it goes (:meth:`StreamDevice.set_lead`: an
adaptive lead, grown when its output runs dry or its link's jitter rises, shrunk when calm).
An underrun at the owner's output (its buffer ran dry: the sound stalls while its clock runs
on) is reported with the report's ``underrun`` frames: an ``underrun`` notice (``source:
"dac"``) and the clock's backward discontinuity.

Nothing here waits: an owner that takes nothing stalls only its own device (its clock stops at
the frames taken; plays on it wait for that clock), never another device of the server.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from audioserver.dacclock import DacClock
from audioserver.devices.base import Device, DeviceError, DeviceNotice
from protocol.audio_ops import STREAM_LEAD_MAX_MS, STREAM_LEAD_MIN_MS, STREAM_LEAD_MS

#: Default seconds of samples the owner holds ahead of its output, and the range it may ask.
DEFAULT_LEAD_S: float = STREAM_LEAD_MS / 1000
MIN_LEAD_S: float = STREAM_LEAD_MIN_MS / 1000
MAX_LEAD_S: float = STREAM_LEAD_MAX_MS / 1000
#: Most frames one take hands over (0.34 s at 48 kHz).
MAX_TAKE_FRAMES: int = 16384


class StreamDevice(Device):
    """A device whose DAC is its owner's output (see module doc)."""

    kind = "stream"

    def __init__(self, *, lead_s: float = DEFAULT_LEAD_S, **kwargs: Any) -> None:
        if not MIN_LEAD_S <= lead_s <= MAX_LEAD_S:
            raise DeviceError(f"lead must be {MIN_LEAD_S:g}..{MAX_LEAD_S:g} s, got {lead_s!r}")
        super().__init__(**kwargs)
        self.lead_frames = max(1, round(lead_s * self.rate))
        self.dac = DacClock(self.rate)
        #: the owner's underrun frames reported so far (a counter that only grows)
        self.underrun_frames = 0
        #: reports taken (for the device map)
        self.reports = 0

    # -- the clock -----------------------------------------------------------------------------

    def _now_locked(self) -> int:
        if not self.started or not self.dac.started:
            return 0
        # never past the frames handed over: the owner cannot play what it was not given
        return min(self.dac.frame_at(self.clock.now_ns()), self.ring.position)

    def _mix_point_locked(self) -> int:
        return self.ring.position  # frames handed to the owner are out of reach

    # -- the owner's side ----------------------------------------------------------------------

    def set_lead(self, lead_s: float) -> None:
        """The owner's lead from now on (an adaptive lead: what its link and output need now).
        Only how far ahead the next takes reach changes: a shorter lead hands nothing until
        the device time catches up, a longer one hands more at once; the clock never moves."""
        if not MIN_LEAD_S <= lead_s <= MAX_LEAD_S:
            raise DeviceError(f"lead must be {MIN_LEAD_S:g}..{MAX_LEAD_S:g} s, got {lead_s!r}")
        with self.lock:
            self.lead_frames = max(1, round(lead_s * self.rate))

    def take(self, most: int = MAX_TAKE_FRAMES) -> tuple[int, np.ndarray]:
        """The next mixed frames for the owner: from the frames taken so far up to ``lead``
        frames past the device time (before the first report: the first ``lead`` frames),
        at most ``most``.  Returns (device time of the first, float32 (n, channels)); n may
        be 0 when none are due yet."""
        with self.lock:
            start = self.ring.position
            if self.lost is not None or not self.started:
                return start, np.zeros((0, self.channels), np.float32)
            due = self._now_locked() + self.lead_frames
            count = max(0, min(due - start, most, self.ring.capacity))
            if count == 0:
                return start, np.zeros((0, self.channels), np.float32)
            block = self._consume_locked(count)
            self.dac.set_ceiling(float(self.ring.position))
            assert block is not None  # count <= capacity: never the stall path
            return start, block

    def due_frames(self) -> int:
        """Frames a :meth:`take` would hand over now."""
        with self.lock:
            return max(0, self._now_locked() + self.lead_frames - self.ring.position)

    def report(self, heard: int, underrun_frames: int = 0) -> int:
        """The owner says: frame ``heard`` is at its output now, and its output has run dry
        for ``underrun_frames`` in all so far (a counter).  Returns the clock's jump (frames;
        0 when none)."""
        if heard < 0 or underrun_frames < 0:
            raise DeviceError("heard and underrun_frames must not be negative")
        with self.lock:
            if self.lost is not None:
                return 0
            sent = self.ring.position
            if heard > sent:
                raise DeviceError(
                    f"frame {heard} cannot be at the output: only {sent} frames were taken"
                )
            self.reports += 1
            now_ns = self.clock.now_ns()
            before = self._now_locked()
            jump = self.dac.observe(now_ns, float(heard), ceiling=float(sent))
            if underrun_frames > self.underrun_frames:
                self._notices.append(
                    DeviceNotice(
                        "underrun",
                        before,
                        {"frames": underrun_frames - self.underrun_frames, "source": "dac"},
                    )
                )
                self.underrun_frames = underrun_frames
            if jump:
                self._notices.append(
                    DeviceNotice(
                        "clock_discontinuity",
                        before,
                        {"jump": jump, "latency_frames": sent - heard, "source": "dac"},
                    )
                )
            return jump

    def close(self) -> None:
        """The owner left: the device is gone (every op on it answers BadDevice)."""
        self.mark_lost("the stream's owner closed its connection")
        super().close()

    def info(self) -> dict[str, Any]:
        out = super().info()
        out.update(
            lead_frames=self.lead_frames,
            taken_frames=self.ring.position,
            underrun_frames=self.underrun_frames,
            reports=self.reports,
        )
        return out
