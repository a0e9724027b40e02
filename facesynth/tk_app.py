"""The Tk window of ``decface face`` (paper §6, Figure 6).

"A Tk widget-based user interface facilitates the interactive use of DECface ... arbitrary text
can be created in the text widget and spoken using one of eight internal voices.  In addition the
user can specify the number of words per minute, as well as the comma and period pause durations.
For the face synthesizer, sliders are associated with six linear muscles ... several graphical
display characteristics can be selected, including texture or wireframe, a physical simulation,
muscles, and an SMP clip generator" (§6).  This window has each of those:

* the face, redrawn by the live loop of :mod:`facesynth.client` at every displayed frame;
* a text box with Speak (Control-Return) and Stop (Escape) buttons, the voice menu (ttsd's
  ``list_voices``), words per minute, comma and period pauses (blank = ttsd's default);
* six muscle sliders (contractions 0..1, live), texture/wireframe, physics (the dynamic
  trajectory of §3.3 instead of the cosine one), the muscles drawn over the face;
* the clip generator: "record the next utterance" writes the frames displayed while it plays,
  on a constant-rate grid from its T0, and the audio the device played from T0 (recorded back
  from the audio server), to a file through :func:`facesynth.video.open_writer` (.mp4, .gif, or
  a PNG folder).

Tk and trio share the main thread through trio's guest mode: trio runs as a guest of Tk's event
loop (:func:`trio.lowlevel.start_guest_run`), its callbacks handed to Tk with ``after idle``; its
I/O waits happen in trio's own helper thread.  So the face loop, the ttsd requests and the Tk
callbacks never run at the same time and need no locks.
"""

from __future__ import annotations

import collections
import functools
import json
import logging
import math
import queue
import signal
import sys
import threading
import tkinter as tk
from collections.abc import Callable, Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import trio

from audioserver.client import AudioClient
from audioserver.client_base import AudioServerError
from facesynth.client import FaceLoop, FaceStats, run_face
from facesynth.expressions import expression_contractions
from facesynth.face_config import FaceConfig
from facesynth.muscles import MUSCLE_NAMES
from facesynth.sync import Track
from facesynth.tk_controls import ClipCapture, ControlledPainter, Controls, ppm_bytes
from facesynth.tts_link import TtsLink
from facesynth.video import open_writer
from protocol.tts_ops import (
    DEFAULT_RATE_WPM,
    RATE_WPM_MAX,
    RATE_WPM_MIN,
    check_pause_ms,
    check_rate_wpm,
)
from service.groups import collapse_single
from ttsd.api import list_voices
from ttsd.client import LinkError, TtsClient, TtsError

log = logging.getLogger("face.tk")

#: The window's title (tests find the window by it).
TITLE = "DECface"
#: Frames the clip writer may hold before the display waits for it (about 4 s at 30 Hz).
CLIP_QUEUE_FRAMES = 120
#: Frames per ``record`` request while recording a clip's audio (0.25 s at 8 kHz: each request
#: waits for the device to play them, so the recording keeps pace with the speech).
RECORD_CHUNK = 2000


class TkHost:
    """Trio guest-mode glue for Tk (after trio's documented Tk example): callbacks from any
    thread go into a queue, and a Tcl ``after idle`` runs them in Tk's thread in order."""

    def __init__(self, root: tk.Tk) -> None:
        self.root = root
        self._queue: collections.deque[Callable[[], Any]] = collections.deque()
        self._tcl_name = root.register(self._run_one)

    def _run_one(self) -> None:
        self._queue.popleft()()

    def run_sync_soon_threadsafe(self, fn: Callable[[], Any]) -> None:
        """Run ``fn`` soon in Tk's thread (callable from any thread: Tcl is thread-enabled)."""
        self._queue.append(fn)
        self.root.call("after", "idle", self._tcl_name)

    def run_sync_soon_not_threadsafe(self, fn: Callable[[], Any]) -> None:
        """The same, from Tk's own thread."""
        self._queue.append(fn)
        self.root.call("after", "idle", self._tcl_name)


