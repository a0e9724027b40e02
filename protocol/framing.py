"""Frames: a 4-byte big-endian unsigned length, then exactly one msgpack map of that many bytes.

Decoding is strict: the body must be one msgpack map with string keys holding only nil, bool,
64-bit ints, float, str, bin, arrays and maps (no ext types, no timestamps), nothing after it,
nested at most :data:`MAX_DEPTH` deep.  A length prefix over the limit is refused at once, before
any of the body is buffered.  Every failure is a fatal :class:`~protocol.errors.ProtocolError`.
"""

from __future__ import annotations

import operator
import struct
from typing import Any

import msgpack

from protocol.errors import ErrorCode, ProtocolError

#: Default hard maximum frame body size in bytes (the 4-byte prefix not counted).
DEFAULT_MAX_FRAME: int = 4 * 1024 * 1024

#: Size of the length prefix in bytes.
HEADER_SIZE: int = 4

#: Deepest nesting of arrays/maps accepted inside one frame (the top-level map is depth 1).
MAX_DEPTH: int = 32

_HEADER = struct.Struct(">I")
_INT64_MIN = -(2**63)
_UINT64_MAX = 2**64 - 1


def _reject_ext(code: int, data: bytes) -> Any:
    raise ValueError(f"msgpack ext type {code} is not allowed")


def _pack_default(obj: Any) -> Any:
    """Accept int-like and float-like scalars (e.g. numpy's) by converting them; reject others."""
    if hasattr(obj, "__index__"):
        return operator.index(obj)
    if isinstance(obj, tuple):
        return list(obj)
    if hasattr(obj, "__float__") and not hasattr(obj, "__len__"):
        return float(obj)
    raise TypeError(f"cannot encode {type(obj).__name__} on the wire")


#: Scalar types a decoded frame may hold (msgpack only makes ints that fit in 64 bits).
_SCALARS = frozenset({type(None), bool, int, float, str, bytes})


def check_plain(obj: Any) -> None:
    """Raise ``ValueError`` unless ``obj`` is a tree of the wire's plain types (see module doc).

    Every decoded frame passes here, so this is written for speed: one type lookup per value.
    """
    stack: list[tuple[Any, int]] = [(obj, 1)]
    while stack:
        value, depth = stack.pop()
        kind = type(value)
        if kind is dict:
            for key in value:
                if type(key) is not str:
                    raise ValueError(f"map key of type {type(key).__name__}; keys must be str")
            items = value.values()
        elif kind is list:
            items = value
        else:
            _check_scalar(value)
            continue
        if depth > MAX_DEPTH:
            raise ValueError(f"nested deeper than {MAX_DEPTH}")
        for item in items:
            kind = type(item)
            if kind is dict or kind is list:
                stack.append((item, depth + 1))
            elif kind is int:
                if not _INT64_MIN <= item <= _UINT64_MAX:
                    _check_scalar(item)
            elif kind not in _SCALARS:
                _check_scalar(item)


def _check_scalar(value: Any) -> None:
    kind = type(value)
    if value is None or kind is bool or kind is float or kind is str or kind is bytes:
        return
    if kind is int:
        if not _INT64_MIN <= value <= _UINT64_MAX:
            raise ValueError(f"integer {value} does not fit in 64 bits")
        return
    raise ValueError(f"value of type {kind.__name__} is not allowed")


#: Leaf types a decoded frame holds (msgpack's ints always fit in 64 bits), and map key types.
_LEAVES = frozenset({type(None), bool, int, float, str, bytes})
_KEYS = frozenset({str})


def _flat_plain(msg: dict[Any, Any]) -> bool:
    """Whether a decoded map is plain at a glance: str keys, each value a leaf or a map of str
    keys to leaves (every request and reply of a clock poll).  The type sets are built at C
    speed; anything else (lists, deeper maps, a bad key) goes through :func:`check_plain`."""
    if not _KEYS.issuperset(map(type, msg)):
        return False
    for value in msg.values():
        kind = type(value)
        if kind is dict:
            if not (
                _KEYS.issuperset(map(type, value)) and _LEAVES.issuperset(map(type, value.values()))
            ):
                return False
        elif kind not in _LEAVES:
            return False
    return True


def flat_map(value: dict[Any, Any]) -> bool:
    """Whether a decoded map holds str keys and leaf values only (checked at C speed): the
    arguments or result of a call such as a clock poll, plain at any depth limit."""
    return _KEYS.issuperset(map(type, value)) and _LEAVES.issuperset(map(type, value.values()))


def unpack_body(body: bytes) -> Any:
    """A frame body as msgpack decodes it (ext types refused, nothing may follow), or None
    where it does not decode; :func:`decode_body` says why, and what else it must be."""
    try:
        return msgpack.unpackb(body, raw=False, strict_map_key=True, ext_hook=_reject_ext)
    except Exception:  # noqa: BLE001 - msgpack raises many types for garbage
        return None


