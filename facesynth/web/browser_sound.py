"""A browser-mode page's sound device: the page's AudioContext as a device of the audio server.

For each page in ``/?audio=browser`` mode the gateway opens a stream device on the audio server
(``open_stream_device``, :mod:`audioserver.devices.stream`) on a connection of the page's own,
so the device goes with the page.  Whenever the page reports the frame at its output (``heard``,
from ``AudioContext.getOutputTimestamp()``, with its underrun count) the gateway passes the
report on (``stream_report``), takes the samples now due (``stream_take``: up to the device's
lead past its device time — the page's adaptive lead, :mod:`facesynth.web.lead`, what its link
needs now) and sends them to the page's AudioWorklet, with the face's poses for that device's
time (paper §3.2: the face follows the clock of the device that makes the sound;
the page reads that clock from its own AudioContext, with no network in between).

Speech: ttsd speaks the page's text on the page's device (``speak(..., device=)``: it places
T0 past the device's latency, as on any device, and resamples to its rate), and the gateway's
TtsLink routes that utterance's events to the page's own :class:`~facesynth.sync.Timeline`;
Stop stops that device's speech (``stop(device=)``).
"""

from __future__ import annotations

import logging
import struct
from collections.abc import Callable
from typing import Any

import trio

from audioserver.client import AudioClient
from audioserver.client_base import AudioConnectionError, AudioServerError
from facesynth.face_config import FaceConfig
from facesynth.painter import FacePainter
from facesynth.sync import Timeline
from facesynth.web.lead import AdaptiveLead
from facesynth.web.poses import PoseStream
from ttsd.client import TtsClient

log = logging.getLogger("face.web")

#: A page's device rate when it names none (ttsd's own synthesis rate).
BROWSER_RATE: int = 16000
#: The lead changes on the audio server only when it moved by at least this (ms).
LEAD_RESOLUTION_MS: float = 1.0
#: The mix point stays this far (ms) short of a T0 it has not reached while the lead grows in
#: the silence before it (ttsd puts T0 its own margin past the mix point, 50 ms by default).
T0_ROOM_MS: float = 10.0
#: An audio message: a marker (−1, so that no pose, whose first double is a device time, is
#: taken for one), the device time of the first sample, then lin16 samples.
SOUND_HEADER = struct.Struct("<2d")


async def connect_page_audio(config: FaceConfig) -> AudioClient:
    """A connection to the audio server of a browser-mode page's own (its device goes with it)."""
    return await AudioClient.connect(
        *config.server, client_name="decface-web-page", token=config.token, tls=config.tls
    )


def pack_sound(start: int, lin16: bytes) -> bytes:
    """The binary message that carries samples from device time ``start`` to the page."""
    return SOUND_HEADER.pack(-1.0, float(start)) + lin16


def unpack_sound(data: bytes) -> tuple[int, bytes]:
    """(start, lin16 samples) of a :func:`pack_sound` message."""
    marker, start = SOUND_HEADER.unpack_from(data)
    if marker != -1.0:
        raise ValueError("not a sound message")
    return int(start), data[SOUND_HEADER.size :]


