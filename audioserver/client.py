"""The audio server's async client (trio), for every package that plays, records or keeps time.

::

    async with AudioClient.connect("127.0.0.1:1411", client_name="face") as audio:
        now = await audio.get_time()                    # TimeReading(device, time, rate, ns)
        res = await audio.play(now.time + now.frames(0.1), samples)   # PlayResult
        rec = await audio.record(res.start, 800)        # RecordResult; rec.samples() -> numpy
        await audio.subscribe(["underrun", "late_data"])
        async for event in audio.events():              # protocol.events.Event(name, body)
            ...

``client = await AudioClient.connect(...)`` works too; then ``await client.aclose()``.

The connection is :class:`service.client.Client`'s: requests are pipelined (any number of
tasks may call methods at once, answers are matched by id), with no background task — whichever
task waits for an answer reads for everyone — so answers reach their callers with one task
switch (paper §3.2: the face asks the device time every frame, so a round trip must be short).
``tls=ClientTls(...)`` speaks TLS to a server started with ``--tls-cert``.

The server answers one connection's requests in order, so a play held by flow control or a
blocking ``record`` delays the requests sent after it on that connection: a face client that
reads the clock every frame should use a connection of its own for ``get_time``.

Errors: a refused request raises :class:`AudioServerError` with the protocol's code; a lost or
refused connection raises :class:`AudioConnectionError` (``Unreachable``, ``Refused`` or
``ConnectionLost`` of :mod:`service.errors`).  Cancelling a call while it waits for
its answer is safe (the late answer is discarded); cancelling it in the middle of sending its
request closes the connection, as the stream would otherwise hold half a frame.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from audioserver import client_base as calls
from audioserver.client_base import (
    AudioConnectionError,
    AudioServerError,
    AudioServerService,
    PlayResult,
    RecordResult,
    TimeReading,
)
from protocol.audio_ops import AUDIO_EVENT_NAMES
from protocol.errors import ErrorCode
from service.client import CONNECT_TIMEOUT_S, Client

__all__ = [
    "CONNECT_TIMEOUT_S",
    "AudioClient",
    "AudioConnectionError",
    "AudioServerError",
    "PlayResult",
    "RecordResult",
    "TimeReading",
]


class AudioClient(AudioServerService, Client):
    """A connection to the audio server ("decface-audio" protocol); see the module docstring."""

    # -- the ops -------------------------------------------------------------------------------
    async def get_time(self, device: int = 0) -> TimeReading:
        """The device time now (frames), its rate (Hz), and the server's monotonic ns then."""
        call = calls.get_time(device)  # (_call's work, without its coroutine: once per frame)
        return call.parse(await self._roundtrip(call.op, call.args))

    async def play(
        self,
        time: int,
        samples: Any,
        *,
        device: int = 0,
        encoding: str | None = None,
        channels: int | None = None,
        context: int | None = None,
        gain_db: float | None = None,
        mode: str | None = None,
    ) -> PlayResult:
        """Play ``samples`` (bytes in ``encoding``, or a numpy array) from device time ``time``.

        Returns when the server has accepted them: at once inside the play window (~4 s),
        else once the window reaches them (AudioFile's flow control).
        """
        return await self._call(
            calls.play(
                time,
                samples,
                device=device,
                encoding=encoding,
                channels=channels,
                context=context,
                gain_db=gain_db,
                mode=mode,
            )
        )

    async def record(
        self,
        time: int,
        frames: int,
        *,
        device: int = 0,
        encoding: str = "lin16",
        block: bool = True,
        source: str = "input",
    ) -> RecordResult:
        """``frames`` frames the device heard from ``time`` (``source="input"``: its ADC;
        ``"monitor"``: what it sent to the DAC); waits for them when ``block``."""
        return await self._call(
            calls.record(
                time,
                frames,
                device=device,
                encoding=encoding,
                block=block,
                channels=calls.device_channels(self.devices, device),
                source=source,
            )
        )

    async def flush(self, time: int, *, device: int = 0, context: int | None = None) -> int:
        """Discard this client's queued audio from ``time`` on; returns the frames discarded."""
        return await self._call(calls.flush(time, device=device, context=context))

    async def create_context(
        self,
        device: int = 0,
        *,
        gain_db: float = 0.0,
        mode: str = "mix",
        encoding: str = "lin16",
        channels: int = 1,
    ) -> int:
        """A new audio context (defaults for play); returns its id."""
        return await self._call(
            calls.create_context(
                device, gain_db=gain_db, mode=mode, encoding=encoding, channels=channels
            )
        )

    async def set_context(
        self,
        context: int,
        *,
        gain_db: float | None = None,
        mode: str | None = None,
        encoding: str | None = None,
        channels: int | None = None,
    ) -> None:
        """Change some attributes of a context."""
        await self._call(
            calls.set_context(
                context, gain_db=gain_db, mode=mode, encoding=encoding, channels=channels
            )
        )

    async def free_context(self, context: int) -> None:
        await self._call(calls.free_context(context))

    async def list_devices(self) -> list[dict[str, Any]]:
        return await self._call(calls.list_devices())

    async def query_device(self, device: int = 0) -> dict[str, Any]:
        return await self._call(calls.query_device(device))

    async def open_stream_device(
        self, rate: int, *, channels: int = 1, lead_ms: float | None = None
    ) -> dict[str, Any]:
        """Open a stream device (a DAC at this end of the connection, see
        ``audioserver/devices/stream.py``); returns {device, rate, lead_frames}.  It is lost
        when this connection closes."""
        return await self._call(calls.open_stream_device(rate, channels=channels, lead_ms=lead_ms))

    async def stream_take(
        self,
        device: int,
        *,
        max_frames: int | None = None,
        encoding: str = "lin16",
        channels: int = 1,
        lead_ms: float | None = None,
    ) -> RecordResult:
        """The next mixed samples of a stream device this connection owns; ``lead_ms`` sets
        the device's lead from now on (None: unchanged)."""
        return await self._call(
            calls.stream_take(
                device,
                max_frames=max_frames,
                encoding=encoding,
                channels=channels,
                lead_ms=lead_ms,
            )
        )

    async def stream_report(
        self, device: int, heard: int, *, underrun_frames: int = 0
    ) -> dict[str, Any]:
        """Report the frame at this stream device's output now; returns {time, jump}."""
        return await self._call(calls.stream_report(device, heard, underrun_frames=underrun_frames))

    async def subscribe(self, events: Iterable[str] = AUDIO_EVENT_NAMES) -> None:
        """Receive these events (default: all); read them with :meth:`events`."""
        await self._call(calls.subscribe(events))

    async def unsubscribe(self, events: Iterable[str] = AUDIO_EVENT_NAMES) -> None:
        await self._call(calls.unsubscribe(events))


__all__ += ["ErrorCode"]
