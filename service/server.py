"""The one server skeleton of the DECface services (the audio server and ttsd).

A :class:`Service` listens (TCP, optionally TLS), admits each connection through the
:class:`~service.budget.ConnectionBudget` (a short-deadline pending slot first), runs the
handshake — ``hello``; a ``challenge`` the client must answer with the token's proof when the
peer is not local and the server has a token; the access policy; an established slot; the
``welcome`` — then reads requests, checks them against the op specs and calls the subclass's
``_op_<name>(session, request_id, args)`` method for each, answering with its result or the
error it raised.  Requests are answered one at a time in order (``ordered = True``: the next is
not read before the answer is out, so a request that waits holds back only its own client) or
each in a task of its own (``ordered = False``, at most ``max_outstanding`` per client).  Any
framing or handshake failure is fatal: ``err(id=nil)`` then close.  Stats count what happened.

A subclass of ``Service[S]`` sets ``protocol``, ``version``, ``ops``, ``what`` (how messages name
it) and ``session_class = S`` (:class:`~service.session.Session`, or a subclass of it holding
per-client state: every session and hook then has that type), writes its ops, and may override
:meth:`Service.welcome`, :meth:`Service.session_opened`, :meth:`Service.session_closed` and
:meth:`Service.op_error` (its own exceptions → protocol errors).  It runs with ``await
self.listen()`` then ``await nursery.start(self.accept, listeners)``; cancelling that ends every
session and closes the listeners.
"""

from __future__ import annotations

import errno
import gc
import itertools
import logging
import os
import resource
import socket
import ssl
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Generic, NoReturn, TypeVar

import trio

from protocol.auth import new_nonce
from protocol.connection import Connection, Role, State
from protocol.errors import ErrorCode, ProtocolError
from protocol.events import (
    Auth,
    Challenge,
    ConnectionClosed,
    ErrorReply,
    Hello,
    Reply,
    Request,
    Welcome,
)
from protocol.framing import DEFAULT_MAX_FRAME
from protocol.schema import OpSpec, lookup_op, validate_args
from service.access import AccessPolicy, is_loopback
from service.address import format_address
from service.budget import DEFAULT_LIMITS, ConnectionBudget, Limits, Slot
from service.errors import ListenError
from service.groups import collapse_single
from service.session import ClientGone, Session
from service.tls import server_context

#: Requests a client's handler answers at most before it lets the other tasks run.
FAIR_REQUESTS: int = 16
#: Seconds a fatal error message may take to go out before the connection is closed anyway.
FATAL_SEND_S: float = 2.0
#: Seconds the answers of a client that hung up may still run (concurrent services).
HANGUP_GRACE_S: float = 2.0
#: Seconds to wait before accepting again when the system is out of descriptors or memory.
ACCEPT_RETRY_S: float = 0.1
_ACCEPT_CAPACITY_ERRNOS = frozenset({errno.EMFILE, errno.ENFILE, errno.ENOMEM, errno.ENOBUFS})
#: accept(2) errors about the one connection, not the listener: skip it
_ACCEPT_IGNORED_ERRNOS = frozenset({errno.ECONNABORTED, errno.EPROTO, errno.EPERM, errno.EAGAIN})


@dataclass
class ServiceConfig:
    """What every service is configured with (each daemon's config adds its own fields)."""

    host: str = "127.0.0.1"
    port: int = 0
    allow: Sequence[str] = ()
    token: str | None = None
    #: loopback peers need not prove the token (False: every peer must, e.g. on a shared host)
    trust_loopback: bool = True
    server_name: str = "decface"
    #: clients past the handshake, in all and from one non-loopback host
    max_connections: int = DEFAULT_LIMITS.max_connections
    max_per_peer: int = DEFAULT_LIMITS.max_per_peer
    #: connections still in the handshake, in all and from one remote host (the oldest is
    #: dropped for a newer one)
    max_pending: int = DEFAULT_LIMITS.max_pending
    max_pending_per_peer: int = DEFAULT_LIMITS.max_pending_per_peer
    #: seconds a connection has to finish its handshake
    handshake_timeout_s: float = 5.0
    partial_frame_timeout_s: float = 10.0
    send_timeout_s: float = 10.0
    max_frame_size: int = DEFAULT_MAX_FRAME
    #: droppable events queued per client before further ones are dropped for it
    out_queue: int = 64
    #: bytes queued for a client before it is closed as too slow; a stream waits past bulk
    max_backlog: int = 16 * 1024 * 1024
    bulk_backlog: int = 1024 * 1024
    #: requests a client may have being answered at once (concurrent services)
    max_outstanding: int = 32
    #: TLS certificate chain and key (PEM); None: plain TCP
    tls_cert: str | None = None
    tls_key: str | None = None


