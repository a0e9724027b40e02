"""Property tests: every event round-trips; random and mutated bytes raise only ProtocolError."""

from __future__ import annotations

import struct

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from protocol import (
    NEED_DATA,
    Auth,
    Challenge,
    Connection,
    ConnectionClosed,
    ErrorCode,
    ErrorReply,
    Event,
    Hello,
    ProtocolError,
    Reply,
    Request,
    Role,
    Welcome,
)
from protocol.audio_ops import OPS_AUDIO
from protocol.schema import validate_args
from tests.protocol.proto_helpers import PROTO, open_pair, raw_frame

SETTINGS = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])

names = st.text(max_size=40)
scalars = (
    st.none()
    | st.booleans()
    | st.integers(-(2**63), 2**64 - 1)
    | st.floats(allow_nan=False)
    | st.text(max_size=20)
    | st.binary(max_size=40)
)
values = st.recursive(
    scalars,
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4)
    ),
    max_leaves=20,
)
maps = st.dictionaries(st.text(max_size=8), values, max_size=5)
ids = st.integers(0, 2**63 - 1)


def pump(conn: Connection, data: bytes) -> list[object]:
    """Feed data and drain events; only ProtocolError may escape, and then the loop stops."""
    out: list[object] = []
    if data:  # b"" would mean EOF; callers signal EOF with pump_eof
        conn.receive_data(data)
    for _ in range(10_000):
        try:
            ev = conn.next_event()
        except ProtocolError as exc:
            assert isinstance(exc.code, ErrorCode)
            if exc.fatal:
                return out
            continue
        if ev is NEED_DATA or isinstance(ev, ConnectionClosed):
            return out
        out.append(ev)
    raise AssertionError("next_event never settled")


def pump_eof(conn: Connection) -> None:
    conn.receive_data(b"")
    try:
        ev = conn.next_event()
    except ProtocolError as exc:
        assert exc.fatal
        return
    assert isinstance(ev, ConnectionClosed)


@SETTINGS
@given(rid=ids, op=names, args=maps)
def test_request_round_trip(rid: int, op: str, args: dict) -> None:
    client, server = open_pair()
    server.receive_data(client.send(Request(rid, op, args)))
    assert server.next_event() == Request(rid, op, args)


@SETTINGS
@given(
    rid=ids,
    result=maps,
    code=st.sampled_from(list(ErrorCode)),
    msg=st.text(max_size=50),
    name=names,
    body=maps,
    fatal_id=st.booleans(),
)
def test_server_messages_round_trip(rid, result, code, msg, name, body, fatal_id) -> None:
    client, server = open_pair()
    client.send(Request(rid, "x", {}))
    server.receive_data(client.send(Request((rid + 1) % 2**63, "y", {})))
    server._outstanding.add(rid)  # as if the first request had arrived
    data = server.send(Event(name, body)) + server.send(Reply(rid, result))
    err_id = None if fatal_id else (rid + 1) % 2**63
    server.next_event()
    data += server.send(ErrorReply(err_id, code, msg))
    client.receive_data(data)
    assert client.next_event() == Event(name, body)
    assert client.next_event() == Reply(rid, result)
    assert client.next_event() == ErrorReply(err_id, code, msg)


@SETTINGS
@given(
    proto=names,
    version=st.integers(-(2**63), 2**63 - 1),
    client=names,
    challenged=st.booleans(),
    server=names,
    info=maps,
    devices=st.lists(maps, max_size=3),
)
def test_handshake_round_trip(proto, version, client, challenged, server, info, devices) -> None:
    c = Connection(Role.CLIENT, protocol=proto, version=version)
    s = Connection(Role.SERVER, protocol=proto, version=version)
    s.receive_data(c.send(Hello(proto, version, client)))
    assert s.next_event() == Hello(proto, version, client)
    if challenged:
        c.receive_data(s.send(Challenge(b"n" * 32)))
        assert c.next_event() == Challenge(b"n" * 32)
        s.receive_data(c.send(Auth(b"p" * 32)))
        assert s.next_event() == Auth(b"p" * 32)
    c.receive_data(s.send(Welcome(proto, version, server, info, devices)))
    assert c.next_event() == Welcome(proto, version, server, info, devices)


@SETTINGS
@given(data=st.binary(max_size=300), as_client=st.booleans(), chunk=st.integers(1, 50))
def test_random_bytes_raise_only_protocol_error(data: bytes, as_client: bool, chunk: int) -> None:
    client, server = open_pair()
    if as_client:
        client.send(Request(1, "x", {}))
    conn = client if as_client else server
    for i in range(0, len(data), chunk):
        pump(conn, data[i : i + chunk])
    pump_eof(conn)


