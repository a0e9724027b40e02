"""The face client (``decface face``): the paper's real-time synchronization loop (§3.2, §3.4).

It connects to the audio server and to ttsd, subscribes to ttsd's utterances, and per frame:
reads the device clock, picks the display slot the frame can be ready for, computes the face for
that slot's device time q₁ — the mouth from the sounding utterance's trajectory at t = q₁ − T0
(§3.2), blinks, breathing and expression on the same time base (§3.4) — renders it, waits until
the device clock reaches q₁ and presents it.  All timing comes from the device clock: frames are
never counted and sleeps are only waits that end in a fresh clock reading, so a slow frame skips
slots instead of accumulating and the face cannot drift.  The sync core is :mod:`facesynth.sync`;
the face at a device time is :mod:`facesynth.painter`, the ttsd link :mod:`facesynth.tts_link`.

``present(frame_rgb)`` is how a display plugs in (Tk, or none for ``--headless``); it may be a
plain function or a coroutine function.  A display whose showing has a costly preparation
(converting the RGB array to a Tk PhotoImage) gives ``present`` a ``prepare(frame_rgb)``
attribute: it is called as soon as the frame is rendered, and ``present`` then gets what it
returned at the slot's device time, so only the swap itself counts against the sync.
"""

from __future__ import annotations

import gc
import inspect
import logging
import math
import sys
import time
from collections.abc import AsyncIterator, Awaitable, Callable
from contextlib import asynccontextmanager
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import trio

from audioserver.client import AudioClient
from audioserver.client_base import AudioConnectionError, AudioServerError, TimeReading
from facesynth.face_config import CONNECT_WAIT_S, FaceConfig
from facesynth.framelog import FrameLog, FrameRecord
from facesynth.painter import FacePainter
from facesynth.sync import FramePacer, Timeline
from facesynth.tts_link import TtsLink, speak_stdin
from protocol.errors import ErrorCode
from service.errors import ConnectionLost
from service.groups import collapse_single
from service.reconnect import LinkChange, LinkState, stay_connected
from service.retry import connect_with_retry
from ttsd.client import TtsClient

log = logging.getLogger("face")

Present = Callable[[np.ndarray], Awaitable[None] | None]

#: Poll the device clock for the last this-many seconds before a frame is due (remote server).
FINAL_POLL_S: float = 0.005
#: Spin on the monotonic clock for the last this-many seconds (server on this host).
FINAL_SPIN_S: float = 0.002
#: A reading stamped less than this before now on our monotonic clock came from this host.
SAME_HOST_NS: int = 50_000_000
#: Wake this much earlier than the render budget asks, for the sleep's own lateness.
WAKE_SLACK_S: float = 0.003
#: A frame presented later than this after its slot's device time counts as late.
LATE_S: float = 0.005


@dataclass
class FaceStats:
    """What one run of the loop did."""

    frames: int = 0
    skipped: int = 0
    #: frames presented more than LATE_S after their slot's device time
    late: int = 0
    utterances: set = field(default_factory=set)
    sync_errors: list[int] = field(default_factory=list)
    rate: int = 0

    def sync_error_ms(self, q: float) -> float:
        """Quantile ``q`` (0..1) of presented − used, in milliseconds."""
        if not self.sync_errors:
            return math.nan
        return 1000.0 * float(np.quantile(np.asarray(self.sync_errors), q)) / self.rate


async def _call_present(present: Present | None, frame: np.ndarray) -> None:
    if present is None:
        return
    out = present(frame)
    if inspect.isawaitable(out):
        await out


async def connect_audio(config: FaceConfig) -> AudioClient:
    """The audio server connection, waiting up to CONNECT_WAIT_S for the server to listen."""
    return await connect_with_retry(
        lambda: AudioClient.connect(
            *config.server, client_name="decface-face", token=config.token, tls=config.tls
        ),
        CONNECT_WAIT_S,
        cap=1.0,
    )


