"""The connection state machine: feed bytes in, get events out; give events, get bytes to send.

One object per connection, for either end (:class:`Role`); every legal state change is one row
of :data:`TRANSITIONS`, which sending and receiving both consult (h11's shape).  In short::

    client                                    server
    AWAIT_HELLO  --send Hello-->              AWAIT_HELLO  --receive Hello-->
    AWAIT_WELCOME                             AWAIT_WELCOME --send Welcome--> OPEN
      --receive Welcome--> OPEN                             --send ErrorReply--> CLOSED
      --receive ErrorReply--> CLOSED                        --send Challenge--> AUTH
      --receive Challenge--> AUTH             AUTH --receive Auth--> AWAIT_WELCOME
    AUTH --send Auth--> AWAIT_WELCOME              --send ErrorReply--> CLOSED
    OPEN: client sends Request (fresh id); server answers Reply/ErrorReply for an outstanding id;
          server may send Event at any time.  ErrorReply(id=None) ends the connection (CLOSED).
    EOF on a frame boundary --> ConnectionClosed(), CLOSED; EOF mid-frame --> fatal BadLength.

A fatal :class:`~protocol.errors.ProtocolError` from :meth:`Connection.next_event` puts the
connection in ERROR: the server may still :meth:`~Connection.send` one ``ErrorReply(None, ...)``
telling the peer why, then it must close.  A non-fatal one concerns a single request whose id is
in ``exc.request_id`` (and in :attr:`Connection.outstanding`): answer it with an ``ErrorReply``.
Misuse of :meth:`Connection.send` (wrong state, unknown id) raises a non-fatal ``BadState`` and
changes nothing.
"""

from __future__ import annotations

from enum import Enum
from typing import Any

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
    _NeedData,
)
from protocol.framing import (
    DEFAULT_MAX_FRAME,
    FrameDecoder,
    decode_body,
    encode_frame,
    flat_map,
    frame_header,
    new_packer,
    unpack_body,
)
from protocol.wire import MAX_NAME_LEN, MAX_REQUEST_ID, from_wire, server_phrase, to_wire


class Role(Enum):
    """Which end of the connection this object speaks for."""

    CLIENT = "client"
    SERVER = "server"

    #: Members are singletons compared by identity; Enum's own hash hashes the name in Python,
    #: on every lookup of the transition table.
    __hash__ = object.__hash__


class State(Enum):
    """Connection state (one for both directions; see the module docstring)."""

    AWAIT_HELLO = "await_hello"
    AWAIT_WELCOME = "await_welcome"
    #: a challenge was sent (server) or received (client); the client's Auth is due
    AUTH = "auth"
    OPEN = "open"
    CLOSED = "closed"
    ERROR = "error"

    __hash__ = object.__hash__  # as Role's


ReceivedEvent = (
    Hello | Challenge | Auth | Welcome | Request | Reply | ErrorReply | Event | ConnectionClosed
)


