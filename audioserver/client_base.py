"""What the async and the blocking audio clients share: results, errors, and each op's call.

Each op is described once, sans-IO, as a :class:`~service.client.Call` — the op name, the
arguments to send and a function turning the server's result map into a typed value — so
:mod:`audioserver.client` (trio) and :mod:`audioserver.blocking` (plain sockets) differ only in
how bytes move (that part is :mod:`service.client` and :mod:`service.blocking`).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from audioserver.codecs import Encoding, decode, encode, int16_to_float
from protocol.audio_ops import (
    AUDIO_DEFAULT_PORT,
    AUDIO_ENV_VAR,
    AUDIO_EVENT_NAMES,
    AUDIO_PROTOCOL,
    AUDIO_PROTOCOL_VERSION,
    ENCODINGS,
    OPS_AUDIO,
)
from protocol.errors import ErrorCode, ProtocolError
from protocol.schema import validate_args, validate_result
from service.client_base import EVENT_BUFFER, READ_SIZE, Call
from service.errors import LinkError, ServiceError

#: The audio server refused a request (``code``: the protocol's error code); the service
#: family's :class:`~service.errors.ServiceError`.
AudioServerError = ServiceError
#: The connection failed or was refused: :class:`~service.errors.Unreachable`,
#: :class:`~service.errors.Refused` (``code`` names why: ``BadAccess`` for a refused token) or
#: :class:`~service.errors.ConnectionLost`; ``code`` is None for a network failure or EOF.
AudioConnectionError = LinkError

__all__ = [
    "EVENT_BUFFER",
    "READ_SIZE",
    "AudioConnectionError",
    "AudioServerService",
    "AudioServerError",
    "Call",
    "PlayResult",
    "RecordResult",
    "TimeReading",
]


class AudioServerService:
    """The audio server as both clients name it (mixed in before
    :class:`service.client.Client` or :class:`service.blocking.BlockingClient`): its protocol
    and version, how messages call it, its default address and what to do when it is
    unreachable."""

    protocol: str = AUDIO_PROTOCOL
    version: int = AUDIO_PROTOCOL_VERSION
    what: str = "the audio server"
    default_port: int = AUDIO_DEFAULT_PORT
    env_var: str | None = AUDIO_ENV_VAR
    hint: str = "start one with `decface server`, or set AUDIOSERVER=host:port"


@dataclass(frozen=True, slots=True)
class TimeReading:
    """One ``get_time`` answer: device time (the frame being heard), rate (Hz), server
    monotonic ns, and the output latency (a play can reach frames from ``time + latency``)."""

    device: int
    time: int
    rate: int
    monotonic_ns: int
    latency: int = 0

    def frames(self, seconds: float) -> int:
        """``seconds`` as a whole number of this device's frames (rounded)."""
        return round(seconds * self.rate)


@dataclass(frozen=True, slots=True)
class PlayResult:
    """One ``play`` answer (frames): when it was accepted, where it starts, how many dropped."""

    accepted_time: int
    start: int
    frames: int
    dropped: int


@dataclass(frozen=True, slots=True)
class RecordResult:
    """One ``record`` answer: ``frames`` frames from device time ``time`` as encoded bytes."""

    time: int
    frames: int
    data: bytes
    encoding: str
    channels: int = 1

    def samples(self) -> np.ndarray:
        """The samples as float32 numpy array, shape ``(frames, channels)``, full scale 1.0."""
        return decode(self.data, Encoding(self.encoding), self.channels)


def device_channels(devices: Iterable[dict[str, Any]], device: int) -> int:
    """The channel count of device ``device`` in a welcome's device maps (1 if unknown)."""
    for dev in devices:
        if dev.get("id") == device and isinstance(dev.get("channels"), int):
            return dev["channels"]
    return 1


def _checked(op: str, args: dict[str, Any]) -> dict[str, Any]:
    """Drop unset (None) arguments and check the rest locally, as the server would."""
    args = {k: v for k, v in args.items() if v is not None}
    try:
        validate_args(OPS_AUDIO[op], args)
    except ProtocolError as exc:
        raise AudioServerError(exc.code, exc.message) from None
    return args