async def _reach_audio(config: FaceConfig, rate: int) -> tuple[AudioClient, TimeReading]:
    """One attempt at the audio server: the connection and its first reading.  A reading
    refused (the device reopening) fails the attempt as a lost connection would; a server back
    at another sample rate cannot be followed by this face's painter: that is an error the user
    must see (``BadMatch``)."""
    audio = await AudioClient.connect(
        *config.server, client_name="decface-face", token=config.token, tls=config.tls
    )
    try:
        reading = await audio.get_time(device=config.device)
    except AudioServerError as exc:
        await audio.aclose()
        if isinstance(exc, AudioConnectionError):
            raise
        raise ConnectionLost(None, str(exc)) from exc
    if reading.rate != rate:
        await audio.aclose()
        raise AudioServerError(
            ErrorCode.BadMatch,
            f"the audio server came back at {reading.rate} Hz; this face runs at {rate} Hz",
        )
    return audio, reading


@asynccontextmanager
async def audio_link(
    config: FaceConfig, rate: int, made: tuple[AudioClient, TimeReading] | None = None
) -> AsyncIterator[tuple[AudioClient, TimeReading]]:
    """A connection to the audio server at ``rate`` Hz and its first reading (``made``: one
    already made), closed on leaving: what :func:`service.reconnect.stay_connected` connects
    for the face and the web gateway."""
    audio, reading = made if made is not None else await _reach_audio(config, rate)
    try:
        yield audio, reading
    finally:
        with trio.CancelScope(shield=True):
            await audio.aclose()


def audio_changes(config: FaceConfig, say: Callable[[str], None]) -> Callable[[LinkChange], None]:
    """The status lines of the face's audio server link (for ``stay_connected``): a loss, a
    refusal (access: said at every attempt, tried again), a reconnection."""
    where = f"{config.server[0]}:{config.server[1]}"

    def changed(change: LinkChange) -> None:
        exc = change.error
        if change.state is LinkState.LOST:
            say(f"lost the audio server at {where} ({exc}); reconnecting")
        elif change.state is LinkState.RECONNECTED:
            say(f"reconnected to the audio server at {where}; its clock starts afresh")
        elif change.state is LinkState.FAILED and getattr(exc, "code", None) is not None:
            say(f"the audio server refused the face: {exc}")

    return changed


async def _wait_until(audio: AudioClient, device: int, due: int, rate: int) -> tuple[int, int]:
    """Wait until the device clock reaches ``due``; returns the first reading and the device
    time at which the wait ended.

    Every wait starts from a fresh device reading.  When the audio server runs on this machine
    (its reading's ``monotonic_ns`` is this host's monotonic clock: the reading was taken less
    than a round trip ago by it), the device time is extrapolated from that reading on the
    monotonic clock it was stamped with — exact to microseconds over a frame's few milliseconds,
    and immune to how late the reply itself arrived — and the process sleeps, then spins the
    last FINAL_SPIN_S, to the very instant.  Otherwise the device clock is polled."""
    first = await audio.get_time(device=device)
    local = time.monotonic_ns()
    if first.time >= due:
        return first.time, first.time
    if 0 <= local - first.monotonic_ns < SAME_HOST_NS:
        target = first.monotonic_ns + (due - first.time) * 1_000_000_000 // rate
        ahead = (target - time.monotonic_ns()) / 1e9
        if ahead > FINAL_SPIN_S:
            await trio.sleep(ahead - FINAL_SPIN_S)
        while time.monotonic_ns() < target:
            pass
        end = first.time + (time.monotonic_ns() - first.monotonic_ns) * rate // 1_000_000_000
        return first.time, end
    now = first.time
    while True:
        ahead = (due - now) / rate
        if ahead <= 0:
            return first.time, now
        if ahead > FINAL_POLL_S:
            await trio.sleep(ahead - FINAL_POLL_S)
        else:
            await trio.sleep(0)
        now = (await audio.get_time(device=device)).time