@SETTINGS
@given(data=st.binary(max_size=200))
def test_random_body_in_valid_frame(data: bytes) -> None:
    for conn in (Connection(Role.SERVER, protocol=PROTO), open_pair()[1], open_pair()[0]):
        pump(conn, struct.pack(">I", len(data)) + data)


def _valid_stream() -> bytes:
    client, server = open_pair()
    c2 = Connection(Role.CLIENT, protocol=PROTO)
    stream = c2.send(Hello(PROTO, 1, "fuzz"))
    c2.state = client.state  # pretend the welcome arrived, to produce requests
    stream += c2.send(Request(1, "play", {"time": 8000, "data": b"\x01\x02" * 8, "gain_db": -3.5}))
    stream += c2.send(Request(2, "subscribe", {"events": ["underrun"]}))
    return stream


VALID = _valid_stream()


@SETTINGS
@given(
    edits=st.lists(
        st.tuples(st.integers(0, len(VALID) - 1), st.integers(0, 255)), min_size=1, max_size=6
    ),
    cut=st.integers(0, len(VALID)),
)
def test_mutated_valid_frames_raise_only_protocol_error(edits, cut) -> None:
    data = bytearray(VALID)
    for pos, byte in edits:
        data[pos] = byte
    server = Connection(Role.SERVER, protocol=PROTO, max_frame_size=4096)
    got = pump(server, bytes(data[:cut]))
    for ev in got:
        if isinstance(ev, Hello) and server.state.name == "AWAIT_WELCOME":
            server.send(Welcome(PROTO, 1, "s", {}, []))
        if isinstance(ev, Request):
            spec = OPS_AUDIO.get(ev.op)
            if spec is not None:
                try:
                    validate_args(spec, ev.args, ev.id)
                except ProtocolError:
                    pass
    pump(server, bytes(data[cut:]))
    pump_eof(server)


@SETTINGS
@given(
    args=st.dictionaries(
        st.sampled_from(
            ["device", "time", "data", "encoding", "channels", "context", "gain_db", "mode", "junk"]
        ),
        values,
        max_size=6,
    ),
    op=st.sampled_from(sorted(OPS_AUDIO)),
)
def test_validate_args_raises_only_protocol_error(args: dict, op: str) -> None:
    try:
        out = validate_args(OPS_AUDIO[op], args, 1)
    except ProtocolError as exc:
        assert exc.code in (ErrorCode.BadRequest, ErrorCode.BadValue, ErrorCode.BadLength)
        return
    assert set(out) <= {f.name for f in OPS_AUDIO[op].args}


def _outcome(conn: Connection, data: bytes) -> list[object]:
    """Every event (or error: code, fatality, request id) ``conn`` reads from ``data``, and
    its state and outstanding ids after each."""
    out: list[object] = []
    conn.receive_data(data)
    for _ in range(100):
        try:
            ev = conn.next_event()
        except ProtocolError as exc:
            out.append((exc.code, exc.fatal, exc.request_id, conn.state, conn.outstanding))
            if exc.fatal:
                return out
            continue
        out.append((ev, conn.state, conn.outstanding))
        if ev is NEED_DATA:
            return out
    raise AssertionError("next_event never settled")


def _full_path_only(conn: Connection) -> Connection:
    """``conn`` reading and sending every message through the full checks (no one-step lane
    for the calls of an open connection)."""
    conn._open_call = lambda body: None  # type: ignore[method-assign]
    conn._send_call = lambda event: None  # type: ignore[method-assign]
    return conn


#: Request ids: mostly ones the connection has outstanding (0 .. 3), then any valid or not.
call_ids = st.integers(0, 3) | st.sampled_from([-1, 2**63 - 1, 2**63, None, "1", 1.0, True])
#: Call arguments and results: plain maps, and maps with a bin key, lists, nested maps.
call_maps = st.dictionaries(st.text(max_size=8), scalars, max_size=4) | st.dictionaries(
    st.text(max_size=8) | st.binary(max_size=3), values, max_size=4
)


@st.composite
def call_messages(draw: st.DrawFn) -> dict:
    """A req, rep or evt map, well formed or with one key dropped, added or mistyped."""
    kind = draw(st.sampled_from(["req", "rep", "req", "rep", "evt"]))
    msg: dict = {"t": kind, "id": draw(call_ids)}
    if kind == "req":
        msg["op"] = draw(st.sampled_from(["get_time", "", "o" * 256, "o" * 257, 0, None]))
        msg["args"] = draw(call_maps | st.sampled_from([0, None, []]))
    elif kind == "rep":
        msg["result"] = draw(call_maps | st.none())
    else:
        msg = {"t": "evt", "name": draw(names), "body": draw(call_maps)}
    change = draw(st.sampled_from(["none", "none", "none", "drop", "add"]))
    if change == "drop":
        del msg[draw(st.sampled_from(sorted(msg)))]
    elif change == "add":
        msg[draw(st.sampled_from(["extra", "op", "result", "args"]))] = draw(values)
    return msg


