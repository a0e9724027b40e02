"""The client base of every DECface service (trio): connect, handshake, pipelined calls.

A :class:`Client` subclass sets ``protocol``, ``version``, ``what`` (how messages name the
service), ``default_port``, ``env_var`` and ``hint`` (what to do when it is unreachable) and
writes its ops as methods over :meth:`Client._call` (a :class:`Call`: op, arguments, and how
the result map becomes a typed value; it and the rest that the blocking client shares are
:mod:`service.client_base`'s, which loads no trio).

Requests are pipelined: any number of tasks may call methods at once, each request carries its
own id and the answers are matched by id.  There is no background task: whichever task is
waiting for an answer reads the socket for everyone, hands each answer to its waiter and queues
events (or routes them, :meth:`Client._route_event`), then passes the reading to another waiter
when its own answer has come.  So the client needs no nursery, yet answers reach their callers
with one task switch.  On plain TCP the socket is taken out of trio's stream and used directly
(a round trip is one trip through the scheduler); over TLS the SSL stream is used.

Errors are one family (:mod:`service.errors`): a refused request raises :class:`ServiceError`
with the protocol's code; :class:`Unreachable`, :class:`Refused` and :class:`ConnectionLost`
say what happened to the connection, naming the service and its address.  Cancelling a call
while it waits for its answer is safe (the late answer is discarded); cancelling it in the
middle of sending its request closes the connection, as the stream would otherwise hold half a
frame.
"""

from __future__ import annotations

import itertools
import socket
import ssl
from collections import deque
from collections.abc import AsyncIterator, Awaitable, Callable, Generator
from typing import Any, Generic, Self, TypeVar

import trio

from protocol.auth import token_proof
from protocol.connection import Connection, Role
from protocol.errors import ErrorCode, ProtocolError
from protocol.events import (
    NEED_DATA,
    Auth,
    Challenge,
    ConnectionClosed,
    ErrorReply,
    Event,
    Hello,
    Reply,
    Request,
    Welcome,
)
from protocol.framing import DEFAULT_MAX_FRAME
from service.address import format_address, parse_address
from service.client_base import (
    CONNECT_TIMEOUT_S,
    EVENT_BUFFER,
    HANDSHAKE_RETRIES,
    READ_SIZE,
    RETRY_FIRST_S,
    SERVICES,
    Call,
    ServiceIdentity,
    mismatch_message,
)
from service.errors import ConnectionLost, LinkError, Refused, ServiceError, Unreachable
from service.tls import ClientTls

#: Why a connection closed: part of a frame may be out, so the stream can no longer be trusted.
_CANCELLED_MID_SEND = "a request was cancelled while being sent; connection closed"


class _Dropped(Exception):
    """The server hung up before answering the hello (tried again by :meth:`Client._open`)."""

    def __init__(self, message: str) -> None:
        super().__init__(message)
        self.message = message


class _Waiter:
    """One task waiting for an answer (or for events).  Its ``wake`` event is made only when
    it has to wait for another task's reading (:meth:`sleep`): a lone caller reads its answer
    itself, and a get_time per frame should not build a trio.Event it never waits on."""

    __slots__ = ("_wake", "done", "result", "error")

    def __init__(self) -> None:
        self._wake: trio.Event | None = None
        self.done = False
        self.result: dict[str, Any] | None = None
        self.error: ServiceError | None = None

    def wake(self) -> None:
        """Let the task go on (it looks again at what it waits for)."""
        if self._wake is not None:
            self._wake.set()

    async def sleep(self) -> None:
        """Wait until :meth:`wake` (a wake that came before is not lost: the task looks at
        ``done`` / the queue before sleeping, and nothing else runs in between)."""
        self._wake = trio.Event()
        try:
            await self._wake.wait()
        finally:
            self._wake = None


C = TypeVar("C", bound="Client")


class Connecting(Generic[C]):
    """What :meth:`Client.connect` returns: awaitable, or an async context manager."""

    def __init__(self, opener: Callable[[], Awaitable[C]]) -> None:
        self._opener = opener
        self._client: C | None = None

    def __await__(self) -> Generator[Any, None, C]:
        return self._opener().__await__()

    async def __aenter__(self) -> C:
        self._client = await self._opener()
        return self._client

    async def __aexit__(self, *exc: object) -> None:
        if self._client is not None:
            await self._client.aclose()