class FaceLoop:
    """One face client's frame loop over connected audio and ttsd clients (see module doc)."""

    def __init__(
        self,
        config: FaceConfig,
        audio: AudioClient,
        painter: FacePainter,
        rate: int,
        present: Present | None,
        flog: FrameLog | None,
    ) -> None:
        self.config = config
        self.audio = audio
        self.painter = painter
        self.rate = rate
        self.present = present
        self.flog = flog
        self.timeline = Timeline()
        self.pacer = FramePacer(rate, config.fps)
        self.stats = FaceStats(rate=rate)
        #: the ttsd connection (speak, stop); set by :func:`run_face`
        self.link: TtsLink | None = None
        self.late = round(LATE_S * rate)
        #: the last clock reading (device time, rate, monotonic ns, latency)
        self.reading: TimeReading | None = None

    async def now(self) -> int:
        """The device time (frames); the reading is kept in :attr:`reading`."""
        reading = await self.audio.get_time(device=self.config.device)
        self.reading = reading
        return reading.time

    def sound_end(self) -> int | None:
        """Where the sound already handed to the DAC ends, at the last reading (None before
        one): the frame heard then plus the output latency."""
        r = self.reading
        return None if r is None else r.time + r.latency

    def forget(self) -> None:
        """The audio server is lost: the utterances known belong to its clock, so they go — at
        the loss, not at the reconnection, since ttsd may reconnect first and announce speech
        on the new clock before the face is back."""
        self.timeline.clear()

    def rebase(self, audio: AudioClient, reading: TimeReading) -> None:
        """Follow a new audio server connection whose clock starts afresh (a restarted
        server); what was known of the old clock went at the loss (:meth:`forget`)."""
        self.audio = audio
        self.reading = reading
        self.pacer = FramePacer(self.rate, self.config.fps)
        self.painter.origin = reading.time

    async def frame(self) -> int:
        """Show one frame; returns the last clock reading.

        Read the clock → pick the slot the frame can make → wait until the slot is near → compute
        the face for the slot's device time and render it → wait until the clock reaches it →
        present → read the clock again (the frame log's ``t_presented``)."""
        rate, pacer = self.rate, self.pacer
        now = await self.now()
        plan = pacer.plan(now)
        # start rendering only when the slot is near, so the newest utterance events are used
        lead = plan.due - pacer.budget() - now - round(WAKE_SLACK_S * rate)
        if lead > 0:
            await trio.sleep(lead / rate)
            now = await self.now()
            if now + pacer.budget() - pacer.margin > plan.due:  # overslept
                plan = pacer.plan(now)
        t_read = now
        c0 = time.perf_counter()
        state = self.painter.state_at(self.timeline, plan.due)
        frame, aperture = self.painter.render(state)
        prepare = getattr(self.present, "prepare", None)
        shown: Any = frame if prepare is None else prepare(frame)  # e.g. Tk: RGB → PhotoImage
        render_s = time.perf_counter() - c0
        ready, now = await _wait_until(self.audio, self.config.device, plan.due, rate)
        pacer.observe(ready - t_read)  # clock reading to frame ready, in device frames
        pacer.commit(plan)
        # a frame that overran its slot is still shown at once: it is the freshest face there
        # is (keeping the previous one up would be staler); the next frame skips ahead
        await _call_present(self.present, shown)
        presented_ns = time.monotonic_ns()
        presented = await self.now()
        stats = self.stats
        skipped = plan.skipped
        stats.frames += 1
        stats.skipped += skipped
        if presented - plan.due > self.late:
            stats.late += 1
        stats.sync_errors.append(presented - plan.due)
        tr = state.track
        if tr is not None:
            stats.utterances.add(tr.id)
        if self.flog is not None:
            self.flog.write(
                FrameRecord(
                    frame=stats.frames - 1,
                    slot=plan.slot,
                    skipped=skipped,
                    device=self.config.device,
                    rate=rate,
                    t_read=t_read,
                    t_used=plan.due,
                    t_presented=presented,
                    t_ready=ready,
                    t_wait_end=now,
                    utterance=None if tr is None else tr.id,
                    t0=None if tr is None else tr.t0,
                    local=state.local,
                    phoneme=state.phoneme,
                    aperture=aperture,
                    blink=state.blink,
                    render_ms=1000.0 * render_s,
                    presented_ns=presented_ns,
                )
            )
        self.timeline.prune(presented, keep=rate)
        return presented


