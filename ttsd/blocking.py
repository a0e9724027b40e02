"""A blocking ttsd client for scripts: plain sockets and the same sans-IO protocol, no trio.

::

    from ttsd.blocking import BlockingTtsClient
    with BlockingTtsClient.connect("127.0.0.1:1412", client_name="script") as tts:
        reply = tts.speak("Hello there.", voice="betty")
        tts.status()["subscribers"]

The methods are those of :class:`ttsd.client.TtsClient`, without ``await`` (the audio server's
is :mod:`audioserver.blocking`); one request is in flight at a time.  Utterance events arriving
meanwhile are queued for :meth:`next_event`.  Every call takes the connection's ``timeout``
(seconds, None = wait forever); a call that times out closes the connection.  One-call helpers
for commands — :func:`speak`, :func:`speak_audio`, :func:`synthesize`, :func:`list_voices`,
:func:`stop` — connect (within :data:`CONNECT_TIMEOUT_S`), wait as long as the daemon takes to
answer, and close.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any, TypeVar

from protocol.events import Event
from protocol.tts_ops import SYNTH_EVENTS, UTTERANCE_EVENTS
from service.blocking import BlockingClient
from service.tls import ClientTls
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
    "CONNECT_TIMEOUT_S",
    "BlockingTtsClient",
    "SpeakAudioResult",
    "SpeakResult",
    "Status",
    "StopResult",
    "Synthesized",
    "TtsError",
    "VoiceList",
    "list_voices",
    "speak",
    "speak_audio",
    "stop",
    "synthesize",
]

#: How long the one-call helpers wait for the connection and handshake (s).
CONNECT_TIMEOUT_S: float = 5.0

T = TypeVar("T")


class BlockingTtsClient(TtsService, BlockingClient):
    """A blocking connection to ttsd; see the module docstring."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        #: the (name, body) events of the synthesize request in flight, and its id
        self._stream: list[tuple[str, dict[str, Any]]] | None = None
        self._stream_id = 0

    def _route_event(self, event: Event) -> bool:
        if event.name in UTTERANCE_EVENTS:
            return False  # queued for next_event()
        rid = event.body.get("request")
        if self._stream is not None and event.name in SYNTH_EVENTS and rid == self._stream_id:
            self._stream.append((event.name, event.body))
        return True  # nothing else is for next_event()

    # -- ops (same names and arguments as TtsClient) -------------------------------------------
    def speak(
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
        return self._call(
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

    def speak_audio(
        self,
        data: bytes,
        sample_rate: int,
        *,
        channels: int = 1,
        text: str | None = None,
        force: bool = False,
        device: int | None = None,
    ) -> SpeakAudioResult:
        """Speak a recording (lin16 little-endian ``data``) as :meth:`speak` speaks text."""
        return self._call(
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

    def synthesize(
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
        """Synthesize without playing: the streamed phonemes and audio, collected
        (``on_chunk(name, body)`` sees each ``phones``/``audio`` event once the reply is in:
        this client reads the stream only while it waits for the reply)."""
        args = calls.synthesize_args(
            text,
            voice=voice,
            rate_wpm=rate_wpm,
            comma_ms=comma_ms,
            period_ms=period_ms,
            sample_rate=sample_rate,
        )
        events: list[tuple[str, dict[str, Any]]] = []
        rid = next(self._ids)
        self._stream, self._stream_id = events, rid
        try:
            result = self._roundtrip("synthesize", args, rid)
        finally:
            self._stream = None
        return calls.synthesized(events, result, self.where, on_chunk)

    def subscribe(self) -> None:
        """Receive utterance events from now on (read them with :meth:`next_event`)."""
        self._call(calls.subscribe())

    def unsubscribe(self) -> None:
        """Stop receiving utterance events."""
        self._call(calls.unsubscribe())

    def stop(self, flush: bool = True, device: int | None = None) -> StopResult:
        """Cut the speech sounding now on ``device`` (None: the daemon's; another device's
        plays on), and with ``flush`` what waits behind it there."""
        return self._call(calls.stop(self.where, flush, device))

    def list_voices(self) -> VoiceList:
        """The voices ttsd offers, and its default."""
        return self._call(calls.list_voices(self.where))

    def status(self) -> Status:
        """What the daemon is doing (see ``protocol/README.md``)."""
        return self._call(calls.status(self.where))


def _once(
    address: str | None,
    token: str | None,
    tls: ClientTls | None,
    fn: Callable[[BlockingTtsClient], T],
) -> T:
    """``fn`` on a fresh connection to ttsd at ``address`` (``TTSD``, then 127.0.0.1:1412),
    waiting as long as the daemon takes to answer."""
    host, port = parse_address(address)
    with BlockingTtsClient.connect(
        host, port, client_name="decface", token=token, timeout=CONNECT_TIMEOUT_S, tls=tls
    ) as client:
        client.timeout = None
        return fn(client)


def speak(
    text: str,
    address: str | None = None,
    *,
    token: str | None = None,
    tls: ClientTls | None = None,
    **params: Any,
) -> SpeakResult:
    """:meth:`BlockingTtsClient.speak` on a connection of its own (params: voice, rate_wpm,
    comma_ms, period_ms, device)."""
    check_text(text)
    return _once(address, token, tls, lambda c: c.speak(text, **params))


def speak_audio(
    path: str | os.PathLike[str],
    address: str | None = None,
    *,
    token: str | None = None,
    tls: ClientTls | None = None,
    text: str | None = None,
    force: bool = False,
    device: int | None = None,
) -> SpeakAudioResult:
    """:meth:`BlockingTtsClient.speak_audio` of a WAV file
    (:func:`ttsd.client_base.recording_payload`), on ``device`` (None: the daemon's)."""
    data, rate, channels = recording_payload(path)
    if text is not None:
        check_text(text)
    return _once(
        address,
        token,
        tls,
        lambda c: c.speak_audio(
            data, rate, channels=channels, text=text, force=force, device=device
        ),
    )


def synthesize(
    text: str,
    address: str | None = None,
    *,
    token: str | None = None,
    tls: ClientTls | None = None,
    **params: Any,
) -> Synthesized:
    """:meth:`BlockingTtsClient.synthesize` on a connection of its own."""
    check_text(text)
    return _once(address, token, tls, lambda c: c.synthesize(text, **params))


def list_voices(
    address: str | None = None, *, token: str | None = None, tls: ClientTls | None = None
) -> VoiceList:
    """:meth:`BlockingTtsClient.list_voices` on a connection of its own."""
    return _once(address, token, tls, lambda c: c.list_voices())


def stop(
    address: str | None = None,
    *,
    token: str | None = None,
    tls: ClientTls | None = None,
    device: int | None = None,
) -> StopResult:
    """:meth:`BlockingTtsClient.stop` on a connection of its own (on ``device``; None: the
    daemon's)."""
    return _once(address, token, tls, lambda c: c.stop(device=device))
