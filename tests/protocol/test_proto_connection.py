"""The connection state machine, edge by edge, over bytes."""

# The tests read fields of the event they have just made the connection produce, without
# narrowing each union first.
# mypy: disable-error-code=union-attr

from __future__ import annotations

import pytest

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
    State,
    Welcome,
)
from protocol.auth import new_nonce, proof_valid, token_proof
from tests.protocol.proto_helpers import PROTO, events, open_pair, raw_frame, server_open


def expect_fatal(conn: Connection, data: bytes, code: ErrorCode) -> ProtocolError:
    conn.receive_data(data)
    with pytest.raises(ProtocolError) as info:
        conn.next_event()
    assert info.value.fatal
    assert info.value.code is code, info.value
    assert conn.state is State.ERROR
    return info.value


def test_handshake_and_round_trip() -> None:
    client, server = open_pair()
    assert client.state is State.OPEN and server.state is State.OPEN
    assert client.peer_welcome.devices == [{"id": 0}]
    assert server.peer_hello.client == "test-client"
    server.receive_data(client.send(Request(1, "get_time", {"device": 0})))
    assert server.next_event() == Request(1, "get_time", {"device": 0})
    assert server.outstanding == {1} and client.outstanding == {1}
    client.receive_data(server.send(Reply(1, {"time": 5})))
    assert client.next_event() == Reply(1, {"time": 5})
    assert client.outstanding == frozenset() and server.outstanding == frozenset()


def test_pipelined_requests_answered_out_of_order() -> None:
    client, server = open_pair()
    data = b"".join(client.send(Request(i, "get_time", {})) for i in range(5))
    server.receive_data(data)
    got = events(server)
    assert [e.id for e in got] == [0, 1, 2, 3, 4]
    out = b"".join(server.send(Reply(i, {})) for i in (4, 2, 0))
    out += server.send(ErrorReply(1, ErrorCode.BadValue, "no")) + server.send(Reply(3, {}))
    client.receive_data(out)
    answers = events(client)
    assert [a.id for a in answers] == [4, 2, 0, 1, 3]
    assert isinstance(answers[3], ErrorReply) and answers[3].code is ErrorCode.BadValue
    assert client.outstanding == frozenset()


def test_client_must_send_hello_first() -> None:
    client = Connection(Role.CLIENT, protocol=PROTO)
    with pytest.raises(ProtocolError) as info:
        client.send(Request(1, "get_time", {}))
    assert info.value.code is ErrorCode.BadState and not info.value.fatal
    assert client.state is State.AWAIT_HELLO


def test_client_cannot_request_before_welcome() -> None:
    client = Connection(Role.CLIENT, protocol=PROTO)
    client.send(Hello(PROTO, 1, "c"))
    assert client.state is State.AWAIT_WELCOME
    with pytest.raises(ProtocolError):
        client.send(Request(1, "get_time", {}))
    with pytest.raises(ProtocolError):
        client.send(Hello(PROTO, 1, "c"))


def test_server_rejects_request_before_hello() -> None:
    server = Connection(Role.SERVER, protocol=PROTO)
    req = raw_frame({"t": "req", "id": 1, "op": "x", "args": {}})
    expect_fatal(server, req, ErrorCode.BadState)


def test_server_rejects_request_between_hello_and_welcome() -> None:
    server = Connection(Role.SERVER, protocol=PROTO)
    server.receive_data(raw_frame({"t": "hello", "protocol": PROTO, "version": 1, "client": "c"}))
    assert isinstance(server.next_event(), Hello)
    req = raw_frame({"t": "req", "id": 1, "op": "x", "args": {}})
    expect_fatal(server, req, ErrorCode.BadState)


@pytest.mark.parametrize(
    "hello",
    [
        {"t": "hello", "protocol": "decface-tts", "version": 1, "client": "c"},
        {"t": "hello", "protocol": PROTO, "version": 2, "client": "c"},
    ],
)
def test_protocol_mismatch_is_bad_match_then_server_may_answer(hello: dict) -> None:
    server = Connection(Role.SERVER, protocol=PROTO)
    exc = expect_fatal(server, raw_frame(hello), ErrorCode.BadMatch)
    data = server.send(ErrorReply(None, exc.code, exc.message))
    assert server.state is State.CLOSED
    client = Connection(Role.CLIENT, protocol=PROTO)
    client.send(Hello(PROTO, 1, "c"))
    client.receive_data(data)
    ev = client.next_event()
    # the message names the server's protocol: the client end reads it back as ``server``
    assert ev == ErrorReply(None, ErrorCode.BadMatch, exc.message, exc.server)
    assert client.state is State.CLOSED
    assert isinstance(client.next_event(), ConnectionClosed)