#: Audio server events the face reports (it keeps drawing through them).
WATCHED_AUDIO_EVENTS: tuple[str, ...] = ("device_lost", "device_restored", "clock_discontinuity")

#: Seconds between two clock readings while the audio device is lost.
DEVICE_RETRY_S: float = 0.25


def describe_audio_event(name: str, body: dict[str, Any], rate: int) -> str | None:
    """The status line for an audio server event about the face's device (None: nothing to
    say).  The face keeps running through all of them: it draws what the device clock says."""
    if name == "device_lost":
        reason = body.get("reason") or "no reason given"
        return f"the audio device was lost ({reason}); the face keeps running"
    if name == "device_restored":
        return "the audio device works again"
    if name == "clock_discontinuity":
        jump = body.get("jump")
        if not isinstance(jump, int) or rate <= 0:
            return "the sound jumped against the device clock; the face follows the clock"
        way = "ahead" if jump > 0 else "back"
        return (
            f"the sound jumped {abs(jump) * 1000 / rate:.0f} ms {way} (an underrun, a stall "
            "or a latency change); the face follows the clock"
        )
    return None


async def _watch_audio(
    audio: AudioClient, device: int, rate: int, notify: Callable[[str], None]
) -> None:
    """Report the device's ``device_lost`` and ``clock_discontinuity`` events via ``notify``;
    ends quietly when the connection does (the frame loop reports that)."""
    try:
        await audio.subscribe(WATCHED_AUDIO_EVENTS)
        async for event in audio.events():
            if event.body.get("device", device) != device:
                continue
            line = describe_audio_event(event.name, event.body, rate)
            if line is not None:
                notify(line)
    except Exception as exc:  # noqa: BLE001 - a lost connection ends the frame loop too
        log.debug("audio event watch ended: %s", exc)


async def _show_frames(
    loop: FaceLoop,
    say: Callable[[str], None],
    done: Callable[[int], bool],
    shown: Callable[[], None],
) -> None:
    """Show frames until ``done(device time)``; ``shown()`` after each.  A lost device (the
    server reopening it, ``BadDevice``) keeps the last face up, is said once and asked again;
    a lost connection is raised (AudioConnectionError: the caller follows the server back)."""
    unavailable: str | None = None
    while True:
        try:
            now = await loop.frame()
        except AudioConnectionError:
            raise
        except AudioServerError as exc:
            if exc.code != ErrorCode.BadDevice:
                raise
            if unavailable is None:
                unavailable = exc.message
                say(f"the audio device is unavailable ({exc.message}); waiting for it")
            await trio.sleep(DEVICE_RETRY_S)
            continue
        if unavailable is not None:
            unavailable = None
            say("the audio device is back; the face follows its clock again")
        shown()
        if done(now):
            return


def _print_status(line: str) -> None:
    print(f"decface face: {line}", file=sys.stderr, flush=True)


