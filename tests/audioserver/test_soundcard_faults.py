"""The sound-card device when the sound server misbehaves: a stalled PulseAudio (SIGSTOP) and a
dead one that comes back.  The clock never runs backward, stops with the sound instead of running
ahead of it, the fault is reported, the server stays up, and a lost device is reopened by
itself."""

from __future__ import annotations

import os
import signal
import time

import pytest
import trio

from audioserver.client import AudioClient
from audioserver.client_base import AudioServerError
from bench.rig.pulse import missing_packages, pulse_daemon
from tests.audioserver.helpers import start_soundcard_server

MISSING = missing_packages()
pytestmark = [
    pytest.mark.skipif(
        bool(MISSING),
        reason=f"needs the system packages {', '.join(MISSING)} "
        "(scripts/setup.sh --test installs them)",
    ),
    pytest.mark.timeout(120),
]
RATE = 8000


async def wait_for_pace(audio: AudioClient) -> None:
    """PulseAudio holds a new stream for a moment: wait until the clock runs."""
    prev = await audio.get_time()
    for _ in range(60):
        await trio.sleep(0.25)
        cur = await audio.get_time()
        if cur.time - prev.time > 0.2 * RATE:
            return
        prev = cur
    pytest.fail("the device clock never started")


class Watch:
    """Polls get_time every 10 ms and gathers the events, checking the clock never goes back."""

    def __init__(self, audio: AudioClient) -> None:
        self.audio = audio
        self.events: list[tuple[str, dict]] = []
        self.times: list[int] = []
        #: (monotonic s, device time) of each reading
        self.stamped: list[tuple[float, int]] = []
        self.errors: list[str] = []

    async def events_task(self) -> None:
        await self.audio.subscribe()
        async for event in self.audio.events():
            self.events.append((event.name, dict(event.body)))

    async def poll_task(self) -> None:
        while True:
            try:
                reading = (await self.audio.get_time()).time
                self.times.append(reading)
                self.stamped.append((time.monotonic(), reading))
            except AudioServerError as exc:
                self.errors.append(str(exc))
            await trio.sleep(0.01)

    def names(self) -> list[str]:
        return [name for name, _ in self.events]


def monotonic(times: list[int]) -> bool:
    return all(b >= a for a, b in zip(times, times[1:], strict=False))


def test_a_stalled_sound_server_is_a_reported_backward_step_never_a_clock_going_back(tmp_path):
    with pulse_daemon(tmp_path / "pa") as pulse:
        proc, port = start_soundcard_server(pulse.env, tmp_path)[:2]
        try:

            async def main() -> Watch:
                async with AudioClient.connect("127.0.0.1", port) as audio:
                    await wait_for_pace(audio)
                    watch = Watch(audio)
                    async with trio.open_nursery() as nursery:
                        nursery.start_soon(watch.events_task)
                        nursery.start_soon(watch.poll_task)
                        await trio.sleep(0.5)
                        os.kill(pulse.proc.pid, signal.SIGSTOP)
                        watch.stopped = time.monotonic()  # type: ignore[attr-defined]
                        await trio.sleep(0.5)
                        os.kill(pulse.proc.pid, signal.SIGCONT)
                        await trio.sleep(2.5)
                        nursery.cancel_scope.cancel()
                    first = await audio.get_time()
                    await trio.sleep(1.0)
                    last = await audio.get_time()
                    watch.ratio = (last.time - first.time) / (  # type: ignore[attr-defined]
                        (last.monotonic_ns - first.monotonic_ns) / 1e9 * RATE
                    )
                    return watch

            watch = trio.run(main)
        finally:
            proc.send_signal(signal.SIGTERM)
            rc = proc.wait(10)
    assert watch.errors == []
    assert monotonic(watch.times), "the clock went back"
    # the device ran dry, and said so ...
    assert {"underrun", "clock_discontinuity"} & set(watch.names()), watch.events
    # ... and the clock waited with it: once the frames handed over had played (~0.1 s), it
    # stood still until the sound server went on, instead of running 0.5 s ahead of the sound
    stopped = watch.stopped  # type: ignore[attr-defined]
    during = [t for m, t in watch.stamped if stopped + 0.2 <= m <= stopped + 0.5]
    assert during and during[-1] - during[0] <= 0.05 * RATE, (during[0], during[-1])
    assert 0.9 < watch.ratio < 1.1  # type: ignore[attr-defined]
    assert rc == 0


def test_a_dead_sound_server_loses_the_device_and_it_is_reopened_when_it_is_back(tmp_path):
    pa_dir = tmp_path / "pa"
    with pulse_daemon(pa_dir) as pulse:
        proc, port = start_soundcard_server(pulse.env, tmp_path)[:2]
        try:

            async def main() -> tuple[Watch, int, int]:
                async with AudioClient.connect("127.0.0.1", port) as audio:
                    await wait_for_pace(audio)
                    watch = Watch(audio)
                    async with trio.open_nursery() as nursery:
                        nursery.start_soon(watch.events_task)
                        nursery.start_soon(watch.poll_task)
                        await trio.sleep(0.3)
                        before = watch.times[-1]
                        pulse.proc.kill()
                        pulse.proc.wait()
                        with trio.fail_after(10):
                            while "device_lost" not in watch.names():
                                await trio.sleep(0.05)
                        assert watch.errors, "a lost device kept answering as if nothing happened"
                        with pulse_daemon(pa_dir):  # the sound server comes back
                            with trio.fail_after(20):
                                while "device_restored" not in watch.names():
                                    await trio.sleep(0.05)
                            # a new PulseAudio stream may hold a second or more before it
                            # runs (longer on a loaded machine): wait for the clock to go on
                            with trio.move_on_after(10):
                                while watch.times[-1] <= before:
                                    await trio.sleep(0.05)
                            await trio.sleep(0.3)
                            nursery.cancel_scope.cancel()
                    return watch, before, watch.times[-1]

            watch, before, after = trio.run(main)
        finally:
            proc.send_signal(signal.SIGTERM)
            rc = proc.wait(10)
    assert rc == 0
    names = watch.names()
    assert names.index("device_lost") < names.index("device_restored")
    assert after > before  # it went on from where it was
    assert monotonic(watch.times), "the clock went back"
    assert any("BadDevice" in e for e in watch.errors)
