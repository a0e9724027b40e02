"""The ttsd daemon: a thin trio layer over :mod:`ttsd.api`, the audio server's client, and the
pure cores :mod:`ttsd.speech_request` and :mod:`ttsd.schedule`, on the service core
(:mod:`service.server`: listening, the connection budget, the handshake with the token
challenge, dispatch, the outbox).

One task per client connection (each request answered in a task of its own), one speaker task
per audio server device spoken on (a :class:`ttsd.lane.Lane`: that device's clock, schedule and
queue, spoken in order; devices sound at the same time), one audio server connection.
``speak`` follows the paper's synchronization model (§3.2, §3.4, Figure 1): the samples are
played relative to a device time T0 read from the audio server, and every face client
subscribed here is told T0 and the phoneme stream before T0, so each computes its mouth from
``get_time() − T0``.  Ops and events are specified in :mod:`protocol.tts_ops`.
"""

from __future__ import annotations

import itertools
import logging
import os
import threading
from collections.abc import AsyncIterator, Iterator
from contextlib import asynccontextmanager
from typing import Any

import numpy as np
import trio

from audioserver.address import parse_server
from audioserver.client import AudioClient
from audioserver.client_base import AudioConnectionError, AudioServerError
from protocol.errors import ErrorCode, ProtocolError
from protocol.events import Event, Welcome
from protocol.phones import Phone
from protocol.tts_ops import (
    DEFAULT_RATE_WPM,
    OPS_TTS,
    SAMPLE_RATES,
    TTS_PROTOCOL,
    TTS_PROTOCOL_VERSION,
    SpeechOptionError,
)
from service.errors import ConnectionLost
from service.groups import collapse_single
from service.reconnect import LinkChange, LinkState, stay_connected
from service.retry import connect_with_retry
from service.server import Service
from service.session import Session
from ttsd import api
from ttsd.chunks import Chunk
from ttsd.daemon_config import DaemonConfig
from ttsd.daemon_speech import OtherSpeech
from ttsd.errors import TextError
from ttsd.job import Job
from ttsd.lane import Lane
from ttsd.peer import Peer
from ttsd.schedule import Schedule, Scheduled
from ttsd.speech_request import Rejected, SpeechParams, check_speech_params

log = logging.getLogger("ttsd")


def _stream_items(params: SpeechParams, sample_rate: int) -> Iterator[Chunk]:
    """:func:`ttsd.api.stream`.  It checks its options on the first ``next``, which
    :func:`_next` turns into a Rejected."""
    return iter(api.stream(params.text, sample_rate=sample_rate, **params.api_kwargs()))


def _classify(item: Any) -> tuple[str, Any]:
    """One item of :func:`ttsd.api.stream` → ("phones", PhonesChunk) | ("audio", AudioChunk)."""
    if isinstance(item, api.PhonesChunk):
        return "phones", item
    if isinstance(item, api.AudioChunk):
        return "audio", item
    raise TypeError(f"ttsd.api.stream yielded {type(item).__name__}")


_DONE = object()


def _lower_thread_priority(nice: int) -> None:
    """Run this worker thread ``nice`` steps below the daemon's main thread (Linux: a thread is
    a task with its own nice value; lowering it needs no privilege).  Synthesis runs far ahead
    of real time, so it can yield the cores to the real-time work on the machine: the audio
    server, the faces' frame loops, this daemon's own event loop."""
    if nice <= 0 or not hasattr(os, "setpriority"):
        return
    try:
        base = os.getpriority(os.PRIO_PROCESS, os.getpid())
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), min(19, base + nice))
    except OSError:
        pass


def _next(it: Iterator[Any], nice: int = 0) -> Any:
    """The stream's next item (run in a worker thread); the API's input errors → Rejected."""
    _lower_thread_priority(nice)
    try:
        return next(it)
    except StopIteration:
        return _DONE
    except SpeechOptionError as exc:
        raise Rejected(exc.code.name, str(exc)) from None
    except TextError as exc:
        raise Rejected("BadLength", str(exc)) from None
    except (ValueError, TypeError) as exc:
        raise Rejected("BadValue", str(exc)) from None


