"""The audio server: its devices, the play/record rings and its ops, on the service core.

:mod:`service.server` does the listening, the connection budget, the handshake (with the token
challenge), the dispatch and the writing; this module holds the devices and the ops.  One task
per client connection, one writer task per client for its events, and one service task per
device.  A client's requests are handled one at a time, in order: a play that reaches beyond the
play window waits, and while it waits that client is not read (AudioFile's flow control, CRL
93/8); a blocking ``record`` waits the same way.  Nothing a client does can block another: every
wait is that client's own, and a handler that never has to wait (a client pipelining requests
faster than they are answered) lets the others run after every ``FAIR_REQUESTS`` answers.
Requests are read straight from the socket (trio is asked to wait only when nothing is there)
and replies are written by the client's handler as soon as they are ready: a get_time costs one
trip through the scheduler.  A client that does not read them stops being read once its socket
is full, and is closed when its socket accepts nothing for ``send_timeout_s``.  Events go to
each subscriber's bounded queue (drained by its writer task) without waiting; when it is full
the event is dropped for that subscriber and counted (the next event it gets carries
``events_dropped``).

Rules the server adds to the ops of :mod:`protocol.audio_ops` (documented in
``protocol/README.md``):

* **Contexts.**  Every client has an implicit default context per device (gain 0 dB, mix,
  lin16, the device's channels); ``create_context`` makes more.  A context belongs to the client
  that made it.  Freeing a context, or the client leaving, drops its queued audio (so a client
  cannot escape its queued-audio limit by reconnecting; ``decface play`` stays connected until
  its sound has played).
* **Channels** of play data must equal the device's (``BadMatch``).
* **Underrun** (per context): when a play continues its context's previous play (it starts
  exactly where the previous one ended) but arrives after the device passed that point, the DAC
  played silence where a stream was expected to continue: ``underrun`` with the frames of
  silence.  A play that starts anywhere else never counts as an underrun (AudioFile plays
  silence between sounds).  A sound card whose DAC itself ran dry reports ``underrun`` with
  ``source: "dac"``.
* **Limits.**  A play may start at most ``max_play_ahead_s`` ahead; a client may have at most
  ``max_queued_s`` of audio queued over all its contexts (beyond that its plays wait, as for the
  window, even before their first frame); at most ``max_contexts`` contexts; at most
  ``max_connections`` connections.
"""

from __future__ import annotations

import itertools
import logging
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import trio

from audioserver import codecs
from audioserver.devices import Device, DeviceError, StreamDevice, make_device
from audioserver.devices.base import MAX_FRAME, DeviceNotice
from audioserver.mixer import RingFull
from protocol.audio_ops import (
    AUDIO_DEFAULT_PORT,
    AUDIO_EVENT_NAMES,
    AUDIO_PROTOCOL,
    AUDIO_PROTOCOL_VERSION,
    OPS_AUDIO,
)
from protocol.errors import ErrorCode, ProtocolError
from protocol.events import Event, Welcome
from protocol.paper import PAPER_SAMPLE_RATE_HZ
from service.groups import collapse_single
from service.server import Service, ServiceConfig
from service.session import ClientGone, Session

log = logging.getLogger("audioserver")

#: Seconds a blocking record waits, once the device time has passed its end, for the input to
#: deliver its last frames (an ADC's frames arrive an input latency after their device time).
RECORD_SETTLE_S: float = 1.0

#: Room left in a frame for the keys around a record reply's sample data.
REPLY_OVERHEAD = 256
#: Smallest piece of a held play written at a time once the window moves (seconds).
FLOW_CHUNK_S = 0.02
#: Longest single sleep while waiting on a device clock (seconds).
MAX_POLL_S = 0.05


