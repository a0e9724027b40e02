"""The gateway's fan-out: the audio server device's poses are computed only while a page shows
them (with twenty browser-mode pages, each device's own poses are the gateway's work), and a
server-mode page that comes gets them at once."""

from __future__ import annotations

import pytest
import trio

from audioserver.server import ServerConfig, serve
from bench.rig.processes import free_ports
from facesynth.web.gateway import CLOCK_READINGS, ReadClock, WebConfig, serve_web
from tests.web.ws_client import talk
from ttsd.daemon import TtsDaemon
from ttsd.daemon_config import DaemonConfig

pytestmark = pytest.mark.timeout(120)


def test_server_device_poses_are_computed_only_while_a_page_shows_them() -> None:
    audio_port, tts_port = free_ports(2)

    async def main() -> tuple[int, dict]:
        async with trio.open_nursery() as nursery:
            await nursery.start(serve, ServerConfig(host="127.0.0.1", port=audio_port))
            daemon = TtsDaemon(
                DaemonConfig(
                    host="127.0.0.1",
                    port=tts_port,
                    preload=False,
                    audioserver=("127.0.0.1", audio_port),
                )
            )
            await nursery.start(daemon.serve)
            config = WebConfig(
                listen=("127.0.0.1", 0),
                server=("127.0.0.1", audio_port),
                ttsd=("127.0.0.1", tts_port),
            )
            gateway = await nursery.start(serve_web, config)
            calls = []
            due = gateway.stream.due
            gateway.stream.due = lambda now: calls.append(now) or due(now)
            start = gateway.reading.time
            with trio.fail_after(10):
                while gateway.reading.time < start + gateway.rate // 2:  # ticks go on
                    await trio.sleep(0.05)
            idle = len(calls)
            got = await trio.to_thread.run_sync(talk, "127.0.0.1", gateway.port)
            nursery.cancel_scope.cancel()
        return idle, got

    idle, got = trio.run(main)
    assert idle == 0  # half a second of ticks, no page: no pose computed
    assert got["poses"] >= 1 and "hello" in got["types"]  # a page gets them at once


def test_pings_are_answered_from_the_fastest_recent_reading_extrapolated() -> None:
    clock = ReadClock()
    assert clock.at(0) is None
    clock.add(0, 40_000_000, 1000, 16000)  # a slow round trip: its middle is uncertain
    clock.add(100_000_000, 101_000_000, 2600, 16000)  # a fast one, at 100.5 ms
    assert clock.at(200_500_000) == 2600 + 1600  # 100 ms later at 16 kHz
    for k in range(CLOCK_READINGS):  # only the last readings count
        clock.add(10**9 + k * 10**7, 10**9 + k * 10**7 + 5_000_000, 50_000 + k, 16000)
    assert clock.at(10**9 + 2_500_000) == 50_000
    clock.clear()
    assert clock.at(0) is None
