"""The stream device: a DAC at the owner's end, its clock from the owner's reports.

The device tests drive a :class:`ManualClock` (no network, no sleeping); the server tests run a
real audio server in-process with an owner and a player over TCP, the owner playing the
samples it takes on a simulated output (a frame counter at the nominal rate on trio's clock).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
import trio

from audioserver.client import AudioClient, AudioServerError
from audioserver.clock import ManualClock
from audioserver.devices import DeviceError, StreamDevice
from protocol import ErrorCode
from tests.audioserver.helpers import run_server

RATE = 16000
MS = 1_000_000  # ns


def _device(lead_s: float = 0.1) -> tuple[StreamDevice, ManualClock]:
    clock = ManualClock(10**12)
    dev = StreamDevice(rate=RATE, lead_s=lead_s, clock=clock)
    dev.start()
    return dev, clock


def test_take_before_any_report_primes_one_lead() -> None:
    dev, _ = _device(0.1)
    assert dev.time() == 0
    start, block = dev.take()
    assert (start, block.shape) == (0, (1600, 1))
    assert dev.take()[1].shape[0] == 0  # nothing more until the output runs
    assert dev.latency() == 1600


def test_device_time_follows_reports_and_takes_stay_one_lead_ahead() -> None:
    dev, clock = _device(0.1)
    tone = np.full((RATE, 1), 0.25, np.float32)
    dev.play("ctx", 0, tone)
    taken = [dev.take()[1]]
    dev.report(0)
    times = []
    for _ in range(100):  # one second of 10 ms steps, the output at the nominal rate
        clock.advance(10 * MS)
        times.append(dev.time())
        taken.append(dev.take()[1])
        dev.report(times[-1])
    assert np.all(np.diff(times) == 160)  # smooth: exactly the nominal rate
    assert times[-1] == 16000
    assert dev.ring.position == times[-1] + 1600  # one lead ahead
    audio = np.concatenate(taken)
    assert audio.shape[0] == 17600
    np.testing.assert_array_equal(audio[:RATE, 0], 0.25)  # the mix, sample for sample
    np.testing.assert_array_equal(audio[RATE:, 0], 0.0)
    assert dev.take_notices() == []


def test_late_reports_do_not_move_the_clock_back() -> None:
    """Reports delayed by a jittery link (each up to 15 ms late) leave the clock on the
    nominal line of the earliest ones: monotonic, at the nominal rate."""
    dev, clock = _device(0.1)
    dev.take()
    dev.report(0)
    rng = np.random.default_rng(1)
    out = 0.0  # the owner's output frame (its own clock, nominal rate)
    times = []
    for _ in range(200):
        clock.advance(10 * MS)
        out += 160
        dev.take()
        late = int(rng.integers(0, 15))  # the report describes the output `late` ms ago
        dev.report(int(out) - late * 16)
        times.append(dev.time())
    assert np.all(np.diff(times) >= 0)
    # the clock stays within the link's best case: no more than 2 ms behind the output
    assert int(out) - times[-1] <= 32
    assert not [n for n in dev.take_notices() if n.name == "clock_discontinuity"]


def test_underrun_is_a_discontinuity_and_the_clock_holds() -> None:
    dev, clock = _device(0.05)
    dev.take()
    dev.report(0)
    for _ in range(10):
        clock.advance(10 * MS)
        dev.take()
        dev.report(dev.time())
    before = dev.time()
    # the owner's output stalled for 100 ms (its buffer ran dry) while it kept taking
    for _ in range(10):
        clock.advance(10 * MS)
        dev.take()
    heard = before
    jump = dev.report(heard, underrun_frames=1600)
    assert -1700 < jump < -1500
    names = [n.name for n in dev.take_notices()]
    assert names == ["underrun", "clock_discontinuity"]
    held = [dev.time()]
    for _ in range(5):
        clock.advance(10 * MS)
        heard += 160
        dev.report(heard, underrun_frames=1600)
        held.append(dev.time())
    # never backward: the clock holds still until the sound is there
    assert held == [held[0]] * len(held) and held[0] > heard


def test_a_new_lead_changes_how_far_takes_reach_and_never_the_clock() -> None:
    """An adaptive lead: shorter hands nothing until the device time catches up, longer
    hands the difference at once; the clock runs on at the nominal rate throughout."""
    dev, clock = _device(0.1)
    dev.take()
    dev.report(0)
    times = []
    for step in range(30):
        if step == 10:
            dev.set_lead(0.05)  # 800 frames shorter
        if step == 20:
            dev.set_lead(0.2)  # 2400 frames longer
        clock.advance(10 * MS)
        times.append(dev.time())
        got = dev.take()[1].shape[0]
        if step == 10:
            assert got == 0  # the device time must first catch up with the shorter lead
        if step == 20:
            assert got == 160 + 2400
        dev.report(times[-1])
    assert np.all(np.diff(times) == 160)
    assert dev.ring.position == times[-1] + 3200
    assert dev.latency() == 3200
    assert not dev.take_notices()
    with pytest.raises(DeviceError):
        dev.set_lead(5.0)
    assert dev.lead_frames == 3200


def test_an_owner_that_takes_nothing_stops_the_clock_at_what_it_took() -> None:
    dev, clock = _device(0.05)
    dev.take()
    dev.report(0)
    clock.advance(10_000 * MS)
    assert dev.time() == 800  # the clock waits at the frames handed over


def test_bad_reports_are_refused_and_change_nothing() -> None:
    dev, _ = _device(0.05)
    dev.take()
    with pytest.raises(DeviceError):
        dev.report(801)
    with pytest.raises(DeviceError):
        dev.report(-1)
    assert dev.reports == 0 and dev.time() == 0
    with pytest.raises(DeviceError):
        StreamDevice(rate=RATE, lead_s=10.0)


def test_close_loses_the_device() -> None:
    dev, _ = _device()
    dev.close()
    assert dev.lost is not None
    assert [n.name for n in dev.take_notices()] == ["device_lost"]


# -- over the server ---------------------------------------------------------------------------


async def _owner(
    audio: AudioClient, device: int, heard_log: list[np.ndarray], stop: trio.Event
) -> None:
    """Play what the device hands over on a simulated output running at the nominal rate on
    trio's clock: every 20 ms, report the frame at the output, then take what is due."""
    got = await audio.stream_take(device)
    heard_log.append(got.samples()[:, 0])
    buffered = got.time + got.frames
    origin = trio.current_time()
    while not stop.is_set():
        await trio.sleep(0.02)
        out = min(buffered, int((trio.current_time() - origin) * RATE))
        await audio.stream_report(device, out)
        got = await audio.stream_take(device)
        heard_log.append(got.samples()[:, 0])
        buffered = got.time + got.frames


