"""The face's link to ttsd: subscribed to its utterances (they feed the
:class:`~facesynth.sync.Timeline`), speaking and stopping, reconnected by itself; and the
piped standard input spoken line by line (``decface face`` reading text)."""

from __future__ import annotations

import logging
import sys
from collections.abc import AsyncIterator, Awaitable, Callable, Mapping
from contextlib import asynccontextmanager
from typing import Any

import trio

from facesynth.face_config import CONNECT_WAIT_S, FaceConfig
from facesynth.sync import BadEvent, Timeline
from service.reconnect import LinkChange, LinkState, stay_connected
from ttsd.client import TtsClient, TtsError

log = logging.getLogger("face")


class TtsLink:
    """The face's connection to ttsd: subscribed, feeding the timeline, reconnected (with the
    subscription renewed) whenever it is lost, so a restarted ttsd is followed again."""

    def __init__(
        self,
        config: FaceConfig,
        timeline: Timeline,
        sound_end: Callable[[], int | None] | None = None,
        notify: Callable[[str], None] | None = None,
        timeline_for: Callable[[int], Timeline | None] | None = None,
        on_connect: Callable[[TtsClient], Awaitable[None]] | None = None,
    ) -> None:
        """``sound_end()``: the device frame where sound already handed to the DAC ends (the
        last clock reading plus the output latency), or None; when the link to ttsd drops, the
        utterances shown are cut there, since the audio server drops a departed client's
        queued audio.  ``notify`` gets the link's status lines.  ``timeline_for(device)``: the
        timeline of an utterance on another device (the web gateway's browser-mode pages, each
        its own device), or None to ignore it; the utterance's later events go there too.
        ``on_connect(client)``: run on every (re)connection, once subscribed (the Tk window
        lists the voices again)."""
        self.config = config
        self.timeline = timeline
        self.sound_end = sound_end
        self.notify = notify
        self.client: TtsClient | None = None
        self.ready = trio.Event()
        self.timeline_for = timeline_for
        #: utterances on other devices: their timelines, by utterance id
        self._elsewhere: dict[Any, Timeline] = {}
        self.on_connect = [on_connect] if on_connect is not None else []
        #: the present outage was logged at warning level already
        self._outage_told = False

    def _lost(self, why: str) -> None:
        """The link dropped: stop the mouth where the sound stops, and say so."""
        end = self.sound_end() if self.sound_end is not None else None
        if end is not None:
            cut = self.timeline.cut(end)
            if cut:
                log.info(
                    "ttsd link lost: utterance(s) %s cut at %d",
                    ", ".join(str(tr.id) for tr in cut),
                    end,
                )
        if self.notify is not None:
            self.notify(
                f"lost ttsd at {self.config.ttsd[0]}:{self.config.ttsd[1]} ({why}); reconnecting"
            )

    async def run(self, *, task_status: Any = trio.TASK_STATUS_IGNORED) -> None:
        """Stay connected (:func:`service.reconnect.stay_connected`) until cancelled:
        ``task_status.started()`` once first subscribed; the first connection waits up to
        CONNECT_WAIT_S for ttsd to listen (a refusal, or ttsd still unreachable then, is
        raised: the user sees it at start), later ones are tried for as long as it takes."""
        await stay_connected(
            self._connect,
            self._follow,
            on_change=self._changed,
            retry_on=(TtsError,),
            first_wait_s=CONNECT_WAIT_S,
            task_status=task_status,
        )

    @asynccontextmanager
    async def _connect(self) -> AsyncIterator[TtsClient]:
        async with TtsClient.connect(
            *self.config.ttsd,
            client_name="decface-face",
            token=self.config.token,
            tls=self.config.tls,
        ) as tts:
            await tts.subscribe()
            yield tts

    def _changed(self, change: LinkChange) -> None:
        """The link's status lines and log: a loss is told (and the mouth cut), the failed
        attempts after it once per outage, a reconnection."""
        host, port = self.config.ttsd
        if change.state is LinkState.RECONNECTED and self.notify is not None:
            self.notify(f"reconnected to ttsd at {host}:{port}")
        elif change.state is LinkState.LOST:
            self.client = None
            self.ready = trio.Event()
            if change.error is not None:
                log.warning("ttsd at %s:%d: %s; reconnecting", host, port, change.error)
            self._outage_told = True
            self._lost(str(change.error) if change.error else "it closed the connection")
        elif change.state is LinkState.FAILED:
            (log.debug if self._outage_told else log.warning)(
                "ttsd at %s:%d: %s; reconnecting", host, port, change.error
            )
            self._outage_told = True
        else:
            self._outage_told = False

    async def _follow(self, tts: TtsClient) -> None:
        """One connection's life: the hooks, then ttsd's events into the timelines until the
        connection ends."""
        self.client = tts
        self.ready.set()
        for hook in self.on_connect:
            await hook(tts)
        seen: set[Any] = set()  # the other devices already warned of
        async for name, body in tts.events():
            if (
                name == "utterance"
                and isinstance(body, dict)
                and body.get("device", self.config.device) != self.config.device
                and self._route(body)
            ):
                continue
            other = self._elsewhere.get(body.get("id")) if isinstance(body, dict) else None
            if other is not None:
                try:
                    other.on_event(name, body)
                except BadEvent as exc:
                    log.warning("ignoring a malformed %s event: %s", name, exc)
                if name == "utterance_end":
                    self._elsewhere.pop(body.get("id"), None)
                continue
            if (
                name == "utterance"
                and isinstance(body, dict)
                and body.get("device", self.config.device) != self.config.device
            ):
                # ttsd speaks on several devices (a browser page is one):
                # another device's speech is not this face's, and routine
                (log.info if body.get("device") not in seen else log.debug)(
                    "utterance %s plays on device %s, not on %s (whose "
                    "clock this face follows): ignored",
                    body.get("id"),
                    body.get("device"),
                    self.config.device,
                )
                seen.add(body.get("device"))
                continue
            try:
                self.timeline.on_event(name, body)
            except BadEvent as exc:
                log.warning("ignoring a malformed %s event from ttsd: %s", name, exc)

    async def connected(self) -> TtsClient:
        """The live ttsd client, waiting for the link to (re)connect if it is down."""
        while (client := self.client) is None:  # a lost link makes a fresh, unset ready
            await self.ready.wait()
        return client

    def _route(self, body: dict[str, Any]) -> bool:
        """An utterance on another device: into the timeline ``timeline_for`` names (True when
        it named one; its later events follow it there)."""
        device = body.get("device")
        timeline = self.timeline_for(device) if self.timeline_for and type(device) is int else None
        if timeline is None:
            return False
        try:
            timeline.on_event("utterance", body)
        except BadEvent as exc:
            log.warning("ignoring a malformed utterance event from ttsd: %s", exc)
            return True
        self._elsewhere[body.get("id")] = timeline
        return True

    async def speak(self, line: str) -> None:
        """Speak one line through ttsd (waiting for the connection, and saying so); tell what
        was spoken, as ``decface say`` does, or why nothing was (a refusal, no words)."""
        config = self.config
        if self.client is None:
            print(
                f"decface face: ttsd at {config.ttsd[0]}:{config.ttsd[1]} is not connected; "
                f"{line[:40]!r} is spoken once it is",
                file=sys.stderr,
                flush=True,
            )
        client = await self.connected()
        try:
            res = await client.speak(
                line,
                voice=config.voice,
                rate_wpm=config.rate_wpm,
                comma_ms=config.comma_ms,
                period_ms=config.period_ms,
                device=config.device,  # where this face's clock is: it shows what it says
            )
        except TtsError as exc:
            print(f"decface face: ttsd refused {line[:40]!r}: {exc}", file=sys.stderr, flush=True)
            return
        if not res.frames and not res.stopped:
            print(f"decface face: {res.spoken()}", file=sys.stderr, flush=True)
            return
        print(res.spoken(), flush=True)
        for w in res.warnings:
            print(f"warning: {w}", file=sys.stderr, flush=True)

    async def stop(self) -> Mapping[str, Any]:
        """Cut the speech now sounding on this face's device (``stop``; other devices' speech
        plays on); {} when ttsd is not connected."""
        if self.client is None:
            return {}
        return await self.client.stop(device=self.config.device)


def _read_stdin_line() -> bytes:
    return sys.stdin.buffer.readline()


async def speak_stdin(link: TtsLink, done: trio.Event) -> None:
    """Speak each line of standard input through ttsd, in order; ``done`` at end of input.

    Lines are read in a worker thread (a terminal's descriptor must stay blocking for the
    shell that shares it), as bytes: a line that is not UTF-8 is reported and skipped."""
    number = 0
    try:
        while True:
            raw = await trio.to_thread.run_sync(_read_stdin_line, abandon_on_cancel=True)
            if not raw:
                break
            number += 1
            try:
                line = raw.decode("utf-8").strip()
            except UnicodeDecodeError as exc:
                print(
                    f"decface face: line {number} of standard input is not UTF-8 text (byte "
                    f"{raw[exc.start]:#04x} at column {exc.start + 1}); skipped",
                    file=sys.stderr,
                    flush=True,
                )
                continue
            if line:
                await link.speak(line)
    finally:
        done.set()
