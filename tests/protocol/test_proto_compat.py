"""Older peers: the ``err`` refusing a hello of another service, read by the rules of the
DECface releases before ``err`` had optional keys (an exact key set; the server's protocol
recovered from the message's fixed phrase), and by this one."""

from __future__ import annotations

import re
from typing import Any

import msgpack

from protocol import Connection, ErrorCode, ErrorReply, Hello, ProtocolError, Role, State
from protocol.wire import from_wire, to_wire
from tests.protocol.proto_helpers import raw_frame

#: The old decoder's rules for ``err``: exactly these keys, a known code, a str message ...
OLD_ERR_KEYS = frozenset({"t", "id", "code", "message"})
#: ... and how the old clients named the service they reached (their ``server_protocol_in``).
OLD_SERVER_PHRASE = re.compile(r"the server speaks '([^']*)' version (-?\d+)")


def old_decode_err(frame: bytes) -> tuple[str, str, tuple[str, int] | None]:
    """An ``err`` frame decoded as an older peer did: (code, message, the server it names);
    AssertionError where the old decoder refused it (a generic protocol error to its user)."""
    msg: dict[str, Any] = msgpack.unpackb(frame[4:], raw=False)
    assert msg["t"] == "err"
    assert set(msg) == OLD_ERR_KEYS, f"an old peer refuses err with keys {sorted(msg)}"
    assert type(msg["code"]) is str and type(msg["message"]) is str and msg["id"] is None
    found = OLD_SERVER_PHRASE.search(msg["message"])
    return msg["code"], msg["message"], (found[1], int(found[2])) if found else None


def refusal(server_protocol: str = "decface-audio") -> bytes:
    """The bytes a server of ``server_protocol`` answers a ttsd client's hello with."""
    server = Connection(Role.SERVER, protocol=server_protocol, version=2)
    server.receive_data(
        raw_frame({"t": "hello", "protocol": "decface-tts", "version": 2, "client": "c"})
    )
    try:
        server.next_event()
    except ProtocolError as exc:
        return server.send(ErrorReply(None, exc.code, exc.message, exc.server))
    raise AssertionError("the mismatched hello was accepted")


def test_an_older_peer_decodes_the_refusal_and_learns_which_service_it_reached():
    code, message, server = old_decode_err(refusal())
    assert code == "BadMatch" and server == ("decface-audio", 2), message


def test_this_release_reads_the_same_refusal_into_its_fields():
    client = Connection(Role.CLIENT, protocol="decface-tts", version=2)
    client.send(Hello("decface-tts", 2, "c"))
    client.receive_data(refusal())
    got = client.next_event()
    assert isinstance(got, ErrorReply) and got.server == ("decface-audio", 2)
    assert client.server_protocol == ("decface-audio", 2) and client.state is State.CLOSED


def test_the_server_named_travels_even_where_the_message_does_not_say_it():
    reply = ErrorReply(None, ErrorCode.BadMatch, "not this one", ("decface-x", 3))
    wire = to_wire(reply)
    assert set(wire) == OLD_ERR_KEYS
    assert from_wire(wire).server == ("decface-x", 3)
    assert wire["message"].startswith("not this one")


def test_the_optional_keys_some_peers_sent_are_still_read():
    msg = {
        "t": "err",
        "id": None,
        "code": "BadMatch",
        "message": "mismatch",
        "protocol": "decface-audio",
        "version": 2,
    }
    got = from_wire(msg)
    assert isinstance(got, ErrorReply) and got.server == ("decface-audio", 2)


def test_other_errors_name_no_server():
    got = from_wire(
        {"t": "err", "id": 3, "code": "BadValue", "message": "the server speaks 'x' version 1"}
    )
    assert isinstance(got, ErrorReply) and got.server is None
