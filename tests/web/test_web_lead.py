"""The adaptive lead of a browser-mode page's device (pure: simulated reports, no network)."""

from __future__ import annotations

import pytest

from facesynth.web.lead import (
    CALM_S,
    MARGIN_MS,
    MAX_MS,
    MAX_STEP_MS,
    MIN_MS,
    SHRINK_MS_PER_S,
    SHRINK_TAU_S,
    SPEECH_MARGIN_MS,
    SPEECH_WINDOW_S,
    START_MS,
    UNDERRUN_GROWTH,
    AdaptiveLead,
)

RATE = 16000


def _calm(lead: AdaptiveLead, t: float, seconds: float, *, gap_s: float = 0.02, **kw) -> float:
    """Reports every ``gap_s`` for ``seconds`` from ``t``; returns the time after."""
    end = t + seconds
    while t < end:
        t += gap_s
        lead.observe(t, underrun_frames=lead.underrun_frames, rate=RATE, **kw)
    return t


def test_with_a_low_water_mark_it_settles_on_the_lead_the_link_used() -> None:
    """The page's ring at its emptiest held the lead less what the link used (output latency,
    gap and round trip together): the lead settles on that used part and the margin."""
    lead = AdaptiveLead(100.0)
    t = 0.0
    for _ in range(600):  # 12 s of reports every 20 ms; the link uses 45 ms of the lead
        t += 0.02
        lead.observe(
            t, underrun_frames=0, rate=RATE, output_ms=20.0, rtt_ms=30.0, low_ms=lead.lead_ms - 45.0
        )
    assert lead.lead_ms == pytest.approx(45.0 + MARGIN_MS, abs=0.5)
    # the sum of the separate worsts (20 + 20 + 30) would have asked for more
    assert lead.lead_ms < 20.0 + 20.0 + 30.0 + MARGIN_MS


def test_it_opens_with_the_pages_output_latency_and_settles_on_what_the_link_needs() -> None:
    assert AdaptiveLead.initial_ms(None) == START_MS
    assert AdaptiveLead.initial_ms(25.0) == START_MS + 25.0
    lead = AdaptiveLead(AdaptiveLead.initial_ms(25.0))
    _calm(lead, 0.0, 10.0, output_ms=25.0, rtt_ms=3.0)
    # output latency + the 20 ms cadence + the round trip + the margin, no more
    assert lead.need_ms == pytest.approx(25.0 + 20.0 + 3.0 + MARGIN_MS)
    assert lead.lead_ms == pytest.approx(lead.need_ms)
    assert lead.lead_ms < 70.0


def test_a_stall_grows_it_at_once_and_it_shrinks_back_slowly_when_calm() -> None:
    lead = AdaptiveLead(AdaptiveLead.initial_ms(10.0))
    t = _calm(lead, 0.0, 40.0, output_ms=10.0, rtt_ms=2.0)
    settled = lead.lead_ms
    # the page's main thread stalls for 150 ms: the next report comes that late
    t += 0.15
    grown = lead.observe(t, underrun_frames=0, rate=RATE, rtt_ms=2.0)
    assert grown == pytest.approx(settled + MAX_STEP_MS)  # at once, one bounded step
    t = _calm(lead, t, 0.2, rtt_ms=2.0)
    assert lead.lead_ms == pytest.approx(10.0 + 150.0 + 2.0 + MARGIN_MS)
    peak = lead.lead_ms
    # calm: the stall leaves the window, but the lead waits CALM_S, then shrinks slowly
    t = _calm(lead, t, CALM_S - 0.3, rtt_ms=2.0)
    assert lead.lead_ms == pytest.approx(peak)
    t = _calm(lead, t, 1.0, rtt_ms=2.0)
    assert settled < lead.lead_ms < peak - SHRINK_MS_PER_S * 0.5  # shrinking
    t = _calm(lead, t, 3 * SHRINK_TAU_S, rtt_ms=2.0)
    assert lead.lead_ms < settled + 0.1 * (peak - settled)  # mostly back within seconds
    _calm(lead, t, 60.0, rtt_ms=2.0)
    assert lead.lead_ms == pytest.approx(settled)  # back to what the link needs, never below


def test_an_underrun_grows_it_by_a_fifth_and_the_dry_spell() -> None:
    lead = AdaptiveLead(80.0)
    t = _calm(lead, 0.0, 6.0, output_ms=20.0, rtt_ms=2.0)
    before = lead.lead_ms
    dry = 1600  # 100 ms of silence at the output
    t += 0.02
    lead.observe(t, underrun_frames=dry, rate=RATE, speaking=True)
    assert lead.underruns == 1
    t = _calm(lead, t, 0.5, speaking=True)
    assert lead.lead_ms == pytest.approx(before * UNDERRUN_GROWTH + 100.0)
    # the same counter again is no new underrun
    lead.observe(t + 0.02, underrun_frames=dry, rate=RATE, speaking=True)
    assert lead.underruns == 1 and lead.lead_ms == pytest.approx(before * UNDERRUN_GROWTH + 100.0)


