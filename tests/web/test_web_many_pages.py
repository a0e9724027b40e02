"""Twenty pages at once in one Chromium, each speaking its own text: each is accepted as its own
utterance and shown, and no page is late — each frame's utterance time, by the page's frame log,
against the audio server's device clock at the moment the frame is on screen."""

from __future__ import annotations

import time

import numpy as np
import pytest

from audioserver.blocking import BlockingAudioClient
from bench.many_pages import AWAIT_JS
from tests.web.web_rig import chromium_browser, web_system

pytestmark = pytest.mark.long

PAGES = 20
#: Each page's size: small, so that twenty software-GL pages fit a loaded 2-core machine's minute
#: (bench/web_sync_bench.py --pages 20 measures them at 512x320).
VIEWPORT = {"width": 256, "height": 160}
#: Waits on a page's promise (window.decface.ready, window.said) fail after this (ms).
WAIT_MS = 120_000
#: Generous bounds for a loaded 2-core CI machine (ms): the bench measures the real figure.
LATE_MEDIAN_MS = 40.0
LATE_MAX_MS = 80.0


def _device_clock(audio_port: int, samples: int = 20) -> tuple[float, float]:
    """(rate, device frame at CLOCK_MONOTONIC 0) of the audio server's device 0, from its own
    readings (each stamped on the server's monotonic clock, the machine's)."""
    with BlockingAudioClient.connect(f"127.0.0.1:{audio_port}") as client:
        readings = [client.get_time(0) for _ in range(samples)]
    rate = readings[0].rate
    return rate, float(np.median([r.time - r.monotonic_ns * rate / 1e9 for r in readings]))


def test_twenty_pages_at_once_each_speak_their_own_text_and_none_is_late(tmp_path) -> None:
    with web_system(tmp_path) as system, chromium_browser() as browser:
        # each page in a context (a window) of its own: a page in a background tab of one
        # window draws no frames
        pages = [browser.new_page(viewport=VIEWPORT) for _ in range(PAGES)]
        for page in pages:  # all load at once: each goto waits only for the response
            page.goto(system.url + "?audio=server", wait_until="commit")
        for page in pages:
            page.evaluate(AWAIT_JS, ["ready", WAIT_MS])
        # a page's times are epoch ms (performance.timeOrigin + now(): the system clock, as
        # Python's time.time()); onto CLOCK_MONOTONIC, where the device clock's readings are
        # (timed evaluations, as the bench does, would take minutes with twenty pages drawing)
        offset = time.monotonic_ns() - time.time_ns()
        # all twenty at once (each page's say is its own request), then the answers
        for i, page in enumerate(pages):
            page.evaluate(
                "([i]) => { window.said = window.decface.say(`Page ${i}.`, {rate: 600}); }",
                [i],
            )
        said = [page.evaluate(AWAIT_JS, ["said", WAIT_MS]) for page in pages]
        last_end = max(s["t0"] + s["frames"] for s in said)
        rate, zero = _device_clock(system.ports[0])
        until = time.monotonic() + (last_end - (zero + time.monotonic_ns() * rate / 1e9)) / rate
        time.sleep(max(0.0, until - time.monotonic()) + 1.0)
        logs = [page.evaluate("window.decface.frameLog()") for page in pages]
    assert all(s["type"] == "said" for s in said)
    t0 = {s["utterance"]: s["t0"] for s in said}
    assert len(t0) == PAGES  # each its own utterance
    # the pages all follow the one device: between them they showed every page's text
    shown = {f["utterance"] for log in logs for f in log if f["utterance"] is not None}
    assert set(t0) <= shown, sorted(set(t0) - shown)
    late_ms = []
    for log in logs:
        frames = [f for f in log if f["utterance"] in t0]
        assert frames, "a page showed none of the texts"
        mono_ns = np.array([f["time_ms"] for f in frames]) * 1e6 + offset
        # where its utterance is on the device clock when the frame is on screen
        due = (zero + mono_ns * rate / 1e9 - np.array([t0[f["utterance"]] for f in frames])) / rate
        late_ms.append(float(np.median(1000 * (due - np.array([f["local_s"] for f in frames])))))
    late = np.abs(np.array(late_ms))
    # none late: every page within the generous bound, and most well within it
    assert np.median(late) < LATE_MEDIAN_MS and np.max(late) < LATE_MAX_MS, late_ms