class ClipWriter:
    """Encodes a clip's frames in a thread of its own, so the display never waits for the
    encoder; :meth:`close` adds the audio and finishes the file."""

    _CLOSE = object()

    def __init__(self, path: Path, size: tuple[int, int], fps: float) -> None:
        self.path = path
        self._writer = open_writer(path, size, fps)  # a bad path fails here, in the caller
        self._queue: queue.Queue[Any] = queue.Queue(CLIP_QUEUE_FRAMES)
        self.error: BaseException | None = None
        self.frames = 0
        self._thread = threading.Thread(target=self._run, name="clip-writer", daemon=True)
        self._thread.start()

    def put(self, frame: np.ndarray) -> None:
        """Queue one frame (an owned copy)."""
        self._queue.put(frame)

    def close(self, audio: np.ndarray | None, sample_rate: int | None) -> None:
        """Queue the end: the audio (int16 mono) is muxed and the file closed."""
        self._queue.put((self._CLOSE, audio, sample_rate))

    def join(self) -> None:
        """Wait for the file to be written; re-raise the encoder's error if it failed."""
        self._thread.join()
        if self.error is not None:
            raise self.error

    def _run(self) -> None:
        while True:
            item = self._queue.get()
            if isinstance(item, tuple) and item and item[0] is self._CLOSE:
                try:
                    if self.error is None:
                        self._writer.close(item[1], item[2])
                except Exception as exc:  # noqa: BLE001 - kept for join() to report
                    self.error = exc
                return
            if self.error is None:
                try:
                    self._writer.write(item)
                    self.frames += 1
                except Exception as exc:  # noqa: BLE001 - kept for join() to report
                    self.error = exc


class UtteranceRecording:
    """What the audio server's device plays during one utterance, read back with ``record``
    while it plays (from T0, in short blocks that wait for the device), so a clip of any length
    gets the samples the device really played, never more than the device's history behind.
    It uses a connection of its own: a blocking record on the face's connection would hold up
    its per-frame clock readings."""

    def __init__(self, config: FaceConfig, track: Track) -> None:
        self.config = config
        self.track = track
        self.samples: np.ndarray | None = None
        self.error: Exception | None = None
        self.done = trio.Event()

    def _target(self) -> int | None:
        """Frames to record: the utterance's length once it is known for good, else None."""
        tr = self.track
        if tr.end_time is not None or tr.complete:
            return max(0, tr.end - tr.t0)
        return None

    async def run(self) -> None:
        tr, parts, got = self.track, [], 0
        try:
            async with AudioClient.connect(
                *self.config.server,
                client_name="decface-clip",
                token=self.config.token,
                tls=self.config.tls,
            ) as audio:
                while True:
                    target = self._target()
                    known = max(0, tr.end - tr.t0)
                    if target is not None and got >= target:
                        break
                    want = min(RECORD_CHUNK, known - got)
                    if want <= 0:  # more phones may come: wait for them
                        await trio.sleep(0.05)
                        continue
                    # what the device played (not its microphone): the monitor
                    rec = await audio.record(tr.t0 + got, want, device=tr.device, source="monitor")
                    if rec.time != tr.t0 + got or rec.frames <= 0:
                        raise ValueError("the device no longer holds the utterance's audio")
                    pcm = np.frombuffer(rec.data, dtype="<i2").reshape(-1, max(1, rec.channels))
                    parts.append(pcm[:, 0].copy())
                    got += rec.frames
            self.samples = np.concatenate(parts)[:got] if parts else np.zeros(0, np.int16)
        except (AudioServerError, ValueError, OSError) as exc:
            self.error = exc
        finally:
            self.done.set()


def _pause(text: str, name: str) -> float | None:
    """A pause in ms from a spinbox (blank or ``auto`` = ttsd's default); ValueError if bad."""
    t = text.strip().lower()
    if t in ("", "auto"):
        return None
    try:
        v = float(t)
    except ValueError:
        raise ValueError(f"{name} pause must be a number of ms (or blank), got {text!r}") from None
    return check_pause_ms(v, f"{name} pause")