def parse_result(op: str, result: dict[str, Any]) -> dict[str, Any]:
    """Check a result map against the op's spec; BadImplementation if the server sent junk."""
    try:
        return validate_result(OPS_AUDIO[op], result)
    except ProtocolError as exc:
        raise AudioServerError(
            ErrorCode.BadImplementation,
            f"malformed {op} result from server: {exc.message}",
        ) from None


def encode_samples(
    samples: Any,
    encoding: str | None,
    channels: int | None,
) -> tuple[bytes, str | None, int | None]:
    """``(data, encoding, channels)`` to send for bytes or a numpy array of samples.

    Bytes go as they are.  A 2-D array is ``(frames, channels)``; a 1-D array is interleaved.
    int16 arrays are LIN16 samples; float arrays are full-scale 1.0 and are sent as float32
    unless ``encoding`` names another encoding.
    """
    if isinstance(samples, (bytes, bytearray, memoryview)):
        return bytes(samples), encoding, channels
    arr = np.asarray(samples)
    if arr.ndim == 2:
        if channels is not None and channels != arr.shape[1]:
            raise AudioServerError(
                ErrorCode.BadMatch,
                f"samples have {arr.shape[1]} channels, channels={channels}",
            )
        channels = int(arr.shape[1])
    elif arr.ndim != 1:
        raise AudioServerError(ErrorCode.BadValue, f"samples must be 1-D or 2-D, not {arr.ndim}-D")
    if arr.dtype == np.int16:
        if encoding in (None, "lin16"):
            return arr.astype("<i2").tobytes(), "lin16", channels
        arr = int16_to_float(arr)
    elif arr.dtype.kind not in "fiu":
        raise AudioServerError(ErrorCode.BadValue, f"samples of dtype {arr.dtype} are not audio")
    floats = np.asarray(arr, dtype=np.float32)
    if not np.all(np.isfinite(floats)):
        raise AudioServerError(ErrorCode.BadValue, "samples hold NaN or infinite values")
    encoding = encoding or "float32"
    if encoding not in ENCODINGS:
        raise AudioServerError(ErrorCode.BadValue, f"unknown encoding {encoding!r}")
    return encode(floats, Encoding(encoding)), encoding, channels


# --- one function per op ----------------------------------------------------------------------


#: The keys of the usual get_time answer (all ints), checked at C speed by :func:`_parse_time`.
_TIME_KEYS = frozenset({"device", "time", "rate", "monotonic_ns", "latency"})
_INTS = frozenset({int})


def _parse_time(r: dict[str, Any]) -> TimeReading:
    # The face polls the clock every frame: check the usual answer (five ints, nothing else)
    # directly; anything else gets the full check and its message.
    if r.keys() == _TIME_KEYS and _INTS.issuperset(map(type, r.values())):
        return TimeReading(r["device"], r["time"], r["rate"], r["monotonic_ns"], r["latency"])
    r = parse_result("get_time", r)
    return TimeReading(r["device"], r["time"], r["rate"], r["monotonic_ns"], r.get("latency", 0))


def get_time(device: int = 0) -> Call:
    """(Made once per device: the call is the same every time, and a face makes it per frame.)"""
    if type(device) is int:
        return _get_time_call(device)
    return Call("get_time", _checked("get_time", {"device": device}), _parse_time)


@functools.lru_cache(maxsize=64)
def _get_time_call(device: int) -> Call:
    return Call("get_time", _checked("get_time", {"device": device}), _parse_time)


def play(
    time: int,
    samples: Any,
    *,
    device: int = 0,
    encoding: str | None = None,
    channels: int | None = None,
    context: int | None = None,
    gain_db: float | None = None,
    mode: str | None = None,
) -> Call:
    data, encoding, channels = encode_samples(samples, encoding, channels)
    args = {
        "device": device,
        "time": time,
        "data": data,
        "encoding": encoding,
        "channels": channels,
        "context": context,
        "gain_db": gain_db,
        "mode": mode,
    }

    def parse(r: dict[str, Any]) -> PlayResult:
        r = parse_result("play", r)
        return PlayResult(r["accepted_time"], r["start"], r["frames"], r["dropped"])

    return Call("play", _checked("play", args), parse)


