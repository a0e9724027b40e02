"""Events ⇄ message maps: the exact keys of every message type (see ``protocol/README.md``).

``to_wire`` builds the map for an event; ``from_wire`` checks a decoded map strictly (exact key
set, field types) and builds the event.  Errors in a ``req`` whose ``id`` is readable are
non-fatal and carry that ``request_id``; every other malformed message is fatal.
"""

from __future__ import annotations

import re
from typing import Any

from protocol.auth import MAX_NONCE_BYTES, MIN_NONCE_BYTES, PROOF_BYTES
from protocol.errors import ERROR_CODE_VALUES, ErrorCode, ProtocolError
from protocol.events import Auth, Challenge, ErrorReply, Event, Hello, Reply, Request, Welcome

#: Longest protocol, client, server, op and event name accepted, in characters.
MAX_NAME_LEN: int = 256
#: Longest error message accepted, in characters.
MAX_MESSAGE_LEN: int = 16384
#: Request ids are integers 0 .. MAX_REQUEST_ID.
MAX_REQUEST_ID: int = 2**63 - 1

#: Exact key sets per wire type; ``optional`` keys may be absent.
KEYS: dict[str, tuple[frozenset[str], frozenset[str]]] = {
    "hello": (frozenset({"t", "protocol", "version", "client"}), frozenset()),
    "challenge": (frozenset({"t", "nonce", "method"}), frozenset()),
    "auth": (frozenset({"t", "proof"}), frozenset()),
    "welcome": (frozenset({"t", "protocol", "version", "server", "info", "devices"}), frozenset()),
    "req": (frozenset({"t", "id", "op", "args"}), frozenset()),
    "rep": (frozenset({"t", "id", "result"}), frozenset()),
    "err": (frozenset({"t", "id", "code", "message"}), frozenset({"protocol", "version"})),
    "evt": (frozenset({"t", "name", "body"}), frozenset()),
}


#: How an ``err`` answering a hello names the server's protocol and version: inside its
#: ``message``, the one field where peers that decode ``err`` by its original exact key set
#: (``t``, ``id``, ``code``, ``message``: every DECface release before the optional keys) find
#: it too.  Sent so; the optional ``protocol``/``version`` keys are only read (see the README).
_SERVER_PHRASE = re.compile(r"the server speaks '([^']*)' version (-?\d+)")


def server_phrase(protocol: str, version: int) -> str:
    """The phrase naming the server's protocol in a hello's ``BadMatch`` message."""
    return f"the server speaks '{protocol}' version {version}"


def server_named_in(message: str) -> tuple[str, int] | None:
    """The server's (protocol, version) that a hello's ``BadMatch`` message names, or None."""
    match = _SERVER_PHRASE.search(message)
    return (match.group(1), int(match.group(2))) if match else None


def _error_message(event: ErrorReply) -> str:
    """``event``'s message, naming ``event.server`` in :func:`server_phrase` if it does not."""
    if event.server is None or server_named_in(event.message) == event.server:
        return event.message
    return f"{event.message} ({server_phrase(*event.server)})"


def to_wire(event: Any) -> dict[str, Any]:
    """The message map for ``event`` (fields are checked by :func:`from_wire` on the way in)."""
    if isinstance(event, Request):
        return {"t": "req", "id": event.id, "op": event.op, "args": event.args}
    if isinstance(event, Reply):
        return {"t": "rep", "id": event.id, "result": event.result}
    if isinstance(event, ErrorReply):
        code = event.code.value if isinstance(event.code, ErrorCode) else str(event.code)
        # event.server travels in the message (see _SERVER_PHRASE), not as keys of its own
        return {"t": "err", "id": event.id, "code": code, "message": _error_message(event)}
    if isinstance(event, Event):
        return {"t": "evt", "name": event.name, "body": event.body}
    if isinstance(event, Hello):
        return {
            "t": "hello",
            "protocol": event.protocol,
            "version": event.version,
            "client": event.client,
        }
    if isinstance(event, Challenge):
        return {"t": "challenge", "nonce": event.nonce, "method": event.method}
    if isinstance(event, Auth):
        return {"t": "auth", "proof": event.proof}
    if isinstance(event, Welcome):
        return {
            "t": "welcome",
            "protocol": event.protocol,
            "version": event.version,
            "server": event.server,
            "info": event.info,
            "devices": event.devices,
        }
    raise ProtocolError(ErrorCode.BadRequest, f"{type(event).__name__} cannot be sent")


def _fail(message: str, request_id: int | None = None) -> ProtocolError:
    return ProtocolError(
        ErrorCode.BadRequest,
        message,
        fatal=request_id is None,
        request_id=request_id,
    )


def _name(msg: dict[str, Any], key: str, limit: int = MAX_NAME_LEN) -> str:
    value = msg[key]
    if type(value) is not str:
        raise _fail(f"{msg['t']}.{key} must be str, got {type(value).__name__}")
    if len(value) > limit:
        raise ProtocolError(
            ErrorCode.BadLength,
            f"{msg['t']}.{key} longer than {limit} characters",
            fatal=True,
        )
    return value