class Client(ServiceIdentity):
    """A connection to a DECface service; see the module docstring."""

    def __init__(
        self,
        sock: socket.socket | None,
        stream: trio.abc.Stream | None,
        conn: Connection,
        where: str,
    ) -> None:
        self._sock = sock
        self._stream = stream
        self._conn = conn
        #: ``HOST:PORT`` of the service (for messages)
        self.where = where
        self._ids = itertools.count(1)
        self._pending: dict[int, _Waiter] = {}
        self._event_waiters: set[_Waiter] = set()
        self._events: deque[Event] = deque()
        self._send_lock = trio.StrictFIFOLock()
        self._reading = False
        self._failure: LinkError | None = None
        self._closed = False
        #: Events dropped because more than EVENT_BUFFER were waiting to be read.
        self.events_dropped = 0
        #: The server's welcome: ``server`` name, ``info`` map, ``devices`` list.
        self.welcome: Welcome | None = None

    # -- opening and closing -------------------------------------------------------------------
    @classmethod
    def address(cls, host: str | None, port: int | None) -> tuple[str, int]:
        """Where to connect: ``host`` may be ``"HOST:PORT"`` (then ``port`` is None); both None
        means ``$env_var``, else 127.0.0.1 at the default port."""
        if port is None:
            return parse_address(
                host, default_port=cls.default_port, env_var=cls.env_var, what=f"{cls.what} address"
            )
        return host or "127.0.0.1", port

    @classmethod
    def connect(
        cls,
        host: str | None = None,
        port: int | None = None,
        *,
        client_name: str = "decface",
        token: str | None = None,
        timeout: float = CONNECT_TIMEOUT_S,
        max_frame_size: int = DEFAULT_MAX_FRAME,
        tls: ClientTls | None = None,
    ) -> Connecting[Self]:
        """Connect and shake hands (proving ``token`` if the server asks).  ``host`` may be
        ``"HOST:PORT"`` (then omit ``port``); both omitted means ``$env_var``, else the default
        address.  Use ``await`` or ``async with``."""
        host, port = cls.address(host, port)

        async def opener() -> Self:
            return await cls._open(host, port, client_name, token, timeout, max_frame_size, tls)

        return Connecting(opener)

    @classmethod
    async def _open(
        cls,
        host: str,
        port: int,
        client_name: str,
        token: str | None,
        timeout: float,
        max_frame_size: int,
        tls: ClientTls | None,
    ) -> Self:
        """Connect and shake hands; a connection the server closed before answering the hello
        (dropped from its pending budget by a flood of newer ones) is tried again, a few times,
        within ``timeout``."""
        deadline = trio.current_time() + timeout
        delay = RETRY_FIRST_S
        for attempt in range(HANDSHAKE_RETRIES + 1):
            try:
                return await cls._open_once(
                    host, port, client_name, token, timeout, max_frame_size, tls, deadline
                )
            except _Dropped as dropped:
                if attempt == HANDSHAKE_RETRIES or trio.current_time() + delay > deadline:
                    raise ConnectionLost(None, dropped.message) from None
            await trio.sleep(delay)
            delay *= 2
        raise AssertionError("unreachable")  # the loop returns or raises

    @classmethod
    async def _open_once(
        cls,
        host: str,
        port: int,
        client_name: str,
        token: str | None,
        timeout: float,
        max_frame_size: int,
        tls: ClientTls | None,
        deadline: float,
    ) -> Self:
        where = format_address(host, port)
        try:
            with trio.fail_at(deadline):
                stream = await trio.open_tcp_stream(host, port)
        except trio.TooSlowError:
            raise Unreachable(
                None, f"no answer from {cls.what} at {where} within {timeout:g} s"
            ) from None
        except OSError as exc:
            raise Unreachable(
                None,
                f"cannot reach {cls.what} at {where}: "
                f"{exc.strerror or exc}" + (f" ({cls.hint})" if cls.hint else ""),
            ) from None
        conn = Connection(
            Role.CLIENT, protocol=cls.protocol, version=cls.version, max_frame_size=max_frame_size
        )
        if tls is None:
            # Take the plain socket out of trio's stream: sending a small request and reading
            # the answer then cost one trip through trio's scheduler instead of three or four.
            sock = socket.socket(fileno=stream.socket.detach())
            sock.setblocking(False)
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            client = cls(sock, None, conn, where)
        else:
            client = cls(
                None,
                trio.SSLStream(stream, tls.context(), server_hostname=tls.server_name or host),
                conn,
                where,
            )
        try:
            with trio.fail_at(deadline):
                if tls is not None:
                    await client._start_tls()
                await client._handshake(Hello(cls.protocol, cls.version, client_name), token)
        except trio.TooSlowError:
            await client.aclose()
            raise Unreachable(
                None, f"{cls.what} at {where} did not answer the handshake within {timeout:g} s"
            ) from None
        except BaseException:
            await client.aclose()
            raise
        return client

    async def _start_tls(self) -> None:
        assert isinstance(self._stream, trio.SSLStream)
        try:
            await self._stream.do_handshake()
        except (trio.BrokenResourceError, trio.ClosedResourceError) as exc:
            cause = exc.__cause__ or exc
            if isinstance(cause, ssl.SSLCertVerificationError):
                why = f"its certificate does not verify ({cause.verify_message or cause})"
            else:
                why = f"{cause} (does it speak TLS? it needs --tls-cert and --tls-key)"
            raise Refused(
                ErrorCode.BadAccess, f"TLS with {self.what} at {self.where} failed: {why}"
            ) from None

    async def _handshake(self, hello: Hello, token: str | None) -> None:
        await self._send(self._conn.send(hello))
        while True:
            try:
                event = self._conn.next_event()
            except ProtocolError as exc:
                raise Refused(
                    exc.code,
                    self._mismatch(exc.message)
                    if exc.code is ErrorCode.BadMatch
                    else f"{self.where} is not {self.what}: {exc.message}",
                ) from None
            if event is NEED_DATA:
                try:
                    chunk = await self._recv()
                except (trio.BrokenResourceError, trio.ClosedResourceError, OSError) as exc:
                    raise _Dropped(
                        f"connection to {self.what} at {self.where} lost during "
                        f"the handshake: {exc}"
                    ) from None
                self._conn.receive_data(chunk)
                continue
            if isinstance(event, Challenge):
                proof = None if token is None else token_proof(token, event.nonce, self.protocol)
                await self._send(self._conn.send(Auth(proof)))
                continue
            if isinstance(event, Welcome):
                self.welcome = event
                return
            if isinstance(event, ErrorReply):
                message = event.message
                if event.code is ErrorCode.BadMatch:
                    message = self._mismatch(message)
                raise Refused(event.code, f"{self.what} at {self.where} refused: {message}")
            hint = "" if self._stream is not None else " (if it speaks TLS, connect with --tls)"
            raise _Dropped(
                f"{self.what} at {self.where} closed the connection during the handshake{hint}"
            )

    async def aclose(self) -> None:
        """Close the connection; calls still waiting get :class:`ConnectionLost`."""
        if not self._closed:
            self._closed = True
            self._fail(ConnectionLost(None, "the client closed the connection"))
            if self._sock is not None:
                trio.lowlevel.notify_closing(self._sock)
                self._sock.close()
            if self._stream is not None:
                with trio.CancelScope(shield=True), trio.move_on_after(1.0):
                    try:
                        await self._stream.aclose()
                    except (trio.BrokenResourceError, trio.ClosedResourceError, OSError):
                        pass
        await trio.lowlevel.checkpoint()

    async def __aenter__(self) -> Self:
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.aclose()

    # -- what the server said at the handshake -------------------------------------------------
    @property
    def server_name(self) -> str:
        return self.welcome.server if self.welcome else ""

    @property
    def info(self) -> dict[str, Any]:
        return dict(self.welcome.info) if self.welcome else {}

    @property
    def devices(self) -> list[dict[str, Any]]:
        """Device maps from the welcome."""
        return list(self.welcome.devices) if self.welcome else []

    @property
    def closed(self) -> bool:
        """True once the connection is closed or lost."""
        return self._failure is not None

    # -- calls and events ----------------------------------------------------------------------
    async def request(self, op: str, args: dict[str, Any] | None = None) -> dict[str, Any]:
        """Any op by name with raw arguments; returns the raw result map (for tools, tests)."""
        return await self._roundtrip(op, dict(args or {}))

    async def next_event(self) -> Event:
        """The next event (oldest first), waiting for one if none is queued."""
        waiter = _Waiter()
        self._event_waiters.add(waiter)
        try:
            while True:
                if self._events:
                    return self._events.popleft()
                if self._failure is not None:
                    raise self._failure
                if self._reading:
                    await waiter.sleep()
                    continue
                await self._read_until(lambda: bool(self._events))
        finally:
            self._event_waiters.discard(waiter)

    async def events(self) -> AsyncIterator[Event]:
        """Events as they come; ends when this client is closed (one consumer)."""
        while True:
            try:
                event = await self.next_event()
            except LinkError:
                if self._closed:
                    return
                raise
            yield event

    def _route_event(self, event: Event) -> bool:
        """A subclass may take an event for itself (True) instead of queueing it."""
        return False

    # -- the machinery -------------------------------------------------------------------------
    async def _call(self, call: Call) -> Any:
        return call.parse(await self._roundtrip(call.op, call.args))

    async def _roundtrip(
        self, op: str, args: dict[str, Any], rid: int | None = None
    ) -> dict[str, Any]:
        """Send one request (id ``rid``, default the next) and wait for its result map."""
        await trio.lowlevel.checkpoint_if_cancelled()
        if self._failure is not None:
            raise self._failure
        if rid is None:
            rid = next(self._ids)
        try:
            data = self._conn.send(Request(rid, op, args))
        except ProtocolError as exc:
            raise ServiceError(exc.code, exc.message) from None
        waiter = _Waiter()
        self._pending[rid] = waiter
        try:
            sent = self._send_at_once(data)  # (what _send does, without its coroutine)
            if sent != len(data):
                await self._send_rest(data[sent:] if sent > 0 else data)
            while not waiter.done:
                if self._reading:
                    await waiter.sleep()
                else:
                    await self._read_until(lambda: waiter.done)
        finally:
            self._pending.pop(rid, None)
        if waiter.error is not None:
            raise waiter.error
        assert waiter.result is not None
        return waiter.result

    def _lost(self, why: object) -> ConnectionLost:
        return ConnectionLost(None, f"connection to {self.what} at {self.where} lost: {why}")

    async def _send(self, data: bytes) -> None:
        """Write one or more whole frames; only this task writes until they are all out."""
        sent = self._send_at_once(data)
        if sent != len(data):
            await self._send_rest(data[sent:] if sent > 0 else data)

    def _send_at_once(self, data: bytes) -> int:
        """The usual case: nobody else is sending and the socket takes it all in one system
        call, with no await (so nothing interleaves, and no lock is needed).  The bytes sent;
        -1 where it cannot be tried (TLS, another task sending, a failed connection)."""
        sock = self._sock
        if sock is None or self._failure is not None or self._send_lock.locked():
            return -1
        try:
            return sock.send(data)
        except BlockingIOError:
            return 0
        except OSError as exc:
            raise self._fail(self._lost(exc)) from None

    async def _send_rest(self, data: bytes) -> None:
        """Write ``data`` under the send lock (after a partial :meth:`_send_at_once` the lock
        is still free: nothing awaited since, so the rest follows in order)."""
        lock = self._send_lock
        sock = self._sock
        try:
            lock.acquire_nowait()  # nobody else is sending: no scheduling trip
        except trio.WouldBlock:
            await lock.acquire()
        try:
            if self._failure is not None:
                raise self._failure
            if self._stream is not None:
                try:
                    await self._stream.send_all(data)
                except trio.Cancelled:
                    self._fail(ConnectionLost(None, _CANCELLED_MID_SEND))
                    raise
                except (trio.BrokenResourceError, trio.ClosedResourceError, OSError) as exc:
                    raise self._fail(self._lost(exc)) from None
                return
            assert sock is not None
            view = memoryview(data)
            while view:
                try:
                    view = view[sock.send(view) :]
                except BlockingIOError:
                    pass
                except OSError as exc:
                    raise self._fail(self._lost(exc)) from None
                if not view:
                    break
                try:
                    await trio.lowlevel.wait_writable(sock)
                except trio.Cancelled:
                    # Part of a frame may be out: the stream can no longer be trusted.
                    self._fail(ConnectionLost(None, _CANCELLED_MID_SEND))
                    raise
                except trio.ClosedResourceError:
                    raise self._failure or ConnectionLost(None, "closed") from None
        finally:
            lock.release()

    async def _recv(self) -> bytes | bytearray:
        """Bytes from the server (``b""`` at EOF), waiting for them through trio."""
        if self._stream is not None:
            return await self._stream.receive_some(READ_SIZE)
        sock = self._sock
        assert sock is not None
        while True:
            try:
                return sock.recv(READ_SIZE)
            except BlockingIOError:
                await trio.lowlevel.wait_readable(sock)

    async def _read_until(self, ready: Callable[[], bool]) -> None:
        """Be the reader until ``ready()`` or the connection fails, then let another read."""
        self._reading = True
        sock = self._sock
        try:
            while not ready() and self._failure is None:
                try:
                    if sock is None:
                        chunk = await self._recv()
                    else:  # what _recv does, without a coroutine per read
                        try:
                            chunk = sock.recv(READ_SIZE)
                        except BlockingIOError:
                            await trio.lowlevel.wait_readable(sock)
                            continue
                except (trio.BrokenResourceError, trio.ClosedResourceError, OSError) as exc:
                    self._fail(self._lost(exc))
                    break
                self._conn.receive_data(chunk)
                self._dispatch()
        finally:
            self._reading = False
            self._wake_all()

    def _dispatch(self) -> None:
        """Hand every complete message received to its waiter; queue events."""
        while self._failure is None:
            try:
                event = self._conn.next_event()
            except ProtocolError as exc:
                if exc.fatal:
                    self._fail(
                        ConnectionLost(
                            exc.code,
                            f"protocol error from {self.what} at {self.where}: {exc.message}",
                        )
                    )
                    return
                continue
            if event is NEED_DATA:
                return
            if isinstance(event, Reply):
                waiter = self._pending.get(event.id)
                if waiter is not None:
                    waiter.result, waiter.done = event.result, True
                    waiter.wake()
            elif isinstance(event, ErrorReply):
                if event.id is None:
                    self._fail(
                        ConnectionLost(
                            event.code,
                            f"{self.what} at {self.where} closed the connection: {event.message}",
                        )
                    )
                    return
                waiter = self._pending.get(event.id)
                if waiter is not None:
                    waiter.error, waiter.done = ServiceError(event.code, event.message), True
                    waiter.wake()
            elif isinstance(event, Event):
                if self._route_event(event):
                    continue
                if len(self._events) >= EVENT_BUFFER:
                    self._events.popleft()
                    self.events_dropped += 1
                self._events.append(event)
                for waiter in self._event_waiters:
                    waiter.wake()
            elif isinstance(event, ConnectionClosed):
                self._fail(
                    ConnectionLost(None, f"{self.what} at {self.where} closed the connection")
                )
                return

    def _fail(self, error: LinkError) -> LinkError:
        """Mark the connection failed (the first reason wins), fail every pending call."""
        if self._failure is None:
            self._failure = error
            self._on_failure(error)
        for waiter in self._pending.values():
            if not waiter.done:
                waiter.error, waiter.done = self._failure, True
        self._wake_all()
        return self._failure

    def _on_failure(self, error: LinkError) -> None:
        """A subclass's hook: the connection just failed."""

    def _wake_all(self) -> None:
        if len(self._pending) < 2 and not self._event_waiters:
            return  # the reader alone (it wakes no one) or nobody waits
        for waiter in self._pending.values():
            waiter.wake()
        for waiter in self._event_waiters:
            waiter.wake()


__all__ = [
    "CONNECT_TIMEOUT_S",
    "EVENT_BUFFER",
    "READ_SIZE",
    "SERVICES",
    "Call",
    "Client",
    "Connecting",
    "ServiceIdentity",
    "mismatch_message",
]