@dataclass
class ServerConfig(ServiceConfig):
    """How to run an audio server (see :func:`serve`; the connection, budget and TLS fields
    are :class:`service.server.ServiceConfig`'s).

    ``devices``: ready-made :class:`~audioserver.devices.Device` objects (started by the server
    unless already started); when empty, one device of backend ``device`` at ``rate`` Hz with
    ``channels`` is made.  ``port=0`` picks a free port (read it from :attr:`AudioServer.port`).
    """

    port: int = AUDIO_DEFAULT_PORT
    server_name: str = "decface-audioserver"
    device: str = "loopback"
    rate: int = PAPER_SAMPLE_RATE_HZ
    channels: int = 1
    devices: Sequence[Device] = ()
    max_contexts: int = 32
    max_queued_s: float = 8.0
    max_play_ahead_s: float = 3600.0
    service_interval_s: float = 0.02
    max_stream_devices: int = 64


@dataclass
class AudioContext:
    """A client's play defaults on one device; its id keys its layers in the device's ring."""

    id: int
    device: Device
    gain_db: float = 0.0
    mode: str = "mix"
    encoding: str = "lin16"
    channels: int = 1
    #: One past the last frame of the latest play (for the underrun rule); None: no stream.
    stream_end: int | None = None


class ClientSession(Session):
    """One connected client: its subscriptions and audio contexts."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.subscriptions: set[str] = set()
        self.contexts: dict[int, AudioContext] = {}
        self.defaults: dict[int, AudioContext] = {}
        #: the stream devices this connection opened (their indices)
        self.streams: set[int] = set()


def _bad(code: ErrorCode, message: str) -> ProtocolError:
    return ProtocolError(code, message)


class AudioServer(Service[ClientSession]):
    """A running server: its devices, its clients, its counters.  Made by :func:`serve`."""

    protocol = AUDIO_PROTOCOL
    version = AUDIO_PROTOCOL_VERSION
    ops = OPS_AUDIO
    what = "the audio server"
    ordered = True
    session_class = ClientSession

    def __init__(self, config: ServerConfig) -> None:
        super().__init__(config, log)
        self.config: ServerConfig = config
        self.devices: list[Device] = list(config.devices) or [
            make_device(config.device, rate=config.rate, channels=config.channels)
        ]
        for index, dev in enumerate(self.devices):
            dev.index = index
        self._context_ids = itertools.count(1)
        self._nursery: trio.Nursery | None = None

    # -- running -------------------------------------------------------------------------------

    async def run(self, *, task_status: Any = trio.TASK_STATUS_IGNORED) -> None:
        """Start the devices, listen, serve until cancelled; then close the devices."""
        started = []
        try:
            for dev in self.devices:
                if not dev.started:
                    dev.start()
                started.append(dev)
            listeners = await self.listen()
            with collapse_single():
                async with trio.open_nursery() as nursery:
                    self._nursery = nursery
                    for dev in self.devices:
                        nursery.start_soon(self._service_device, dev)
                    await nursery.start(self.accept, listeners)
                    log.info(
                        "audio server on %s:%d, devices: %s",
                        self.config.host,
                        self.port,
                        ", ".join(f"{d.index}={d.kind}@{d.rate}Hz" for d in self.devices),
                    )
                    task_status.started(self)
        finally:
            for dev in started:
                dev.close()

    async def _service_device(self, dev: Device) -> None:
        """The device's clock task: advance it, turn its notices into events (until a stream
        device's owner leaves)."""
        while dev.started or not isinstance(dev, StreamDevice):
            try:
                notices = dev.service()
            except Exception as exc:  # a failing backend loses its device only
                log.exception("device %d failed", dev.index)
                dev.mark_lost(f"the device failed: {type(exc).__name__}: {exc}")
                notices = dev.take_notices()
            for notice in notices:
                self.publish(notice.name, dev, notice)
            await trio.sleep(self.config.service_interval_s)

    # -- events --------------------------------------------------------------------------------

    def publish(
        self, name: str, dev: Device, notice: DeviceNotice | None = None, **details: Any
    ) -> None:
        """Send event ``name`` about ``dev`` to every subscriber, never waiting for any."""
        body = {
            "device": dev.index,
            "device_time": notice.device_time if notice else dev.time(),
            "wall_time_ns": time.time_ns(),
            **(notice.details if notice else {}),
            **details,
        }
        for session in list(self.sessions.values()):
            if name not in session.subscriptions or not session.open:
                continue
            if session.events_dropped:
                body_out = {**body, "events_dropped": session.events_dropped}
            else:
                body_out = body
            if session.post(Event(name, body_out), droppable=True):
                session.events_dropped = 0
            elif not session.closed:
                session.events_dropped += 1
                self.stats["events_dropped"] += 1

    # -- the service's hooks -------------------------------------------------------------------

    def welcome(self, session: Session) -> Welcome:
        return Welcome(
            AUDIO_PROTOCOL,
            AUDIO_PROTOCOL_VERSION,
            self.config.server_name,
            info=self._info(),
            devices=[dev.info() for dev in self.devices],
        )

    def session_closed(self, session: ClientSession) -> None:
        # A client's contexts and queued audio go with it (per-client limits stay honest).
        for ctx in [*session.contexts.values(), *session.defaults.values()]:
            ctx.device.forget(ctx.id)
        for index in session.streams:  # its stream devices go with it
            dev = self.devices[index]
            dev.close()
            for notice in dev.take_notices():
                self.publish(notice.name, dev, notice)
        session.streams.clear()

    def _info(self) -> dict[str, Any]:
        return {
            "max_frame_size": self.config.max_frame_size,
            "events": list(AUDIO_EVENT_NAMES),
            "max_play_ahead_s": self.config.max_play_ahead_s,
            "max_queued_s": self.config.max_queued_s,
        }

    # -- helpers for the ops -------------------------------------------------------------------

    def _device(self, index: int) -> Device:
        if index >= len(self.devices):
            raise _bad(
                ErrorCode.BadDevice, f"no device {index}; this server has {len(self.devices)}"
            )
        dev = self.devices[index]
        if dev.lost is not None:
            raise _bad(ErrorCode.BadDevice, f"device {index} is lost: {dev.lost}")
        return dev

    def _context(self, session: ClientSession, context_id: int) -> AudioContext:
        ctx = session.contexts.get(context_id)
        if ctx is None:
            raise _bad(
                ErrorCode.BadContext, f"no audio context {context_id} belongs to this connection"
            )
        return ctx

    def _context_on(self, session: ClientSession, context_id: int, dev: Device) -> AudioContext:
        """The client's context ``context_id``, which must be on ``dev`` (else BadMatch)."""
        ctx = self._context(session, context_id)
        if ctx.device is not dev:
            raise _bad(
                ErrorCode.BadMatch,
                f"context {ctx.id} is on device {ctx.device.index}, not {dev.index}",
            )
        return ctx

    def _default_context(self, session: ClientSession, dev: Device) -> AudioContext:
        ctx = session.defaults.get(dev.index)
        if ctx is None:
            ctx = AudioContext(next(self._context_ids), dev, channels=dev.channels)
            session.defaults[dev.index] = ctx
        return ctx

    def _queued(self, session: ClientSession) -> int:
        """Frames this client has queued, summed over its contexts (a lost device's audio
        will never play, so it does not count)."""
        return sum(
            ctx.device.queued_frames(ctx.id)
            for ctx in [*session.contexts.values(), *session.defaults.values()]
            if ctx.device.lost is None
        )

    async def _wait_for_time(
        self, dev: Device, frame: int, session: ClientSession | None = None
    ) -> None:
        """Sleep until ``dev``'s time reaches ``frame`` (the device may be lost meanwhile).

        With ``session``, also watch its socket: a client that hangs up while its play is held
        (or its record waits) ends the wait at once instead of holding its slot until then.
        """
        if session is None:
            await self._sleep_until(dev, frame)
            return
        gone = False
        with collapse_single():
            async with trio.open_nursery() as nursery:

                async def watch() -> None:
                    nonlocal gone
                    # more data means the client pipelines more: alive, stop watching
                    if await session.peer_hung_up():
                        gone = True
                        nursery.cancel_scope.cancel()

                nursery.start_soon(watch)
                await self._sleep_until(dev, frame)
                nursery.cancel_scope.cancel()
        if gone:
            raise ClientGone()

    async def _wait_recorded(
        self, dev: Device, source: str, frame: int, session: ClientSession
    ) -> None:
        """After the device time passed ``frame``: wait (at most :data:`RECORD_SETTLE_S`) for
        ``source`` to hold it too — an ADC's frames arrive an input latency after their time."""
        deadline = trio.current_time() + RECORD_SETTLE_S
        while dev.recorded_end(source) < frame and trio.current_time() < deadline:
            if dev.lost is not None:
                raise _bad(ErrorCode.BadDevice, f"device {dev.index} was lost: {dev.lost}")
            if not session.open:
                raise ClientGone()
            await trio.sleep(0.005)

    async def _sleep_until(self, dev: Device, frame: int) -> None:
        while True:
            if dev.lost is not None:
                raise _bad(ErrorCode.BadDevice, f"device {dev.index} was lost: {dev.lost}")
            remaining = dev.seconds_until(frame)
            if remaining <= 0:
                return
            await trio.sleep(min(max(remaining, 0.0005), MAX_POLL_S))

    def _check_ahead(self, dev: Device, start: int, frames: int) -> None:
        if start + frames > MAX_FRAME:
            raise _bad(
                ErrorCode.BadValue, f"time {start} + {frames} frames passes the 64-bit device clock"
            )
        ahead = start - dev.time()
        limit = round(self.config.max_play_ahead_s * dev.rate)
        if ahead > limit:
            raise _bad(
                ErrorCode.BadValue,
                f"time {start} is {ahead / dev.rate:.1f} s ahead of the device; the "
                f"limit is {self.config.max_play_ahead_s:g} s",
            )

    # -- the ops -------------------------------------------------------------------------------

    async def _op_get_time(self, session: ClientSession, rid: int, args: dict) -> dict:
        dev = self._device(args["device"])
        now, latency = dev.time_and_latency()
        return {
            "device": dev.index,
            "time": now,
            "rate": dev.rate,
            "monotonic_ns": time.monotonic_ns(),
            "latency": latency,
        }

    async def _op_play(self, session: ClientSession, rid: int, args: dict) -> dict:
        dev = self._device(args["device"])
        if "context" in args:
            ctx = self._context_on(session, args["context"], dev)
        else:
            ctx = self._default_context(session, dev)
        encoding = codecs.parse_encoding(args.get("encoding", ctx.encoding))
        channels = args.get("channels", ctx.channels)
        if channels != dev.channels:
            raise _bad(
                ErrorCode.BadMatch, f"{channels}-channel data for a {dev.channels}-channel device"
            )
        samples = codecs.decode(args["data"], encoding, channels)
        start, frames = args["time"], samples.shape[0]
        self._check_ahead(dev, start, frames)
        gain_db = args.get("gain_db", ctx.gain_db)
        if gain_db:
            samples = samples * np.float32(10.0 ** (gain_db / 20.0))
        preempt = args.get("mode", ctx.mode) == "preempt"
        limit = max(1, round(self.config.max_queued_s * dev.rate))
        chunk = max(1, round(FLOW_CHUNK_S * dev.rate))
        dropped = offset = 0
        while offset < frames:
            # Held while the client's queued audio (all its contexts) leaves no room.
            piece = min(chunk, frames - offset)
            while (excess := self._queued(session) + piece - limit) > 0:
                await self._wait_for_time(dev, dev.time() + min(excess, chunk), session)
            try:
                res = dev.play(ctx.id, start + offset, samples[offset:], preempt=preempt)
            except RingFull as exc:
                raise _bad(ErrorCode.BadAlloc, str(exc)) from None
            dropped += res.dropped
            offset += res.dropped + res.written
            if offset >= frames:
                break
            # Held: wait until the window reaches the next piece (AudioFile's flow control).
            piece = min(chunk, frames - offset)
            await self._wait_for_time(dev, start + offset + piece - dev.window_frames, session)
        accepted = dev.time()
        continues = ctx.stream_end == start
        ctx.stream_end = start + frames
        if dropped:
            self.publish("late_data", dev, frames=dropped, time=start)
            if continues:
                self.publish("underrun", dev, frames=dropped, time=start)
        return {"accepted_time": accepted, "start": start, "frames": frames, "dropped": dropped}

    async def _op_record(self, session: ClientSession, rid: int, args: dict) -> dict:
        dev = self._device(args["device"])
        start, frames = args["time"], args["frames"]
        encoding = codecs.parse_encoding(args["encoding"])
        size = frames * dev.channels * encoding.sample_bytes
        if size > self.config.max_frame_size - REPLY_OVERHEAD:
            raise _bad(
                ErrorCode.BadLength,
                f"{frames} frames of {encoding.value} ({size} bytes) do not fit in one "
                f"frame of at most {self.config.max_frame_size} bytes; ask for fewer",
            )
        if frames > dev.history_frames:
            raise _bad(
                ErrorCode.BadValue,
                f"{frames} frames exceed the device's recorded "
                f"history of {dev.history_frames} frames",
            )
        self._check_ahead(dev, start, frames)
        source = args["source"]
        try:
            oldest = dev.oldest_recorded(source)
        except DeviceError as exc:
            raise _bad(ErrorCode.BadMatch, str(exc)) from None
        if start < oldest:
            raise _bad(
                ErrorCode.BadValue,
                f"time {start} is older than the recorded history, which starts at {oldest}",
            )
        if args["block"]:
            await self._wait_for_time(dev, start + frames, session)
            await self._wait_recorded(dev, source, start + frames, session)
        try:
            block = dev.record(start, frames, source)
        except ValueError as exc:
            raise _bad(ErrorCode.BadValue, str(exc)) from None
        except DeviceError as exc:
            raise _bad(ErrorCode.BadMatch, str(exc)) from None
        return {
            "time": start,
            "frames": int(block.shape[0]),
            "data": codecs.encode(block, encoding),
            "encoding": encoding.value,
        }

    async def _op_create_context(self, session: ClientSession, rid: int, args: dict) -> dict:
        dev = self._device(args["device"])
        if len(session.contexts) >= self.config.max_contexts:
            raise _bad(
                ErrorCode.BadAlloc,
                f"this connection already has {self.config.max_contexts} contexts (the limit)",
            )
        if args["channels"] != dev.channels:
            raise _bad(
                ErrorCode.BadMatch,
                f"a {args['channels']}-channel context for a {dev.channels}-channel device",
            )
        ctx = AudioContext(
            next(self._context_ids),
            dev,
            gain_db=args["gain_db"],
            mode=args["mode"],
            encoding=args["encoding"],
            channels=args["channels"],
        )
        session.contexts[ctx.id] = ctx
        return {"context": ctx.id}

    async def _op_set_context(self, session: ClientSession, rid: int, args: dict) -> dict:
        ctx = self._context(session, args["context"])
        if "channels" in args and args["channels"] != ctx.device.channels:
            raise _bad(
                ErrorCode.BadMatch,
                f"a {args['channels']}-channel context for a {ctx.device.channels}-channel device",
            )
        for key in ("gain_db", "mode", "encoding", "channels"):
            if key in args:
                setattr(ctx, key, args[key])
        return {}

    async def _op_free_context(self, session: ClientSession, rid: int, args: dict) -> dict:
        ctx = self._context(session, args["context"])
        del session.contexts[ctx.id]
        ctx.device.forget(ctx.id)  # its queued audio goes with it
        return {}

    async def _op_flush(self, session: ClientSession, rid: int, args: dict) -> dict:
        dev = self._device(args["device"])
        if "context" in args:
            targets = [self._context_on(session, args["context"], dev)]
        else:
            targets = [c for c in session.contexts.values() if c.device is dev]
            if dev.index in session.defaults:
                targets.append(session.defaults[dev.index])
        flushed = 0
        for ctx in targets:
            flushed += dev.flush(ctx.id, args["time"])
            ctx.stream_end = None  # a flushed stream is not expected to continue
        return {"flushed": flushed}

    async def _op_list_devices(self, session: ClientSession, rid: int, args: dict) -> dict:
        return {"devices": [dev.info() for dev in self.devices]}

    async def _op_query_device(self, session: ClientSession, rid: int, args: dict) -> dict:
        index = args["device"]
        if index >= len(self.devices):
            raise _bad(
                ErrorCode.BadDevice, f"no device {index}; this server has {len(self.devices)}"
            )
        return self.devices[index].info()

    async def _op_open_stream_device(self, session: ClientSession, rid: int, args: dict) -> dict:
        open_now = sum(1 for d in self.devices if isinstance(d, StreamDevice) and d.started)
        if open_now >= self.config.max_stream_devices:
            raise _bad(
                ErrorCode.BadAlloc,
                f"{open_now} stream devices are open (the limit is "
                f"{self.config.max_stream_devices})",
            )
        try:
            dev = StreamDevice(
                rate=args["rate"], channels=args["channels"], lead_s=args["lead_ms"] / 1000
            )
        except DeviceError as exc:
            raise _bad(ErrorCode.BadValue, str(exc)) from None
        # a closed stream device's slot is given to the next one (the list never shrinks)
        free = [
            i for i, d in enumerate(self.devices) if isinstance(d, StreamDevice) and not d.started
        ]
        if free:
            dev.index = free[0]
            self.devices[dev.index] = dev
        else:
            dev.index = len(self.devices)
            self.devices.append(dev)
        dev.name = f"stream{dev.index}"
        dev.start()
        session.streams.add(dev.index)
        if self._nursery is not None:
            self._nursery.start_soon(self._service_device, dev)
        log.info("stream device %d opened at %d Hz for %s", dev.index, dev.rate, session.peer)
        return {"device": dev.index, "rate": dev.rate, "lead_frames": dev.lead_frames}

    def _stream(self, session: ClientSession, index: int) -> StreamDevice:
        dev = self._device(index)
        if not isinstance(dev, StreamDevice):
            raise _bad(ErrorCode.BadDevice, f"device {index} is not a stream device")
        if index not in session.streams:
            raise _bad(ErrorCode.BadAccess, f"stream device {index} belongs to another client")
        return dev

    async def _op_stream_take(self, session: ClientSession, rid: int, args: dict) -> dict:
        dev = self._stream(session, args["device"])
        encoding = codecs.parse_encoding(args["encoding"])
        if "lead_ms" in args:
            try:
                dev.set_lead(args["lead_ms"] / 1000)
            except DeviceError as exc:
                raise _bad(ErrorCode.BadValue, str(exc)) from None
        most = min(args["max_frames"], dev.ring.capacity)
        start, block = dev.take(most)
        return {
            "time": start,
            "frames": int(block.shape[0]),
            "data": codecs.encode(block, encoding),
            "encoding": encoding.value,
        }

    async def _op_stream_report(self, session: ClientSession, rid: int, args: dict) -> dict:
        dev = self._stream(session, args["device"])
        try:
            jump = dev.report(args["heard"], args["underrun_frames"])
        except DeviceError as exc:
            raise _bad(ErrorCode.BadValue, str(exc)) from None
        return {"time": dev.time(), "jump": jump}

    async def _op_subscribe(self, session: ClientSession, rid: int, args: dict) -> dict:
        session.subscriptions.update(args["events"])
        return {}

    async def _op_unsubscribe(self, session: ClientSession, rid: int, args: dict) -> dict:
        session.subscriptions.difference_update(args["events"])
        return {}


async def serve(
    config: ServerConfig | None = None, *, task_status: Any = trio.TASK_STATUS_IGNORED
) -> None:
    """Run an audio server until cancelled.

    With ``await nursery.start(serve, config)`` the caller gets the running
    :class:`AudioServer` (its ``port``, ``devices``, ``stats``) once it listens.
    """
    server = AudioServer(config or ServerConfig())
    await server.run(task_status=task_status)


def open_default_device(
    rate: int = PAPER_SAMPLE_RATE_HZ,
    channels: int = 1,
) -> tuple[Device, str]:
    """A started sound-card device when a DAC opens, else a started loopback; and why."""
    try:
        dev = make_device("sounddevice", rate=rate, channels=channels)
        dev.start()
        return dev, f"using the sound card: {dev.name}"
    except DeviceError as exc:
        dev = make_device("loopback", rate=rate, channels=channels)
        dev.start()
        return dev, f"no sound card ({exc}); using the loopback device"


__all__ = ["AudioServer", "ServerConfig", "open_default_device", "serve"]