def test_an_underrun_in_silence_raises_the_speech_lead_not_the_one_t0_goes_past() -> None:
    lead = AdaptiveLead(80.0)
    t = _calm(lead, 0.0, 6.0, output_ms=20.0, rtt_ms=2.0)
    before = lead.lead_ms
    t += 0.02
    lead.observe(t, underrun_frames=1600, rate=RATE)  # 100 ms dry, nobody speaking
    t = _calm(lead, t, 0.5)
    assert lead.idle_ms == pytest.approx(before) and lead.lead_ms == pytest.approx(before)
    assert lead.speech_ms == pytest.approx(before * UNDERRUN_GROWTH + 100.0)
    # the next utterance sounds with it
    t = _calm(lead, t, 0.5, speaking=True)
    assert lead.lead_ms == pytest.approx(before * UNDERRUN_GROWTH + 100.0)
    # and it decays once calm, as the idle lead's floor does
    _calm(lead, t, CALM_S + 3 * SHRINK_TAU_S)
    assert lead.speech_ms < before + 0.1 * (before * (UNDERRUN_GROWTH - 1) + 100.0)


def test_a_nearly_dry_ring_grows_it_before_it_runs_dry() -> None:
    lead = AdaptiveLead(60.0)
    t = _calm(lead, 0.0, 6.0, output_ms=5.0, rtt_ms=1.0)
    before = lead.lead_ms
    lead.observe(t + 0.02, underrun_frames=0, rate=RATE, low_ms=1.0, speaking=True)
    assert lead.lead_ms > before + MARGIN_MS


def test_it_stays_within_its_bounds() -> None:
    lead = AdaptiveLead(60.0)
    t = 0.0
    for _ in range(200):  # underrun after underrun
        t += 0.02
        lead.observe(t, underrun_frames=lead.underrun_frames + 8000, rate=RATE, speaking=True)
    assert lead.lead_ms == MAX_MS
    quiet = AdaptiveLead(60.0)
    _calm(quiet, 0.0, 30.0, gap_s=0.001, output_ms=0.0, rtt_ms=0.0)
    assert quiet.lead_ms == MIN_MS


def _used(lead: AdaptiveLead, t: float, seconds: float, used_ms: float, **kw) -> float:
    """Reports every 20 ms for ``seconds``, the link using ``used_ms`` of the lead in force."""
    end = t + seconds
    while t < end:
        t += 0.02
        lead.observe(
            t,
            underrun_frames=lead.underrun_frames,
            rate=RATE,
            output_ms=20.0,
            low_ms=lead.lead_ms - used_ms,
            **kw,
        )
    return t


def test_speech_is_covered_by_the_burst_of_an_utterance_start_long_after_it_passed() -> None:
    """A burst (the link used 150 ms once, at an utterance's start) leaves the idle lead — what
    T0 goes past — within seconds, but the speech lead still covers it for SPEECH_WINDOW_S."""
    lead = AdaptiveLead(200.0)
    t = _used(lead, 0.0, 1.0, 50.0)
    t = _used(lead, t, 0.1, 150.0, speaking=True)  # the burst, while speaking
    t = _used(lead, t, 15.0, 50.0)  # silence after it
    assert lead.lead_ms == pytest.approx(50.0 + MARGIN_MS, abs=1.0)  # idle: what is used now
    assert lead.idle_ms == lead.lead_ms
    assert lead.speech_ms == pytest.approx(150.0 + SPEECH_MARGIN_MS, abs=1.0)
    # the next utterance: the speech lead is in force at once (in steps), no room limit
    t = _used(lead, t, 0.2, 50.0, speaking=True)
    assert lead.lead_ms == pytest.approx(150.0 + SPEECH_MARGIN_MS, abs=1.0)
    assert lead.idle_ms == pytest.approx(50.0 + MARGIN_MS, abs=1.0)  # T0 still goes past this
    # a burst is forgotten after the window
    t = _used(lead, t, SPEECH_WINDOW_S + 1.0, 50.0)
    assert lead.speech_ms == pytest.approx(50.0 + SPEECH_MARGIN_MS, abs=1.0)
    # and in silence the lead in force is the idle lead again
    assert lead.lead_ms == pytest.approx(lead.idle_ms)


def test_the_speech_lead_grows_in_the_silence_before_t0_no_further_than_its_room() -> None:
    lead = AdaptiveLead(250.0)
    t = _used(lead, 0.0, 1.0, 50.0)
    t = _used(lead, t, 0.1, 200.0)  # a burst: the speech lead wants 220
    t = _used(lead, t, 15.0, 50.0)
    idle = lead.lead_ms
    # an utterance is placed 45 ms past the mix point: the lead grows by that less the margin
    room = idle + 45.0 - 10.0
    grown = lead.observe(
        t + 0.02,
        underrun_frames=0,
        rate=RATE,
        low_ms=lead.lead_ms - 50.0,
        speaking=True,
        room_ms=room,
    )
    assert grown == pytest.approx(room)
    # the room shrinks as the device time nears T0: the lead holds, it does not shrink
    held = lead.observe(
        t + 0.04,
        underrun_frames=0,
        rate=RATE,
        low_ms=lead.lead_ms - 50.0,
        speaking=True,
        room_ms=room - 20.0,
    )
    assert held == pytest.approx(room)
    # the mix point is past T0 (no room given): on in steps to the speech lead
    t = _used(lead, t + 0.04, 0.2, 50.0, speaking=True)
    assert lead.lead_ms == pytest.approx(200.0 + SPEECH_MARGIN_MS, abs=1.0)