def _deep(depth: int) -> dict:
    return {"a": _deep(depth - 1)} if depth > 1 else {}


#: Calls at an open server (ids 1 and 3 outstanding) and client (0, 1 and 2**63-1
#: outstanding) at each edge of the one-step reading, as well-formed neighbours.
EDGE_CALLS = [
    *[
        (False, {"t": "req", "id": rid, "op": op, "args": args})
        for rid, op, args in [
            (0, "get_time", {"device": 0}),
            (1, "get_time", {"device": 0}),  # already outstanding
            (2**63 - 1, "o" * 256, {}),
            (2**63, "x", {}),
            (-1, "x", {}),
            (True, "x", {}),
            (0, "o" * 257, {}),
            (0, 7, {}),
            (0, "x", {b"k": 1}),
            (0, "x", {"k": [1, {"j": b""}]}),
            (0, "x", {"k": {"j": 1}}),
            (0, "x", {"k": _deep(31)}),
            (0, "x", {"k": _deep(32)}),
            (0, "x", None),
            (0, "x", []),
        ]
    ],
    (False, {"t": "req", "id": 0, "op": "x", "args": {}, "extra": 1}),
    (False, {"t": "req", "id": 0, "op": "x"}),
    (False, {"t": "rep", "id": 0, "result": {}}),
    *[
        (True, {"t": "rep", "id": rid, "result": result})
        for rid, result in [
            (0, {"device": 0, "time": 5}),
            (2**63 - 1, {}),
            (2, {}),  # not outstanding
            (True, {}),
            (0, {b"k": 1}),
            (0, {"k": [1]}),
            (0, {"k": {"j": _deep(31)}}),
            (0, None),
        ]
    ],
    (True, {"t": "rep", "id": 0, "result": {}, "extra": 1}),
    (True, {"t": "rep", "id": 0}),
    (True, {"t": "req", "id": 0, "op": "x", "args": {}}),
]


@pytest.mark.parametrize(("as_client", "message"), EDGE_CALLS)
def test_open_call_edges_read_as_the_full_checks_read_them(as_client: bool, message: dict) -> None:
    _same_reading([message], as_client)


@settings(SETTINGS, max_examples=1000)
@given(
    messages=st.lists(call_messages(), min_size=1, max_size=4),
    as_client=st.booleans(),
)
def test_open_calls_read_as_the_full_checks_read_them(messages: list, as_client: bool) -> None:
    """The calls of an open connection, read in one step, give the events, errors and state
    the strict decode, from_wire and the transition table give, message by message."""
    _same_reading(messages, as_client)


def _same_reading(messages: list, as_client: bool) -> None:
    outcomes = []
    for fast in (True, False):
        client, server = open_pair()
        conn = client if as_client else server
        if not fast:
            _full_path_only(conn)
        if as_client:
            for rid in (0, 1, 2**63 - 1):
                client.send(Request(rid, "x", {}))
        else:
            server._outstanding.update((1, 3))
        outcomes.append(_outcome(conn, b"".join(raw_frame(m) for m in messages)))
    assert outcomes[0] == outcomes[1]


@SETTINGS
@given(rid=call_ids, op=names, args=call_maps, result=call_maps, outstanding=st.booleans())
def test_open_calls_sent_as_the_full_checks_send_them(
    rid: object, op: str, args: dict, result: dict, outstanding: bool
) -> None:
    """Requests and replies sent in one step give the bytes (or the error) and the state the
    full checks give."""
    outcomes = []
    for fast in (True, False):
        client, server = open_pair()
        if not fast:
            _full_path_only(client)
            _full_path_only(server)
        if outstanding and type(rid) is int:
            server._outstanding.add(rid)
            client._outstanding.add(rid)
        got: list[object] = []
        sends = ((client, Request(rid, op, args)), (server, Reply(rid, result)))  # type: ignore[arg-type]
        for conn, event in sends:
            try:
                got.append(conn.send(event))
            except ProtocolError as exc:
                got.append((exc.code, exc.fatal))
            got.append((conn.state, conn.outstanding))
        outcomes.append(got)
    assert outcomes[0] == outcomes[1]