def _listen_hint(code: int | None) -> str:
    if code == errno.EADDRINUSE:
        return "something already listens there: stop it, or pick another --listen"
    if code == errno.EADDRNOTAVAIL:
        return "that is not an address of this machine"
    if code == errno.EACCES:
        return "ports below 1024 need privileges; pick another --listen"
    return "check --listen"


def settle_heap() -> None:
    """Collect, then freeze what a daemon holds once it is up (modules, devices, caches): the
    collector's full passes then never walk it again, which otherwise stalls the event loop
    for ~10 ms now and then under a churn of connections.  For the daemons' commands (a
    process-wide setting: not for libraries or tests)."""
    gc.collect()
    gc.freeze()


def raise_open_files_limit(needed: int) -> None:
    """Raise this process's soft limit on open files to ``needed`` (at most the hard limit)."""
    try:
        soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
        if soft != resource.RLIM_INFINITY and soft < needed:
            top = needed if hard == resource.RLIM_INFINITY else min(needed, hard)
            resource.setrlimit(resource.RLIMIT_NOFILE, (top, hard))
    except (OSError, ValueError):
        pass


def _tune(sock: trio.socket.SocketType) -> None:
    """What trio's SocketStream sets on a socket: no Nagle delay, and little unsent data held
    in the kernel (so a client that does not read is felt as backpressure, not buffered)."""
    try:
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        if hasattr(socket, "TCP_NOTSENT_LOWAT"):
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NOTSENT_LOWAT, 2**14)
    except OSError:
        pass


#: The session class of a service (:attr:`Service.session_class`).
S = TypeVar("S", bound=Session)