def speech_options(voice: str, wpm: str, comma: str, period: str) -> dict[str, Any]:
    """The ``speak`` options from the speech controls' text; ValueError (with what is wrong,
    in the words ttsd would use: :mod:`protocol.tts_ops`' checks) for a rate or pause ttsd
    would refuse."""
    try:
        rate = float(wpm)
    except ValueError:
        raise ValueError(f"words per minute must be a number, got {wpm!r}") from None
    return {
        "voice": voice.strip() or None,
        "rate_wpm": check_rate_wpm(rate, "words per minute"),
        "comma_ms": _pause(comma, "comma"),
        "period_ms": _pause(period, "period"),
    }


def _photo_image(w: int, h: int) -> tuple[Any, Callable[[np.ndarray], None]]:
    """A PhotoImage for the face and the function that puts a frame into it: Pillow's ImageTk
    paste (0.75-0.8 ms a 512x320 frame on a shown image, against 1.0 ms for a binary PPM through
    ``configure(data=)``; bench/tk_photo_bench.py), or the PPM when Pillow lacks its Tk part."""
    try:  # Pillow's Tk part is optional (some builds lack it)
        from PIL import Image, ImageTk

        photo = ImageTk.PhotoImage(Image.new("RGB", (w, h)))

        def paste(frame: np.ndarray) -> None:
            photo.paste(Image.fromarray(frame))

        paste(np.zeros((h, w, 3), np.uint8))  # fails here if Pillow cannot reach Tk
        return photo, paste
    except (ImportError, tk.TclError):
        plain = tk.PhotoImage(width=w, height=h)
        return plain, lambda frame: plain.configure(data=ppm_bytes(frame), format="PPM")


