"""The async (trio) client library for ttsd (protocol "decface-tts", ``protocol/tts_ops.py``)::

    async with TtsClient.connect("127.0.0.1", 1412, client_name="face") as tts:
        await tts.subscribe()
        reply = await tts.speak("Hello there.", voice="betty", rate_wpm=165)
        async for name, body in tts.events():      # utterance, utterance_phones, utterance_end
            ...

For scripts, the same ops without an event loop: :mod:`ttsd.blocking` (no trio).  What both
share — the results, each op's request, the reading of a ``synthesize`` stream — is
:mod:`ttsd.client_base`'s.  The daemon's address is ``HOST:PORT`` (:func:`parse_address`);
``TTSD`` in the environment is the default, then 127.0.0.1:1412.  The connection is
:class:`service.client.Client`'s (pipelined, no background task); errors are
:mod:`service.errors`'s family: :class:`TtsError` for a refused request, ``Unreachable`` /
``Refused`` / ``ConnectionLost`` for the connection.
"""

from __future__ import annotations

import math
from collections.abc import AsyncIterator, Callable
from typing import Any

import trio

from protocol.events import Event
from protocol.tts_ops import SYNTH_EVENTS, TTS_DEFAULT_PORT, UTTERANCE_EVENTS
from service.client import EVENT_BUFFER, Client, Connecting
from service.errors import ConnectionLost, LinkError, Refused, Unreachable
from service.groups import collapse_single
from service.tls import ClientTls
from service.tokens import TOKEN_FILE_ENV_VAR, read_token
from ttsd import client_base as calls
from ttsd.client_base import (
    SpeakAudioResult,
    SpeakResult,
    Status,
    StopResult,
    Synthesized,
    TtsError,
    TtsService,
    VoiceList,
    check_text,
    parse_address,
    recording_payload,
)

__all__ = [
    "EVENT_BUFFER",
    "TOKEN_FILE_ENV_VAR",
    "ConnectionLost",
    "LinkError",
    "Refused",
    "SpeakAudioResult",
    "SpeakResult",
    "Status",
    "StopResult",
    "Synthesized",
    "TtsClient",
    "TtsError",
    "Unreachable",
    "VoiceList",
    "check_text",
    "parse_address",
    "read_token",
    "recording_payload",
]