class BrowserSound:
    """One page's stream device, its utterances and its poses (see module doc); ``painter``
    paints at :data:`BROWSER_RATE` (the device's rate)."""

    def __init__(
        self, config: FaceConfig, painter: FacePainter, send: Callable[[bytes], None]
    ) -> None:
        self.config = config
        self.painter = painter
        self.timeline = Timeline()
        self.stream = PoseStream(painter, self.timeline)
        self.send = send
        self.owner: AudioClient | None = None
        self.device = -1
        self.rate = BROWSER_RATE
        self.lead = AdaptiveLead()
        #: the lead (ms) the audio server takes with now
        self.lead_set_ms = 0.0
        #: frames handed to the page so far (the device's mix point)
        self.taken = 0
        self.time = 0
        self._report: dict[str, Any] | None = None
        self._wake = trio.Event()

    async def _connect(self) -> AudioClient:
        return await connect_page_audio(self.config)

    async def open(
        self,
        rate: int = BROWSER_RATE,
        output_ms: float | None = None,
        owner: AudioClient | None = None,
    ) -> dict[str, Any]:
        """Open the page's device at ``rate`` Hz, with the lead a page whose output latency is
        ``output_ms`` starts from, on ``owner`` (a connection made ahead for the next page: a
        page's start need not wait for the handshake; None, or one that was lost since: a new
        one); returns {device, rate, lead_frames}."""
        self.lead = AdaptiveLead(AdaptiveLead.initial_ms(output_ms))
        self.lead_set_ms = self.lead.lead_ms
        opened: dict[str, Any] | None = None
        if owner is not None:
            self.owner = owner
            try:
                opened = await owner.open_stream_device(rate, lead_ms=self.lead_set_ms)
            except AudioConnectionError:
                await self.aclose()  # the spare went stale (a restarted server): a new one
        if opened is None:
            self.owner = await self._connect()
            opened = await self.owner.open_stream_device(rate, lead_ms=self.lead_set_ms)
        self.device = int(opened["device"])
        self.rate = int(opened["rate"])
        log.info("page sound: stream device %d at %d Hz", self.device, self.rate)
        return opened

    def report(self, heard: int, underrun: int, **measured: float | None) -> None:
        """The page's newest report (an older one not yet passed on is replaced): the frame at
        its output, its underrun counter, and what it measured (``latency_ms``, ``low_ms``,
        ``rtt_ms``: see :meth:`AdaptiveLead.observe`)."""
        self._report = {"heard": heard, "underrun": underrun, **measured}
        self._wake.set()

    async def run(self) -> None:
        """Pass the reports on and send the page what is due: samples, then poses."""
        assert self.owner is not None
        await self._take()
        while True:
            await self._wake.wait()
            self._wake = trio.Event()
            if self._report is None:
                continue
            rep = self._report
            self._report = None
            try:
                res = await self.owner.stream_report(
                    self.device, min(rep["heard"], self.taken), underrun_frames=rep["underrun"]
                )
            except AudioServerError as exc:
                log.info("page sound: report refused: %s", exc)
                continue
            self.time = int(res["time"])
            before = self.lead.underruns
            speaking, room_ms = self.speech_ahead()
            self.lead.observe(
                trio.current_time(),
                underrun_frames=rep["underrun"],
                rate=self.rate,
                output_ms=rep.get("latency_ms"),
                low_ms=rep.get("low_ms"),
                rtt_ms=rep.get("rtt_ms"),
                speaking=speaking,
                room_ms=room_ms,
            )
            if self.lead.underruns > before:
                log.info(
                    "page sound: device %d ran dry at the page; its lead grows to %.0f ms",
                    self.device,
                    self.lead.lead_ms,
                )
            await self._take()
            due = self.stream.due(self.time)
            if due:
                self.send(b"".join(p.pack(self.rate) for p in due))
            self.timeline.prune(self.time, keep=self.rate)

    def speech_ahead(self) -> tuple[bool, float | None]:
        """Whether an utterance is pending or sounding on the device (its speech lead is in
        force, :mod:`facesynth.web.lead`), and the room before the earliest T0 the mix point has
        not reached (ms: the lead that keeps the mix point :data:`T0_ROOM_MS` short of it; a
        play ttsd placed there may not have landed yet) or None."""
        speaking = False
        t0: int | None = None
        for track in self.timeline.tracks():
            if track.stopped or (track.complete and track.end <= self.time):
                continue
            speaking = True
            if track.t0 > self.taken and (t0 is None or track.t0 < t0):
                t0 = track.t0
        if t0 is None:
            return speaking, None
        return speaking, 1000 * (t0 - self.time) / self.rate - T0_ROOM_MS

    async def _take(self) -> None:
        assert self.owner is not None
        lead_ms: float | None = None
        if abs(self.lead.lead_ms - self.lead_set_ms) >= LEAD_RESOLUTION_MS:
            lead_ms = self.lead_set_ms = self.lead.lead_ms
        got = await self.owner.stream_take(self.device, lead_ms=lead_ms)
        if got.frames:
            self.taken = got.time + got.frames
            self.send(pack_sound(got.time, got.data))

    async def say(
        self, tts: TtsClient, text: str, voice: str | None, rate_wpm: float | None
    ) -> dict[str, Any]:
        """Speak ``text`` on the page's device; the reply fields (utterance, t0, frames) once
        ttsd has queued it all (its events reach this page's timeline through the gateway's
        TtsLink)."""
        res = await tts.speak(text, voice=voice, rate_wpm=rate_wpm, device=self.device)
        return {"utterance": res.id, "t0": res.t0, "frames": res.frames}

    async def stop(self, tts: TtsClient) -> None:
        """Cut the speech sounding on the page's device (ttsd's stop: the face's utterance
        ends where the sound does, by ttsd's utterance_end)."""
        await tts.stop(device=self.device)

    async def aclose(self) -> None:
        """Close the device's connection: the device, and the speech queued on it, go."""
        if self.owner is not None:
            with trio.CancelScope(shield=True):
                await self.owner.aclose()
        self.owner = None