class Connection:
    """Sans-IO protocol state for one connection end."""

    def __init__(
        self,
        role: Role,
        *,
        protocol: str,
        version: int = 1,
        max_frame_size: int = DEFAULT_MAX_FRAME,
    ) -> None:
        self.role = Role(role)
        self.protocol = protocol
        self.version = version
        self.max_frame_size = max_frame_size
        self.state = State.AWAIT_HELLO
        self._decoder = FrameDecoder(max_frame_size)
        self._packer = new_packer()
        peer = Role.CLIENT if self.role is Role.SERVER else Role.SERVER
        #: :data:`TRANSITIONS` as this end sends (its role's rows) and receives (the peer's)
        self._sends = {kind: t for (who, kind), t in TRANSITIONS.items() if who is self.role}
        self._receives = {kind: t for (who, kind), t in TRANSITIONS.items() if who is peer}
        self._outstanding: set[int] = set()
        #: the one call message each end receives in OPEN ("req" at a server, "rep" at a
        #: client), read by :meth:`_open_call` (and sent by :meth:`_send_call`) in one step
        self._calls_in = "req" if self.role is Role.SERVER else "rep"
        self._eof = False
        self._error: ProtocolError | None = None
        #: The peer's Hello (server end) or Welcome (client end) once received.
        self.peer_hello: Hello | None = None
        self.peer_welcome: Welcome | None = None
        #: The challenge of this connection once sent (server end) or received (client end).
        self.challenge: Challenge | None = None
        #: The client's answer to the challenge (server end) once received.
        self.peer_auth: Auth | None = None
        #: The server's (protocol, version) as the client end learned it: from its welcome,
        #: or from the ``err`` (BadMatch) that refused the hello; None until then.
        self.server_protocol: tuple[str, int] | None = None

    # -- introspection -------------------------------------------------------------------------
    @property
    def outstanding(self) -> frozenset[int]:
        """Request ids sent (client) or received (server) and not yet answered."""
        return frozenset(self._outstanding)

    @property
    def buffered(self) -> int:
        """Received bytes not yet turned into events."""
        return self._decoder.buffered

    def __repr__(self) -> str:
        return (
            f"<Connection {self.role.value} {self.protocol!r} v{self.version} "
            f"{self.state.value} outstanding={len(self._outstanding)}>"
        )

    # -- receiving -----------------------------------------------------------------------------
    def receive_data(self, data: bytes | bytearray) -> None:
        """Feed bytes read from the peer; ``b""`` means the peer closed its end (EOF)."""
        if self._eof:
            if data:
                raise ProtocolError(ErrorCode.BadState, "data received after EOF")
            return
        if not data:
            self._eof = True
            return
        if self.state in (State.CLOSED, State.ERROR):
            return  # nothing more is read once the connection is finished
        self._decoder.feed(data)

    def next_event(self) -> ReceivedEvent | _NeedData:
        """The next event from the peer, :data:`NEED_DATA`, or ``ConnectionClosed()`` after EOF."""
        if self.state is State.ERROR:
            assert self._error is not None
            raise self._error
        if self.state is State.CLOSED:
            return ConnectionClosed()
        try:
            body = self._decoder.next_body()
            if body is None:
                if not self._eof:
                    return NEED_DATA
                if self._decoder.buffered:
                    raise ProtocolError(
                        ErrorCode.BadLength,
                        f"connection closed in the middle of a frame "
                        f"({self._decoder.buffered} bytes of it received)",
                        fatal=True,
                    )
                self.state = State.CLOSED
                return ConnectionClosed()
            if self.state is State.OPEN:
                call = self._open_call(body)
                if call is not None:
                    return call
            event = from_wire(decode_body(body))
            self._on_receive(event)
            return event
        except ProtocolError as exc:
            if not exc.fatal and exc.request_id is not None:
                exc = self._admit_bad_request(exc, exc.request_id)
            if exc.fatal:
                self.state = State.ERROR
                self._error = exc
            raise exc from None

    def _open_call(self, body: bytes) -> Request | Reply | None:
        """The usual message of an open connection in one step: a request at the server, a
        reply at the client, exactly its keys, well typed, its ``args``/``result`` a map of
        str keys to plain leaves (what the strict decode, :func:`from_wire` and
        :meth:`_on_receive` accept, checked at once).  None for anything else, then read by
        those (for their errors and the other messages); nothing is changed then."""
        msg = unpack_body(body)
        if type(msg) is not dict or msg.get("t") != self._calls_in:
            return None
        rid = msg.get("id")
        if type(rid) is not int or not 0 <= rid <= MAX_REQUEST_ID:
            return None
        outstanding = self._outstanding
        if self.role is Role.SERVER:
            op, args = msg.get("op"), msg.get("args")
            if (
                len(msg) != 4
                or type(op) is not str
                or len(op) > MAX_NAME_LEN
                or type(args) is not dict
                or not flat_map(args)
                or rid in outstanding
            ):
                return None
            outstanding.add(rid)
            return Request(rid, op, args)
        result = msg.get("result")
        if len(msg) != 3 or type(result) is not dict or not flat_map(result):
            return None
        if rid not in outstanding:
            return None
        outstanding.discard(rid)
        return Reply(rid, result)

    def _admit_bad_request(self, exc: ProtocolError, rid: int) -> ProtocolError:
        """A malformed request with a readable id ``rid``: make it answerable, or make it fatal."""
        if self.role is not Role.SERVER or self.state is not State.OPEN:
            return self._bad_state("req")
        if rid in self._outstanding:
            return ProtocolError(
                ErrorCode.BadRequest,
                f"request id {rid} is already outstanding",
                fatal=True,
            )
        self._outstanding.add(rid)
        return exc

    def _bad_state(self, what: str) -> ProtocolError:
        return ProtocolError(
            ErrorCode.BadState,
            f"{what} not allowed from the {self._peer_name()} in state {self.state.value}",
            fatal=True,
        )

    def _peer_name(self) -> str:
        return "client" if self.role is Role.SERVER else "server"

    def _on_receive(self, event: object) -> None:
        """Apply a received message: the peer sent it, so :data:`TRANSITIONS` is read with
        the peer's role (the table the sending end consults with its own)."""
        kind = _kind(event)
        new_state = self._receives.get(kind, _NONE).get(self.state)
        if new_state is None or (kind == "challenge" and self.challenge is not None):
            raise self._bad_state(kind)
        if isinstance(event, Request):  # the calls first: a server reads little else
            if event.id in self._outstanding:
                raise ProtocolError(
                    ErrorCode.BadRequest,
                    f"request id {event.id} is already outstanding",
                    fatal=True,
                )
            self._outstanding.add(event.id)
        elif isinstance(event, Reply):
            self._take_outstanding_received(event.id)
        elif isinstance(event, Hello):
            self._check_match(event.protocol, event.version, "client")
            self.peer_hello = event
        elif isinstance(event, Welcome):
            self.server_protocol = (event.protocol, event.version)
            self._check_match(event.protocol, event.version, "server")
            self.peer_welcome = event
        elif isinstance(event, Auth):
            self.peer_auth = event
        elif isinstance(event, Challenge):
            self.challenge = event
        elif isinstance(event, ErrorReply) and event.id is not None:
            self._take_outstanding_received(event.id)
        elif isinstance(event, ErrorReply) and event.server is not None:
            self.server_protocol = event.server  # the err(BadMatch) refusing our hello
        self.state = new_state

    def _take_outstanding_received(self, rid: int) -> None:
        if rid not in self._outstanding:
            raise ProtocolError(
                ErrorCode.BadState,
                f"answer for request id {rid}, which is not outstanding",
                fatal=True,
            )
        self._outstanding.discard(rid)

    def _check_match(self, protocol: str, version: int, who: str) -> None:
        if protocol != self.protocol or version != self.version:
            if who == "client":  # the server end: the hello's protocol is the client's
                server = (self.protocol, self.version)
                text = f"the client speaks {protocol!r} version {version}; {server_phrase(*server)}"
            else:  # the client end: the welcome's protocol is the server's
                server = (protocol, version)
                mine = f"the client speaks {self.protocol!r} version {self.version}"
                text = f"{server_phrase(*server)}; {mine}"
            raise ProtocolError(ErrorCode.BadMatch, text, fatal=True, server=server)

    # -- sending -------------------------------------------------------------------------------
    def send(
        self,
        event: Hello | Challenge | Auth | Welcome | Request | Reply | ErrorReply | Event,
    ) -> bytes:
        """The bytes to write for ``event``; ``ProtocolError`` (non-fatal) if it may not be sent."""
        if self.state is State.OPEN:
            data = self._send_call(event)
            if data is not None:
                return data
        new_state = self._check_send(event)
        data = encode_frame(to_wire(event), self.max_frame_size, self._packer)
        # Commit only after encoding succeeded, so a failed send changes nothing.
        if isinstance(event, Request):
            self._outstanding.add(event.id)
        elif isinstance(event, (Reply, ErrorReply)) and event.id is not None:
            self._outstanding.discard(event.id)
        elif isinstance(event, Challenge):
            self.challenge = event
        if new_state is not None:
            self.state = new_state
        return data

    def _send_call(self, event: object) -> bytes | None:
        """The usual message of an open connection in one step: a request from the client
        (a fresh id), a reply from the server (to an outstanding id), encoded within the
        frame limit.  None for anything else, then sent by the full checks (for their errors
        and the other messages); nothing is changed then."""
        message: dict[str, Any]
        if type(event) is Reply and self.role is Role.SERVER:
            rid = event.id
            if rid not in self._outstanding:
                return None
            message = {"t": "rep", "id": rid, "result": event.result}
        elif type(event) is Request and self.role is Role.CLIENT:
            rid = event.id
            if type(rid) is not int or not 0 <= rid <= MAX_REQUEST_ID or rid in self._outstanding:
                return None
            message = {"t": "req", "id": rid, "op": event.op, "args": event.args}
        else:
            return None
        try:
            body = self._packer.pack(message)
        except Exception:  # noqa: BLE001 - encode_frame says why, on the full path
            return None
        if len(body) > self.max_frame_size:
            return None
        if message["t"] == "rep":
            self._outstanding.discard(rid)
        else:
            self._outstanding.add(rid)
        return frame_header(len(body)) + body

    def _check_send(self, event: object) -> State | None:
        """The state after sending ``event`` (None: unchanged), from :data:`TRANSITIONS` read
        with this end's role; a non-fatal BadState (nothing changed) if it may not be sent."""
        kind = _kind(event)
        state = self.state
        table = self._sends.get(kind)
        if table is None:
            raise self._local(f"a {self.role.value} cannot send {type(event).__name__}")
        new_state = table.get(state)
        if new_state is None or (kind == "challenge" and self.challenge is not None):
            raise self._local(
                f"{type(event).__name__} not allowed in state {state.value} ({_WHEN[kind]})"
            )
        if isinstance(event, Request):
            if type(event.id) is not int or not 0 <= event.id <= MAX_REQUEST_ID:
                raise ProtocolError(ErrorCode.BadValue, "request id must be int 0 .. 2**63-1")
            if event.id in self._outstanding:
                raise ProtocolError(
                    ErrorCode.BadRequest,
                    f"request id {event.id} is already outstanding",
                )
        elif isinstance(event, Reply | ErrorReply) and event.id is not None:
            if event.id not in self._outstanding:
                raise self._local(f"request id {event.id} is not outstanding")
        return None if new_state is state else new_state

    def _local(self, message: str) -> ProtocolError:
        return ProtocolError(ErrorCode.BadState, message)