async def run_face(
    config: FaceConfig,
    present: Present | None = None,
    *,
    painter_factory: Callable[..., FacePainter] | None = None,
    notify: Callable[[str], None] | None = None,
    on_tts_connect: Callable[[TtsClient], Awaitable[None]] | None = None,
    task_status: Any = trio.TASK_STATUS_IGNORED,
) -> FaceStats:
    """Run the face until cancelled, ``duration_s`` has passed, or piped text is all spoken.

    ``task_status.started(loop)`` is called once subscribed to ttsd and the first frame is
    shown; the :class:`FaceLoop` it passes is the handle a display's controls use:
    ``loop.link.speak(text)`` / ``loop.link.stop()``, ``loop.painter.set_mode(...)``,
    ``set_trajectory``, ``set_contractions``, ``set_expression``; ``loop.stats``.
    ``painter_factory`` (default :class:`FacePainter`) builds the painter from FacePainter's
    keyword arguments; the Tk window passes a subclass that follows its controls per frame.
    ``notify`` gets a status line for each audio device event the face reports (default: printed
    to standard error); ``on_tts_connect(client)`` runs on each connection of the face's ttsd
    link (the Tk window lists the voices through it)."""
    flog = FrameLog(config.frame_log) if config.frame_log else None
    say = notify or _print_status
    audio = await connect_audio(config)
    try:
        first = await audio.get_time(device=config.device)
        rate = int(first.rate)
        painter = (painter_factory or FacePainter)(
            sample_rate=rate,
            origin=first.time,
            size=config.size,
            mode=config.mode,
            trajectory=config.trajectory,
            expression=config.expression,
            blink_seed=config.blink_seed,
            face=config.face,
        )
        loop = FaceLoop(config, audio, painter, rate, present, flog)
        loop.reading = first
        for _ in range(2):  # the first renders build caches: keep them out of the budget
            painter.render(painter.state_at(loop.timeline, first.time))
        gc.collect()
        gc.freeze()  # the long-lived model and caches: no collector pass walks them again
        stdin_done = trio.Event()
        end_at = None if config.duration_s is None else first.time + round(config.duration_s * rate)
        with collapse_single():
            async with trio.open_nursery() as nursery:
                link = loop.link = TtsLink(
                    config,
                    loop.timeline,
                    sound_end=loop.sound_end,
                    notify=say,
                    on_connect=on_tts_connect,
                )
                await nursery.start(link.run)
                if config.speak_stdin:
                    nursery.start_soon(speak_stdin, link, stdin_done)
                started = False

                def shown() -> None:
                    nonlocal started
                    if not started:
                        started = True
                        task_status.started(loop)

                def done(now: int) -> bool:
                    if end_at is not None:
                        return now >= end_at
                    return (
                        config.speak_stdin
                        and stdin_done.is_set()
                        and not config.stay
                        and all(tr.end + rate // 2 < now for tr in loop.timeline.tracks())
                    )

                async def frames(conn: tuple[AudioClient, TimeReading]) -> None:
                    """The frame loop over one audio server connection (a new one: its clock
                    starts afresh, the loop follows it)."""
                    nonlocal end_at
                    audio, reading = conn
                    if audio is not loop.audio:
                        assert loop.reading is not None
                        if end_at is not None:
                            end_at = reading.time + max(0, end_at - loop.reading.time)
                        loop.rebase(audio, reading)
                    with collapse_single():
                        async with trio.open_nursery() as watch:
                            watch.start_soon(_watch_audio, audio, config.device, rate, say)
                            await _show_frames(loop, say, done, shown)
                            watch.cancel_scope.cancel()
                    nursery.cancel_scope.cancel()  # the face is done: not a lost link
                    await trio.sleep_forever()

                said_change = audio_changes(config, say)

                def changed(change: LinkChange) -> None:
                    if change.state is LinkState.LOST:
                        loop.forget()
                    said_change(change)

                # the audio server went away: the last face stays up, the loop follows it back
                await stay_connected(
                    lambda: audio_link(config, rate),
                    frames,
                    on_change=changed,
                    first=audio_link(config, rate, (audio, first)),
                )
    finally:
        with trio.CancelScope(shield=True):
            await audio.aclose()
        if flog is not None:
            flog.close()
    return loop.stats