def _int(msg: dict[str, Any], key: str) -> int:
    value = msg[key]
    if type(value) is not int:
        raise _fail(f"{msg['t']}.{key} must be int, got {type(value).__name__}")
    return value


def _map(msg: dict[str, Any], key: str, request_id: int | None = None) -> dict[str, Any]:
    value = msg[key]
    if type(value) is not dict:
        raise _fail(f"{msg['t']}.{key} must be map, got {type(value).__name__}", request_id)
    return value


def _request_id(msg: dict[str, Any], key: str = "id") -> int:
    value = msg[key]
    if type(value) is not int or not 0 <= value <= MAX_REQUEST_ID:
        raise _fail(f"{msg['t']}.{key} must be an int 0 .. 2**63-1, got {value!r:.40}")
    return value


def _bin(msg: dict[str, Any], key: str, low: int, high: int) -> bytes:
    value = msg[key]
    if type(value) is not bytes:
        raise _fail(f"{msg['t']}.{key} must be bin, got {type(value).__name__}")
    if not low <= len(value) <= high:
        raise ProtocolError(
            ErrorCode.BadLength,
            f"{msg['t']}.{key} must be {low} .. {high} bytes, got {len(value)}",
            fatal=True,
        )
    return value


Message = Hello | Challenge | Auth | Welcome | Request | Reply | ErrorReply | Event


def from_wire(msg: dict[str, Any]) -> Message:
    """Build the event for one decoded message map; ``ProtocolError`` if it is malformed."""
    kind = msg.get("t")
    # The two messages of every call first: exactly their keys, well typed (anything else, and
    # every error message, comes from the full checks below).
    if kind == "rep" and len(msg) == 3:
        given, result = msg.get("id"), msg.get("result")
        if type(given) is int and 0 <= given <= MAX_REQUEST_ID and type(result) is dict:
            return Reply(given, result)
    elif kind == "req" and len(msg) == 4:
        given, op, args = msg.get("id"), msg.get("op"), msg.get("args")
        if (
            type(given) is int
            and 0 <= given <= MAX_REQUEST_ID
            and type(op) is str
            and len(op) <= MAX_NAME_LEN
            and type(args) is dict
        ):
            return Request(given, op, args)
    if type(kind) is not str or kind not in KEYS:
        raise _fail(f"unknown message type {kind!r:.40}")
    required, optional = KEYS[kind]
    keys = msg.keys()
    missing = required - keys
    extra = keys - required - optional
    rid: int | None = None
    if kind == "req" and "id" in msg:
        rid = _request_id(msg)
    if missing:
        raise _fail(f"{kind} lacks key(s) {', '.join(sorted(missing))}", rid)
    if extra:
        raise _fail(f"{kind} has unknown key(s) {', '.join(sorted(extra))[:200]}", rid)

    if rid is not None:  # a req: its id is a required key, read above
        op = msg["op"]
        if type(op) is not str or len(op) > MAX_NAME_LEN:
            raise _fail(f"req.op must be str of at most {MAX_NAME_LEN} characters", rid)
        return Request(rid, op, _map(msg, "args", rid))
    if kind == "rep":
        return Reply(_request_id(msg), _map(msg, "result"))
    if kind == "err":
        eid = None if msg["id"] is None else _request_id(msg)
        code = msg["code"]
        if type(code) is not str or code not in ERROR_CODE_VALUES:
            raise _fail(f"err.code {code!r:.40} is not a known error code")
        message = _name(msg, "message", MAX_MESSAGE_LEN)
        server = None
        if "protocol" in msg or "version" in msg:  # as peers of one release sent it
            if not ("protocol" in msg and "version" in msg):
                raise _fail("err.protocol and err.version come together")
            server = (_name(msg, "protocol"), _int(msg, "version"))
        elif code == ErrorCode.BadMatch and eid is None:
            server = server_named_in(message)
        return ErrorReply(eid, ErrorCode(code), message, server)
    if kind == "evt":
        return Event(_name(msg, "name"), _map(msg, "body"))
    if kind == "hello":
        return Hello(_name(msg, "protocol"), _int(msg, "version"), _name(msg, "client"))
    if kind == "challenge":
        return Challenge(_bin(msg, "nonce", MIN_NONCE_BYTES, MAX_NONCE_BYTES), _name(msg, "method"))
    if kind == "auth":
        proof = None if msg["proof"] is None else _bin(msg, "proof", PROOF_BYTES, PROOF_BYTES)
        return Auth(proof)
    # welcome
    devices = msg["devices"]
    if type(devices) is not list or any(type(d) is not dict for d in devices):
        raise _fail("welcome.devices must be a list of maps")
    return Welcome(
        _name(msg, "protocol"),
        _int(msg, "version"),
        _name(msg, "server"),
        _map(msg, "info"),
        devices,
    )
