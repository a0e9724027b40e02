"""Running a server in-process for a test, and a raw client over the sans-IO connection."""

from __future__ import annotations

import struct
import subprocess
from collections.abc import Awaitable, Callable
from pathlib import Path
from typing import Any

import msgpack
import numpy as np
import pytest
import trio

from audioserver.server import AudioServer, ServerConfig, serve
from bench.rig.processes import start_server
from protocol.audio_ops import AUDIO_PROTOCOL, AUDIO_PROTOCOL_VERSION
from protocol.auth import token_proof
from protocol.connection import Connection, Role
from protocol.events import NEED_DATA, Auth, Challenge, ConnectionClosed, ErrorReply, Hello, Request

TEST_TIMEOUT_S = 30.0


def run_server(
    test: Callable[[AudioServer], Awaitable[Any]],
    *,
    timeout_s: float = TEST_TIMEOUT_S,
    **config: Any,
) -> Any:
    """trio.run ``test(server)`` with a server on a free port; cancel the server afterwards."""
    config.setdefault("port", 0)

    async def main() -> Any:
        with trio.fail_after(timeout_s):
            async with trio.open_nursery() as nursery:
                server = await nursery.start(serve, ServerConfig(**config))
                result = await test(server)
                nursery.cancel_scope.cancel()
        return result

    return trio.run(main)


class RawClient:
    """A client speaking the protocol by hand, able to send anything at all."""

    def __init__(self, stream: trio.SocketStream) -> None:
        self.stream = stream
        self.conn = Connection(Role.CLIENT, protocol=AUDIO_PROTOCOL, version=AUDIO_PROTOCOL_VERSION)
        self.next_id = 1

    @classmethod
    async def open(cls, port: int, *, hello: bool = True, host: str = "127.0.0.1") -> RawClient:
        client = cls(await trio.open_tcp_stream(host, port))
        if hello:
            await client.stream.send_all(
                client.conn.send(Hello(AUDIO_PROTOCOL, AUDIO_PROTOCOL_VERSION, "raw"))
            )
        return client

    async def answer(self, token: str | None) -> Any:
        """The server's answer to the hello, answering a challenge with ``token``'s proof."""
        event = await self.next()
        if isinstance(event, Challenge):
            proof = None if token is None else token_proof(token, event.nonce, AUDIO_PROTOCOL)
            await self.stream.send_all(self.conn.send(Auth(proof)))
            event = await self.next()
        return event

    async def next(self) -> Any:
        """The next message from the server (ConnectionClosed at EOF)."""
        while True:
            event = self.conn.next_event()
            if event is not NEED_DATA:
                return event
            try:
                data = await self.stream.receive_some(65536)
            except trio.BrokenResourceError:
                data = b""
            self.conn.receive_data(data)

    async def request(self, op: str, **args: Any) -> Any:
        """Send one request (checked only for framing) and return its answer."""
        rid = self.next_id
        self.next_id += 1
        await self.stream.send_all(self.conn.send(Request(rid, op, args)))
        while True:
            event = await self.next()
            if getattr(event, "id", None) == rid or isinstance(event, ConnectionClosed):
                return event
            if isinstance(event, ErrorReply) and event.id is None:
                return event

    async def send_raw(self, data: bytes) -> None:
        await self.stream.send_all(data)


def start_soundcard_server(
    env: dict[str, str], tmp: Path, *extra: str
) -> tuple[subprocess.Popen, int, str]:
    """``decface server --device sounddevice --output pulse`` on a free port, started by the
    rig (:func:`bench.rig.processes.start_server`, its log ``tmp/server.log``) in ``env`` (a
    private PulseAudio's); returns the process, its port and its banner line."""
    try:
        proc, address = start_server(
            tmp, ("--device", "sounddevice", "--output", "pulse", *extra), env=env
        )
    except RuntimeError as exc:
        pytest.fail(f"server did not start: {exc}")
    log = (tmp / "server.log").read_text()
    banner = next(line for line in log.splitlines() if "listening on" in line)
    return proc, int(address.rsplit(":", 1)[1]), banner


def col(values: Any) -> np.ndarray:
    """``values`` as one channel of float32 samples, shape (frames, 1)."""
    return np.asarray(values, dtype=np.float32).reshape(-1, 1)


async def read_until_closed(stream: trio.SocketStream, limit: float = 5.0) -> bytes:
    """Everything the server sends until it closes the connection (fails after ``limit`` s)."""
    chunks = []
    with trio.fail_after(limit):
        while True:
            try:
                data = await stream.receive_some(65536)
            except trio.BrokenResourceError:
                break
            if not data:
                break
            chunks.append(data)
    return b"".join(chunks)


def decode_frames(data: bytes) -> list[dict[str, Any]]:
    """Split raw server output into decoded messages."""
    out = []
    while len(data) >= 4:
        (n,) = struct.unpack(">I", data[:4])
        out.append(msgpack.unpackb(data[4 : 4 + n], raw=False))
        data = data[4 + n :]
    return out