def test_a_stream_device_plays_what_a_client_queues_and_goes_with_its_owner() -> None:
    async def test(server: Any) -> None:
        async with AudioClient.connect("127.0.0.1", server.port) as owner:
            opened = await owner.open_stream_device(RATE, lead_ms=80)
            device = opened["device"]
            assert device == 1 and opened["lead_frames"] == 1280
            heard: list[np.ndarray] = []
            stop = trio.Event()
            async with trio.open_nursery() as nursery:
                nursery.start_soon(_owner, owner, device, heard, stop)
                async with AudioClient.connect("127.0.0.1", server.port) as player:
                    with pytest.raises(AudioServerError) as err:
                        await player.stream_take(device)
                    assert err.value.code is ErrorCode.BadAccess
                    await trio.sleep(0.2)
                    now = await player.get_time(device=device)
                    assert now.time > 0 and now.latency > 0
                    at = now.time + now.latency + 800
                    tone = np.full(1600, 0.5, np.float32)
                    res = await player.play(at, tone, device=device)
                    assert res.dropped == 0
                    await trio.sleep(0.4)
                    t1 = (await player.get_time(device=device)).time
                    await trio.sleep(0.2)
                    t2 = (await player.get_time(device=device)).time
                    # the device runs at about real time (a loaded machine: generous bounds)
                    assert 0.5 * 0.2 * RATE < t2 - t1 < 2.0 * 0.2 * RATE
                stop.set()
            audio = np.concatenate(heard)
            np.testing.assert_allclose(audio[at : at + 1600], 0.5, atol=1e-4)
            assert np.all(audio[:at] == 0) and np.all(audio[at + 1600 :] == 0)
            assert (await owner.query_device(device))["backend"] == "stream"
            with pytest.raises(AudioServerError) as err:
                await owner.stream_take(device, lead_ms=1.0)
            assert err.value.code is ErrorCode.BadValue
            await owner.stream_take(device, lead_ms=60)
            assert (await owner.query_device(device))["lead_frames"] == 960
        await trio.sleep(0.1)
        assert server.devices[device].lost is not None  # the owner left: the device is gone
        async with AudioClient.connect("127.0.0.1", server.port) as other:
            with pytest.raises(AudioServerError) as err:
                await other.get_time(device=device)
            assert err.value.code is ErrorCode.BadDevice
            again = await other.open_stream_device(RATE)
            assert again["device"] == device  # the slot is given to the next one

    run_server(test)


def test_a_stalled_owner_does_not_stall_the_other_devices() -> None:
    async def test(server: Any) -> None:
        async with AudioClient.connect("127.0.0.1", server.port) as owner:
            device = (await owner.open_stream_device(RATE, lead_ms=50))["device"]
            await owner.stream_take(device)  # takes once, then never again
            await owner.stream_report(device, 0)
            async with AudioClient.connect("127.0.0.1", server.port) as player:
                t0 = (await player.get_time(device=0)).time
                await trio.sleep(0.3)
                t1 = (await player.get_time(device=0)).time
                assert t1 - t0 > 0.15 * RATE  # device 0 runs on
                assert (await player.get_time(device=device)).time <= 800

    run_server(test, rate=RATE)