def test_bool_version_is_rejected() -> None:
    server = Connection(Role.SERVER, protocol=PROTO)
    hello = {"t": "hello", "protocol": PROTO, "version": True, "client": "c"}
    expect_fatal(server, raw_frame(hello), ErrorCode.BadRequest)


def test_hello_carries_no_token() -> None:
    server = Connection(Role.SERVER, protocol=PROTO)
    bad = {"t": "hello", "protocol": PROTO, "version": 1, "client": "c", "token": "s3"}
    exc = expect_fatal(server, raw_frame(bad), ErrorCode.BadRequest)
    assert "token" in exc.message


def _challenged() -> tuple[Connection, Connection]:
    client = Connection(Role.CLIENT, protocol=PROTO)
    server = Connection(Role.SERVER, protocol=PROTO)
    server.receive_data(client.send(Hello(PROTO, 1, "c")))
    assert isinstance(server.next_event(), Hello)
    client.receive_data(server.send(Challenge(new_nonce())))
    assert isinstance(client.next_event(), Challenge)
    assert client.state is State.AUTH and server.state is State.AUTH
    return client, server


def test_challenge_then_auth_then_welcome() -> None:
    client, server = _challenged()
    nonce = client.challenge.nonce
    assert nonce == server.challenge.nonce and len(nonce) == 32
    with pytest.raises(ProtocolError):
        client.send(Request(1, "get_time", {}))  # not before the welcome
    server.receive_data(client.send(Auth(token_proof("s3", nonce, PROTO))))
    auth = server.next_event()
    assert isinstance(auth, Auth) and server.peer_auth == auth
    assert proof_valid("s3", server.challenge.nonce, PROTO, auth.proof)
    assert not proof_valid("s4", server.challenge.nonce, PROTO, auth.proof)
    with pytest.raises(ProtocolError):
        server.send(Challenge(new_nonce()))  # one challenge per connection
    client.receive_data(server.send(Welcome(PROTO, 1, "s", {}, [])))
    assert isinstance(client.next_event(), Welcome) and client.state is State.OPEN


def test_a_proof_binds_the_nonce_and_the_protocol() -> None:
    nonce = new_nonce()
    proof = token_proof("s3", nonce, PROTO)
    assert len(proof) == 32 and b"s3" not in proof
    assert proof_valid("s3", nonce, PROTO, proof)
    assert not proof_valid("s3", new_nonce(), PROTO, proof)
    assert not proof_valid("s3", nonce, "decface-tts", proof)
    assert not proof_valid("s3", nonce, PROTO, None)


def test_auth_out_of_turn_and_malformed_challenges_are_fatal() -> None:
    server = Connection(Role.SERVER, protocol=PROTO)
    server.receive_data(Connection(Role.CLIENT, protocol=PROTO).send(Hello(PROTO, 1, "c")))
    server.next_event()
    expect_fatal(server, raw_frame({"t": "auth", "proof": b"p" * 32}), ErrorCode.BadState)
    client, server = _challenged()
    expect_fatal(server, raw_frame({"t": "auth", "proof": b"short"}), ErrorCode.BadLength)
    client = Connection(Role.CLIENT, protocol=PROTO)
    client.send(Hello(PROTO, 1, "c"))
    expect_fatal(
        client,
        raw_frame({"t": "challenge", "nonce": b"n" * 8, "method": "hmac-sha256"}),
        ErrorCode.BadLength,
    )
    client, server = _challenged()
    again = raw_frame({"t": "challenge", "nonce": b"n" * 32, "method": "hmac-sha256"})
    expect_fatal(client, again, ErrorCode.BadState)


def test_an_unchallenged_client_cannot_send_auth_and_the_server_may_refuse_it() -> None:
    client = Connection(Role.CLIENT, protocol=PROTO)
    client.send(Hello(PROTO, 1, "c"))
    with pytest.raises(ProtocolError):
        client.send(Auth(None))
    client, server = _challenged()
    server.receive_data(client.send(Auth(None)))
    assert server.next_event() == Auth(None)
    client.receive_data(server.send(ErrorReply(None, ErrorCode.BadAccess, "a token is required")))
    assert client.next_event().code is ErrorCode.BadAccess and client.state is State.CLOSED


