"""What the async ttsd client (:mod:`ttsd.client`) and the blocking one (:mod:`ttsd.blocking`)
share, with no trio in it: ttsd as a client names it (:class:`TtsService`), the typed results,
each op's request as a :class:`~service.client_base.Call`, and the reading of a
``synthesize`` stream (its ``phones`` and ``audio`` events, checked as they came) — so the two
clients differ only in how bytes move, as the audio server's do (:mod:`audioserver.client_base`).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pcm.convert import mix_down, to_int16
from protocol.errors import ErrorCode, ProtocolError
from protocol.phones import Phone, PhoneError, parse_phones
from protocol.schema import validate_result
from protocol.tts_ops import (
    MAX_AUDIO_BYTES,
    MAX_AUDIO_SECONDS,
    OPS_TTS,
    TTS_DEFAULT_PORT,
    TTS_ENV_VAR,
    TTS_PROTOCOL,
    TTS_PROTOCOL_VERSION,
    SpeechOptionError,
)
from protocol.tts_ops import check_text as _check_length
from service.address import parse_address as _parse_address
from service.client_base import Call
from service.errors import ServiceError
from service.results import ResultMap

#: ttsd refused a request (``code``: the protocol's error code) or the connection failed (a
#: :class:`~service.errors.LinkError`): the service family's :class:`ServiceError`.
TtsError = ServiceError


class TtsService:
    """ttsd as both clients name it (mixed in before :class:`service.client.Client` or
    :class:`service.blocking.BlockingClient`): its protocol and version, how messages call it,
    its default address and what to do when it is unreachable."""

    protocol: str = TTS_PROTOCOL
    version: int = TTS_PROTOCOL_VERSION
    what: str = "ttsd"
    default_port: int = TTS_DEFAULT_PORT
    env_var: str | None = TTS_ENV_VAR
    hint: str = "start one with `decface ttsd`, or set TTSD=host:port"


def parse_address(
    text: str | None = None, default_port: int = TTS_DEFAULT_PORT, env_var: str | None = TTS_ENV_VAR
) -> tuple[str, int]:
    """``HOST:PORT`` / ``HOST`` / ``:PORT`` / ``[v6]:PORT`` → (host, port).  ``None`` or empty
    uses the environment variable ``env_var`` (``TTSD``), then 127.0.0.1 and ``default_port``.
    Raises ValueError with a clear message for anything else."""
    return _parse_address(text, default_port=default_port, env_var=env_var, what="ttsd address")


def check_text(text: str) -> str:
    """``text`` if it can travel (valid Unicode, at most ``MAX_TEXT_CHARS`` characters);
    TtsError (BadValue, or BadLength naming the limit) saying what is wrong."""
    try:
        _check_length(text)
        text.encode("utf-8")
    except SpeechOptionError as exc:
        raise TtsError(exc.code, str(exc)) from None
    except UnicodeEncodeError as exc:
        raise TtsError(
            ErrorCode.BadValue,
            f"the text is not valid Unicode at character "
            f"{exc.start} ({text[exc.start : exc.end]!r}: bytes that were not UTF-8 "
            "where it was read)",
        ) from None
    return text


@dataclass(frozen=True)
class SpeakResult(ResultMap):
    """A ``speak`` answer: utterance ``id``, where it sounds (``device``, device times ``t0`` ..
    ``end`` at ``rate`` Hz, ``frames`` samples), whether a stop cut it, the front end's
    warnings.  Reads as the result map too (``r["t0"]``)."""

    id: int
    device: int
    t0: int
    frames: int
    end: int
    rate: int
    stopped: bool
    warnings: list[str]

    def spoken(self) -> str:
        """The line that tells a user what was spoken: ``utterance ID t0 T0 frames N rate R
        device D`` (T0 is on device D's clock; `` stopped`` when cut), or, when nothing
        sounded, ``nothing was spoken: WHY``."""
        if not self.frames and not self.stopped:
            return "nothing was spoken: " + ("; ".join(self.warnings) or "the text has no words")
        return (
            f"utterance {self.id} t0 {self.t0} frames {self.frames} rate {self.rate} "
            f"device {self.device}" + (" stopped" if self.stopped else "")
        )


@dataclass(frozen=True)
class SpeakAudioResult(SpeakResult):
    """A ``speak_audio`` answer: a :class:`SpeakResult` plus the words aligned
    (``transcript``) and whether they were recognized rather than given."""

    transcript: str = ""
    recognized: bool = False


@dataclass(frozen=True)
class StopResult(ResultMap):
    """A ``stop`` answer: the ids cut or dropped, and where the silence starts (None if
    nothing sounded)."""

    stopped: list[int]
    end_time: int | None = None


@dataclass(frozen=True)
class VoiceList(ResultMap):
    """A ``list_voices`` answer: the voice maps and the daemon's default voice."""

    voices: list[dict[str, Any]]
    default: str


@dataclass(frozen=True)
class Status(ResultMap):
    """A ``status`` answer (see ``protocol/README.md``); ``speaking`` is None when idle."""

    audioserver: str
    device: int
    rate: int
    queued: int
    queue_limit: int
    subscribers: int
    lead_frames: int
    speaking: int | None = None
    latency_frames: int | None = None
    #: each device spoken on: {device, rate, queued, speaking (when it is)}
    devices: list[dict[str, Any]] | None = None


@dataclass
class Synthesized:
    """What a remote ``synthesize`` returned: samples, the phoneme stream (checked as it came:
    :func:`protocol.phones.parse_phones`), and the reply's totals."""

    samples: np.ndarray
    sample_rate: int
    phones: list[Phone] = field(default_factory=list)
    result: dict[str, Any] = field(default_factory=dict)


def _typed(op: str, cls: type[Any], args: dict[str, Any], where: str) -> Call:
    """``op`` with ``args`` (those given: None is left out), its result checked against the
    spec and made an instance of ``cls``; ``where`` names ttsd in the error for a malformed
    one."""

    def parse(result: dict[str, Any]) -> Any:
        try:
            checked = validate_result(OPS_TTS[op], result)
        except ProtocolError as exc:
            raise TtsError(
                ErrorCode.BadImplementation,
                f"malformed {op} result from ttsd at {where}: {exc.message}",
            ) from None
        return cls.from_result(checked)

    return Call(op, clean_args(args), parse)


def clean_args(args: dict[str, Any] | None) -> dict[str, Any]:
    """The arguments given (None means "not given": the daemon's default)."""
    return {k: v for k, v in (args or {}).items() if v is not None}


def _untyped(op: str) -> Call:
    return Call(op, {}, dict)


def speak(
    where: str,
    text: str,
    *,
    voice: str | None = None,
    rate_wpm: float | None = None,
    comma_ms: float | None = None,
    period_ms: float | None = None,
    device: int | None = None,
) -> Call:
    """``speak``: ``text`` on the audio server, on ``device`` (None: the daemon's) (a
    :class:`SpeakResult`)."""
    return _typed(
        "speak",
        SpeakResult,
        {
            "text": check_text(text),
            "voice": voice,
            "rate_wpm": rate_wpm,
            "comma_ms": comma_ms,
            "period_ms": period_ms,
            "device": device,
        },
        where,
    )


def speak_audio(
    where: str,
    data: bytes,
    sample_rate: int,
    *,
    channels: int = 1,
    text: str | None = None,
    force: bool = False,
    device: int | None = None,
) -> Call:
    """``speak_audio``: a recording spoken as text is, on ``device`` (None: the daemon's) (a
    :class:`SpeakAudioResult`)."""
    return _typed(
        "speak_audio",
        SpeakAudioResult,
        {
            "data": data,
            "sample_rate": sample_rate,
            "channels": channels,
            "text": None if text is None else check_text(text),
            "force": force,
            "device": device,
        },
        where,
    )


def synthesize_args(
    text: str,
    *,
    voice: str | None = None,
    rate_wpm: float | None = None,
    comma_ms: float | None = None,
    period_ms: float | None = None,
    sample_rate: int | None = None,
) -> dict[str, Any]:
    """The arguments of one ``synthesize`` request (those given)."""
    return clean_args(
        {
            "text": check_text(text),
            "voice": voice,
            "rate_wpm": rate_wpm,
            "comma_ms": comma_ms,
            "period_ms": period_ms,
            "sample_rate": sample_rate,
        }
    )


def synthesized(
    events: list[tuple[str, dict[str, Any]]],
    result: dict[str, Any],
    where: str,
    on_chunk: Callable[[str, dict[str, Any]], None] | None = None,
) -> Synthesized:
    """The :class:`Synthesized` of one ``synthesize`` request: its streamed ``events``
    (``(name, body)``, in arrival order; ``on_chunk`` sees each) and its reply's ``result``.
    TtsError (BadImplementation) for phones out of order, a gap in the audio, or a total that
    is not the reply's."""
    chunks: list[np.ndarray] = []
    phones: list[Phone] = []
    offset = 0
    for name, body in events:
        if on_chunk is not None:
            on_chunk(name, body)
        if name == "phones":
            try:
                phones += parse_phones(
                    body.get("phonemes"), not_before=phones[-1].end if phones else 0
                )
            except PhoneError as exc:
                raise TtsError(
                    ErrorCode.BadImplementation,
                    f"malformed phones from ttsd at {where}: {exc}",
                ) from None
        elif name == "audio":
            if body.get("offset") != offset:
                raise TtsError(
                    ErrorCode.BadImplementation,
                    f"audio chunk at {body.get('offset')}, expected {offset}",
                )
            pcm = np.frombuffer(body.get("data", b""), dtype="<i2")
            chunks.append(pcm)
            offset += len(pcm)
    samples = np.concatenate(chunks) if chunks else np.zeros(0, np.int16)
    if len(samples) != result.get("frames"):
        raise TtsError(
            ErrorCode.BadImplementation,
            f"got {len(samples)} samples, the reply says {result.get('frames')}",
        )
    return Synthesized(samples.astype(np.int16), int(result["sample_rate"]), phones, result)


def subscribe() -> Call:
    """``subscribe``: utterance events from now on."""
    return _untyped("subscribe")


def unsubscribe() -> Call:
    """``unsubscribe``: no more utterance events."""
    return _untyped("unsubscribe")


def stop(where: str, flush: bool = True, device: int | None = None) -> Call:
    """``stop``: cut the speech sounding now on ``device`` (None: the daemon's; with ``flush``,
    what waits behind it there too)."""
    return _typed("stop", StopResult, {"flush": flush, "device": device}, where)


def list_voices(where: str) -> Call:
    """``list_voices``: the voices and the default (a :class:`VoiceList`)."""
    return _typed("list_voices", VoiceList, {}, where)


def status(where: str) -> Call:
    """``status``: what the daemon is doing (a :class:`Status`)."""
    return _typed("status", Status, {}, where)


def recording_payload(path: str | os.PathLike[str]) -> tuple[bytes, int, int]:
    """A WAV file (any rate, width and channel count :func:`ttsd.align.read_wav` reads) as
    ``speak_audio``'s ``(data, sample_rate, channels)``: lin16 frames, the channels kept
    unless that would pass :data:`protocol.tts_ops.MAX_AUDIO_BYTES` (then mixed to mono).
    Raises ``ttsd.align.AlignError`` (a ValueError) for a file it cannot read, or one too big
    for one request."""
    # the aligner's reader loads the front end (~0.4 s): only say --audio needs it
    from ttsd.align import AlignError, read_wav_frames

    x, rate = read_wav_frames(path)
    seconds = x.shape[0] / rate
    if seconds > MAX_AUDIO_SECONDS:
        raise AlignError(
            f"{path}: {seconds:.1f} s of audio; ttsd speaks at most "
            f"{MAX_AUDIO_SECONDS:g} s of a recording at a time (split it)"
        )
    if x.shape[0] * x.shape[1] * 2 > MAX_AUDIO_BYTES:
        x = mix_down(x)[:, None]
    if x.shape[0] * 2 > MAX_AUDIO_BYTES:
        raise AlignError(
            f"{path}: {seconds:.1f} s at {rate} Hz is {x.shape[0] * 2} bytes as "
            f"lin16 mono; one request carries at most {MAX_AUDIO_BYTES} (resample "
            "it first, e.g. ffmpeg -i IN.wav -ac 1 -ar 16000 OUT.wav)"
        )
    return to_int16(x).tobytes(), rate, int(x.shape[1])


__all__ = [
    "Call",
    "SpeakAudioResult",
    "SpeakResult",
    "Status",
    "StopResult",
    "Synthesized",
    "TtsError",
    "TtsService",
    "VoiceList",
    "check_text",
    "parse_address",
    "recording_payload",
]
