"""The clients and ``decface time/play/record`` against the real audio server over TCP.

The server runs in-process on 127.0.0.1 (a free port) with the loopback device; the blocking
client and the CLI run in a worker thread, as a script would, while trio serves.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import trio

from audioserver.blocking import BlockingAudioClient
from audioserver.client import AudioClient, AudioServerError
from decface.cli import main as decface_main
from pcm import mix_down, read_wav, resample
from pcm import write_wav as write_any_wav
from protocol import ErrorCode
from tests.audioserver.helpers import run_server


def in_thread(fn: Any, *args: Any) -> Any:
    return trio.to_thread.run_sync(fn, *args)


def write_wav(path: Path, samples: np.ndarray, rate: int) -> None:
    """int16 samples, shape (frames, channels)."""
    write_any_wav(path, samples.astype(np.int16), rate)


def test_cli_time_play_record_round_trip(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """A 16 kHz stereo WAV played at a chosen time is recorded back, mono at 8 kHz, exactly."""
    import scipy.signal  # noqa: F401  (its first import takes seconds: not while the clock runs)

    t = np.arange(4000) / 16000.0  # 0.25 s
    left = 0.3 * np.sin(2 * np.pi * 440 * t)
    right = 0.1 * np.sin(2 * np.pi * 440 * t)
    stereo = np.rint(np.stack([left, right], axis=1) * 32767).astype(np.int16)
    src, out = tmp_path / "tone.wav", tmp_path / "heard.wav"
    write_wav(src, stereo, 16000)

    async def test(server: Any) -> None:
        where = f"127.0.0.1:{server.port}"
        async with AudioClient.connect("127.0.0.1", server.port) as audio:
            before = (await audio.get_time()).time
            assert await in_thread(decface_main, ["time", "--server", where]) == 0
            after = (await audio.get_time()).time
        line = capsys.readouterr().out
        frames, rate = int(line.split()[0]), int(line.split()[2])
        # the device time at the moment it asked: after ours before it, before ours after it
        assert rate == 8000 and before <= frames <= after, (before, line, after)
        at = frames + 32000  # 4 s ahead, the resampler warm: in time on a loaded machine too
        assert (
            await in_thread(decface_main, ["play", str(src), "--server", where, "--at", str(at)])
            == 0
        )
        played = capsys.readouterr().out
        assert f"start {at} frames" in played and "dropped" not in played
        assert (
            await in_thread(
                decface_main,
                ["record", str(out), "--seconds", "0.25", "--at", str(at), "--server", where],
            )
            == 0
        )
        assert "recorded 2000 frames" in capsys.readouterr().out

    run_server(test)
    heard, rate = read_wav(str(out))
    assert rate == 8000 and heard.shape == (2000, 1)
    samples, src_rate = read_wav(str(src))
    expected = np.clip(np.rint(resample(mix_down(samples), src_rate, 8000) * 32768), -32768, 32767)
    assert np.array_equal(np.rint(heard[:, 0] * 32768), expected)
    spectrum = np.abs(np.fft.rfft(heard[:, 0]))
    assert abs(np.argmax(spectrum) * 8000 / 2000 - 440) <= 4  # the tone survived resampling
    assert 0.15 < np.max(np.abs(heard)) < 0.25  # the mono mix of 0.3 and 0.1


def test_cli_default_start_is_now_plus_100_ms(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    src = tmp_path / "click.wav"
    write_wav(src, np.full((80, 1), 1000, dtype=np.int16), 8000)

    async def test(server: Any) -> None:
        async with AudioClient.connect("127.0.0.1", server.port) as audio:
            before = (await audio.get_time()).time
            assert (
                await in_thread(
                    decface_main, ["play", str(src), "--server", f"127.0.0.1:{server.port}"]
                )
                == 0
            )
            after = (await audio.get_time()).time
            start = int(capsys.readouterr().out.split()[1])
            assert before + 800 <= start <= after + 800
            rec = await audio.record(start, 80)
            assert np.array_equal(np.frombuffer(rec.data, "<i2"), np.full(80, 1000))

    run_server(test)


def _tone_wav(path: Path, kind: str) -> None:
    """One second of 440 Hz at 44.1 kHz, as ``kind``: mono/stereo and 8/16/24-bit or float."""
    from scipy.io import wavfile

    t = np.arange(44100) / 44100.0
    tone = 0.4 * np.sin(2 * np.pi * 440 * t)
    stereo = np.stack([tone, tone], axis=1)
    if kind == "float32":
        wavfile.write(path, 44100, stereo.astype(np.float32))
    else:
        width = {"mono8": 1, "mono16": 2, "stereo16": 2, "stereo24": 3}[kind]
        write_any_wav(path, tone if kind.startswith("mono") else stereo, 44100, width=width)


WAV_KINDS = ("mono8", "mono16", "stereo16", "stereo24", "float32")


def test_play_sounds_any_wav_at_the_device_rate(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    """A 44.1 kHz tone of every common kind, played by ``decface play`` at its default start on
    an 8 kHz device, is heard whole: nothing dropped, the tone at its pitch and level.  The first
    in a process of its own, as a user runs it (the resampler's first import included, which is
    what the default start has to allow for); the other kinds, which differ only in how the
    file is read, through the same command in this process (a fresh process each cost 3 s)."""
    import scipy.signal  # noqa: F401  (this process's first import: not while the clock runs)

    for kind in WAV_KINDS:
        _tone_wav(tmp_path / f"{kind}.wav", kind)

    async def play(kind: str, where: str, fresh: bool) -> str:
        argv = ["play", str(tmp_path / f"{kind}.wav"), "--server", where]
        if not fresh:
            assert await in_thread(decface_main, argv) == 0
            return capsys.readouterr().out
        done = await trio.run_process(
            [sys.executable, "-m", "decface.cli", *argv],
            capture_stdout=True,
            capture_stderr=True,
            check=False,
        )
        assert done.returncode == 0, done.stderr.decode()
        return done.stdout.decode()

    async def test(server: Any) -> None:
        where = f"127.0.0.1:{server.port}"
        async with AudioClient.connect("127.0.0.1", server.port) as audio:
            for i, kind in enumerate(WAV_KINDS):
                out = await play(kind, where, fresh=i == 0)
                assert "dropped" not in out and "8000 frames" in out, (kind, out)
                start = int(out.split()[1])
                rec = await audio.record(start, 8000, source="monitor")
                heard = np.frombuffer(rec.data, "<i2") / 32768.0
                spectrum = np.abs(np.fft.rfft(heard))
                assert abs(np.argmax(spectrum) * 8000 / len(heard) - 440) <= 2, kind
                mid = heard[1000:7000]
                assert abs(np.sqrt(np.mean(mid**2)) - 0.4 / np.sqrt(2)) < 0.02, kind

    run_server(test, timeout_s=180.0)


def test_cli_errors_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    bad = tmp_path / "not.wav"
    bad.write_bytes(b"RIFF nonsense")

    async def test(server: Any) -> None:
        where = f"127.0.0.1:{server.port}"
        assert await in_thread(decface_main, ["play", str(bad), "--server", where]) == 1
        assert "not a WAV file" in capsys.readouterr().err
        assert await in_thread(decface_main, ["time", "--server", "127.0.0.1:1"]) == 1
        assert "cannot reach" in capsys.readouterr().err
        assert await in_thread(decface_main, ["time", "--server", "host:99999"]) == 1
        assert "port" in capsys.readouterr().err

    run_server(test)


def test_blocking_client_against_server() -> None:
    def script(port: int) -> None:
        with BlockingAudioClient.connect("127.0.0.1", port, client_name="script") as audio:
            assert audio.devices[0]["rate"] == 8000
            assert audio.list_devices()[0]["backend"] == "loopback"
            assert audio.query_device(0)["channels"] == 1
            now = audio.get_time()
            at = now.time + now.frames(0.2)
            tone = (0.25 * np.sin(np.arange(400) / 5.0)).astype(np.float32)
            res = audio.play(at, tone)  # float32 on the wire
            assert (res.start, res.frames, res.dropped) == (at, 400, 0)
            ctx = audio.create_context(gain_db=-6.0206)
            audio.play(at, tone, context=ctx, encoding="float32")
            rec = audio.record(at, 400, encoding="float32")
            expected = tone + tone * np.float32(10 ** (-6.0206 / 20))
            assert np.allclose(rec.samples()[:, 0], expected, atol=1e-6)
            audio.set_context(ctx, mode="preempt")
            audio.free_context(ctx)
            with pytest.raises(AudioServerError) as info:
                audio.free_context(ctx)
            assert info.value.code in (ErrorCode.BadContext, ErrorCode.BadValue)
            # late audio is dropped and counted, and the late_data event arrives
            audio.subscribe(["late_data"])
            now = audio.get_time()
            late = audio.play(max(0, now.time - 100), np.zeros(200, dtype=np.int16))
            assert late.dropped >= 100
            event = audio.next_event()
            assert event.name == "late_data" and event.body["device"] == 0
            assert {"device_time", "wall_time_ns"} <= set(event.body)
            # flush removes what this client queued
            now = audio.get_time()
            audio.play(now.time + 4000, np.full(400, 500, dtype=np.int16))
            assert audio.flush(now.time + 4000) == 400

    async def test(server: Any) -> None:
        await in_thread(script, server.port)

    run_server(test)


def test_async_client_pipelined_and_exact_mix() -> None:
    async def test(server: Any) -> None:
        async with (
            AudioClient.connect(f"127.0.0.1:{server.port}") as a,
            AudioClient.connect(f"127.0.0.1:{server.port}") as b,
        ):
            readings: list[int] = []

            async def poll() -> None:
                for _ in range(10):
                    readings.append((await a.get_time()).time)

            async with trio.open_nursery() as nursery:
                for _ in range(10):
                    nursery.start_soon(poll)
            assert len(readings) == 100
            now = await a.get_time()
            at = now.time + now.frames(0.2)
            x = np.full(300, 20000, dtype=np.int16)
            y = np.full(300, 20000, dtype=np.int16)
            y[:100] = -5000
            await a.play(at, x)
            await b.play(at + 100, y)
            rec = await b.record(at, 500, encoding="lin16")
            got = np.frombuffer(rec.data, "<i2")
            want = np.zeros(500, dtype=np.int32)
            want[:300] += 20000
            want[100:400] += y
            assert np.array_equal(got, np.clip(want, -32768, 32767))
            # non-blocking record of the future returns what exists: nothing yet
            future = await a.record(rec.time + 80000, 10, block=False)
            assert future.frames == 0
            with pytest.raises(AudioServerError) as info:
                await a.get_time(device=7)
            assert info.value.code is ErrorCode.BadDevice

    run_server(test)


def test_async_client_held_play_then_lands_on_time() -> None:
    """A play beyond the window waits (the server stops reading us), then lands exactly."""
    from audioserver.devices import make_device

    async def test(server: Any) -> None:
        async with AudioClient.connect("127.0.0.1", server.port) as audio:
            now = await audio.get_time()
            window = server.devices[0].window_frames
            at = now.time + window + 2400  # 0.3 s past the window's end
            with trio.fail_after(5):
                res = await audio.play(at, np.full(160, 3000, dtype=np.int16))
            assert res.accepted_time >= at + 160 - window
            rec = await audio.record(at - 10, 180)
            got = np.frombuffer(rec.data, "<i2")
            assert np.all(got[:10] == 0) and np.all(got[10:170] == 3000) and np.all(got[170:] == 0)

    run_server(test, devices=[make_device("loopback", window_s=0.5)])
