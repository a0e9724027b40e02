"""The running system as a user starts it — ``decface server`` (the loopback device, or a
private PulseAudio's null sink), ``decface ttsd`` and a headless ``decface face`` — as child
processes on free ports (:mod:`bench.rig.processes`), for the end-to-end tests and the
benchmarks; and the user's hands on it (``decface say``, the device clock, what it played)."""

from __future__ import annotations

import contextlib
import json
import re
import subprocess
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from bench.rig.processes import (
    run_decface,
    start_face,
    start_server,
    start_ttsd,
    stop_processes,
)
from bench.rig.pulse import MonitorCapture, PulseDaemon, missing_packages, pulse_daemon


@dataclass
class Said:
    """One ``decface say``: the text and what ttsd answered."""

    text: str
    id: int
    t0: int
    frames: int
    rate: int
    stopped: bool = False


@dataclass
class System:
    """The running system: ``audio`` and ``tts`` are ``127.0.0.1:PORT``; ``pulse`` and
    ``capture`` only on the PulseAudio device (:func:`running_system`)."""

    tmp: Path
    device: str = "loopback"
    audio: str = ""
    tts: str = ""
    procs: list[subprocess.Popen] = field(default_factory=list)
    face: subprocess.Popen | None = None
    frame_log: Path | None = None
    pulse: PulseDaemon | None = None
    capture: MonitorCapture | None = None

    def start(
        self,
        face_seconds: float | None,
        face_args: Sequence[str] = (),
        tts_args: Sequence[str] = (),
    ) -> None:
        """Start the server and ttsd (with ``tts_args``), and (unless ``face_seconds`` is None)
        a headless face that runs that long."""
        if self.pulse is not None:
            srv, self.audio = start_server(
                self.tmp, ("--device", "sounddevice", "--output", "pulse"), self.pulse.env
            )
        else:
            srv, self.audio = start_server(self.tmp)
        self.procs.append(srv)
        tts, self.tts = start_ttsd(self.tmp, self.audio, tts_args)
        self.procs.append(tts)
        self.frame_log = self.tmp / "frames.jsonl"
        if face_seconds is None:
            return
        self.face = start_face(
            self.tmp, self.audio, self.tts, face_seconds, face_args, self.frame_log
        )
        self.procs.append(self.face)

    def say(self, text: str, *args: str) -> Said:
        out = run_decface("say", text, "--ttsd", self.tts, *args, background=True)
        m = re.search(r"utterance (\d+) t0 (\d+) frames (\d+) rate (\d+)( stopped)?", out)
        assert m, out
        return Said(text, int(m[1]), int(m[2]), int(m[3]), int(m[4]), bool(m[5]))

    def say_back_to_back(self, texts: Sequence[str]) -> list[Said]:
        """Speak ``texts`` one after another over one ttsd connection (the client API ``decface
        say`` uses, in this process): each is queued as soon as the one before is accepted,
        while it still sounds, however slowly new processes start on a loaded machine."""
        from ttsd.blocking import BlockingTtsClient

        said = []
        with BlockingTtsClient.connect(self.tts, client_name="e2e", timeout=60) as tts:
            for text in texts:
                r = tts.speak(text)
                said.append(Said(text, r.id, r.t0, r.frames, r.rate, r.stopped))
        return said

    def now(self) -> int:
        """The device time (an in-process client: no process start per reading)."""
        from audioserver.blocking import BlockingAudioClient

        with BlockingAudioClient.connect(self.audio, client_name="e2e") as audio:
            return audio.get_time().time

    def record(self, start: int, frames: int) -> np.ndarray:
        """What the loopback device played from ``start`` (waits until it has been played)."""
        from audioserver.blocking import BlockingAudioClient

        parts = []
        with BlockingAudioClient.connect(self.audio, client_name="e2e", timeout=60) as audio:
            got = 0
            while got < frames:
                rec = audio.record(start + got, min(65536, frames - got), encoding="lin16")
                assert rec.time == start + got, "the device no longer holds that time"
                parts.append(np.frombuffer(rec.data, dtype="<i2"))
                got += rec.frames
        return np.concatenate(parts)

    def wait_face(self, timeout: float) -> str:
        assert self.face is not None
        self.face.wait(timeout=timeout)
        return (self.tmp / "face.log").read_text()

    def frames(self) -> list[dict[str, Any]]:
        assert self.frame_log is not None
        return [json.loads(line) for line in self.frame_log.read_text().splitlines()]

    def stop(self) -> None:
        stop_processes(self.procs)


@contextlib.contextmanager
def running_system(
    device: str, tmp: Path, *, face_seconds: float, face_args: Sequence[str] = ()
) -> Iterator[System]:
    """Start (for ``device`` "pulse") a PulseAudio daemon with a null sink and the monitor
    capture, then the audio server, ttsd and a headless face with a frame log; yield the
    :class:`System`; stop everything on the way out, whatever happened."""
    if device not in ("pulse", "loopback"):
        raise ValueError(f"device must be pulse or loopback, got {device!r}")
    tmp = Path(tmp)
    tmp.mkdir(parents=True, exist_ok=True)
    system = System(tmp, device)
    with contextlib.ExitStack() as stack:
        stack.callback(system.stop)
        if device == "pulse":
            missing = missing_packages(capture=True)
            if missing:
                raise RuntimeError(f"the PulseAudio rig needs {', '.join(missing)}")
            system.pulse = stack.enter_context(pulse_daemon(tmp / "pulse"))
            # the capture first: it sets the sink's latency (~5 ms) before the server's stream
            system.capture = stack.enter_context(MonitorCapture(system.pulse, tmp / "monitor.bin"))
        system.start(face_seconds, face_args)
        yield system