class FaceWindow:
    """The window's widgets and what they do; :meth:`main` is the trio side."""

    def __init__(self, root: tk.Tk, config: FaceConfig) -> None:
        self.root = root
        self.config = config
        self.controls = Controls(mode=config.mode, base_trajectory=config.trajectory)
        if config.expression:
            self.controls.contractions = expression_contractions(config.expression).copy()
        self.painter: ControlledPainter | None = None
        self.loop: FaceLoop | None = None
        self.shown = 0
        self.final_stats: FaceStats | None = None
        self.cancel_scope = trio.CancelScope()
        self.nursery: trio.Nursery | None = None
        self._tts_send, self._tts_recv = trio.open_memory_channel[Any](math.inf)
        self._clip_armed: tuple[int, Path] | None = None
        self._capture: ClipCapture | None = None
        self._clip_writer: ClipWriter | None = None
        self._clip_audio: UtteranceRecording | None = None
        self._voices_listed = False
        self.widgets: dict[str, tk.Widget] = {}

        root.title(TITLE)
        root.geometry("+0+0")
        w, h = config.size
        left = tk.Frame(root)
        left.grid(row=0, column=0, sticky="nw")
        self.photo, self._paste = _photo_image(w, h)
        face = tk.Label(left, image=self.photo, bd=0, highlightthickness=0, padx=0, pady=0)
        face.grid(row=0, column=0, sticky="nw")
        self.widgets["face"] = face
        panel = tk.Frame(root, padx=6, pady=2)
        panel.grid(row=0, column=1, sticky="n")
        self._build_speech(left, config)
        self._build_panel(panel, list_voices())
        self.status = tk.StringVar(value="connecting to the audio server and ttsd ...")
        tk.Label(
            left, textvariable=self.status, anchor="w", justify="left", fg="#333", wraplength=w - 8
        ).grid(row=2, column=0, sticky="we", padx=4)
        root.bind("<Escape>", lambda _e: self.stop())
        root.protocol("WM_DELETE_WINDOW", self.close)

    # -- widgets -------------------------------------------------------------------------------
    def _build_speech(self, root: tk.Misc, config: FaceConfig) -> None:
        box = tk.Frame(root, padx=4, pady=4)
        box.grid(row=1, column=0, sticky="we")
        self.text = tk.Text(box, width=52, height=4, wrap="word", undo=True)
        self.text.insert("1.0", "First, a few practice questions.")
        self.text.grid(row=0, column=0, rowspan=2, sticky="we")

        def speak_key(_event: tk.Event) -> str:
            self.speak()
            return "break"  # Ctrl-Return speaks; it types no newline

        self.text.bind("<Control-Return>", speak_key)
        speak = tk.Button(box, text="Speak", width=7, command=self.speak)
        speak.grid(row=0, column=1, padx=4, sticky="n")
        stop = tk.Button(box, text="Stop", width=7, command=self.stop)
        stop.grid(row=1, column=1, padx=4, sticky="n")
        self.widgets.update(text=self.text, speak=speak, stop=stop)

    def _build_panel(self, panel: tk.Frame, voices: list[str]) -> None:
        config = self.config
        speech = tk.LabelFrame(panel, text="Speech", padx=4, pady=2)
        speech.grid(row=0, column=0, sticky="we")
        speech.columnconfigure(1, weight=1)
        self.voice = tk.StringVar(value=config.voice or (voices[0] if voices else ""))
        tk.Label(speech, text="voice").grid(row=0, column=0, sticky="w")
        self.voice_menu = tk.OptionMenu(speech, self.voice, *(voices or [""]))
        self.voice_menu.grid(row=0, column=1, sticky="we")
        self.wpm = tk.StringVar(value=f"{config.rate_wpm or DEFAULT_RATE_WPM:g}")
        self.comma = tk.StringVar(value="" if config.comma_ms is None else f"{config.comma_ms:g}")
        self.period = tk.StringVar(
            value="" if config.period_ms is None else f"{config.period_ms:g}"
        )
        for row, (label, var, lo, hi, inc) in enumerate(
            (
                ("words/min", self.wpm, RATE_WPM_MIN, RATE_WPM_MAX, 5),
                ("comma ms", self.comma, 0, 2000, 10),
                ("period ms", self.period, 0, 4000, 20),
            ),
            start=1,
        ):
            tk.Label(speech, text=label).grid(row=row, column=0, sticky="w")
            keep = var.get()
            spin = tk.Spinbox(speech, textvariable=var, from_=lo, to=hi, increment=inc, width=7)
            var.set(keep)  # a Spinbox sets its variable to from_; blank means ttsd's default
            spin.grid(row=row, column=1, sticky="we")
            self.widgets[label.split()[0].replace("/", "_")] = spin
        self.widgets["voice"] = self.voice_menu

        muscles = tk.LabelFrame(panel, text="Muscles", padx=4, pady=0)
        muscles.grid(row=1, column=0, sticky="we")
        self.sliders: list[tk.Scale] = []
        for i, name in enumerate(MUSCLE_NAMES):
            level = tk.DoubleVar(value=float(self.controls.contractions[i]))
            side = "L" if name.endswith("_left") else "R" if name.endswith("_right") else ""
            label = name.removesuffix("_left").removesuffix("_right").replace("_", " ")
            scale = tk.Scale(
                muscles,
                label=f"{label} {side}".strip(),
                variable=level,
                from_=0.0,
                to=1.0,
                resolution=0.01,
                orient="horizontal",
                length=150,
                showvalue=True,
                font="TkDefaultFont 8",
                command=functools.partial(self._muscle, i),
            )
            scale.grid(row=i // 2, column=i % 2, sticky="we")
            self.sliders.append(scale)
            self.widgets[f"muscle{i}"] = scale

        display = tk.LabelFrame(panel, text="Display", padx=4, pady=2)
        display.grid(row=2, column=0, sticky="we")
        self.mode = tk.StringVar(value=self.controls.mode)
        for col, mode in enumerate(("texture", "wireframe")):
            rb = tk.Radiobutton(
                display, text=mode, value=mode, variable=self.mode, command=self._mode
            )
            rb.grid(row=0, column=col, sticky="w")
            self.widgets[mode] = rb
        self.physics = tk.BooleanVar(value=self.controls.physics)
        self.overlay = tk.BooleanVar(value=self.controls.overlay)
        cb = tk.Checkbutton(display, text="physics", variable=self.physics, command=self._physics)
        cb.grid(row=1, column=0, sticky="w")
        self.widgets["physics"] = cb
        cb = tk.Checkbutton(display, text="muscles", variable=self.overlay, command=self._overlay)
        cb.grid(row=1, column=1, sticky="w")
        self.widgets["overlay"] = cb

        clip = tk.LabelFrame(panel, text="Clip", padx=4, pady=2)
        clip.grid(row=3, column=0, sticky="we")
        self.record = tk.BooleanVar(value=False)
        cb = tk.Checkbutton(
            clip, text="record the next utterance", variable=self.record, command=self._record
        )
        cb.grid(row=0, column=0, columnspan=2, sticky="w")
        self.clip_path = tk.StringVar(value=str(Path.cwd() / "decface-clip.mp4"))
        entry = tk.Entry(clip, textvariable=self.clip_path, width=30)
        entry.grid(row=1, column=0, columnspan=2, sticky="we")
        self.widgets.update(record=cb, clip_path=entry)

    def layout(self) -> dict[str, list[int]]:
        """Each named widget's [x, y, width, height] on the screen (logged with -v, so a
        test or a script can drive the window with xdotool)."""
        return {
            name: [w.winfo_rootx(), w.winfo_rooty(), w.winfo_width(), w.winfo_height()]
            for name, w in self.widgets.items()
        }

    def _log_layout(self) -> None:
        if not self.root.winfo_ismapped() or self.widgets["face"].winfo_width() <= 1:
            self.root.after(50, self._log_layout)
            return
        log.info("layout %s", json.dumps(self.layout()))

    # -- control callbacks (Tk's thread; between frames) ---------------------------------------
    def _muscle(self, index: int, value: str) -> None:
        try:
            self.controls.set_contraction(index, float(value))
        except ValueError as exc:
            self.status.set(str(exc))

    def _mode(self) -> None:
        self.controls.set_mode(self.mode.get())

    def _physics(self) -> None:
        self.controls.physics = bool(self.physics.get())
        self.status.set(f"mouth trajectory: {self.controls.trajectory}")

    def _overlay(self) -> None:
        self.controls.overlay = bool(self.overlay.get())

    def _record(self) -> None:
        if not self.record.get():
            self._clip_armed = None
            return
        path = Path(self.clip_path.get().strip()).expanduser()
        if not path.name or not path.parent.is_dir():
            self.status.set(f"clip: no folder {path.parent} to write {path.name!r} in")
            self.record.set(False)
            return
        if self.painter is None or self.painter.last_time is None:
            self.status.set("clip: the face is not running yet")
            self.record.set(False)
            return
        self._clip_armed = (self.painter.last_time, path)
        self.status.set(f"clip: the next utterance goes to {path}")

    def speak(self) -> None:
        """Speak the text box's text through ttsd with the speech controls' settings."""
        text = self.text.get("1.0", "end").strip()
        if not text:
            self.status.set("nothing to speak: type some text")
            return
        try:
            opts = speech_options(
                self.voice.get(), self.wpm.get(), self.comma.get(), self.period.get()
            )
        except ValueError as exc:
            self.status.set(str(exc))
            return
        self._tts_send.send_nowait(("speak", text, opts))

    def stop(self) -> None:
        """Cut the speech now sounding on this face's device."""
        self._tts_send.send_nowait(("stop",))

    def close(self) -> None:
        """Close the window: the face loop is cancelled and the window destroyed after it."""
        self.cancel_scope.cancel()

    # -- the display ---------------------------------------------------------------------------
    def present(self, frame: np.ndarray) -> None:
        """Show one frame (called by the face loop when its device time has come).  Tk redraws
        the label when it is next idle; drawing it here, before returning, makes the frame log's
        ``presented_ns`` the time the frame went to the X server, not a later one."""
        self._paste(frame)
        self.root.update_idletasks()
        self.shown += 1
        if self._clip_armed is not None or self._capture is not None:
            self._clip_frame(frame)

    def _clip_frame(self, frame: np.ndarray) -> None:
        painter = self.painter
        if painter is None or painter.last_time is None:
            return
        t, track = painter.last_time, painter.last_track
        if self._capture is None:
            if self._clip_armed is None:
                return
            armed_at, path = self._clip_armed
            if track is None or track.t0 < armed_at:
                return
            try:
                self._clip_writer = ClipWriter(path, self.config.size, self.config.fps)
            except (OSError, ValueError) as exc:
                self.status.set(f"clip: cannot write {path}: {exc}")
                self._clip_armed = None
                self.record.set(False)
                return
            self._clip_armed = None
            self.record.set(False)
            self._capture = ClipCapture(track, self.config.fps, self._clip_writer.put)
            self._clip_audio = UtteranceRecording(self.config, track)
            assert self.nursery is not None
            self.nursery.start_soon(self._clip_audio.run)
            self.status.set(f"clip: recording utterance {track.id} to {path}")
        capture = self._capture
        if track is not None and track.id == capture.track.id:
            capture.feed(t, frame)
        elif t >= capture.track.end:
            self._capture, writer, recording = None, self._clip_writer, self._clip_audio
            self._clip_writer = self._clip_audio = None
            assert self.nursery is not None and writer is not None and recording is not None
            self.nursery.start_soon(self._finish_clip, capture, writer, recording)

    async def _finish_clip(
        self, capture: ClipCapture, writer: ClipWriter, recording: UtteranceRecording
    ) -> None:
        n = await trio.to_thread.run_sync(capture.finish)
        tr = capture.track
        with trio.move_on_after(10):
            await recording.done.wait()
        audio, note = recording.samples, ""
        if audio is None:
            note = f" (no audio: {recording.error or 'the recording did not finish'})"
        writer.close(audio, tr.sample_rate)
        try:
            await trio.to_thread.run_sync(writer.join)
        except Exception as exc:  # noqa: BLE001 - a failed clip is reported, the face goes on
            self.status.set(f"clip: writing {writer.path} failed: {exc}")
            return
        secs = capture.frames / tr.sample_rate
        msg = f"clip: wrote {writer.path} ({n} frames, {secs:.3f} s, {capture.shown} shown){note}"
        log.info("%s", msg)
        self.status.set(msg)

    # -- the trio side ---------------------------------------------------------------------------
    def _make_painter(self, **kwargs: Any) -> ControlledPainter:
        self.painter = ControlledPainter(self.controls, **kwargs)
        return self.painter

    async def _tts_requests(self, link: TtsLink) -> None:
        """Speak/stop requests from the buttons over the face's own ttsd link, each in a task
        (so Stop is answered while a long Speak is being accepted); a request made while ttsd
        is away waits until the link is back."""
        with collapse_single():
            async with trio.open_nursery() as nursery:
                async for request in self._tts_recv:
                    nursery.start_soon(self._tts_request, link, request)

    async def _tts_request(self, link: TtsLink, request: tuple) -> None:
        tts = await link.connected()
        try:
            if request[0] == "speak":
                _, text, opts = request
                self.status.set(f"speaking: {text[:50]}")
                # on the device whose clock this face follows: it shows what it says
                res = await tts.speak(text, device=self.config.device, **opts)
                self.status.set(
                    f"utterance {res['id']}: {res['frames'] / res['rate']:.2f} s"
                    + (" (stopped)" if res.get("stopped") else "")
                )
            else:
                stopped = await tts.stop(device=self.config.device)
                self.status.set(f"stopped {stopped.get('stopped') or 'nothing'}")
        except TtsError as exc:  # a lost link is followed back by the link itself
            self.status.set(f"ttsd refused: {exc}")

    async def _list_voices(self, tts: TtsClient) -> None:
        """On every connection of the face's ttsd link: the voice menu from ttsd's list."""
        try:
            self._set_voices(await tts.list_voices())
        except TtsError as exc:
            if isinstance(exc, LinkError):
                raise  # the link is lost: it reconnects, and lists them again
            self.status.set(f"ttsd: cannot list the voices: {exc}")

    def _set_voices(self, listing: Mapping[str, Any]) -> None:
        voices = [v for v in listing.get("voices", []) if v.get("name")]
        # a voice ttsd lists as not installed (a neural one without decface[neural]) is shown,
        # greyed out, with how to install it
        names = [str(v["name"]) for v in voices if v.get("installed", True)]
        if not names:
            return
        menu = self.voice_menu["menu"]
        menu.delete(0, "end")
        for v in voices:
            name = str(v["name"])
            if name in names:
                menu.add_command(label=name, command=lambda n=name: self.voice.set(n))
            else:
                how = v.get("install") or "not installed"
                menu.add_command(label=f"{name} ({how})", state="disabled")
        first = not self._voices_listed
        self._voices_listed = True
        if (first and self.config.voice is None) or self.voice.get() not in names:
            self.voice.set(str(listing.get("default") or names[0]))  # not after a reconnect

    async def main(self) -> FaceStats | None:
        """Run the face loop with this window as its display until the window is closed."""
        config = replace(self.config, stay=True)  # a window stays until it is closed
        ended = trio.Event()
        with self.cancel_scope:
            with collapse_single():
                async with trio.open_nursery() as nursery:
                    self.nursery = nursery
                    nursery.start_soon(self._close_on_sigterm)
                    self.loop = await nursery.start(self._run_loop, config, ended)
                    assert self.loop.link is not None
                    nursery.start_soon(self._tts_requests, self.loop.link)
                    self.status.set("ready: type text and press Speak (Control-Return)")
                    self.root.after(0, self._log_layout)
                    await ended.wait()
                    nursery.cancel_scope.cancel()
        return self.final_stats or (self.loop.stats if self.loop else None)

    async def _close_on_sigterm(self) -> None:
        """SIGTERM (``kill``, ``decface up`` escalating) closes the window like its close box,
        so the frame log and a clip being written are finished."""
        with trio.open_signal_receiver(signal.SIGTERM) as signals:
            async for _ in signals:
                self.close()

    async def _run_loop(
        self, config: FaceConfig, ended: trio.Event, *, task_status: Any = trio.TASK_STATUS_IGNORED
    ) -> None:
        try:
            self.final_stats = await run_face(
                config,
                self.present,
                painter_factory=self._make_painter,
                notify=self.status.set,
                on_tts_connect=self._list_voices,
                task_status=task_status,
            )
        finally:
            ended.set()


def display_available() -> bool:
    """True when Tk can open a window on $DISPLAY."""
    try:
        root = tk.Tk()
    except tk.TclError:
        return False
    root.destroy()
    return True


def run_window(config: FaceConfig) -> int:
    """``decface face`` with the window: Tk's event loop hosts trio's (guest mode) until the
    window is closed, ``--duration`` passes or Ctrl-C; returns the exit status."""
    root = tk.Tk()
    window = FaceWindow(root, config)
    host = TkHost(root)
    done: dict[str, Any] = {}

    def on_done(outcome: Any) -> None:
        done["outcome"] = outcome
        root.destroy()

    def report(exc: type, value: BaseException, tb: Any) -> None:
        if isinstance(value, KeyboardInterrupt):
            window.close()  # Ctrl-C landed in a Tk callback: stop like a closed window
            return
        log.error("Tk callback failed", exc_info=(exc, value, tb))

    root.report_callback_exception = report
    trio.lowlevel.start_guest_run(
        window.main,
        run_sync_soon_threadsafe=host.run_sync_soon_threadsafe,
        run_sync_soon_not_threadsafe=host.run_sync_soon_not_threadsafe,
        done_callback=on_done,
    )
    try:
        root.mainloop()
    except KeyboardInterrupt:
        window.close()
        while "outcome" not in done:
            root.update()
    outcome = done.get("outcome")
    if outcome is None:
        return 1
    status = 0
    try:
        stats = outcome.unwrap()
    except KeyboardInterrupt:  # as the headless face: Ctrl-C exits with 130
        stats, status = (window.loop.stats if window.loop else None), 130
    if stats is not None and stats.frames:
        print(
            f"face: {stats.frames} frames shown in the window, {stats.skipped} slots skipped, "
            f"sync error p50 {stats.sync_error_ms(0.5):.2f} ms, "
            f"p99 {stats.sync_error_ms(0.99):.2f} ms",
            file=sys.stderr,
        )
    return status