#: Every legal state change of a connection, in one table that does not know which end it is
#: on (h11's shape): ``(sender, message kind) → {state: next state}``.  Sending reads it with
#: this end's role, receiving with the peer's, so what one end may send is exactly what the
#: other may receive.  A kind is the message's wire name; ``"err"`` answers one request and
#: ``"close"`` is an ``err`` with ``id=nil``, which ends the connection.  (The server also
#: sends ``close`` from ERROR: the one message that tells a peer why before it is dropped.)
TRANSITIONS: dict[tuple[Role, str], dict[State, State]] = {
    (Role.CLIENT, "hello"): {State.AWAIT_HELLO: State.AWAIT_WELCOME},
    (Role.CLIENT, "auth"): {State.AUTH: State.AWAIT_WELCOME},
    (Role.CLIENT, "req"): {State.OPEN: State.OPEN},
    (Role.SERVER, "challenge"): {State.AWAIT_WELCOME: State.AUTH},  # once per connection
    (Role.SERVER, "welcome"): {State.AWAIT_WELCOME: State.OPEN},
    (Role.SERVER, "rep"): {State.OPEN: State.OPEN},
    (Role.SERVER, "err"): {State.OPEN: State.OPEN},
    (Role.SERVER, "evt"): {State.OPEN: State.OPEN},
    (Role.SERVER, "close"): {
        State.AWAIT_WELCOME: State.CLOSED,
        State.AUTH: State.CLOSED,
        State.OPEN: State.CLOSED,
        State.ERROR: State.CLOSED,
    },
}

#: When each kind may be sent, for the message refusing one out of turn.
_WHEN: dict[str, str] = {
    "hello": "a Hello is sent first",
    "auth": "an Auth answers a Challenge",
    "req": "requests once the connection is open",
    "challenge": "a Challenge answers a Hello, once",
    "welcome": "a Welcome answers a Hello",
    "rep": "replies once the connection is open",
    "err": "an ErrorReply answers a request once the connection is open",
    "evt": "events once the connection is open",
    "close": "an ErrorReply(id=None) ends the handshake or an open connection",
}

_KINDS: dict[type, str] = {
    Hello: "hello",
    Auth: "auth",
    Request: "req",
    Challenge: "challenge",
    Welcome: "welcome",
    Reply: "rep",
    Event: "evt",
}


def _kind(event: object) -> str:
    """The :data:`TRANSITIONS` kind of a message (its class's name for anything else)."""
    if isinstance(event, ErrorReply):
        return "close" if event.id is None else "err"
    return _KINDS.get(type(event), type(event).__name__)


_NONE: dict[State, State] = {}


__all__ = ["TRANSITIONS", "Connection", "Role", "State", "NEED_DATA"]