def record(
    time: int,
    frames: int,
    *,
    device: int = 0,
    encoding: str = "lin16",
    block: bool = True,
    channels: int = 1,
    source: str = "input",
) -> Call:
    """``channels`` is the device's channel count, used only to shape :meth:`samples`;
    ``source``: ``"input"`` (the ADC) or ``"monitor"`` (what was sent to the DAC)."""
    args = {
        "device": device,
        "time": time,
        "frames": frames,
        "encoding": encoding,
        "block": block,
        "source": source,
    }

    def parse(r: dict[str, Any]) -> RecordResult:
        r = parse_result("record", r)
        return RecordResult(r["time"], r["frames"], r["data"], r["encoding"], channels)

    return Call("record", _checked("record", args), parse)


def _empty(op: str) -> Callable[[dict[str, Any]], None]:
    def parse(r: dict[str, Any]) -> None:
        parse_result(op, r)

    return parse


def create_context(
    device: int = 0,
    *,
    gain_db: float = 0.0,
    mode: str = "mix",
    encoding: str = "lin16",
    channels: int = 1,
) -> Call:
    args = {
        "device": device,
        "gain_db": gain_db,
        "mode": mode,
        "encoding": encoding,
        "channels": channels,
    }
    return Call(
        "create_context",
        _checked("create_context", args),
        lambda r: parse_result("create_context", r)["context"],
    )


def set_context(
    context: int,
    *,
    gain_db: float | None = None,
    mode: str | None = None,
    encoding: str | None = None,
    channels: int | None = None,
) -> Call:
    args = {
        "context": context,
        "gain_db": gain_db,
        "mode": mode,
        "encoding": encoding,
        "channels": channels,
    }
    return Call("set_context", _checked("set_context", args), _empty("set_context"))


def free_context(context: int) -> Call:
    return Call(
        "free_context", _checked("free_context", {"context": context}), _empty("free_context")
    )


def flush(time: int, *, device: int = 0, context: int | None = None) -> Call:
    args = {"device": device, "time": time, "context": context}
    return Call("flush", _checked("flush", args), lambda r: parse_result("flush", r)["flushed"])


def list_devices() -> Call:
    return Call("list_devices", {}, lambda r: parse_result("list_devices", r)["devices"])


def query_device(device: int = 0) -> Call:
    return Call(
        "query_device",
        _checked("query_device", {"device": device}),
        lambda r: parse_result("query_device", r),
    )


def _names(events: Iterable[str]) -> list[str]:
    names = [events] if isinstance(events, str) else list(events)
    return names or list(AUDIO_EVENT_NAMES)


def subscribe(events: Iterable[str] = AUDIO_EVENT_NAMES) -> Call:
    return Call("subscribe", _checked("subscribe", {"events": _names(events)}), _empty("subscribe"))


def unsubscribe(events: Iterable[str] = AUDIO_EVENT_NAMES) -> Call:
    return Call(
        "unsubscribe", _checked("unsubscribe", {"events": _names(events)}), _empty("unsubscribe")
    )


def open_stream_device(rate: int, *, channels: int = 1, lead_ms: float | None = None) -> Call:
    """A new stream device owned by this connection; the reply's map (device, rate,
    lead_frames)."""
    args = {"rate": rate, "channels": channels, "lead_ms": lead_ms}
    return Call(
        "open_stream_device",
        _checked("open_stream_device", args),
        lambda r: parse_result("open_stream_device", r),
    )


def stream_take(
    device: int,
    *,
    max_frames: int | None = None,
    encoding: str = "lin16",
    channels: int = 1,
    lead_ms: float | None = None,
) -> Call:
    """The next mixed samples of a stream device this connection owns (a RecordResult; no
    frames when none are due); ``lead_ms`` sets its lead from now on (None: unchanged)."""
    args = {
        "device": device,
        "max_frames": max_frames,
        "encoding": encoding,
        "lead_ms": lead_ms,
    }

    def parse(r: dict[str, Any]) -> RecordResult:
        r = parse_result("stream_take", r)
        return RecordResult(r["time"], r["frames"], r["data"], r["encoding"], channels)

    return Call("stream_take", _checked("stream_take", args), parse)


def stream_report(device: int, heard: int, *, underrun_frames: int = 0) -> Call:
    """Tell the server which frame is at this stream device's output now; the reply's map
    (time, jump)."""
    args = {"device": device, "heard": heard, "underrun_frames": underrun_frames}
    return Call(
        "stream_report",
        _checked("stream_report", args),
        lambda r: parse_result("stream_report", r),
    )