class TtsDaemon(Service[Peer]):
    """The daemon's state; :meth:`serve` runs it."""

    protocol = TTS_PROTOCOL
    version = TTS_PROTOCOL_VERSION
    ops = OPS_TTS
    what = "ttsd"
    ordered = False
    session_class = Peer

    def __init__(self, config: DaemonConfig) -> None:
        super().__init__(config, log)
        self.config: DaemonConfig = config
        self.audio: AudioClient | None = None  # once connected
        self.audio_address = config.audioserver
        #: the sample rate of the daemon's own device (config.device)
        self.rate = 0
        #: one lane per device spoken on (its clock, schedule, queue and speaker): made on the
        #: first request that names the device, dropped when the device goes away
        self._lanes: dict[int, Lane] = {}
        self._lanes_lock = trio.Lock()
        #: utterance ids, shared by every lane's schedule (an id is unique across devices)
        self._utterance_ids = itertools.count(1)
        self._nursery: trio.Nursery | None = None
        #: every job waiting to be spoken, on any device (a stop drops its device's)
        self._waiting: list[Job] = []
        #: one (re)connection to the audio server at a time (the speakers, _follow_audio)
        self._connect_lock = trio.Lock()
        self._synth_limit = trio.CapacityLimiter(max(1, config.max_synthesize))
        self.voices: list[dict[str, Any]] = []
        self.default_voice = config.default_voice or "paul"
        self.port = config.port
        #: speak_audio, and speak / synthesize by another engine (config.engine)
        self.other = OtherSpeech(config, self._waiting)

    @property
    def peers(self) -> list[Peer]:
        """The connected clients."""
        return list(self.sessions.values())

    @property
    def _client(self) -> AudioClient:
        """The audio server connection, where one is known to be open (after
        :meth:`_connect_audio` or :meth:`_ensure_audio`); between a lost connection and the
        next one, the same :class:`~service.errors.ConnectionLost` a dropped link raises."""
        if self.audio is None:
            raise ConnectionLost(None, "no connection to the audio server (reconnecting)")
        return self.audio

    # -- running -------------------------------------------------------------------------------
    async def serve(self, *, task_status: Any = trio.TASK_STATUS_IGNORED) -> None:
        """Listen, connect to the audio server (waiting up to ``connect_wait_s`` for it to come
        up), and serve until cancelled.  ``task_status`` gets the port listened on."""
        host, port = self._audio_hostport()
        # listen first: a port in use is reported at once, naming it; connections made while
        # the audio server is being reached wait in the backlog
        listeners = await self.listen()
        try:
            await self._connect_audio(self.config.connect_wait_s)
            reading = await self._client.get_time(device=self.config.device)
            self.rate = int(reading.rate)
            own = self._new_lane(self.config.device, self.rate)
            self._load_voices()
            if self.config.preload:
                # the first request is then fast (a neural default voice: its model loaded)
                try:
                    await trio.to_thread.run_sync(api.preload, self.default_voice)
                except ValueError as exc:  # a neural voice that cannot load: its requests say so
                    log.warning("the default voice %s cannot speak: %s", self.default_voice, exc)
            log.info(
                "ttsd listening on %s:%d, speaking on %s:%d device %d at %d Hz",
                self.config.host,
                self.port,
                host,
                port,
                self.config.device,
                self.rate,
            )
            with collapse_single():
                async with trio.open_nursery() as nursery:
                    self._nursery = nursery
                    nursery.start_soon(self._speaker, own)
                    nursery.start_soon(self._follow_audio)
                    await nursery.start(self.accept, listeners)
                    task_status.started(self.port)
        finally:
            self._nursery = None
            with trio.CancelScope(shield=True):
                for listener in listeners:
                    await listener.aclose()
                if self.audio is not None:
                    await self.audio.aclose()

    def _new_lane(self, device: int, rate: int) -> Lane:
        """A lane for ``device`` at ``rate`` Hz (its speaker is started by the caller)."""
        lead = round(self.config.lead_ms * rate / 1000)
        lane = Lane.open(
            device, rate, Schedule(lead=lead, ids=self._utterance_ids), self.config.max_queue
        )
        self._lanes[device] = lane
        return lane

    async def _lane(self, device: Any) -> Lane:
        """The lane of ``device`` (a request's field; None: the daemon's own device), made and
        its speaker started on first use.  BadDevice when the audio server has no such device
        (nothing is queued)."""
        n = self.config.device if device is None else int(device)
        lane = self._lanes.get(n)
        if lane is not None and lane.lost is None:
            return lane
        await self._ensure_audio()
        async with self._lanes_lock:
            lane = self._lanes.get(n)
            if lane is not None and lane.lost is None:
                return lane
            try:
                with trio.fail_after(10.0):
                    reading = await self._client.get_time(device=n)
            except AudioServerError as exc:  # (a lost connection included)
                host, port = self._audio_hostport()
                raise Rejected(
                    "BadDevice",
                    f"cannot speak on device {n} of the audio server at {host}:{port}: "
                    f"{exc.message}",
                ) from None
            lane = self._new_lane(n, int(reading.rate))
            if n == self.config.device:
                self.rate = lane.rate
            assert self._nursery is not None  # requests are served inside serve's nursery
            self._nursery.start_soon(self._speaker, lane)
            return lane

    def _lose(self, lane: Lane, reason: str) -> None:
        """``lane``'s device went away: its utterance ends now, where its clock would be
        (:meth:`Lane.time_now`: it can no longer be read; ``utterance_end`` stopped), what
        waits for it is answered BadDevice, and the lane goes (a device of that number later
        gets a fresh one).  Other lanes are untouched."""
        if lane.lost is not None:
            return
        lane.lost = reason
        lane.send.close()
        log.warning("device %d went away (%s): its speech is dropped", lane.device, reason)
        for utt in lane.schedule.stop(lane.time_now(trio.current_time())):
            self._publish("utterance_end", {"id": utt.id, "end_time": utt.end, "stopped": True})
        error = Rejected("BadDevice", f"device {lane.device} went away: {reason}")
        for job in [j for j in self._waiting if j.device == lane.device]:
            if job is not lane.current:
                job.dropped = True
                self._waiting.remove(job)
                job.finish(error=error)
        if self._lanes.get(lane.device) is lane:
            del self._lanes[lane.device]

    async def _connect_audio(self, wait_s: float) -> None:
        """(Re)connect to the audio server, retrying for up to ``wait_s`` seconds (a service
        started at the same time may not listen yet).  Raises AudioConnectionError after."""
        host, port = self._audio_hostport()
        old, self.audio = self.audio, None
        if old is not None:
            with trio.CancelScope(shield=True):
                await old.aclose()

        def not_yet(exc: AudioConnectionError) -> None:
            log.info("audio server %s:%d not there yet (%s); retrying", host, port, exc)

        self.audio = await connect_with_retry(
            lambda: AudioClient.connect(
                host,
                port,
                client_name="ttsd",
                token=self.config.audio_token,
                tls=self.config.audio_tls,
            ),
            wait_s,
            on_retry=not_yet,
        )
        # a device that goes away is told at once (_follow_audio reads the events)
        with trio.CancelScope(shield=True):
            await self.audio.subscribe(["device_lost"])
        # a new connection may be a new server whose clocks started afresh: what was placed on
        # the old clocks no longer holds, and the old mix contexts are gone
        for lane in self._lanes.values():
            lane.context = None
            lane.schedule.new_epoch()
            lane.last_time, lane.read_at = 0, trio.current_time()

    async def _ensure_audio(self) -> None:
        """Reconnect if the audio server connection was lost; BadDevice if it cannot be."""

        async with self._connect_lock:
            if self.audio is not None and not self.audio.closed:
                return
            try:
                await self._connect_audio(2.0)
            except AudioConnectionError as exc:
                raise Rejected("BadDevice", f"the audio server is unreachable: {exc}") from None

    async def _follow_audio(self) -> None:
        """Notice at once when the audio server goes away (reading the connection's events,
        which end when the server does), and reconnect until it is back
        (:func:`service.reconnect.stay_connected`): its clocks then start afresh, so the
        schedules do too (:meth:`Schedule.new_epoch`), and the first utterance after it needs
        no reconnection of its own.  A ``device_lost`` event (the connection is subscribed to
        it) drops that device's lane at once, even while it is idle."""
        await stay_connected(
            self._shared_audio, self._read_audio_events, on_change=self._audio_changed
        )

    @asynccontextmanager
    async def _shared_audio(self) -> AsyncIterator[AudioClient]:
        """The audio server connection the speakers share: the one open, or a new one (one
        attempt at a time, under the lock: a speak meanwhile gets its BadDevice quickly).  It
        is not closed on leaving: the next :meth:`_connect_audio` replaces it."""
        async with self._connect_lock:
            if self.audio is None or self.audio.closed:
                await self._connect_audio(0.0)
            assert self.audio is not None
            audio = self.audio
        yield audio

    async def _read_audio_events(self, audio: AudioClient) -> None:
        async for event in audio.events():  # ends with the connection
            self._on_audio_event(event)

    def _audio_changed(self, change: LinkChange) -> None:
        if change.state is LinkState.LOST and change.error is not None:
            log.warning("lost the audio server (%s); reconnecting", change.error)
        elif change.state is LinkState.RECONNECTED:
            log.warning("reconnected to the audio server")

    def _on_audio_event(self, event: Event) -> None:
        """One event of the audio server: a ``device_lost`` ends that device's speech
        (:meth:`_lose`); the others are not ttsd's business."""
        body = event.body
        if event.name != "device_lost" or not isinstance(body, dict):
            return
        lane = self._lanes.get(body.get("device", -1))
        if lane is not None:
            self._lose(lane, str(body.get("reason") or "the device was lost"))

    def _audio_hostport(self) -> tuple[str, int]:
        if self.audio_address is not None:
            return self.audio_address
        return parse_server(None)

    def _load_voices(self) -> None:
        self.voices = [
            {k: val for k, val in v.items() if isinstance(val, str | int | float)}
            for v in api.voice_maps()
        ]
        names = {v["name"] for v in self.voices}
        if self.default_voice not in names and self.voices:
            self.default_voice = self.voices[0]["name"]

    # -- the service's hooks -------------------------------------------------------------------
    def welcome(self, session: Session) -> Welcome:
        return Welcome(
            TTS_PROTOCOL, TTS_PROTOCOL_VERSION, self.config.server_name, self._info(), []
        )

    def op_error(self, exc: Exception) -> ProtocolError | None:
        if isinstance(exc, Rejected):
            return ProtocolError(ErrorCode(exc.code), exc.message)
        return None

    def _info(self) -> dict[str, Any]:
        host, port = self._audio_hostport()
        return {
            "audioserver": f"{host}:{port}",
            "device": self.config.device,
            "rate": self.rate,
            "default_voice": self.default_voice,
        }

    def _params(self, args: dict[str, Any]) -> SpeechParams:
        names = frozenset(v["name"] for v in self.voices) or None
        return check_speech_params(
            args["text"],
            voice=args.get("voice") or self.default_voice,
            rate_wpm=args.get("rate_wpm", args.get("rate")),
            comma_ms=args.get("comma_ms", args.get("comma")),
            period_ms=args.get("period_ms", args.get("period")),
            voices=names,
            max_text_chars=self.config.max_text_chars,
        )

    # -- ops -----------------------------------------------------------------------------------
    async def _op_subscribe(self, peer: Peer, rid: int, args: dict[str, Any]) -> dict[str, Any]:
        peer.subscribed = True
        # a face that (re)subscribes while an utterance sounds gets it at once, not never
        for lane in list(self._lanes.values()):
            for utt in sorted(lane.schedule.live(), key=lambda u: u.t0):
                if utt.complete and utt.end <= lane.last_time:
                    continue
                peer.post(Event("utterance", self._announcement(utt)))
                if utt.complete:
                    end = {"id": utt.id, "end_time": utt.end, "stopped": utt.stopped}
                    peer.post(Event("utterance_end", end))
        return {}

    def _announcement(self, utt: Scheduled, phones: list[Phone] | None = None) -> dict[str, Any]:
        """The ``utterance`` event of ``utt`` (with ``phones``, default all known so far)."""
        rate = utt.sample_rate
        return {
            "id": utt.id,
            "device": utt.device,
            "t0": utt.t0,
            "rate": rate,
            "voice": utt.voice,
            "wpm": utt.rate_wpm,
            "complete": utt.complete if phones is None else False,
            "phonemes": [p.to_json(rate) for p in (utt.phones if phones is None else phones)],
        }

    async def _op_unsubscribe(self, peer: Peer, rid: int, args: dict[str, Any]) -> dict[str, Any]:
        peer.subscribed = False
        return {}

    async def _op_list_voices(self, peer: Peer, rid: int, args: dict[str, Any]) -> dict[str, Any]:
        return {"voices": list(self.voices), "default": self.default_voice}

    async def _op_status(self, peer: Peer, rid: int, args: dict[str, Any]) -> dict[str, Any]:
        out = dict(self._info())
        del out["default_voice"]
        own = self._lanes.get(self.config.device)
        out.update(
            queued=len(self._waiting),
            queue_limit=self.config.max_queue,
            subscribers=sum(1 for p in self.peers if p.subscribed),
            lead_frames=own.schedule.lead if own is not None else 0,
            latency_frames=own.latency if own is not None else 0,
        )
        if own is not None and own.current is not None and own.current.utt is not None:
            out["speaking"] = own.current.utt.id
        devices = []
        for n, lane in sorted(self._lanes.items()):
            entry = {
                "device": n,
                "rate": lane.rate,
                "queued": sum(1 for j in self._waiting if j.device == n),
            }
            if lane.current is not None and lane.current.utt is not None:
                entry["speaking"] = lane.current.utt.id
            devices.append(entry)
        out["devices"] = devices
        return out

    async def _op_speak(self, peer: Peer, rid: int, args: dict[str, Any]) -> dict[str, Any]:
        params = self._params(args)
        lane = await self._lane(args.get("device"))
        if self.other.engine is None:
            await self._ready(params)
            job = Job(params, device=lane.device)
        else:
            job = await self.other.engine_job(params, lane.rate, self.default_voice, lane.device)
        return await self._submit(lane, job)

    async def _op_speak_audio(self, peer: Peer, rid: int, args: dict[str, Any]) -> dict[str, Any]:
        lane = await self._lane(args.get("device"))
        job, prepared = await self.other.recording_job(args, lane.rate, lane.device)
        result = dict(await self._submit(lane, job))
        result.update(transcript=prepared.transcript, recognized=prepared.recognized)
        return result

    async def _ready(self, params: SpeechParams) -> None:
        """The request's voice ready to speak its text (a neural voice's model loaded, once
        per daemon; :func:`ttsd.api.prepare_voice`) before it is queued: a voice that is not
        installed, a bad model or a text with nothing to say is that request's error, and
        nothing is queued."""
        voice = params.voice or self.default_voice
        if not any(v["name"] == voice and v.get("kind") == "neural" for v in self.voices):
            return  # a Klatt voice is always ready (its options are checked as it speaks)
        try:
            await trio.to_thread.run_sync(api.prepare_voice, voice, params.text)
        except (ValueError, TypeError) as exc:
            raise Rejected("BadValue", str(exc)) from None

    async def _submit(self, lane: Lane, job: Job) -> dict[str, Any]:
        """Queue ``job`` for ``lane``'s speaker; its reply once spoken (or dropped by a stop,
        which may have happened while it was being prepared)."""
        if not job.dropped:
            try:
                lane.send.send_nowait(job)
            except (trio.WouldBlock, trio.ClosedResourceError) as exc:
                if job in self._waiting:
                    self._waiting.remove(job)
                if isinstance(exc, trio.ClosedResourceError):
                    raise Rejected(
                        "BadDevice", f"device {lane.device} went away: {lane.lost}"
                    ) from None
                raise Rejected(
                    "BadAlloc",
                    f"the speech queue of device {lane.device} is full "
                    f"({self.config.max_queue} utterances waiting)",
                ) from None
            if job not in self._waiting:
                self._waiting.append(job)
        await job.done.wait()
        if job.error is not None:
            raise job.error
        assert job.result is not None
        return job.result

    async def _op_synthesize(self, peer: Peer, rid: int, args: dict[str, Any]) -> dict[str, Any]:
        params = self._params(args)
        rate = args.get("sample_rate", 8000)
        if rate not in SAMPLE_RATES:
            raise Rejected("BadValue", f"sample_rate {rate} is not one of {SAMPLE_RATES}")
        frames = phonemes = 0
        warnings: list[str] = []
        if self.other.engine is None:
            await self._ready(params)
        used = api.RateUsed()
        voice_used = params.voice or self.default_voice
        async with self._synth_limit:
            it = (
                _stream_items(params, rate)
                if self.other.engine is None
                else await self.other.engine_items(params, rate, self.default_voice)
            )
            while not peer.closed:
                item = await trio.to_thread.run_sync(_next, it, self.config.synth_nice)
                if item is _DONE:
                    break
                kind, chunk = _classify(item)
                if kind == "phones":
                    warnings.extend(chunk.warnings)
                    used.add(chunk)
                    if chunk.phones and chunk.voice is not None:
                        voice_used = chunk.voice
                    body = {
                        "request": rid,
                        "sample_rate": rate,
                        "phonemes": [p.to_json(rate) for p in chunk.phones],
                    }
                    phonemes += len(chunk.phones)
                    await peer.post_bulk(Event("phones", body))
                elif len(chunk.samples):
                    pcm = np.asarray(chunk.samples, dtype="<i2")
                    body = {
                        "request": rid,
                        "offset": frames,
                        "frames": len(pcm),
                        "data": pcm.tobytes(),
                    }
                    frames += len(pcm)
                    await peer.post_bulk(Event("audio", body))
        return {
            "frames": frames,
            "sample_rate": rate,
            "phonemes": phonemes,
            # what the speech was made with: inline commands and clamping applied
            "voice": voice_used if self.other.engine is None else self.other.engine.name,
            "rate_wpm": used.value(params.rate_wpm or DEFAULT_RATE_WPM),
            "warnings": warnings,
        }

    async def _op_stop(self, peer: Peer, rid: int, args: dict[str, Any]) -> dict[str, Any]:
        lane = await self._lane(args.get("device"))
        ids: list[int] = []
        if args.get("flush", True):
            for job in [j for j in self._waiting if j.device == lane.device]:
                if job is not lane.current:
                    job.dropped = True
                    self._waiting.remove(job)
                    job.finish(
                        {
                            "id": 0,
                            "device": lane.device,
                            "t0": 0,
                            "frames": 0,
                            "end": 0,
                            "rate": lane.rate,
                            "stopped": True,
                            "warnings": [],
                        }
                    )
        await self._ensure_audio()
        try:
            async with lane.lock:
                now = await self._time(lane)
                # what is already in the DAC's buffers sounds anyway: cut after it
                margin = round(self.config.stop_margin_ms * lane.rate / 1000)
                cut = now + lane.latency + margin
                hit = lane.schedule.stop(cut)
                if lane.current is not None and lane.current.scope is not None:
                    lane.current.scope.cancel()
                if lane.context is not None:
                    # drop ttsd's own queued samples from the cut on and nothing else: the
                    # other clients' audio mixed into the same span plays on (a flush is per
                    # context), and so does ttsd's speech on the other devices
                    with trio.CancelScope(shield=True):
                        await self._client.flush(cut, device=lane.device, context=lane.context)
        except AudioServerError as exc:
            if not _device_gone(exc):
                raise
            self._lose(lane, exc.message)
            raise Rejected("BadDevice", f"device {lane.device} went away: {exc.message}") from None
        for utt in hit:
            ids.append(utt.id)
            self._publish("utterance_end", {"id": utt.id, "end_time": utt.end, "stopped": True})
        out: dict[str, Any] = {"stopped": ids}
        if hit:
            out["end_time"] = cut
        return out

    async def _speech_ctx(self, lane: Lane) -> int:
        """The mix context ttsd's speech is played in on ``lane``'s device (its own, so a stop
        can flush it)."""
        ctx = lane.context
        if ctx is None:
            with trio.CancelScope(shield=True):
                ctx = int(await self._client.create_context(device=lane.device, mode="mix"))
            lane.context = ctx
        assert ctx is not None  # the shielded scope is never cancelled: create_context ran
        return ctx

    def _publish(self, name: str, body: dict[str, Any]) -> None:
        for peer in self.peers:
            if peer.subscribed and peer.open:
                peer.post(Event(name, body))

    # -- the speakers (one per lane) -----------------------------------------------------------
    async def _speaker(self, lane: Lane) -> None:
        async for job in lane.recv:
            if job.dropped:
                continue
            if lane.lost is not None:  # queued just before the device went away
                job.finish(error=Rejected("BadDevice", f"device {lane.device} went away"))
                continue
            lane.current = job
            try:
                try:
                    await self._ensure_audio()
                    await self._speak(lane, job)
                except AudioConnectionError:
                    if job.utt is not None:
                        raise  # some of it may have sounded: do not say it twice
                    # the connection died while idle, unnoticed: once more on a new one
                    if self.audio is not None:
                        with trio.CancelScope(shield=True):
                            await self.audio.aclose()
                    await self._ensure_audio()
                    await self._speak(lane, job)
            except Rejected as exc:
                job.finish(error=exc)
            except AudioServerError as exc:
                if _device_gone(exc):
                    self._lose(lane, exc.message)
                    why = f"device {lane.device} went away: {exc.message}"
                else:
                    why = f"the audio server failed: {exc}"
                job.finish(error=Rejected("BadDevice", why))
            except Exception as exc:  # the next utterance must still be spoken
                log.exception("speak failed")
                job.finish(error=Rejected("BadImplementation", f"{type(exc).__name__}: {exc}"))
            finally:
                if job in self._waiting:
                    self._waiting.remove(job)
                lane.current = None
                if lane.lost is None:
                    lane.schedule.forget(await self._now_or(lane, 0))

    async def _time(self, lane: Lane) -> int:
        """The device time now on ``lane``'s device (the frame being heard); also notes the
        device's output latency (:attr:`Lane.latency`).  Shielded (and bounded): a stop
        cancelling the speaker must not interrupt a request half-sent on the shared audio
        connection."""
        with trio.CancelScope(shield=True), trio.fail_after(10.0):
            reading = await self._client.get_time(device=lane.device)
        lane.latency = reading.latency
        if reading.time < lane.last_time:
            log.warning(
                "device %d's clock went back (%d -> %d): a new epoch",
                lane.device,
                lane.last_time,
                reading.time,
            )
            lane.schedule.new_epoch()
        lane.last_time, lane.read_at = reading.time, trio.current_time()
        return reading.time

    async def _now_or(self, lane: Lane, default: int) -> int:
        try:
            return await self._time(lane)
        except Exception:  # noqa: BLE001
            return default

    async def _speak(self, lane: Lane, job: Job) -> None:
        rate = lane.rate
        it = job.items(rate) if job.items is not None else _stream_items(job.params, rate)
        pending: list[Phone] = []
        utt: Scheduled | None = None
        ahead = round(self.config.play_ahead_s * rate)
        with trio.CancelScope() as scope:
            job.scope = scope
            while True:
                item = await trio.to_thread.run_sync(_next, it, self.config.synth_nice)
                if item is _DONE:
                    break
                kind, chunk = _classify(item)
                if kind == "phones":
                    job.warnings.extend(chunk.warnings)
                    if utt is None:
                        pending.extend(chunk.phones)
                    else:
                        lane.schedule.add(utt, chunk.phones)
                        self._publish(
                            "utterance_phones",
                            {
                                "id": utt.id,
                                "complete": False,
                                "phonemes": [p.to_json(rate) for p in chunk.phones],
                            },
                        )
                    continue
                if not len(chunk.samples):
                    continue
                if utt is None:
                    async with lane.lock:
                        # T0 goes past the output latency: a play reaches no earlier frame
                        now = await self._time(lane) + lane.latency
                        utt = self._begin(lane, job, now, pending)
                        ctx = await self._speech_ctx(lane)
                start = utt.t0 + chunk.start
                await self._pace(lane, start, ahead)  # outside the lock: a stop need not wait
                async with lane.lock:
                    with trio.CancelScope(shield=True):  # a stop waits for it, then flushes
                        await self._client.play(
                            start,
                            np.asarray(chunk.samples, np.int16),
                            device=lane.device,
                            context=ctx,
                        )
                    lane.schedule.add(utt, samples=len(chunk.samples))
        if utt is None:  # nothing to say (empty text, or only punctuation), or stopped at once
            now = await self._now_or(lane, 0)
            utt = self._begin(lane, job, now, pending, publish=False)
            if scope.cancelled_caught:
                utt.cut_at = utt.t0
        stopped = utt.stopped
        if not stopped:
            end = lane.schedule.finish(utt)
            if utt.submitted or utt.phones:
                self._publish("utterance_end", {"id": utt.id, "end_time": end, "stopped": False})
        else:
            utt.complete = True
        job.finish(
            {
                "id": utt.id,
                "device": utt.device,
                "t0": utt.t0,
                "frames": utt.submitted,
                "end": utt.end,
                "rate": rate,
                "stopped": stopped,
                "warnings": job.warnings[:50],
            }
        )

    def _begin(
        self, lane: Lane, job: Job, now: int, phones: list[Phone], publish: bool = True
    ) -> Scheduled:
        params = job.params
        utt = lane.schedule.begin(
            now=now,
            device=lane.device,
            sample_rate=lane.rate,
            voice=params.voice or self.default_voice,
            rate_wpm=float(params.rate_wpm or DEFAULT_RATE_WPM),
        )
        job.utt = utt
        lane.schedule.add(utt, phones)
        if publish:
            self._publish("utterance", self._announcement(utt, phones))
        return utt

    async def _pace(self, lane: Lane, start: int, ahead: int) -> None:
        """Wait (re-reading the device clock) until ``start`` is within ``ahead`` frames."""
        while True:
            now = await self._time(lane)
            if start - now <= ahead:
                return
            await trio.sleep((start - now - ahead) / lane.rate + 0.001)


def _device_gone(exc: AudioServerError) -> bool:
    """True when the audio server refused because the device is not there (any more): a
    device that went away, not a lost connection to the server."""
    return not isinstance(exc, AudioConnectionError) and exc.code == ErrorCode.BadDevice


async def serve(config: DaemonConfig, *, task_status: Any = trio.TASK_STATUS_IGNORED) -> None:
    """Run ttsd with ``config`` until cancelled (``task_status`` gets the port listened on)."""
    await TtsDaemon(config).serve(task_status=task_status)
