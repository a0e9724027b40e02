"""One client connection of a service: its protocol state, its socket, and its outbox.

Replies (and the handshake's messages) are written by :meth:`Session.send` at once — behind
whatever already waits in the outbox, so every message reaches the client in the order it was
made: on a plain TCP socket straight to its file descriptor in one system call when the socket
takes it all (the usual case: no trip through trio's scheduler), else through the stream under
a lock, for at most ``send_timeout_s`` without progress before the client is closed as too
slow.
Requests are read the same way: one ``read`` when bytes are waiting, trio is asked to wait only
when none are.  Events go through the outbox (:meth:`Session.post`), drained by the session's
writer task, never waiting: a *droppable* event is dropped when ``out_queue`` messages already
wait (the caller counts it), any other message closes a client that lets more than
``max_backlog`` bytes pile up; :meth:`Session.post_bulk` waits while more than
``bulk_backlog`` bytes wait (backpressure for a stream of data).  Over TLS the same rules hold,
through the TLS stream.
"""

from __future__ import annotations

import logging
import os
import socket
from collections import deque
from typing import Any

import trio

from protocol.connection import Connection, State
from protocol.errors import ErrorCode, ProtocolError
from protocol.events import NEED_DATA

log = logging.getLogger("service")

#: Bytes asked of the socket per read.
READ_SIZE: int = 65536


class ClientGone(Exception):
    """The client hung up while its request waited; its handler just ends."""


