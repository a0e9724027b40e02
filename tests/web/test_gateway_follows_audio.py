"""The web gateway in-process follows a restarted audio server back by itself (a new clock: the
pages are told ``epoch``), and says so in its status lines."""

from __future__ import annotations

import logging

import pytest
import trio

from audioserver.server import ServerConfig, serve
from bench.rig.processes import free_ports
from facesynth.web.gateway import WebConfig, serve_web
from ttsd.daemon import TtsDaemon
from ttsd.daemon_config import DaemonConfig

pytestmark = pytest.mark.timeout(120)


def test_the_gateway_follows_a_restarted_audio_server(caplog: pytest.LogCaptureFixture) -> None:
    audio_port, tts_port = free_ports(2)
    caplog.set_level(logging.INFO)

    async def audio_server(scope: trio.CancelScope, task_status=trio.TASK_STATUS_IGNORED):
        with scope:
            await serve(ServerConfig(host="127.0.0.1", port=audio_port), task_status=task_status)

    async def main() -> tuple[int, int]:
        async with trio.open_nursery() as nursery:
            first_server = trio.CancelScope()
            await nursery.start(audio_server, first_server)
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
            before = gateway.audio
            with trio.fail_after(10):
                while gateway.reading.time < 800:  # its clock is followed
                    await trio.sleep(0.05)
            first_server.cancel()  # the audio server goes away ...
            with trio.fail_after(10):
                while gateway.audio is not None:
                    await trio.sleep(0.02)
            await trio.sleep(0.3)
            await nursery.start(audio_server, trio.CancelScope())  # ... and comes back
            with trio.fail_after(20):
                while gateway.audio is None or gateway.audio is before:
                    await trio.sleep(0.05)
            start = gateway.reading.time
            with trio.fail_after(10):
                while gateway.reading.time < start + 800:  # the new clock, followed
                    await trio.sleep(0.05)
            end = gateway.reading.time
            nursery.cancel_scope.cancel()
        return start, end

    start, end = trio.run(main)
    assert end > start
    said = [r.getMessage() for r in caplog.records]
    assert any(m.startswith("lost the audio server (") for m in said), said
    assert "reconnected to the audio server; its clock starts afresh" in said, said
