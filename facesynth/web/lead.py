"""A browser-mode page's adaptive lead: how far ahead of the frame at its output its samples go.

The audio server hands a stream device's samples to its owner up to the device's lead past the
device time (``stream_take``); the page's AudioWorklet plays them from a ring.  The lead is what
absorbs the link's and the page's main thread's stalls ahead of the DAC — never the clock (paper
§3.2: the device clock is the one time base; protocol/README "Device time").  A long lead costs
latency: ttsd puts an utterance's T0 past it, so text → first heard sample grows with it.  So
the lead is what this link needs now (:class:`AdaptiveLead`, pure: the gateway feeds it each
report of the page):

* **need** = the most of the lead the link used in the last :data:`WINDOW_S` — the lead less
  the page's low-water mark (the fewest samples its worklet's ring held between two reports):
  the page's output latency (samples rendered, not yet heard: ``AudioContext.outputLatency`` +
  ``baseLatency`` + a render quantum) and the gap and round trip of that take/report exchange,
  stalls included, as they came together — + :data:`MARGIN_MS`.  A page that states no
  low-water mark: its output latency + the longest gap between two takes + the longest round
  trip it measured (a report sent → its samples received), each the most in the window;
* **grow at once** when the need rises above the lead (jitter rose), when the ring ran nearly
  dry (the page's low-water mark under :data:`LOW_MS`), and by a fifth plus the dry spell
  when an underrun happened (the worklet ran dry: the audio server made a
  ``clock_discontinuity`` of it, and the utterance goes on from where the sound stalled);
* **shrink slowly** when calm — no growth for :data:`CALM_S` — by its excess over the need in
  :data:`SHRINK_TAU_S` (at least :data:`SHRINK_MS_PER_S`), never below the need.

Every step up is at most :data:`MAX_STEP_MS` (a play ttsd placed just past the old lead must
still land ahead of the mix point: ttsd's own T0 margin covers that much).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

from protocol.audio_ops import STREAM_LEAD_MAX_MS

#: The lead a page's device opens with before anything is measured (ms): its output latency as
#: the page states it is added (:meth:`AdaptiveLead.initial_ms`).
START_MS: float = 120.0
#: The shortest and longest lead this controller sets (ms).
MIN_MS: float = 40.0
MAX_MS: float = min(1000.0, STREAM_LEAD_MAX_MS)
#: Safety added to the need (ms).
MARGIN_MS: float = 10.0
#: The page's ring counts as nearly dry below this (ms of samples left at its emptiest).
LOW_MS: float = 5.0
#: The window over which gaps and round trips are kept (s).
WINDOW_S: float = 3.0
#: Seconds without growth before the lead shrinks; how fast it then shrinks: by the larger of
#: SHRINK_MS_PER_S and its excess over the need in SHRINK_TAU_S (an underrun's growth, or a
#: stall's, is mostly gone in a few seconds of calm, the last milliseconds slowly).
CALM_S: float = 3.0
SHRINK_MS_PER_S: float = 5.0
SHRINK_TAU_S: float = 4.0
#: The most one step may lengthen the lead (ms).
MAX_STEP_MS: float = 40.0
#: After an underrun the lead grows by this factor (and the underrun's own length).
UNDERRUN_GROWTH: float = 1.2


@dataclass
class AdaptiveLead:
    """One page's lead (ms; see module doc).  Feed it :meth:`observe` at each report the gateway
    passes on; :attr:`lead_ms` is the lead to take with."""

    lead_ms: float = START_MS
    #: the page's output latency (ms), as it last said
    output_ms: float = 0.0
    underrun_frames: int = 0
    underruns: int = 0
    _gaps: deque[tuple[float, float]] = field(default_factory=deque)
    _rtts: deque[tuple[float, float]] = field(default_factory=deque)
    _used: deque[tuple[float, float]] = field(default_factory=deque)
    _last_take: float | None = None
    _last_growth: float = float("-inf")
    _last_seen: float | None = None
    #: what an underrun or a nearly dry ring asked for (ms); it decays when calm
    _floor: float = 0.0

    @staticmethod
    def initial_ms(output_ms: float | None) -> float:
        """The lead to open the device with, for a page whose output latency is ``output_ms``
        (None: not known yet)."""
        return _clamp(START_MS + (output_ms or 0.0))

    @property
    def need_ms(self) -> float:
        """The lead the link needs now (ms): the most of it that was used in the window (the
        lead less the page's low-water mark: the output latency and the gap and round trip of
        the same exchange, as they were), or where the page states no low-water mark, output
        latency + longest gap + longest round trip; and the margin."""
        if self._used:
            return max(u for _, u in self._used) + MARGIN_MS
        gap = max((g for _, g in self._gaps), default=0.0)
        rtt = max((r for _, r in self._rtts), default=0.0)
        return self.output_ms + gap + rtt + MARGIN_MS

    def observe(
        self,
        now_s: float,
        *,
        underrun_frames: int,
        rate: int,
        output_ms: float | None = None,
        low_ms: float | None = None,
        rtt_ms: float | None = None,
    ) -> float:
        """One report of the page at ``now_s`` (the gateway's monotonic seconds, the instant
        of the take it is followed by): its underrun counter (device frames at ``rate``), its
        output latency, the least it had buffered since its last report and the round trip
        it measured (ms; None: not said).  Returns the new lead (ms)."""
        if output_ms is not None:
            self.output_ms = output_ms
        if self._last_take is not None:
            self._keep(self._gaps, now_s, 1000 * (now_s - self._last_take))
        self._last_take = now_s
        if rtt_ms is not None:
            self._keep(self._rtts, now_s, rtt_ms)
        if low_ms is not None:
            self._keep(self._used, now_s, max(0.0, self.lead_ms - low_ms))
        lead = self.lead_ms
        dt = 0.0 if self._last_seen is None else now_s - self._last_seen
        self._last_seen = now_s
        calm = now_s - self._last_growth >= CALM_S
        if calm:
            self._floor = max(0.0, self._floor - _shrink(self._floor, self.need_ms, dt))
        if underrun_frames > self.underrun_frames:
            dry_ms = 1000 * (underrun_frames - self.underrun_frames) / rate
            self.underruns += 1
            self._floor = max(self._floor, lead * UNDERRUN_GROWTH + dry_ms)
        elif low_ms is not None and low_ms < LOW_MS:
            self._floor = max(self._floor, lead + (LOW_MS - low_ms) + MARGIN_MS)
        self.underrun_frames = max(self.underrun_frames, underrun_frames)
        target = _clamp(max(self.need_ms, self._floor))
        if target > lead:
            lead = min(target, lead + MAX_STEP_MS)
            self._last_growth = now_s
        elif calm:
            lead = max(target, lead - _shrink(lead, target, dt))
        self.lead_ms = _clamp(lead)
        return self.lead_ms

    def _keep(self, window: deque[tuple[float, float]], now_s: float, value: float) -> None:
        window.append((now_s, value))
        while window and window[0][0] < now_s - WINDOW_S:
            window.popleft()


def _shrink(ms: float, target: float, dt: float) -> float:
    """How much a lead (or floor) of ``ms`` shrinks towards ``target`` in ``dt`` s of calm."""
    return max(SHRINK_MS_PER_S * dt, (ms - target) * dt / SHRINK_TAU_S)


def _clamp(ms: float) -> float:
    return min(MAX_MS, max(MIN_MS, ms))


__all__ = ["AdaptiveLead"]