class Service(Generic[S]):
    """A running service: its sessions, budget and counters (see the module docstring)."""

    protocol: str = ""
    version: int = 1
    ops: Mapping[str, OpSpec] = {}
    #: how messages name this service ("the audio server", "ttsd")
    what: str = "the server"
    ordered: bool = True
    session_class: type[S]

    def __init__(self, config: ServiceConfig, log: logging.Logger | None = None) -> None:
        self.config = config
        self.log = log or logging.getLogger("service")
        self.access = AccessPolicy(config.allow, config.token, trust_loopback=config.trust_loopback)
        self.budget = ConnectionBudget(
            Limits(
                max_connections=config.max_connections,
                max_per_peer=config.max_per_peer,
                max_pending=config.max_pending,
                max_pending_per_peer=config.max_pending_per_peer,
            )
        )
        self.tls: ssl.SSLContext | None = None
        if config.tls_cert:
            self.tls = server_context(config.tls_cert, config.tls_key)
        self.sessions: dict[int, S] = {}
        self.port: int = 0
        self.stats: dict[str, int] = {
            "connections": 0,
            "requests": 0,
            "rejected": 0,
            "refused": 0,
            "closed_slow": 0,
            "events_dropped": 0,
            "protocol_errors": 0,
            "dropped_pending": 0,
            "handshake_timeouts": 0,
        }
        self._ids = itertools.count(1)
        #: each op's handler, by op name (every op of the registry has one)
        self.handlers = {name: getattr(self, f"_op_{name}") for name in self.ops}
        #: each op's spec, its compiled argument check (None: the full check only) and its
        #: handler, found in one lookup per request
        self._calls = {
            name: (spec, spec._fast_args, self.handlers[name]) for name, spec in self.ops.items()
        }

    # -- what a subclass may change ------------------------------------------------------------
    def welcome(self, session: S) -> Welcome:
        """The welcome a client gets once admitted."""
        return Welcome(self.protocol, self.version, self.config.server_name, {}, [])

    def session_opened(self, session: S) -> None:
        """A client finished its handshake (it is in :attr:`sessions` now)."""

    def session_closed(self, session: S) -> None:
        """A client that finished its handshake is gone (its resources go with it)."""

    def op_error(self, exc: Exception) -> ProtocolError | None:
        """The protocol error for an exception an op raised; None: a server failure."""
        return None

    # -- listening -----------------------------------------------------------------------------
    async def listen(self) -> list[trio.SocketListener]:
        """Open the listeners (:attr:`port` is then the port); ListenError naming the address."""
        config = self.config
        raise_open_files_limit(config.max_connections + config.max_pending + 64)
        where = format_address(config.host, config.port)
        try:
            listeners = await trio.open_tcp_listeners(config.port, host=config.host)
        except socket.gaierror as exc:
            raise ListenError(
                None,
                f"cannot listen on {where}: {exc.strerror or exc} "
                "(not a host name or address of this machine)",
            ) from None
        except OSError as exc:
            raise ListenError(
                exc.errno,
                f"cannot listen on {where}: "
                f"{(exc.strerror or str(exc)).lower()} ({_listen_hint(exc.errno)})",
            ) from None
        self.port = listeners[0].socket.getsockname()[1]
        return listeners

    async def accept(
        self, listeners: list[trio.SocketListener], *, task_status: Any = trio.TASK_STATUS_IGNORED
    ) -> None:
        """Serve every connection the listeners accept, until cancelled (then every session
        ends and the listeners close)."""
        async with trio.open_nursery() as nursery:
            for listener in listeners:
                nursery.start_soon(self._accept_loop, listener, nursery)
            task_status.started()

    async def _accept_loop(self, listener: trio.SocketListener, nursery: trio.Nursery) -> None:
        # A loop of our own rather than trio.serve_listeners: a connection starts as the bare
        # socket (no stream, no forced close), so one that is dropped from the pending budget
        # costs as little as it can — under a flood of them that is most of the work.
        sock = listener.socket
        async with listener:
            while True:
                try:
                    client, address = await sock.accept()
                except OSError as exc:
                    if exc.errno in _ACCEPT_CAPACITY_ERRNOS:
                        self.log.error(
                            "accept: %s; retrying in %g s", os.strerror(exc.errno), ACCEPT_RETRY_S
                        )
                        await trio.sleep(ACCEPT_RETRY_S)
                    elif exc.errno not in _ACCEPT_IGNORED_ERRNOS:
                        raise
                    continue
                nursery.start_soon(self._handle, client, address[0])

    # -- one connection ------------------------------------------------------------------------
    async def _handle(self, sock: trio.socket.SocketType, peer: str) -> None:
        self.stats["connections"] += 1
        cancel = trio.CancelScope()
        stats = self.stats
        config = self.config
        transport: trio.abc.Stream | None = None
        try:
            conn = Connection(
                Role.SERVER,
                protocol=self.protocol,
                version=self.version,
                max_frame_size=config.max_frame_size,
            )
            if self.tls is not None:
                transport = trio.SSLStream(trio.SocketStream(sock), self.tls, server_side=True)
            else:
                _tune(sock)
            session = self.session_class(
                next(self._ids),
                peer,
                transport,
                sock,
                conn,
                config,
                stats,
                cancel,
                plain=self.tls is None,
            )
        except Exception:  # this connection only
            self.log.exception("cannot serve a connection from %s", peer)
            sock.close()
            return

        def drop() -> None:
            stats["dropped_pending"] += 1
            cancel.cancel()

        slot = self.budget.admit(peer, is_loopback(peer), drop)
        opened = False
        try:
            with cancel:
                if not await self._handshake(session, slot):
                    return
                self.sessions[session.id] = session
                opened = True
                self.session_opened(session)
                await self._run_session(session)
        except ClientGone:
            self.log.info("client %d (%s) left while its request waited", session.id, peer)
        except Exception:  # one client's failure must not reach the others
            self.log.exception("client %d (%s) failed", session.id, peer)
        finally:
            try:
                self.budget.release(slot)
                session.closed = True
                if opened:
                    del self.sessions[session.id]
                    self.session_closed(session)
            finally:
                if transport is not None:
                    with trio.CancelScope(shield=True), trio.move_on_after(FATAL_SEND_S):
                        await trio.aclose_forcefully(transport)
                sock.close()

    async def _handshake(self, session: S, slot: Slot) -> bool:
        """Hello, the challenge when one is due, access and budget checks, welcome; within
        ``handshake_timeout_s``.  False (the peer told why, when it can be) if it failed."""
        timeout = self.config.handshake_timeout_s
        with trio.move_on_after(timeout):
            try:
                stream = session.stream if self.tls is not None else None
                if isinstance(stream, trio.SSLStream):  # always, under TLS
                    try:
                        await stream.do_handshake()
                    except (trio.BrokenResourceError, trio.ClosedResourceError):
                        self.log.info(
                            "client %d (%s): TLS handshake failed", session.id, session.peer
                        )
                        return False
                return await self._greet(session, slot)
            except ProtocolError as exc:
                await self._fatal(session, exc)
                return False
        self.stats["handshake_timeouts"] += 1
        if session.conn.state in (State.AWAIT_WELCOME, State.AUTH):
            await self._fatal(
                session,
                ProtocolError(
                    ErrorCode.BadRequest,
                    f"the handshake did not finish within {timeout:g} s",
                    fatal=True,
                ),
            )
        return False  # no hello in time: close without a word (the peer never spoke)

    async def _greet(self, session: S, slot: Slot) -> bool:
        hello = await session.next_event()
        if not isinstance(hello, Hello):
            return False  # EOF before the hello
        session.name = hello.client
        why = self.access.peer_refusal(session.peer)
        if why is None and self.access.needs_proof(session.peer):
            nonce = new_nonce()
            await session.send(Challenge(nonce))
            auth = await session.next_event()
            if not isinstance(auth, Auth):
                return False
            why = self.access.proof_refusal(self.protocol, nonce, auth.proof)
        if why is not None:
            self.stats["refused"] += 1
            raise ProtocolError(ErrorCode.BadAccess, why, fatal=True)
        why = self.budget.establish(slot)
        if why is not None:
            self.stats["rejected"] += 1
            raise ProtocolError(ErrorCode.BadAlloc, why, fatal=True)
        await session.send(self.welcome(session))
        return True

    async def _fatal(self, session: Session, exc: ProtocolError) -> None:
        """Tell the peer why (when the state allows it) before the connection closes."""
        self.stats["protocol_errors"] += 1
        self.log.info("client %d (%s): %s", session.id, session.peer, exc)
        with trio.move_on_after(FATAL_SEND_S):
            try:
                await session.send(ErrorReply(None, exc.code, exc.message, exc.server))
            except ProtocolError:
                pass  # before its hello the peer cannot be answered; just close

    async def _run_session(self, session: Session) -> None:
        with collapse_single():
            async with trio.open_nursery() as nursery:
                nursery.start_soon(session.writer)
                try:
                    if self.ordered:
                        await self._serve_in_order(session)
                    else:
                        await self._serve_concurrently(session, nursery)
                finally:
                    session.finish()  # the writer sends what is queued, then ends
                if not self.ordered:
                    nursery.cancel_scope.deadline = trio.current_time() + HANGUP_GRACE_S

    async def _serve_in_order(self, session: Session) -> None:
        answer = self._answer
        while True:
            try:
                event = await session.next_event()
            except ProtocolError as exc:
                if exc.fatal or exc.request_id is None:
                    await self._fatal(session, exc)
                    return
                await session.send(ErrorReply(exc.request_id, exc.code, exc.message))
            else:
                if type(event) is Request:
                    await answer(session, event)
                elif isinstance(event, ConnectionClosed):
                    return
            # Requests that arrive faster than they are answered never make the handler wait;
            # let the other clients run now and then, so one busy client cannot starve them.
            session.unyielded += 1
            if session.unyielded >= FAIR_REQUESTS:
                session.unyielded = 0
                await trio.lowlevel.checkpoint()

    async def _serve_concurrently(self, session: Session, nursery: trio.Nursery) -> None:
        limit = self.config.max_outstanding
        while not session.closed:
            try:
                event = await session.next_event()
            except ProtocolError as exc:
                if exc.fatal or exc.request_id is None:
                    await self._fatal(session, exc)
                    return
                await session.send(ErrorReply(exc.request_id, exc.code, exc.message))
                continue
            if isinstance(event, ConnectionClosed):
                return
            if not isinstance(event, Request):
                continue
            if session.outstanding >= limit:
                await session.send(
                    ErrorReply(event.id, ErrorCode.BadAlloc, f"more than {limit} requests pending")
                )
                continue
            session.outstanding += 1
            nursery.start_soon(self._answer_counted, session, event)

    async def _answer_counted(self, session: Session, req: Request) -> None:
        try:
            await self._answer(session, req)
        finally:
            session.outstanding -= 1

    def _unknown_op(self, req: Request) -> NoReturn:
        lookup_op(self.ops, req.op, req.id)  # raises BadOp, naming the op
        raise AssertionError(f"no handler for op {req.op!r}")

    async def _answer(self, session: Session, req: Request) -> None:
        """Run one request and send its answer."""
        self.stats["requests"] += 1
        try:
            spec, fast_args, handler = self._calls.get(req.op) or self._unknown_op(req)
            args = None if fast_args is None else fast_args(req.args)
            if args is None:  # not the usual arguments: the full check, and its message
                args = validate_args(spec, req.args, req.id)
            result = await handler(session, req.id, args)
            try:
                await session.send(Reply(req.id, result))
                return
            except ProtocolError as exc:  # e.g. the reply would not fit in a frame
                error = exc
        except ProtocolError as exc:
            error = exc
        except ClientGone:
            raise
        except Exception as exc:  # a server bug answers this request only
            mapped = self.op_error(exc)
            if mapped is None:
                self.log.exception("op %r failed", req.op)
                mapped = ProtocolError(
                    ErrorCode.BadImplementation,
                    f"{self.what} failed on {req.op!r}: {type(exc).__name__}: {exc}"[:500],
                )
            error = mapped
        if not session.closed:
            await session.send(ErrorReply(req.id, error.code, error.message))


__all__ = ["FAIR_REQUESTS", "Service", "ServiceConfig", "raise_open_files_limit", "settle_heap"]
