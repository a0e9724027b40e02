"""``/?audio=browser`` in a real browser: the page's AudioContext is the sound device.

Headless Chromium plays into a private PulseAudio null sink (``PULSE_SERVER``), whose monitor is
captured in a process of its own (bench/rig/pulse.py): the page's text is heard there, its frame
log follows the utterance on the device time it reads from its own AudioContext, and closing the
page frees its device on the audio server.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from audioserver.blocking import BlockingAudioClient
from bench.rig.pulse import MonitorCapture, missing_packages, pulse_daemon
from tests.web.web_rig import chromium, web_system
from ttsd import api

pytestmark = pytest.mark.long

#: The null sink's rate (the browser plays at its own and PulseAudio resamples).
SINK_RATE = 16000
#: A 10 ms block of the sink is speech above this RMS (of int16 samples).
LOUD_RMS = 300
TEXT = "Bob may map a mop."


def loud_seconds(samples: np.ndarray, rate: int) -> float:
    """Seconds of ``samples`` in 10 ms blocks louder than :data:`LOUD_RMS`."""
    n = rate // 100
    x = np.asarray(samples, dtype=np.float64)
    blocks = x[: len(x) // n * n].reshape(-1, n)
    return float((np.sqrt((blocks**2).mean(axis=1)) > LOUD_RMS).sum() * n / rate)


def test_the_page_is_the_sound_device_and_its_mouth_follows_what_it_plays(tmp_path: Path) -> None:
    missing = missing_packages(capture=True)
    if missing:
        pytest.skip(f"needs {', '.join(missing)}")
    with (
        pulse_daemon(tmp_path, rate=SINK_RATE) as pa,
        web_system(tmp_path) as system,
        chromium(env=pa.env) as browser,
    ):
        page = browser.new_page()
        errors: list[str] = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        with MonitorCapture(pa, tmp_path / "cap.bin") as cap:
            page.goto(system.url + "?audio=browser")
            page.evaluate("window.decface.ready")
            assert "plays in this browser" in page.inner_text("#status")
            state = page.evaluate("window.decface.soundState()")
            device = state["device"]
            rate = state["rate"]  # the AudioContext's own
            assert device >= 1 and 8000 <= rate <= 192000
            said = page.evaluate(f"window.decface.say('{TEXT}', {{voice: 'paul'}})")
            utt, seconds = said["utterance"], said["frames"] / rate
            time.sleep(seconds + 1.0)
            log = page.evaluate("window.decface.frameLog()")
            end = page.evaluate("window.decface.soundState()")
        chunks = cap.chunks
        mine = [f for f in log if f["utterance"] == utt]
        assert mine, "no frame showed the utterance"
        local = [f["local_s"] for f in mine]
        assert all(b >= a for a, b in zip(local, local[1:], strict=False))  # its clock's order
        assert 0 <= local[0] < 0.5 and local[-1] <= seconds + 0.05
        apertures = [f["aperture"] for f in mine]
        assert max(apertures) > 8.0 and min(apertures) < 2.0  # open on vowels, shut on B/M/P
        # the device time the page reads runs on: it played the whole utterance and more
        assert end["heard"] - state["heard"] > said["frames"]
        # the sound came out of the browser: the sink's monitor heard about as much speech as
        # the same text synthesized here holds (its pauses and edges are silence)
        pcm = np.frombuffer(b"".join(c for _, c in chunks), dtype="<i2")
        heard_s = loud_seconds(pcm, SINK_RATE)
        speech_s = loud_seconds(api.synthesize(TEXT, voice="paul", sample_rate=rate).samples, rate)
        assert 0.7 * speech_s < heard_s < 1.3 * speech_s, (heard_s, speech_s, seconds)
        assert not errors
        # closing the page frees its device (and its speech) on the audio server
        audio = system.ports[0]
        page.close()
        deadline = time.monotonic() + 10
        with BlockingAudioClient.connect(f"127.0.0.1:{audio}") as client:
            while time.monotonic() < deadline:
                devices = client.list_devices()
                if devices[device]["lost"]:
                    break
                time.sleep(0.2)
            assert devices[device]["lost"], devices[device]
