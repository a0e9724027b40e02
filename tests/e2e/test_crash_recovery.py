"""Every process survives the crash of the others and recovers by itself: kill -9 ttsd in the
middle of an utterance, then the audio server, with a headless face running throughout.

Checked: the face never exits; when ttsd dies its mouth stops where the sound stops (the audio
server drops a departed client's queued audio) instead of miming the rest of the utterance; a
restarted ttsd on the same port is followed again and the first ``say`` after it listens is
shown; a restarted audio server (whose clock starts afresh) is followed by the face and by
ttsd, whose next utterance goes on the new clock at once rather than after the old clock's
end-of-speech mark.  Bounds are generous (a loaded 2-core CI machine); the figures are printed.
"""

from __future__ import annotations

import signal
import time

import numpy as np
import pytest

from bench.rig.processes import run_decface as decface
from bench.rig.processes import spawn_decface, wait_for_log
from bench.rig.system import System

pytestmark = pytest.mark.timeout(240)

LONG = (
    "Bob bought a big map of Bombay, and Mama made many more maps of the bay "
    "by the pier, but Peter put them back."
)


def _restart(system: System, args: list[str], log_name: str, pattern: str):
    log = system.tmp / log_name
    proc = spawn_decface(args, log)
    system.procs.append(proc)
    wait_for_log(log, pattern, proc, 60)
    return proc, time.monotonic()


def _frames_of(system: System, t0: int) -> list[dict]:
    return [f for f in system.frames() if f["t0"] == t0]


def test_face_and_ttsd_survive_and_follow_restarts(tmp_path):
    system = System(tmp_path)
    try:
        system.start(face_seconds=200)
        server, tts = system.procs[0], system.procs[1]
        audio_port = system.audio.rsplit(":", 1)[1]
        tts_port = system.tts.rsplit(":", 1)[1]
        rate = 8000

        # -- ttsd dies 1.5 s into a long utterance -----------------------------------------
        said = system.say(LONG)
        while system.now() < said.t0 + round(1.5 * rate):
            time.sleep(0.02)
        tts.send_signal(signal.SIGKILL)
        tts.wait(10)
        killed_at = system.now()
        time.sleep(1.0)
        assert system.face is not None and system.face.poll() is None, "the face exited"
        # the sound stopped: the loopback device played silence soon after the kill
        heard = system.record(killed_at + round(0.2 * rate), round(0.5 * rate))
        assert np.max(np.abs(heard.astype(np.int32))) == 0
        # ... and so did the mouth: no frame of that utterance after it
        shown = _frames_of(system, said.t0)
        assert shown, "the utterance was never shown"
        last = max(f["t_used"] for f in shown)
        mime_ms = 1000 * (last - killed_at) / rate
        print(
            f"mouth moved {mime_ms:.0f} ms past ttsd's death (utterance "
            f"{said.frames / rate:.1f} s long)"
        )
        assert mime_ms < 300, f"the face mimed {mime_ms:.0f} ms of speech nobody heard"

        # -- ttsd comes back on the same port ------------------------------------------------
        tts, listening = _restart(
            system,
            ["ttsd", "--listen", f"127.0.0.1:{tts_port}", "--audioserver", system.audio],
            "ttsd2.log",
            r"ttsd listening on",
        )
        # through ttsd's client API in this process (what `decface say` does): the time taken
        # is ttsd's answer, not a Python start-up on a loaded machine
        second = system.say_back_to_back(["Mama may buy a map."])[0]
        said_after = time.monotonic() - listening
        deadline = time.monotonic() + 10
        while not _frames_of(system, second.t0) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert _frames_of(system, second.t0), "the face did not show the restarted ttsd's speech"
        print(f"first say after the ttsd restart answered {said_after:.2f} s after it listened")
        assert said_after < 10

        # -- the audio server dies and comes back: its clock starts afresh -----------------
        server.send_signal(signal.SIGKILL)
        server.wait(10)
        time.sleep(0.5)
        server, listening = _restart(
            system,
            ["server", "--listen", f"127.0.0.1:{audio_port}", "--device", "loopback"],
            "server2.log",
            r"listening on",
        )
        third = system.say_back_to_back(["Bob put the pepper back."])[0]
        said_after = time.monotonic() - listening
        print(
            f"first say after the audio server restart answered {said_after:.2f} s after it "
            f"listened; T0 {third.t0} on the new clock"
        )
        # on the new clock (which started at 0 a moment ago), not after the old clock's marks
        assert third.t0 < 30 * rate
        assert said_after < 10
        deadline = time.monotonic() + 15
        while not _frames_of(system, third.t0) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert _frames_of(system, third.t0), "the face did not follow the restarted server"
        assert system.face.poll() is None, "the face exited"
        face_log = (tmp_path / "face.log").read_text()
        assert "reconnected to the audio server" in face_log, face_log
        assert tts.poll() is None, "ttsd exited when the audio server went away"
        decface("say", "Bye.", "--ttsd", system.tts, background=True)
    finally:
        system.stop()
