"""The sound-card backend for real: PortAudio → ALSA's pulse plugin → a PulseAudio null sink.

The test starts its own PulseAudio daemon with a null sink (a virtual device that keeps real
time; ALSA's plain ``null`` PCM does not pace) and runs ``python -m audioserver --device
sounddevice`` against it, then checks over the wire that the device clock advances at real time,
that played audio comes back from the monitor exactly, and that the input (the null sink's
monitor source, opened full duplex) heard it at the device times it was played at.
"""

import contextlib
import signal
import subprocess

import numpy as np
import pytest
import trio

from audioserver.client import AudioClient
from audioserver.client_base import AudioServerError
from bench.input_placement_bench import SEARCH, tone_lag_ms
from bench.input_placement_bench import TONE as PLACEMENT_TONE
from bench.rig.pulse import PulseError, missing_packages, pulse_daemon
from protocol.errors import ErrorCode
from tests.audioserver.helpers import start_soundcard_server

MISSING = missing_packages()
pytestmark = pytest.mark.skipif(
    bool(MISSING),
    reason=f"needs the system packages {', '.join(MISSING)} "
    "(scripts/setup.sh --test installs them)",
)


@pytest.fixture
def pulse(tmp_path):
    """A private PulseAudio daemon with a null sink (bench/rig/pulse.py); yields the
    environment that reaches it."""
    with contextlib.ExitStack() as stack:
        try:
            daemon = stack.enter_context(pulse_daemon(tmp_path))
        except PulseError as exc:
            pytest.fail(str(exc))
        yield daemon.env


def test_sounddevice_clock_keeps_real_time_and_plays(pulse, tmp_path):
    proc, port, banner = start_soundcard_server(pulse, tmp_path)
    try:
        result = trio.run(measure, port)
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            rc = proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            rc = None
    assert "sounddevice" in banner
    info, ratio, played, monitor, heard, reading = result
    assert info["backend"] == "sounddevice" and info["rate"] == 8000
    assert info["input"] is True, info["input_error"]
    assert 0.9 < ratio < 1.1, f"device clock ran at {ratio:.3f}x real time"
    # the device time is the frame being heard: a play can reach only frames past the
    # PortAudio and PulseAudio buffers, which get_time reports as the latency
    assert reading.latency >= info["portaudio_buffer_frames"] // 2 > 0
    assert played.dropped == 0 and played.frames == 1600
    # the monitor is what was sent to the DAC for those device times, exactly
    assert np.array_equal(np.frombuffer(monitor.data, "<i2"), np.frombuffer(TONE, "<i2"))
    # the input (the null sink's monitor source: what the sink played) holds the tone at the
    # same device times, through PulseAudio and back: find it by cross-correlation
    got = np.frombuffer(heard.data, "<i2")
    ref = np.frombuffer(TONE, "<i2").astype(np.float64)
    lag, score = tone_lag_ms(got)  # got starts SEARCH frames (100 ms) before the tone
    # 0.1-0.4 ms on a quiet machine; +47.9 ms was seen once with the two cores loaded four
    # times over (the clocks' slewed estimates lag a latency change there): the bound is for a
    # loaded CI machine, the figure itself is the A/V sync bench's
    assert abs(lag) <= 60.0, f"the input heard the tone {lag:+.1f} ms off its device time"
    assert score > 0.5 * float(np.dot(ref, ref))
    assert rc == 0  # SIGTERM stops the server cleanly


TONE = PLACEMENT_TONE.tobytes()


async def measure(port):
    with trio.fail_after(40):
        async with AudioClient.connect("127.0.0.1", port) as audio:
            info = await audio.query_device(0)
            # PulseAudio may hold a new stream a second or two before it runs: wait for pace.
            prev = await audio.get_time()
            for _ in range(40):
                await trio.sleep(0.25)
                cur = await audio.get_time()
                rate = (cur.time - prev.time) / ((cur.monotonic_ns - prev.monotonic_ns) / 1e9)
                prev = cur
                if abs(rate / cur.rate - 1) < 0.1:
                    break
            first = await audio.get_time()
            await trio.sleep(2.0)
            last = await audio.get_time()
            elapsed = (last.monotonic_ns - first.monotonic_ns) / 1e9
            ratio = (last.time - first.time) / (elapsed * last.rate)
            start = last.time + last.latency + 2400
            played = await audio.play(start, TONE)
            monitor = await audio.record(start, 1600, source="monitor")
            heard = await audio.record(start - SEARCH, 1600 + 2 * SEARCH, source="input")
            return info, ratio, played, monitor, heard, last


def test_output_only_sound_card_says_it_has_no_input(pulse, tmp_path):
    proc, port, _ = start_soundcard_server(pulse, tmp_path, "--no-input")
    try:
        trio.run(no_input, port)
    finally:
        proc.kill()
        proc.wait()


async def no_input(port):
    with trio.fail_after(30):
        async with AudioClient.connect("127.0.0.1", port) as audio:
            info = await audio.query_device(0)
            assert info["input"] is False and "output only" in info["input_error"]
            now = await audio.get_time()
            with pytest.raises(AudioServerError) as err:
                await audio.record(max(0, now.time - 80), 80, source="input")
            assert err.value.code == ErrorCode.BadMatch
            assert "has no input" in str(err.value) and "monitor" in str(err.value)
            rec = await audio.record(max(0, now.time - 80), 80, source="monitor")
            assert rec.frames == 80