#: The 4-byte length prefix of a body of N bytes: ``frame_header(N) + body`` is the frame.
frame_header = _HEADER.pack


def new_packer() -> msgpack.Packer:
    """A msgpack packer for :func:`encode_frame`, made once per connection end (one is not
    safe for two threads at once: a connection end is used by one task at a time)."""
    return msgpack.Packer(use_bin_type=True, default=_pack_default, autoreset=True)


def encode_frame(
    message: dict[str, Any],
    max_frame_size: int = DEFAULT_MAX_FRAME,
    packer: msgpack.Packer | None = None,
) -> bytes:
    """Encode one message map as a frame; ``ProtocolError`` (non-fatal) if it cannot be sent.
    ``packer`` (from :func:`new_packer`): reuse it instead of making one for this frame."""
    if not isinstance(message, dict):
        raise ProtocolError(ErrorCode.BadRequest, "a frame holds one map")
    try:
        body = (packer or new_packer()).pack(message)
    except OverflowError as exc:
        raise ProtocolError(ErrorCode.BadValue, f"integer does not fit in 64 bits: {exc}") from None
    except UnicodeEncodeError as exc:
        raise ProtocolError(
            ErrorCode.BadValue,
            f"text is not valid Unicode: {exc.object[exc.start : exc.end]!r} at character "
            f"{exc.start} (lone surrogates: bytes that were not UTF-8 where text was read)",
        ) from None
    except (TypeError, ValueError) as exc:
        raise ProtocolError(ErrorCode.BadValue, f"cannot encode message: {exc}") from None
    if len(body) > max_frame_size:
        raise ProtocolError(
            ErrorCode.BadLength,
            f"message of {len(body)} bytes exceeds the frame limit of {max_frame_size} bytes",
        )
    return _HEADER.pack(len(body)) + body


def decode_body(body: bytes) -> dict[str, Any]:
    """Decode one frame body strictly into a map; fatal ``ProtocolError`` on anything else."""
    try:
        obj = msgpack.unpackb(
            body,
            raw=False,
            strict_map_key=True,
            use_list=True,
            ext_hook=_reject_ext,
        )
    except msgpack.ExtraData:
        raise ProtocolError(
            ErrorCode.BadRequest,
            "trailing bytes after the message inside the frame",
            fatal=True,
        ) from None
    except Exception as exc:  # noqa: BLE001 - msgpack raises many types for garbage
        raise ProtocolError(
            ErrorCode.BadRequest,
            f"frame body is not valid msgpack: {type(exc).__name__}: {exc}",
            fatal=True,
        ) from None
    if not isinstance(obj, dict):
        raise ProtocolError(
            ErrorCode.BadRequest,
            f"frame holds a {type(obj).__name__}, not a map",
            fatal=True,
        )
    if _flat_plain(obj):
        return obj
    try:
        check_plain(obj)
    except ValueError as exc:
        raise ProtocolError(ErrorCode.BadRequest, f"frame content: {exc}", fatal=True) from None
    return obj


class FrameDecoder:
    """Splits a byte stream into frame bodies, refusing oversize length prefixes up front."""

    def __init__(self, max_frame_size: int = DEFAULT_MAX_FRAME) -> None:
        if max_frame_size < 1 or max_frame_size > 0xFFFFFFFF:
            raise ValueError("max_frame_size must be within 1 .. 2**32-1 bytes")
        self.max_frame_size = max_frame_size
        self._buf = bytearray()
        self._pos = 0  # start of the first unread byte in _buf

    @property
    def buffered(self) -> int:
        """Bytes received but not yet returned as a frame."""
        return len(self._buf) - self._pos

    def feed(self, data: bytes | bytearray) -> None:
        """Append received bytes."""
        if self._pos and self._pos == len(self._buf):
            self._buf.clear()
            self._pos = 0
        self._buf += data

    def next_body(self) -> bytes | None:
        """The next complete frame body, or ``None`` when more bytes are needed."""
        buf, pos = self._buf, self._pos
        if len(buf) - pos < HEADER_SIZE:
            return None
        (length,) = _HEADER.unpack_from(buf, pos)
        if length > self.max_frame_size:
            raise ProtocolError(
                ErrorCode.BadLength,
                f"length prefix {length} exceeds the frame limit of {self.max_frame_size} bytes",
                fatal=True,
            )
        end = pos + HEADER_SIZE + length
        if len(buf) < end:
            if pos:  # keep the partial frame at the front so the buffer does not creep
                del buf[:pos]
                self._pos = 0
            return None
        body = bytes(buf[pos + HEADER_SIZE : end])
        if end == len(buf):
            buf.clear()
            self._pos = 0
        else:
            self._pos = end
        return body