class Session:
    """One client connection (made by the service for each accepted connection)."""

    def __init__(
        self,
        sid: int,
        peer: str,
        stream: trio.abc.Stream | None,
        sock: trio.socket.SocketType,
        conn: Connection,
        config: Any,
        stats: dict[str, int],
        cancel: trio.CancelScope,
        *,
        plain: bool = True,
    ) -> None:
        self.id = sid
        self.peer = peer
        self._stream = stream
        #: the TCP socket (under TLS too, for peeking at a hang-up)
        self.socket = sock
        self.conn = conn
        self.config = config
        self.stats = stats
        #: cancelling it ends the session
        self.cancel = cancel
        #: the client's name from its hello
        self.name = ""
        #: requests answered since this client's handler last let other tasks run
        self.unyielded = 0
        #: requests being answered (services that answer concurrently)
        self.outstanding = 0
        #: droppable events dropped since the last one delivered
        self.events_dropped = 0
        #: True once the session is over (or being closed)
        self.closed = False
        #: the socket's descriptor for direct reads and writes; -1 under TLS.  It stays valid
        #: until the service closes the stream, after the session's last read and write.
        self.fd = sock.fileno() if plain else -1
        self._send_lock = trio.Lock()
        self._queue: deque[bytes] = deque()
        self._backlog = 0
        self._wake = trio.Event()
        self._drained = trio.Event()
        self._finishing = False

    @property
    def stream(self) -> trio.abc.Stream:
        """The stream over the socket (the TLS stream under TLS); made when first needed."""
        if self._stream is None:
            self._stream = trio.SocketStream(self.socket)
        return self._stream

    @property
    def open(self) -> bool:
        """Whether the handshake is done and the session not over."""
        return self.conn.state is State.OPEN and not self.closed

    def close(self, why: str | None = None) -> None:
        """End the session (from any task)."""
        if why is not None and not self.closed:
            log.info("client %d (%s): %s", self.id, self.peer, why)
        self.closed = True
        self._drained.set()
        self.cancel.cancel()

    # -- reading -------------------------------------------------------------------------------
    async def next_event(self) -> Any:
        """The next message from the client (``ConnectionClosed`` at EOF); ProtocolError if
        it is malformed or a half frame stalls for ``partial_frame_timeout_s``."""
        conn = self.conn
        fd = self.fd
        while True:
            event = conn.next_event()
            if event is not NEED_DATA:
                return event
            if fd < 0:
                await self.receive()
                continue
            # what receive() does, without a coroutine per read (one per request otherwise)
            data: bytes | bytearray
            try:
                data = os.read(fd, READ_SIZE)
            except BlockingIOError:
                data = await self._wait_and_receive()
            except OSError:
                data = b""
            conn.receive_data(data)

    async def receive(self) -> None:
        """Read more bytes into the connection (``b""`` at EOF; a reset reads as EOF)."""
        data: bytes | bytearray
        if self.fd >= 0:
            try:
                data = os.read(self.fd, READ_SIZE)
            except BlockingIOError:
                data = await self._wait_and_receive()
            except OSError:
                data = b""
        else:
            data = await self._wait_and_receive()
        self.conn.receive_data(data)

    async def _wait_and_receive(self) -> bytes | bytearray:
        """Wait until bytes come, then read; BadLength if a half frame stalls."""
        self.unyielded = 0  # waiting lets the other tasks run
        buffered = self.conn.buffered
        if not buffered:  # between frames a client may stay silent as long as it likes
            return await self._read_when_ready()
        timeout = self.config.partial_frame_timeout_s
        with trio.move_on_after(timeout):
            return await self._read_when_ready()
        raise ProtocolError(
            ErrorCode.BadLength,
            f"incomplete frame: {buffered} bytes, then nothing for {timeout:g} s",
            fatal=True,
        )

    async def _read_when_ready(self) -> bytes | bytearray:
        fd = self.fd
        if fd < 0:
            try:
                return await self.stream.receive_some(READ_SIZE)
            except (trio.BrokenResourceError, trio.ClosedResourceError, OSError):
                return b""
        while True:
            try:
                await trio.lowlevel.wait_readable(fd)
            except trio.ClosedResourceError:
                return b""
            try:
                return os.read(fd, READ_SIZE)
            except BlockingIOError:
                continue
            except OSError:
                return b""

    async def peer_hung_up(self) -> bool:
        """Wait until the client sends more (False) or hangs up (True), reading nothing."""
        try:
            data = await self.socket.recv(1, socket.MSG_PEEK)
        except (OSError, trio.ClosedResourceError):
            return True
        return not data

    # -- writing -------------------------------------------------------------------------------
    async def send(self, message: Any) -> None:
        """Encode ``message`` and write it now, in order with everything else written."""
        data = self.conn.send(message)
        if self._queue:
            await self.write(data)
        else:  # what write() does, without a coroutine more per reply
            sent = self._write_at_once(data)
            if sent != len(data):
                await self._write_rest(data, sent)

    async def write(self, data: bytes) -> None:
        """Write bytes now, after whatever waits in the outbox (so the client reads messages
        in the order they were made); close the client if its socket accepts nothing for too
        long."""
        if self._queue:
            if self._enqueue(data):
                while self._backlog > self.config.bulk_backlog and not self.closed:
                    self._drained = trio.Event()
                    await self._drained.wait()
            return
        await self._write_now(data)

    async def _write_now(self, data: bytes) -> None:
        sent = self._write_at_once(data)
        if sent != len(data):
            await self._write_rest(data, sent)

    def _write_at_once(self, data: bytes) -> int:
        """The fast path: the bytes of ``data`` the socket took in one system call, without a
        trip through the scheduler (nothing awaits here, so nothing interleaves); -1 where it
        cannot be tried (TLS, or another task is writing); all of it if the peer is gone (the
        session is then closed)."""
        if self.fd < 0 or self._send_lock.locked():
            return -1
        try:
            return os.write(self.fd, data)
        except BlockingIOError:
            return 0
        except OSError:
            self.close()  # the peer is gone
            return len(data)

    async def _write_rest(self, data: bytes, sent: int) -> None:
        """Write what :meth:`_write_at_once` did not (``sent`` bytes of ``data`` are out)."""
        lock = self._send_lock
        if sent < 0:
            async with lock:
                await self._send_rest(data)
            return
        lock.acquire_nowait()  # still free: no await since it was checked; the rest follows
        try:
            await self._send_rest(data[sent:])
        finally:
            lock.release()

    async def _send_rest(self, data: bytes) -> None:
        timeout = self.config.send_timeout_s
        with trio.move_on_after(timeout) as scope:
            try:
                await self.stream.send_all(data)
            except (trio.BrokenResourceError, trio.ClosedResourceError, OSError):
                self.close()  # the peer is gone
                return
        if scope.cancelled_caught:
            self.stats["closed_slow"] += 1
            self.close(f"read nothing for {timeout:.1f} s: closed")

    def post(self, message: Any, *, droppable: bool = False) -> bool:
        """Queue ``message`` for the writer task without waiting; False if it was not queued
        (dropped, unencodable, or the session is over).  See the module docstring."""
        if self.closed or self._finishing:
            return False
        if droppable and len(self._queue) >= self.config.out_queue:
            return False
        try:
            data = self.conn.send(message)
        except ProtocolError as exc:
            log.warning("cannot send %s to client %d: %s", type(message).__name__, self.id, exc)
            return False
        return self._enqueue(data)

    def _enqueue(self, data: bytes) -> bool:
        if self._backlog + len(data) > self.config.max_backlog:
            self.stats["closed_slow"] += 1
            self.close(f"{self._backlog} bytes unread: closed")
            return False
        self._queue.append(data)
        self._backlog += len(data)
        self._wake.set()
        return True

    async def post_bulk(self, message: Any) -> bool:
        """Queue one message of a stream, first waiting while the client is behind."""
        while self._backlog > self.config.bulk_backlog and not self.closed:
            self._drained = trio.Event()
            await self._drained.wait()
        return self.post(message)

    def finish(self) -> None:
        """No more messages: the writer task writes what is queued, then ends."""
        self._finishing = True
        self._wake.set()

    async def writer(self) -> None:
        """The session's writer task: drain the outbox until :meth:`finish`."""
        queue = self._queue
        bulk = self.config.bulk_backlog
        while True:
            while queue and not self.closed:
                data = queue[0]
                await self._write_now(data)
                queue.popleft()
                self._backlog -= len(data)
                if self._backlog <= bulk:
                    self._drained.set()
            if self._finishing or self.closed:
                return
            self._wake = trio.Event()
            await self._wake.wait()


__all__ = ["READ_SIZE", "ClientGone", "Session"]