class TtsClient(TtsService, Client):
    """One connection to ttsd.  Requests may run concurrently (each waits for its own reply)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        #: where each synthesize request's phones/audio events go, by request id
        self._streams: dict[int, trio.MemorySendChannel] = {}

    @classmethod
    def connect(  # type: ignore[override]  # ttsd's own keywords (connect_timeout)
        cls,
        host: str | None = "127.0.0.1",
        port: int | None = TTS_DEFAULT_PORT,
        *,
        client_name: str = "ttsd-client",
        token: str | None = None,
        connect_timeout: float = 5.0,
        tls: ClientTls | None = None,
    ) -> Connecting[TtsClient]:
        """Connect and shake hands (proving ``token`` if ttsd asks); ``await`` it or use it as
        ``async with``.  ``host`` may be ``"HOST:PORT"`` with ``port=None``."""
        return super().connect(
            host, port, client_name=client_name, token=token, timeout=connect_timeout, tls=tls
        )

    def _route_event(self, event: Event) -> bool:
        if event.name in UTTERANCE_EVENTS:
            return False  # queued for events()
        body = event.body
        rid = body.get("request")
        chan = (
            self._streams.get(rid) if event.name in SYNTH_EVENTS and isinstance(rid, int) else None
        )
        if chan is not None:
            try:
                chan.send_nowait((event.name, body))
            except (trio.WouldBlock, trio.BrokenResourceError):
                pass
        return True  # nothing else is for events()

    async def request(
        self,
        op: str,
        args: dict[str, Any] | None = None,
        stream_to: trio.MemorySendChannel | None = None,
    ) -> dict[str, Any]:
        """Send one request and wait for its result; :class:`TtsError` on an error."""
        rid = next(self._ids)
        if stream_to is not None:
            self._streams[rid] = stream_to
        try:
            return dict(await self._roundtrip(op, calls.clean_args(args), rid))
        finally:
            self._streams.pop(rid, None)

    # -- ops -----------------------------------------------------------------------------------
    async def speak(
        self,
        text: str,
        *,
        voice: str | None = None,
        rate_wpm: float | None = None,
        comma_ms: float | None = None,
        period_ms: float | None = None,
        device: int | None = None,
    ) -> SpeakResult:
        """Speak ``text`` on the audio server, on ``device`` (None: the daemon's); returns once
        all its samples are accepted."""
        return await self._call(
            calls.speak(
                self.where,
                text,
                voice=voice,
                rate_wpm=rate_wpm,
                comma_ms=comma_ms,
                period_ms=period_ms,
                device=device,
            )
        )

    async def speak_audio(
        self,
        data: bytes,
        sample_rate: int,
        *,
        channels: int = 1,
        text: str | None = None,
        force: bool = False,
        device: int | None = None,
    ) -> SpeakAudioResult:
        """Speak a recording (lin16 little-endian ``data``, ``channels`` interleaved, at
        ``sample_rate``) as :meth:`speak` speaks text, aligned to ``text`` (None: recognized);
        returns once all its samples are accepted by the audio server."""
        return await self._call(
            calls.speak_audio(
                self.where,
                data,
                sample_rate,
                channels=channels,
                text=text,
                force=force,
                device=device,
            )
        )

    async def synthesize(
        self,
        text: str,
        *,
        voice: str | None = None,
        rate_wpm: float | None = None,
        comma_ms: float | None = None,
        period_ms: float | None = None,
        sample_rate: int | None = None,
        on_chunk: Callable[[str, dict[str, Any]], None] | None = None,
    ) -> Synthesized:
        """Synthesize without playing: collects the streamed phonemes and audio chunks
        (``on_chunk(name, body)`` sees each ``phones``/``audio`` event as it comes)."""
        args = calls.synthesize_args(
            text,
            voice=voice,
            rate_wpm=rate_wpm,
            comma_ms=comma_ms,
            period_ms=period_ms,
            sample_rate=sample_rate,
        )
        send, recv = trio.open_memory_channel[tuple[str, dict]](math.inf)
        events: list[tuple[str, dict[str, Any]]] = []
        result: dict[str, Any] = {}

        async def ask() -> None:
            with send:
                result.update(await self.request("synthesize", args, stream_to=send))

        with collapse_single():
            async with trio.open_nursery() as nursery:
                nursery.start_soon(ask)
                async with recv:
                    async for item in recv:
                        if on_chunk is not None:
                            on_chunk(*item)
                        events.append(item)
        return calls.synthesized(events, result, self.where)

    async def subscribe(self) -> None:
        """Receive utterance events from now on (read them with :meth:`events`)."""
        await self._call(calls.subscribe())

    async def unsubscribe(self) -> None:
        """Stop receiving utterance events."""
        await self._call(calls.unsubscribe())

    async def events(  # type: ignore[override]  # (name, body) pairs, not Event objects
        self,
    ) -> AsyncIterator[tuple[str, dict[str, Any]]]:
        """The utterance events received, as ``(name, body)``; ends when this client is closed,
        raises :class:`~service.errors.ConnectionLost` when the connection is lost."""
        async for event in super().events():
            yield event.name, event.body

    async def stop(self, flush: bool = True, device: int | None = None) -> StopResult:
        """Cut the speech sounding now on ``device`` (None: the daemon's; another device's
        plays on), and with ``flush`` what waits behind it there."""
        return await self._call(calls.stop(self.where, flush, device))

    async def list_voices(self) -> VoiceList:
        """The voices ttsd offers, and its default."""
        return await self._call(calls.list_voices(self.where))

    async def status(self) -> Status:
        """What the daemon is doing (see ``protocol/README.md``)."""
        return await self._call(calls.status(self.where))