def test_a_mismatch_names_the_server_protocol() -> None:
    server = Connection(Role.SERVER, protocol="decface-audio", version=2)
    exc = expect_fatal(
        server,
        raw_frame({"t": "hello", "protocol": "decface-tts", "version": 2, "client": "c"}),
        ErrorCode.BadMatch,
    )
    assert exc.server == ("decface-audio", 2)
    # the server's answer carries it (in the message, where older peers read it too), and the
    # client end learns it
    client = Connection(Role.CLIENT, protocol="decface-tts", version=2)
    client.send(Hello("decface-tts", 2, "c"))
    client.receive_data(server.send(ErrorReply(None, exc.code, exc.message, exc.server)))
    got = client.next_event()
    assert isinstance(got, ErrorReply) and got.server == ("decface-audio", 2)
    assert client.server_protocol == ("decface-audio", 2) and client.state is State.CLOSED


def test_server_refuses_access_and_closes() -> None:
    client = Connection(Role.CLIENT, protocol=PROTO)
    server = Connection(Role.SERVER, protocol=PROTO)
    server.receive_data(client.send(Hello(PROTO, 1, "c")))
    server.next_event()
    client.receive_data(server.send(ErrorReply(None, ErrorCode.BadAccess, "token required")))
    assert server.state is State.CLOSED
    assert client.next_event().code is ErrorCode.BadAccess
    assert client.state is State.CLOSED
    with pytest.raises(ProtocolError):
        server.send(Welcome(PROTO, 1, "s", {}, []))


def test_second_hello_is_bad_state() -> None:
    server = server_open()
    hello = {"t": "hello", "protocol": PROTO, "version": 1, "client": "c"}
    expect_fatal(server, raw_frame(hello), ErrorCode.BadState)


def test_client_sends_duplicate_outstanding_id_locally_refused() -> None:
    client, _ = open_pair()
    client.send(Request(1, "a", {}))
    with pytest.raises(ProtocolError) as info:
        client.send(Request(1, "b", {}))
    assert info.value.code is ErrorCode.BadRequest and not info.value.fatal
    assert client.outstanding == {1}


def test_server_duplicate_outstanding_id_is_fatal_bad_request() -> None:
    server = server_open()
    server.receive_data(raw_frame({"t": "req", "id": 9, "op": "a", "args": {}}))
    server.next_event()
    expect_fatal(
        server, raw_frame({"t": "req", "id": 9, "op": "a", "args": {}}), ErrorCode.BadRequest
    )


def test_id_reusable_after_answer() -> None:
    client, server = open_pair()
    for _ in range(3):
        server.receive_data(client.send(Request(1, "a", {})))
        server.next_event()
        client.receive_data(server.send(Reply(1, {})))
        client.next_event()


@pytest.mark.parametrize("rid", [-1, 2**63, True, 1.0, "1", None])
def test_bad_request_ids_are_fatal(rid: object) -> None:
    server = server_open()
    expect_fatal(
        server, raw_frame({"t": "req", "id": rid, "op": "a", "args": {}}), ErrorCode.BadRequest
    )


@pytest.mark.parametrize(
    "msg",
    [
        {"t": "req", "id": 3, "op": "a", "args": [1]},
        {"t": "req", "id": 3, "op": 5, "args": {}},
        {"t": "req", "id": 3, "op": "a"},
        {"t": "req", "id": 3, "op": "a", "args": {}, "extra": 1},
    ],
)
def test_malformed_request_with_readable_id_is_non_fatal(msg: dict) -> None:
    server = server_open()
    server.receive_data(raw_frame(msg) + raw_frame({"t": "req", "id": 4, "op": "b", "args": {}}))
    with pytest.raises(ProtocolError) as info:
        server.next_event()
    exc = info.value
    assert not exc.fatal and exc.request_id == 3 and exc.code is ErrorCode.BadRequest
    assert server.state is State.OPEN and 3 in server.outstanding
    server.send(ErrorReply(exc.request_id, exc.code, exc.message))
    assert server.next_event() == Request(4, "b", {})


def test_unknown_message_type_and_missing_keys_are_fatal() -> None:
    expect_fatal(server_open(), raw_frame({"t": "bogus"}), ErrorCode.BadRequest)
    expect_fatal(server_open(), raw_frame({"x": 1}), ErrorCode.BadRequest)
    expect_fatal(server_open(), raw_frame({"t": 1}), ErrorCode.BadRequest)


def test_client_may_not_send_server_messages() -> None:
    client, _ = open_pair()
    for ev in (
        Reply(1, {}),
        Event("x", {}),
        Welcome(PROTO, 1, "s", {}, []),
        ErrorReply(1, ErrorCode.BadValue, "x"),
    ):
        with pytest.raises(ProtocolError):
            client.send(ev)


def test_server_may_not_send_client_messages() -> None:
    server = server_open()
    for ev in (Request(1, "x", {}), Hello(PROTO, 1, "c")):
        with pytest.raises(ProtocolError):
            server.send(ev)


