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

Two leads, because what the lead costs and what it buys are at different moments.  It costs
latency only when ttsd places an utterance (T0 goes past the lead in force then); it buys
safety only while speech sounds (a dry spell in silence is heard by no one).  So the lead
above is the **idle lead**, the one in force in silence and the one T0 is placed past; while
an utterance is pending or sounding (``speaking``) the **speech lead** is in force: the idle
lead, or more — the most of the lead the link used in the last :data:`SPEECH_WINDOW_S` (a
span that holds several utterances' starts, when ttsd's synthesis, the gateway's poses and
the page's decoding come together) + :data:`SPEECH_MARGIN_MS`, and what the underruns and
nearly dry rings asked for (one in silence raises only the speech lead: a dry spell there is
heard by no one, and T0 need not wait for it).  It grows in the silence
before T0, never past what that silence allows: the mix point stays ``room_ms`` short of a T0
whose first play may not have landed yet (the caller says how much room there is), so the
utterance starts at the idle lead's latency and sounds at the speech lead's safety.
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
#: The span whose most used lead the speech lead covers (s), and the safety added to it (ms).
SPEECH_WINDOW_S: float = 20.0
SPEECH_MARGIN_MS: float = 20.0


@dataclass
class AdaptiveLead:
    """One page's lead (ms; see module doc).  Feed it :meth:`observe` at each report the gateway
    passes on; :attr:`lead_ms` is the lead to take with (the idle lead in silence, the speech
    lead while speaking), :attr:`idle_ms` the one ttsd's T0 goes past in silence."""

    lead_ms: float = START_MS
    #: the idle lead (ms; 0: not set yet, the opening lead_ms)
    idle_ms: float = 0.0
    #: the page's output latency (ms), as it last said
    output_ms: float = 0.0
    underrun_frames: int = 0
    underruns: int = 0
    _gaps: deque[tuple[float, float]] = field(default_factory=deque)
    _rtts: deque[tuple[float, float]] = field(default_factory=deque)
    _used: deque[tuple[float, float]] = field(default_factory=deque)
    #: the used lead over SPEECH_WINDOW_S, only the reports no later one exceeds (time,
    #: used; the used falls along it, so its first is the most)
    _peaks: deque[tuple[float, float]] = field(default_factory=deque)
    _last_take: float | None = None
    _last_growth: float = float("-inf")
    _last_seen: float | None = None
    #: what an underrun or a nearly dry ring asked for (ms); it decays when calm
    _floor: float = 0.0
    #: the same for the speech lead alone (one in silence raises only that), and when it last
    #: rose
    _speech_floor: float = 0.0
    _last_speech_growth: float = float("-inf")

    def __post_init__(self) -> None:
        if not self.idle_ms:
            self.idle_ms = self.lead_ms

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

    @property
    def speech_ms(self) -> float:
        """The lead while speaking (ms): the idle lead, or the most of the lead used in the last
        :data:`SPEECH_WINDOW_S` and :data:`SPEECH_MARGIN_MS`, if more."""
        return _clamp(max(self.idle_ms, self._speech_need(), self._speech_floor))

    def _speech_need(self) -> float:
        return (self._peaks[0][1] if self._peaks else 0.0) + SPEECH_MARGIN_MS

    def observe(
        self,
        now_s: float,
        *,
        underrun_frames: int,
        rate: int,
        output_ms: float | None = None,
        low_ms: float | None = None,
        rtt_ms: float | None = None,
        speaking: bool = False,
        room_ms: float | None = None,
    ) -> float:
        """One report of the page at ``now_s`` (the gateway's monotonic seconds, the instant
        of the take it is followed by): its underrun counter (device frames at ``rate``), its
        output latency, the least it had buffered since its last report and the round trip
        it measured (ms; None: not said); whether an utterance is pending or sounding on the
        device (``speaking``), and how long a lead keeps the mix point short of a T0 whose
        first play may not have landed (``room_ms``; None: no such T0).  Returns the lead to
        take with (ms)."""
        if output_ms is not None:
            self.output_ms = output_ms
        if self._last_take is not None:
            self._keep(self._gaps, now_s, 1000 * (now_s - self._last_take))
        self._last_take = now_s
        if rtt_ms is not None:
            self._keep(self._rtts, now_s, rtt_ms)
        in_force = self.lead_ms
        if low_ms is not None:
            used = max(0.0, in_force - low_ms)
            self._keep(self._used, now_s, used)
            peaks = self._peaks
            while peaks and peaks[-1][1] <= used:
                peaks.pop()  # never the most again while this one is in the window
            self._keep(peaks, now_s, used, SPEECH_WINDOW_S)
        idle = self.idle_ms
        dt = 0.0 if self._last_seen is None else now_s - self._last_seen
        self._last_seen = now_s
        calm = now_s - self._last_growth >= CALM_S
        if calm:
            self._floor = max(0.0, self._floor - _shrink(self._floor, self.need_ms, dt))
        if now_s - self._last_speech_growth >= CALM_S:
            self._speech_floor = max(
                0.0, self._speech_floor - _shrink(self._speech_floor, self._speech_need(), dt)
            )
        asked: float | None = None
        if underrun_frames > self.underrun_frames:
            dry_ms = 1000 * (underrun_frames - self.underrun_frames) / rate
            self.underruns += 1
            asked = in_force * UNDERRUN_GROWTH + dry_ms
        elif low_ms is not None and low_ms < LOW_MS:
            asked = in_force + (LOW_MS - low_ms) + MARGIN_MS
        if asked is not None:
            # a dry spell in silence is heard by no one: it raises the speech lead, not the
            # lead T0 goes past (the link's own need still raises that, through the window)
            if speaking:
                self._floor = max(self._floor, asked)
            if asked > self._speech_floor:
                self._speech_floor = asked
                self._last_speech_growth = now_s
        self.underrun_frames = max(self.underrun_frames, underrun_frames)
        target = _clamp(max(self.need_ms, self._floor))
        if target > idle:
            idle = min(target, max(idle, in_force) + MAX_STEP_MS)
            self._last_growth = now_s
        elif calm:
            idle = max(target, idle - _shrink(idle, target, dt))
        self.idle_ms = _clamp(idle)
        want = self.speech_ms if speaking else self.idle_ms
        if want > in_force:
            grown = min(want, in_force + MAX_STEP_MS)
            if room_ms is not None:  # the silence before a T0 not yet in the mix
                grown = min(grown, max(in_force, room_ms))
            self.lead_ms = _clamp(grown)
        else:
            self.lead_ms = _clamp(want)
        return self.lead_ms

    def _keep(
        self,
        window: deque[tuple[float, float]],
        now_s: float,
        value: float,
        span_s: float = WINDOW_S,
    ) -> None:
        window.append((now_s, value))
        while window and window[0][0] < now_s - span_s:
            window.popleft()


def _shrink(ms: float, target: float, dt: float) -> float:
    """How much a lead (or floor) of ``ms`` shrinks towards ``target`` in ``dt`` s of calm."""
    return max(SHRINK_MS_PER_S * dt, (ms - target) * dt / SHRINK_TAU_S)


def _clamp(ms: float) -> float:
    return min(MAX_MS, max(MIN_MS, ms))


__all__ = ["AdaptiveLead"]
