"""``decface web``: the face in a web browser, served with a WebSocket link to the daemons.

A thin trio layer (hypercorn's trio worker serving a Starlette app: no hand-written HTTP) over
the pure parts: the page's messages (:mod:`facesynth.web.messages`) and the face computed here
per device-time slot (:mod:`facesynth.web.poses`, on :class:`~facesynth.painter.FacePainter`).

The page is a remote face of the audio server's device (``/?audio=server``), as ``decface face``
on another machine is: it estimates the offset between its clock and the device clock by round
trips through this gateway (``ping`` → the device time read from the audio server → ``pong``;
the fastest round trip of the last ones kept) and draws each frame for the device time at which
it will be on screen (paper §3.2: the device clock is the one time base).  The gateway follows
ttsd's utterances (:class:`~facesynth.tts_link.TtsLink`) and sends every page the face's node
positions for each slot from now to ``HORIZON_S`` ahead, again whenever an utterance arrives,
grows or is cut.

A page in ``/?audio=browser`` mode is a sound device of its own
(:mod:`facesynth.web.browser_sound`): the gateway opens a stream device for it on the audio
server, passes the page's reports of the frame at its output on, sends it the samples then due
and that device's poses, and speaks the page's text on it.

Access, as the daemons have it (:class:`service.access.AccessPolicy`): loopback pages are
admitted; pages from other hosts must come from an ``--allow`` network and, with a token, prove
it by the challenge–response of :mod:`protocol.auth` (the token never travels); the WebSocket's
``Origin`` must be this gateway's own (or one given with ``--origin``); TLS with
``--tls-cert/--tls-key``.
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import trio
from hypercorn.config import Config as HypercornConfig
from hypercorn.trio import serve as hypercorn_serve
from starlette.applications import Starlette
from starlette.requests import Request
from starlette.responses import FileResponse, HTMLResponse, PlainTextResponse, Response
from starlette.routing import Mount, Route, WebSocketRoute
from starlette.staticfiles import StaticFiles
from starlette.websockets import WebSocket, WebSocketDisconnect

from audioserver.client import AudioClient
from audioserver.client_base import AudioConnectionError, AudioServerError, TimeReading
from facesynth.client import audio_changes, audio_link, connect_audio
from facesynth.face_config import FaceConfig
from facesynth.painter import FacePainter
from facesynth.sync import Timeline
from facesynth.tts_link import TtsLink
from facesynth.web.browser_sound import BROWSER_RATE, BrowserSound, connect_page_audio
from facesynth.web.messages import (
    MAX_IN_FLIGHT,
    MAX_MESSAGE_BYTES,
    WEB_DEFAULT_PORT,
    WEB_PROTOCOL,
    LinkRefused,
    parse_message,
    reply,
)
from facesynth.web.poses import HEADER, PoseStream, mesh_description
from protocol.auth import new_nonce, proof_valid
from service.access import AccessPolicy
from service.errors import ConnectionLost
from service.reconnect import LinkChange, LinkState, stay_connected
from service.tls import ClientTls
from ttsd.client import TtsError

log = logging.getLogger("face.web")

#: Where the page's files are.
STATIC_DIR = Path(__file__).resolve().parent / "static"
#: Seconds between two pose batches (each covers the slots from now to the horizon).
TICK_S: float = 0.03
#: Replies a page's outbox holds; a page that falls this far behind is closed ("too slow"),
#: so a slow page cannot stall the others (its poses are not queued: a newer one replaces).
OUTBOX: int = 512
#: Seconds a page has to answer the token challenge.
AUTH_TIMEOUT_S: float = 10.0
#: Most pages connected at once.
MAX_PAGES: int = 256
#: Seconds an idle HTTP connection is kept open (as nginx's default) for the page's next request.
KEEP_ALIVE_S: float = 75.0
#: Binary messages (sound, poses of a browser-mode page) a page's outbox holds before the page
#: is closed as too slow.
BINARY_OUTBOX: int = 64


@dataclass
class WebConfig:
    """How ``decface web`` runs (its flags)."""

    listen: tuple[str, int] = ("127.0.0.1", WEB_DEFAULT_PORT)
    server: tuple[str, int] = ("127.0.0.1", 1411)
    ttsd: tuple[str, int] = ("127.0.0.1", 1412)
    #: the token: proven by non-loopback pages, and to the daemons
    token: str | None = None
    #: TLS to the daemons (None: plain TCP)
    tls: ClientTls | None = None
    device: int = 0
    allow: tuple[str, ...] = ()
    tls_cert: str | None = None
    tls_key: str | None = None
    #: Origins other than the gateway's own whose pages may open the link
    origins: tuple[str, ...] = ()
    face: Path | None = None
    trajectory: str = "cosine"
    expression: str | None = None

    def face_config(self) -> FaceConfig:
        return FaceConfig(
            server=self.server,
            ttsd=self.ttsd,
            token=self.token,
            tls=self.tls,
            device=self.device,
            trajectory=self.trajectory,
            expression=self.expression,
            face=self.face,
        )


#: Clock readings :class:`ReadClock` keeps (a tick's each: about a quarter of a second).
CLOCK_READINGS: int = 8


class ReadClock:
    """The device clock as the gateway read it: of the last :data:`CLOCK_READINGS` readings
    (each stamped with the middle of its round trip on this host's monotonic clock), the one
    with the fastest round trip, extrapolated at the device's rate.  A page's ping is answered
    from it at once (paper §3.2: the device time now), not from a reading of its own that waits
    its turn on the one audio server connection behind the other pages' — a wait that fell
    unevenly on the ping's two halves and so into the page's clock offset."""

    def __init__(self) -> None:
        self.readings: list[tuple[int, int, int, int]] = []  # (rtt ns, mid ns, time, rate)

    def clear(self) -> None:
        """Forget the readings (a new device clock)."""
        self.readings = []

    def add(self, sent_ns: int, received_ns: int, device_time: int, rate: int) -> None:
        """A reading of ``device_time`` (frames at ``rate`` Hz) asked at ``sent_ns`` and
        answered at ``received_ns``."""
        mid = (sent_ns + received_ns) // 2
        self.readings.append((received_ns - sent_ns, mid, device_time, rate))
        del self.readings[:-CLOCK_READINGS]

    def at(self, local_ns: int) -> int | None:
        """The device time (frames) at this host's monotonic ``local_ns``; None: no reading."""
        if not self.readings:
            return None
        _, mid, device_time, rate = min(self.readings)
        return device_time + round((local_ns - mid) * rate / 1e9)


@dataclass(eq=False)
class Page:
    """One connected page: its outbox of replies, the poses not yet sent (one per slot: a newer
    pose of a slot replaces the older), and what it has in flight."""

    peer: str
    send: trio.MemorySendChannel[str]
    receive: trio.MemoryReceiveChannel[str]
    in_flight: int = 0
    closed: str | None = None
    scope: trio.CancelScope = field(default_factory=trio.CancelScope)
    poses: dict[int, bytes] = field(default_factory=dict)
    wake: trio.Event = field(default_factory=trio.Event)
    #: browser mode: the page's own sound device, and its binary messages not yet sent
    sound: BrowserSound | None = None
    binary: list[bytes] = field(default_factory=list)

    def post_binary(self, message: bytes) -> None:
        """Queue a binary message (sound, or a browser-mode page's poses); a page that does
        not take them is closed, not waited for."""
        if self.closed is not None:
            return
        if len(self.binary) >= BINARY_OUTBOX:
            self.closed = "the page fell behind (too slow to take its sound)"
            self.scope.cancel()
            return
        self.binary.append(message)
        self.wake.set()

    def post(self, message: str) -> None:
        """Queue a reply; a page too far behind is closed, not waited for."""
        if self.closed is not None:
            return
        try:
            self.send.send_nowait(message)
        except trio.WouldBlock:
            self.closed = "the page fell behind (too slow to take its replies)"
            self.scope.cancel()
        except (trio.BrokenResourceError, trio.ClosedResourceError):
            self.closed = "closed"
        self.wake.set()

    def post_poses(self, poses: list[tuple[int, bytes]], oldest: int) -> None:
        """Queue poses (device time, packed); those of slots before ``oldest`` are dropped, so
        a page that cannot keep up holds at most the horizon's worth, never a backlog."""
        if not poses:
            return
        for t, packed in poses:
            self.poses[t] = packed
        if next(iter(self.poses)) < oldest:
            self.poses = {t: p for t, p in self.poses.items() if t >= oldest}
        self.wake.set()

    def take_poses(self) -> bytes:
        """The poses queued, as one binary message (slots in order), and none left."""
        out = b"".join(p for _, p in sorted(self.poses.items()))
        self.poses = {}
        return out


class Gateway:
    """The running gateway: the audio server and ttsd links, the poses, the pages."""

    def __init__(self, config: WebConfig) -> None:
        self.config = config
        self.policy = AccessPolicy(config.allow, config.token)
        self.face_config = config.face_config()
        self.pages: set[Page] = set()
        self.timeline = Timeline()
        self.audio: AudioClient | None = None
        self.reading: TimeReading | None = None
        self.rate = 0
        self.painter: FacePainter | None = None
        #: the painters of browser-mode pages' devices, by their rate
        self.browser_painters: dict[int, FacePainter] = {}
        self.stream: PoseStream | None = None
        self.link: TtsLink | None = None
        self.mesh: dict[str, Any] = {}
        self.voices: list[str] = []
        self.default_voice: str | None = None
        self.port = 0
        self.urls: list[str] = []
        self._audio_lock = trio.Lock()
        self.clock = ReadClock()
        self._mesh_json = b"{}"
        self._index_html = ""
        #: an audio server connection made ahead for the next browser-mode page
        self._spare: AudioClient | None = None
        self._making_spare = False
        self._nursery: trio.Nursery | None = None

    # -- the device clock ----------------------------------------------------------------------

    async def now(self) -> TimeReading:
        """A fresh device clock reading (the frame being heard now)."""
        if self.audio is None:
            raise AudioConnectionError(None, "not connected to the audio server")
        sent = time.monotonic_ns()
        reading = await self.audio.get_time(device=self.config.device)
        self.clock.add(sent, time.monotonic_ns(), reading.time, reading.rate)
        self.reading = reading
        return reading

    def sound_end(self) -> int | None:
        r = self.reading
        return None if r is None else r.time + r.latency

    def notify(self, line: str) -> None:
        log.info("%s", line)
        self.broadcast(reply("status", line=line))

    def broadcast(self, message: str) -> None:
        for page in list(self.pages):
            page.post(message)

    def server_listeners(self) -> list[Page]:
        """The pages that show the audio server's device (a browser-mode page gets its own
        device's poses)."""
        return [page for page in self.pages if page.sound is None]

    async def _follow_audio(self) -> None:
        """Send poses every TICK_S; follow a restarted audio server back (a new clock)."""
        assert self.audio is not None and self.reading is not None
        face_changes = audio_changes(self.face_config, self.notify)

        def changed(change: LinkChange) -> None:
            if change.state is LinkState.LOST:
                self.audio = None
                # its utterances go now: ttsd may be back first, with speech on the new clock
                self.timeline.clear()
                self.notify(f"lost the audio server ({change.error}); reconnecting")
            elif change.state is LinkState.RECONNECTED:
                self.notify("reconnected to the audio server; its clock starts afresh")
            elif change.state is LinkState.FAILED:
                face_changes(change)  # a refusal is said, as the face says it

        await stay_connected(
            lambda: audio_link(self.face_config, self.rate),
            self._send_poses,
            on_change=changed,
            first=audio_link(self.face_config, self.rate, (self.audio, self.reading)),
        )

    async def _send_poses(self, conn: tuple[AudioClient, TimeReading]) -> None:
        """The poses over one audio server connection (a new one: its clock starts afresh)."""
        assert self.stream is not None and self.painter is not None
        audio, reading = conn
        if audio is not self.audio:
            self.audio, self.reading = audio, reading
            self.clock.clear()
            self.painter.origin = reading.time
            self.stream.reset()
            self.broadcast(reply("epoch"))
        while True:
            try:
                async with self._audio_lock:
                    reading = await self.now()
            except AudioServerError as exc:  # no device clock: follow it back as a lost link
                if isinstance(exc, AudioConnectionError):
                    raise
                raise ConnectionLost(None, str(exc)) from exc
            listeners = self.server_listeners()
            if listeners:  # computed only while a page shows them (nobody else needs them)
                due = [(p.time, p.pack(self.rate)) for p in self.stream.due(reading.time)]
                for page in listeners:
                    page.post_poses(due, reading.time - self.rate // 10)
            self.timeline.prune(reading.time, keep=self.rate)
            await trio.sleep(TICK_S)

    def _first_poses(self) -> list[tuple[int, bytes]]:
        """The poses a new page needs at once: every slot from now to the horizon."""
        if self.stream is None or self.reading is None:
            return []
        return [(p.time, p.pack(self.rate)) for p in self.stream.window(self.reading.time)]

    # -- the pages -----------------------------------------------------------------------------

    def _origin_refusal(self, ws: WebSocket) -> str | None:
        origin = ws.headers.get("origin")
        if origin is None:
            return None  # not a browser (a browser always sends it): the token rules hold
        if origin in self.config.origins:
            return None
        parts = urlsplit(origin)
        host = ws.headers.get("host", "")
        if parts.netloc and parts.netloc.lower() == host.lower():
            return None
        return f"origin {origin[:60]} is not this gateway's"

    async def _admit(self, ws: WebSocket, peer: str) -> None:
        """Accept or refuse a page (LinkRefused says why)."""
        refusal = self.policy.peer_refusal(peer) or self._origin_refusal(ws)
        if refusal:
            raise LinkRefused(refusal)
        if len(self.pages) >= MAX_PAGES:
            raise LinkRefused(f"the gateway serves at most {MAX_PAGES} pages")
        if not self.policy.needs_proof(peer):
            return
        assert self.config.token is not None
        nonce = new_nonce()
        await ws.send_text(reply("challenge", nonce=nonce.hex(), protocol=WEB_PROTOCOL))
        with trio.move_on_after(AUTH_TIMEOUT_S) as timeout:
            msg = parse_message((await ws.receive()).get("text"))
        if timeout.cancelled_caught:
            raise LinkRefused("no answer to the token challenge")
        if msg["op"] != "auth" or not proof_valid(
            self.config.token, nonce, WEB_PROTOCOL, msg["proof"]
        ):
            raise LinkRefused("this gateway requires the token (its proof was missing or wrong)")

    async def websocket(self, ws: WebSocket) -> None:
        peer = ws.client.host if ws.client else ""
        await ws.accept()
        try:
            await self._admit(ws, peer)
        except LinkRefused as exc:
            log.info("page from %s refused: %s", peer, exc.reason)
            await _close(ws, exc.code, exc.reason)
            return
        except WebSocketDisconnect:
            return
        send, receive = trio.open_memory_channel[str](OUTBOX)
        page = Page(peer, send, receive)
        page.post(self._hello())
        page.post_poses(self._first_poses(), 0)
        self.pages.add(page)
        reason: LinkRefused | None = None
        try:
            with page.scope:
                async with trio.open_nursery() as nursery:
                    nursery.start_soon(self._send_loop, ws, page)
                    try:
                        await self._receive_loop(ws, page, nursery)
                    except LinkRefused as exc:
                        reason = exc
                    nursery.cancel_scope.cancel()
        except WebSocketDisconnect:
            pass
        finally:
            self.pages.discard(page)
            send.close()
            if page.sound is not None:  # its device, and its speech, go with it
                await page.sound.aclose()
        if reason is None and page.closed is not None and page.closed != "closed":
            reason = LinkRefused(page.closed)
        if reason is not None:
            log.info("page from %s closed: %s", peer, reason.reason)
            await _close(ws, reason.code, reason.reason)

    def _hello(self) -> str:
        return reply(
            "hello",
            rate=self.rate,
            device=self.config.device,
            voices=self.voices,
            default_voice=self.default_voice,
            ttsd=self.link is not None and self.link.client is not None,
            pose_bytes=HEADER.size + 8 * int(self.mesh.get("nodes", 0)),
            audio=["server", "browser"],  # the modes this gateway serves
        )

    async def _send_loop(self, ws: WebSocket, page: Page) -> None:
        try:
            while True:
                await page.wake.wait()
                page.wake = trio.Event()
                while True:
                    try:
                        await ws.send_text(page.receive.receive_nowait())
                    except trio.WouldBlock:
                        break
                if page.poses and page.sound is None:
                    await ws.send_bytes(page.take_poses())
                while page.binary:
                    await ws.send_bytes(page.binary.pop(0))
        except (WebSocketDisconnect, RuntimeError, OSError):
            page.closed = "closed"
            page.scope.cancel()

    async def _receive_loop(self, ws: WebSocket, page: Page, nursery: trio.Nursery) -> None:
        while True:
            raw = await ws.receive()
            if raw.get("type") == "websocket.disconnect":
                return
            msg = parse_message(raw.get("text"))
            op = msg["op"]
            if op == "ping":
                page.post(await self._pong(msg))
                continue
            if op == "auth":
                raise LinkRefused("auth: the page is already admitted")
            if op == "heard":
                if page.sound is None:
                    raise LinkRefused("heard: the page has no sound device (send audio first)")
                page.sound.report(
                    msg["heard"],
                    msg["underrun"],
                    latency_ms=msg.get("latency_ms"),
                    low_ms=msg.get("low_ms"),
                    rtt_ms=msg.get("rtt_ms"),
                )
                continue
            if op == "audio":
                if page.sound is not None:
                    raise LinkRefused("audio: the page has its sound device already")
                await self._open_sound(page, msg, nursery)
                continue
            if page.in_flight >= MAX_IN_FLIGHT:
                page.post(reply("error", id=msg["id"], message="too many requests in flight"))
                continue
            page.in_flight += 1
            nursery.start_soon(self._request, page, msg)

    async def _pong(self, msg: dict[str, Any]) -> str:
        """The device time now, from the readings the ticks take (:class:`ReadClock`); a
        reading of its own only before the first."""
        now = self.clock.at(time.monotonic_ns()) if self.audio is not None else None
        if now is not None:
            return reply("pong", id=msg["id"], t=msg["t"], device_time=now, rate=self.rate)
        try:
            async with self._audio_lock:
                reading = await self.now()
        except (AudioConnectionError, AudioServerError) as exc:
            return reply("error", id=msg["id"], message=f"no device clock: {exc}")
        return reply("pong", id=msg["id"], t=msg["t"], device_time=reading.time, rate=reading.rate)

    def _page_timeline(self, device: int) -> Timeline | None:
        """The timeline of the browser-mode page whose device this is (None: no such page)."""
        for page in self.pages:
            if page.sound is not None and page.sound.device == device:
                return page.sound.timeline
        return None

    async def _open_sound(self, page: Page, msg: dict[str, Any], nursery: trio.Nursery) -> None:
        """Browser mode: open the page's own sound device and serve it (see browser_sound)."""
        rate = int(msg.get("rate") or BROWSER_RATE)
        painter = self.browser_painters.get(rate)
        if painter is None:
            painter = self.browser_painters[rate] = FacePainter(
                sample_rate=rate,
                origin=0,
                trajectory=self.config.trajectory,
                expression=self.config.expression,
                face=self.config.face,
            )
        sound = BrowserSound(self.face_config, painter, page.post_binary)
        page.sound = sound
        page.poses = {}
        try:
            opened = await sound.open(rate, msg.get("latency_ms"), self._take_spare())
        except (AudioConnectionError, AudioServerError) as exc:
            page.post(reply("error", id=msg["id"], message=f"no sound device: {exc}"))
            return
        page.post(
            reply(
                "audio",
                id=msg["id"],
                device=opened["device"],
                rate=opened["rate"],
                lead_frames=opened["lead_frames"],
            )
        )
        nursery.start_soon(self._serve_sound, page, sound)

    def _take_spare(self) -> AudioClient | None:
        """The audio server connection made ahead for the next browser-mode page (None: none
        ready); another is made for the page after it."""
        spare, self._spare = self._spare, None
        if self._nursery is not None and not self._making_spare:
            self._making_spare = True
            self._nursery.start_soon(self._make_spare)
        return spare

    async def _make_spare(self) -> None:
        try:
            spare = await connect_page_audio(self.face_config)
        except (AudioConnectionError, AudioServerError, OSError) as exc:
            log.info("no spare audio server connection for the next page: %s", exc)
            return
        finally:
            self._making_spare = False
        if self._spare is None:
            self._spare = spare
        else:
            await spare.aclose()

    async def _serve_sound(self, page: Page, sound: BrowserSound) -> None:
        try:
            await sound.run()
        except (AudioConnectionError, AudioServerError) as exc:
            page.closed = f"lost its sound device ({exc})"
            page.scope.cancel()

    async def _request(self, page: Page, msg: dict[str, Any]) -> None:
        try:
            link = self.link
            client = None if link is None else link.client
            if client is None:
                page.post(reply("error", id=msg["id"], message="ttsd is not connected"))
                return
            try:
                if page.sound is not None and msg["op"] == "say":
                    said = await page.sound.say(
                        client, msg["text"], msg.get("voice"), msg.get("rate")
                    )
                    page.post(reply("said", id=msg["id"], **said))
                elif page.sound is not None:
                    await page.sound.stop(client)
                    page.post(reply("stopped", id=msg["id"]))
                elif msg["op"] == "say":
                    res = await client.speak(
                        msg["text"], voice=msg.get("voice"), rate_wpm=msg.get("rate")
                    )
                    page.post(
                        reply(
                            "said",
                            id=msg["id"],
                            utterance=res["id"],
                            t0=res["t0"],
                            frames=res["frames"],
                        )
                    )
                else:
                    await client.stop()
                    page.post(reply("stopped", id=msg["id"]))
            except TtsError as exc:
                page.post(reply("error", id=msg["id"], message=str(exc)))
        finally:
            page.in_flight -= 1

    # -- HTTP ----------------------------------------------------------------------------------

    def _guard(
        self, handler: Callable[[Request], Awaitable[Response]]
    ) -> Callable[[Request], Awaitable[Response]]:
        async def guarded(request: Request) -> Response:
            peer = request.client.host if request.client else ""
            refusal = self.policy.peer_refusal(peer)
            if refusal:
                return PlainTextResponse(refusal, status_code=403)
            return await handler(request)

        return guarded

    async def _index(self, request: Request) -> Response:
        return HTMLResponse(self._index_html)

    async def _mesh(self, request: Request) -> Response:
        return Response(self._mesh_json, media_type="application/json")

    def _prepare_page(self) -> None:
        """The page and the face's data, made once: the mesh as JSON bytes, and the page with a
        preload of each of the face's textures (so the browser fetches them with the page, not
        after the mesh that names them)."""
        self._mesh_json = json.dumps(self.mesh, separators=(",", ":")).encode()
        links = "\n".join(
            f'<link rel="preload" href="{url}" as="image">' for url in self.mesh.get("textures", [])
        )
        page = (STATIC_DIR / "index.html").read_text(encoding="utf-8")
        self._index_html = page.replace("<!--textures-->", links)

    async def _texture(self, request: Request) -> Response:
        assert self.painter is not None
        textures = self.painter.model.mesh.textures
        index = request.path_params["index"]
        if not 0 <= index < len(textures):
            return PlainTextResponse("no such texture", status_code=404)
        return FileResponse(textures[index], media_type="image/png")

    def app(self) -> Starlette:
        static = StaticFiles(directory=STATIC_DIR)

        async def static_guarded(scope: Any, receive: Any, send: Any) -> None:
            peer = scope.get("client") or ("",)
            if self.policy.peer_refusal(peer[0]):
                await PlainTextResponse("not allowed", status_code=403)(scope, receive, send)
                return
            await static(scope, receive, send)

        return Starlette(
            routes=[
                Route("/", self._guard(self._index)),
                Route("/face/mesh.json", self._guard(self._mesh)),
                Route("/face/texture/{index:int}", self._guard(self._texture)),
                Mount("/static", app=static_guarded),
                WebSocketRoute("/link", self.websocket),
            ]
        )

    # -- running -------------------------------------------------------------------------------

    async def run(self, *, task_status: Any = trio.TASK_STATUS_IGNORED) -> None:
        """Connect to the daemons, serve the page until cancelled."""
        config = self.config
        self.audio = await connect_audio(self.face_config)
        try:
            first = await self.now()
            self.rate = int(first.rate)
            self.painter = FacePainter(
                sample_rate=self.rate,
                origin=first.time,
                trajectory=config.trajectory,
                expression=config.expression,
                face=config.face,
            )
            self.stream = PoseStream(self.painter, self.timeline)
            self.mesh = mesh_description(self.painter)
            self._prepare_page()
            hc = HypercornConfig()
            hc.bind = [f"{_bracket(config.listen[0])}:{config.listen[1]}"]
            hc.websocket_max_message_size = MAX_MESSAGE_BYTES
            hc.accesslog = None
            # a browser reuses an idle connection for the next request: closed by the server
            # at the moment it does (hypercorn's 5 s by default; a loaded machine's twenty
            # pages load for longer), the page's load fails (ERR_EMPTY_RESPONSE)
            hc.keep_alive_timeout = KEEP_ALIVE_S
            hc.errorlog = logging.getLogger("face.web.http")
            if config.tls_cert:
                hc.certfile = config.tls_cert
                hc.keyfile = config.tls_key or config.tls_cert
            async with trio.open_nursery() as nursery:
                self.link = TtsLink(
                    self.face_config,
                    self.timeline,
                    sound_end=self.sound_end,
                    notify=self.notify,
                    timeline_for=self._page_timeline,
                )
                await nursery.start(self.link.run)
                try:
                    listing = await self.link.client.list_voices()  # type: ignore[union-attr]
                    self.voices = [str(v["name"]) for v in listing.voices]
                    self.default_voice = listing.default
                except (TtsError, AttributeError, KeyError) as exc:
                    log.warning("cannot list ttsd's voices: %s", exc)
                nursery.start_soon(self._follow_audio)
                self._nursery = nursery
                self._take_spare()  # the first page's connection, made ahead
                binds = await nursery.start(partial_serve(self.app(), hc))
                self.urls = list(binds)
                self.port = int(urlsplit(self.urls[0]).port or 0)
                task_status.started(self)
        finally:
            with trio.CancelScope(shield=True):
                if self.audio is not None:
                    await self.audio.aclose()
                if self._spare is not None:
                    await self._spare.aclose()


def partial_serve(app: Starlette, hc: HypercornConfig) -> Callable[..., Awaitable[None]]:
    async def run(*, task_status: Any = trio.TASK_STATUS_IGNORED) -> None:
        await hypercorn_serve(app, hc, task_status=task_status)  # type: ignore[arg-type]

    return run


def _bracket(host: str) -> str:
    return f"[{host}]" if ":" in host else host


async def _close(ws: WebSocket, code: int, reason: str) -> None:
    try:
        await ws.close(code=code, reason=reason)
    except (RuntimeError, OSError, WebSocketDisconnect):
        pass


async def serve_web(config: WebConfig, *, task_status: Any = trio.TASK_STATUS_IGNORED) -> None:
    """Run a gateway until cancelled; ``task_status.started(gateway)`` once it listens."""
    gateway = Gateway(config)
    await gateway.run(task_status=task_status)


__all__ = ["Gateway", "WebConfig", "serve_web"]