def test_server_reply_for_unknown_id_refused_locally() -> None:
    server = server_open()
    with pytest.raises(ProtocolError) as info:
        server.send(Reply(77, {}))
    assert not info.value.fatal and server.state is State.OPEN
    with pytest.raises(ProtocolError):
        server.send(ErrorReply(77, ErrorCode.BadOp, "x"))


@pytest.mark.parametrize(
    "msg",
    [
        {"t": "rep", "id": 5, "result": {}},
        {"t": "err", "id": 5, "code": "BadValue", "message": "m"},
    ],
)
def test_client_rejects_answer_for_unknown_id(msg: dict) -> None:
    client, _ = open_pair()
    expect_fatal(client, raw_frame(msg), ErrorCode.BadState)


def test_client_rejects_unknown_error_code() -> None:
    client, _ = open_pair()
    client.send(Request(5, "a", {}))
    expect_fatal(
        client,
        raw_frame({"t": "err", "id": 5, "code": "BadNews", "message": "m"}),
        ErrorCode.BadRequest,
    )


def test_client_rejects_requests_and_hello_from_server() -> None:
    client, _ = open_pair()
    expect_fatal(
        client, raw_frame({"t": "req", "id": 1, "op": "a", "args": {}}), ErrorCode.BadState
    )
    client, _ = open_pair()
    expect_fatal(
        client,
        raw_frame({"t": "hello", "protocol": PROTO, "version": 1, "client": "c"}),
        ErrorCode.BadState,
    )


def test_events_from_server_only_in_open() -> None:
    client, server = open_pair()
    client.receive_data(server.send(Event("underrun", {"device": 0})))
    assert client.next_event() == Event("underrun", {"device": 0})
    server_new = Connection(Role.SERVER, protocol=PROTO)
    with pytest.raises(ProtocolError):
        server_new.send(Event("underrun", {}))
    expect_fatal(server, raw_frame({"t": "evt", "name": "x", "body": {}}), ErrorCode.BadState)


def test_event_before_welcome_is_bad_state() -> None:
    client = Connection(Role.CLIENT, protocol=PROTO)
    client.send(Hello(PROTO, 1, "c"))
    expect_fatal(client, raw_frame({"t": "evt", "name": "x", "body": {}}), ErrorCode.BadState)


def test_welcome_mismatch_at_client_is_bad_match() -> None:
    client = Connection(Role.CLIENT, protocol=PROTO)
    client.send(Hello(PROTO, 1, "c"))
    welcome = {
        "t": "welcome",
        "protocol": "decface-tts",
        "version": 1,
        "server": "s",
        "info": {},
        "devices": [],
    }
    expect_fatal(client, raw_frame(welcome), ErrorCode.BadMatch)


def test_welcome_devices_must_be_maps() -> None:
    client = Connection(Role.CLIENT, protocol=PROTO)
    client.send(Hello(PROTO, 1, "c"))
    welcome = {
        "t": "welcome",
        "protocol": PROTO,
        "version": 1,
        "server": "s",
        "info": {},
        "devices": [1],
    }
    expect_fatal(client, raw_frame(welcome), ErrorCode.BadRequest)


def test_connection_level_error_closes_client() -> None:
    client, server = open_pair()
    client.send(Request(1, "a", {}))
    client.receive_data(server.send(ErrorReply(None, ErrorCode.BadImplementation, "bye")))
    assert server.state is State.CLOSED
    assert client.next_event().id is None
    assert client.state is State.CLOSED
    client.receive_data(raw_frame({"t": "rep", "id": 1, "result": {}}))
    assert isinstance(client.next_event(), ConnectionClosed)


def test_error_state_repeats_error_and_allows_one_error_reply() -> None:
    server = server_open()
    exc = expect_fatal(server, raw_frame([1]), ErrorCode.BadRequest)
    with pytest.raises(ProtocolError) as again:
        server.next_event()
    assert again.value is exc
    with pytest.raises(ProtocolError):
        server.send(Event("x", {}))
    server.send(ErrorReply(None, exc.code, exc.message))
    assert server.state is State.CLOSED


def test_long_names_rejected() -> None:
    server = Connection(Role.SERVER, protocol=PROTO)
    hello = {"t": "hello", "protocol": PROTO, "version": 1, "client": "c" * 300}
    expect_fatal(server, raw_frame(hello), ErrorCode.BadLength)


def test_need_data_on_empty() -> None:
    server = Connection(Role.SERVER, protocol=PROTO)
    assert server.next_event() is NEED_DATA
    assert repr(NEED_DATA) == "NEED_DATA"
