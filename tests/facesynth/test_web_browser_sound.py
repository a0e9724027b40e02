"""The browser-mode pieces that need no network: the page's audio/heard messages, the sound
message."""

from __future__ import annotations

import numpy as np
import pytest

from facesynth.web.browser_sound import pack_sound, unpack_sound
from facesynth.web.messages import LinkRefused, parse_message
from facesynth.web.poses import HEADER


def test_audio_and_heard_messages_are_checked() -> None:
    assert parse_message('{"op": "audio", "id": 3, "rate": 48000}')["rate"] == 48000
    assert parse_message('{"op": "audio", "id": 3}')["op"] == "audio"
    msg = parse_message('{"op": "heard", "heard": 4410, "underrun": 0}')
    assert (msg["heard"], msg["underrun"]) == (4410, 0)
    msg = parse_message(
        '{"op": "heard", "heard": 1, "underrun": 0, "latency_ms": 12, "low_ms": 3.5, "rtt_ms": 2}'
    )
    assert (msg["latency_ms"], msg["low_ms"], msg["rtt_ms"]) == (12.0, 3.5, 2.0)
    assert parse_message('{"op": "audio", "id": 3, "latency_ms": 20.5}')["latency_ms"] == 20.5
    for bad in (
        '{"op": "audio", "id": 1, "rate": 100}',
        '{"op": "audio", "id": 1, "rate": 4.5e4}',
        '{"op": "heard", "heard": -1, "underrun": 0}',
        '{"op": "heard", "heard": 1}',
        '{"op": "heard", "heard": 1.5, "underrun": 0}',
        '{"op": "heard", "heard": 1, "underrun": 0, "low_ms": -1}',
        '{"op": "heard", "heard": 1, "underrun": 0, "rtt_ms": 1e9}',
        '{"op": "heard", "heard": 1, "underrun": 0, "latency_ms": "5"}',
        '{"op": "audio", "id": 1, "latency_ms": NaN}',
    ):
        with pytest.raises(LinkRefused):
            parse_message(bad)


def test_a_sound_message_is_never_taken_for_a_pose() -> None:
    lin16 = np.arange(-5, 5, dtype="<i2").tobytes()
    msg = pack_sound(123456, lin16)
    assert unpack_sound(msg) == (123456, lin16)
    # a pose's first double is its device time (>= 0): the page tells them apart by it
    assert np.frombuffer(msg[:8], "<f8")[0] == -1.0
    with pytest.raises(ValueError):
        unpack_sound(HEADER.pack(5.0, 0, 0, 0, 0, 0, 0))
