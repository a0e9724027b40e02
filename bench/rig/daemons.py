"""Both daemons in-process on trio, on free ports of 127.0.0.1, and a relay that records what a
client sends."""

from __future__ import annotations

import functools
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from dataclasses import dataclass, field
from typing import Any

import trio

from audioserver.server import AudioServer, ServerConfig, serve
from ttsd.daemon import TtsDaemon
from ttsd.daemon_config import DaemonConfig


@dataclass
class Daemons:
    audio: AudioServer
    tts: TtsDaemon | None
    _nursery: trio.Nursery | None = None
    _tts_config: dict[str, Any] = field(default_factory=dict)
    _tts_ended: trio.Event | None = None
    _tts_scope: trio.CancelScope | None = None

    @property
    def audio_port(self) -> int:
        return self.audio.port

    @property
    def tts_port(self) -> int:
        assert self.tts is not None
        return self.tts.port

    async def _start_tts(self, port: int) -> None:
        assert self._nursery is not None
        config = DaemonConfig(
            port=port, audioserver=("127.0.0.1", self.audio.port), **self._tts_config
        )
        self.tts = TtsDaemon(config)
        self._tts_scope, self._tts_ended = trio.CancelScope(), trio.Event()
        await self._nursery.start(self._serve_tts, self.tts, self._tts_scope, self._tts_ended)

    @staticmethod
    async def _serve_tts(
        daemon: TtsDaemon,
        scope: trio.CancelScope,
        ended: trio.Event,
        task_status: Any = trio.TASK_STATUS_IGNORED,
    ) -> None:
        try:
            with scope:
                await daemon.serve(task_status=task_status)
        finally:
            ended.set()

    async def restart_tts(self, down_s: float = 0.5) -> None:
        """ttsd goes away (its clients' connections end), and ``down_s`` later a fresh one
        listens on the same port: what a client that follows ttsd back must survive."""
        assert self._tts_scope is not None and self._tts_ended is not None
        port = self.tts_port
        self._tts_scope.cancel()
        await self._tts_ended.wait()
        await trio.sleep(down_s)
        await self._start_tts(port)


@asynccontextmanager
async def daemons(
    *, tts: bool = True, audio_config: dict[str, Any] | None = None, **tts_config: Any
) -> AsyncIterator[Daemons]:
    """A loopback audio server (and ttsd on it, with ``tts_config``: not preloaded unless it
    says ``preload=True``); cancelled on exit."""
    async with trio.open_nursery() as nursery:
        audio = await nursery.start(serve, ServerConfig(port=0, **(audio_config or {})))
        tts_config.setdefault("preload", False)
        rig = Daemons(audio, None, nursery, tts_config)
        if tts:
            await rig._start_tts(tts_config.pop("port", 0))
        try:
            yield rig
        finally:
            nursery.cancel_scope.cancel()


class Relay:
    """A TCP relay to ``port`` that keeps every byte clients sent through it."""

    def __init__(self, port: int) -> None:
        self.target = port
        self.port = 0
        self.sent = bytearray()

    async def start(self, nursery: trio.Nursery) -> None:
        listeners = await nursery.start(
            functools.partial(trio.serve_tcp, self._handle, 0, host="127.0.0.1")
        )
        self.port = listeners[0].socket.getsockname()[1]

    async def _handle(self, client: trio.SocketStream) -> None:
        async with client, await trio.open_tcp_stream("127.0.0.1", self.target) as server:

            async def pump(src: trio.SocketStream, dst: trio.SocketStream, keep: bool) -> None:
                try:
                    async for chunk in src:
                        if keep:
                            self.sent += chunk
                        await dst.send_all(chunk)
                except (trio.BrokenResourceError, trio.ClosedResourceError):
                    pass
                nursery.cancel_scope.cancel()

            async with trio.open_nursery() as nursery:
                nursery.start_soon(pump, client, server, True)
                nursery.start_soon(pump, server, client, False)
