"""The page's link to the gateway: what each side sends, checked here (pure).

Text messages are JSON objects with an ``op`` (page → gateway) or a ``type`` (gateway → page);
poses travel as binary messages (:mod:`facesynth.web.poses`).  A message that is not what this
module accepts closes that page's link only, with the reason (:class:`LinkRefused`).

The token: a page from a host other than loopback must prove it holds the gateway's token the
way every DECface client does (:mod:`protocol.auth`): the gateway's first message is a
``challenge`` with a fresh nonce, the page answers ``auth`` with
HMAC-SHA256(token, "decface-auth\\0" + "decface-web" + "\\0" + nonce) made by WebCrypto; the
token never travels.
"""

from __future__ import annotations

import json
from typing import Any

from protocol.tts_ops import MAX_TEXT_CHARS, check_rate_wpm, check_text

#: The gateway's default port (``decface web --listen``).
WEB_DEFAULT_PORT: int = 8080
#: The protocol name the page's token proof is made for (keeps a proof for ttsd from counting).
WEB_PROTOCOL: str = "decface-web"
#: Largest text message a page may send (a ``say`` of the longest text ttsd takes, as JSON).
MAX_MESSAGE_BYTES: int = 6 * MAX_TEXT_CHARS + 1024
#: WebSocket close code for a policy refusal (RFC 6455 §7.4.1: 1008 policy violation).
CLOSE_POLICY: int = 1008
#: WebSocket close code for a message too big (RFC 6455: 1009).
CLOSE_TOO_BIG: int = 1009
#: Device rates a browser-mode page may ask for (its AudioContext's own rate).
MIN_AUDIO_RATE: int = 8000
MAX_AUDIO_RATE: int = 192000
#: Longest duration a page may report having measured (its output latency, round trip...).
MAX_MEASURED_MS: float = 10000.0
#: Most say/stop/ping messages a page may have in flight at once.
MAX_IN_FLIGHT: int = 8


class LinkRefused(Exception):
    """A page's message cannot be accepted: its link closes with ``code`` and this reason."""

    def __init__(self, reason: str, code: int = CLOSE_POLICY) -> None:
        super().__init__(reason)
        self.reason = reason[:120]  # a close frame's reason is at most 123 bytes
        self.code = code


def _field(
    msg: dict[str, Any], name: str, kind: type | tuple[type, ...], required: bool = True
) -> Any:
    value = msg.get(name)
    if value is None:
        if required:
            raise LinkRefused(f"{msg.get('op')}: {name} is missing")
        return None
    if isinstance(value, bool) or not isinstance(value, kind):
        raise LinkRefused(f"{msg.get('op')}: {name} has the wrong type")
    return value


def _milliseconds(msg: dict[str, Any], name: str) -> None:
    """An optional duration the page measured (ms, 0..MAX_MEASURED_MS), made a float."""
    value = _field(msg, name, (int, float), required=False)
    if value is None:
        return
    if not 0 <= value <= MAX_MEASURED_MS:  # NaN fails too
        raise LinkRefused(f"{msg.get('op')}: {name} must be 0..{MAX_MEASURED_MS:g} ms")
    msg[name] = float(value)


def parse_message(text: str | bytes | None) -> dict[str, Any]:
    """One page message, checked: ``auth`` {proof}, ``say`` {id, text, voice?, rate?},
    ``stop`` {id}, ``ping`` {id, t}; in browser mode ``audio`` {id, rate?, latency_ms?} (open
    the page's sound device; its output latency) and ``heard`` {heard, underrun, latency_ms?,
    low_ms?, rtt_ms?} (the frame at its output now, the frames its output ran dry for in all;
    its output latency, the least it held buffered since its last report, the round trip of
    its last report to the samples that answered it: what the adaptive lead is made of).
    LinkRefused if anything is wrong."""
    if text is None:
        raise LinkRefused("the page sent a binary message; only JSON text is accepted")
    if isinstance(text, bytes):
        raise LinkRefused("the page sent a binary message; only JSON text is accepted")
    if len(text) > MAX_MESSAGE_BYTES:
        raise LinkRefused("message too big", CLOSE_TOO_BIG)
    try:
        msg = json.loads(text)
    except ValueError:
        raise LinkRefused("the page sent a message that is not JSON") from None
    if not isinstance(msg, dict):
        raise LinkRefused("a message must be a JSON object")
    op = msg.get("op")
    if op == "auth":
        proof = _field(msg, "proof", str)
        try:
            msg["proof"] = bytes.fromhex(proof)
        except ValueError:
            raise LinkRefused("auth: proof is not hex") from None
    elif op == "say":
        _field(msg, "id", int)
        try:
            check_text(_field(msg, "text", str))
        except ValueError as exc:
            raise LinkRefused(f"say: {exc}", CLOSE_TOO_BIG) from None
        _field(msg, "voice", str, required=False)
        rate = _field(msg, "rate", (int, float), required=False)
        if rate is not None:
            try:
                msg["rate"] = check_rate_wpm(float(rate), "rate")
            except ValueError as exc:
                raise LinkRefused(f"say: {exc}") from None
    elif op == "audio":
        _field(msg, "id", int)
        rate = _field(msg, "rate", int, required=False)
        if rate is not None and not MIN_AUDIO_RATE <= rate <= MAX_AUDIO_RATE:
            raise LinkRefused(f"audio: rate must be {MIN_AUDIO_RATE}..{MAX_AUDIO_RATE} Hz")
        _milliseconds(msg, "latency_ms")
    elif op == "heard":
        if _field(msg, "heard", int) < 0 or _field(msg, "underrun", int) < 0:
            raise LinkRefused("heard: frames must not be negative")
        for name in ("latency_ms", "low_ms", "rtt_ms"):
            _milliseconds(msg, name)
    elif op in ("stop", "ping"):
        _field(msg, "id", int)
        if op == "ping":
            _field(msg, "t", (int, float))
    else:
        raise LinkRefused(f"unknown op {str(op)[:40]!r}")
    return msg


def reply(kind: str, **fields: Any) -> str:
    """A gateway message to the page."""
    return json.dumps({"type": kind, **fields}, separators=(",", ":"))
