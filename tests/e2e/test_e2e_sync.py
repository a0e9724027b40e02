"""The whole chain end to end: ``decface server --device loopback``,
``decface ttsd`` and ``decface face --headless --frame-log`` as processes over TCP, text sent
with ``decface say``.

Checked: the loopback recording holds the synthesized speech at T0 sample-exactly; the face's
frame log shows closed lips in every P/B/M and open lips in the vowels, at the very phoneme the
audio is playing (the frame's device time − T0 indexes the phoneme stream); the sync error
(presented device time − the device time the frame was computed for) has p99 ≤ 20 ms (a bound
for a loaded 2-core machine: the figure itself, about 1 ms when quiet, is the bench's; sync as
heard is judged in test_av_sync.py and bench/av_sync_bench.py); and it
does not drift over the run.
"""

from __future__ import annotations

import signal
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from bench.rig.processes import run_decface as decface
from bench.rig.system import Said, System
from protocol.phones import Phone
from ttsd import blocking as tts_client
from ttsd.phonemes import BILABIALS, VOWELS

#: Lip aperture (pixels of the 512x320 reference frame, facesynth.render.mouth_aperture): at
#: most CLOSED_PX in the frames within half a display period of a bilabial's key time (its
#: middle, where eq. 2 reaches the closed viseme: 0 px there; half a period away it depends on
#: the phone's length and the frame phase — 2.6 px for the 50 ms M of "me" in a two-sentence
#: text at 180 wpm), at least OPEN_PX in the frames of a stressed vowel (the lowest such maximum
#: over the Harvard sentences, at the worst frame phase, is 7.8 px).
CLOSED_PX = 3.0
OPEN_PX = 5.0
#: Bound on the frame log's presented - used p99 (ms): generous, other work shares the cores
#: (17 ms was seen at load 33), and still well under the 33 ms a frame a display slot late
#: would show.
SYNC_P99_MS = 20.0

SENTENCES = [
    "Peter bought a map of Bombay.",
    "Mama made my bed, but Bob put the pen back.",
    "A big brown pup ran up the bumpy path.",
    "Please pass me the maple syrup, Bobby. Bob may come by.",  # two sentences
]


@dataclass
class Expected:
    samples: np.ndarray
    phones: list[Phone]


class Recorder:
    """Records each utterance from the loopback device as soon as it is said (in a thread:
    ``decface record`` waits until the device has played it)."""

    def __init__(self, system: System) -> None:
        self.system = system
        self.heard: dict[int, np.ndarray] = {}
        self.threads: list[threading.Thread] = []
        self.errors: list[BaseException] = []

    def add(self, said: Said) -> None:
        def run() -> None:
            try:
                self.heard[said.id] = self.system.record(said.t0, said.frames)
            except BaseException as exc:  # noqa: BLE001 - reported by the test
                self.errors.append(exc)

        t = threading.Thread(target=run, daemon=True)
        t.start()
        self.threads.append(t)

    def join(self) -> None:
        for t in self.threads:
            t.join(timeout=90)
        assert not self.errors, self.errors


def _check(
    system: System,
    said: list[Said],
    heard: dict[int, np.ndarray],
    frames: list[dict],
    stopped: dict[int, int] | None = None,
) -> dict[str, float]:
    """All the end-to-end checks; returns the measured figures."""
    stopped = stopped or {}
    rate = said[0].rate
    by_id = {}
    synthesized: dict[str, Expected] = {}
    for s in said:
        if s.text not in synthesized:  # what ttsd makes of the text, fetched from it
            got = tts_client.synthesize(s.text, system.tts)
            synthesized[s.text] = Expected(got.samples, got.phones)
        exp = synthesized[s.text]
        by_id[s.id] = (s, exp)
        rec = heard[s.id]
        if s.id in stopped:  # cut by a stop: the speech up to the cut, silence after it
            k = stopped[s.id] - s.t0  # (until the next utterance starts)
            nxt = min((x.t0 for x in said if x.t0 > s.t0), default=s.t0 + len(rec)) - s.t0
            assert np.array_equal(rec[:k], exp.samples[:k]), s.text
            assert not rec[k:nxt].any() and np.abs(exp.samples[k:nxt]).max() > 1000, s.text
        else:
            assert s.frames == len(exp.samples), s.text
            assert np.array_equal(rec, exp.samples), f"not sample-exact at T0: {s.text!r}"
    # consecutive utterances never overlap, and one said while the previous still sounds
    # follows it back to back, sample for sample (most here: each say returns >1 s before the
    # end of its speech)
    back_to_back = 0
    for a, b in zip(said, said[1:], strict=False):
        if a.id not in stopped:
            assert b.t0 >= a.t0 + a.frames
            back_to_back += b.t0 == a.t0 + a.frames
    assert back_to_back >= (len(said) - 1 - len(stopped)) // 2, back_to_back
    # the face: each frame's phoneme is the one sounding at its device time
    spoken = [f for f in frames if f["utterance"] is not None]
    assert spoken, "the face never followed an utterance"
    lips: dict[tuple[int, int], list[tuple[int, float]]] = {}
    for f in spoken:
        s, exp = by_id[f["utterance"]]
        assert f["t0"] == s.t0
        local = f["t_used"] - s.t0
        assert f["local"] == local
        i = next(i for i, p in enumerate(exp.phones) if p.start <= local < p.end)
        assert f["phoneme"] == exp.phones[i].symbol
        lips.setdefault((s.id, i), []).append((local, f["aperture"]))
    # lips: closed at each P/B/M's key time (its middle, where the viseme is reached), open in
    # stressed vowels; judged on the frames that fall within half a display period of the key
    closures = opens = unseen = 0
    half = rate / 30 / 2
    for uid, (s, exp) in by_id.items():
        for i, p in enumerate(exp.phones):
            if uid in stopped and s.t0 + p.end > stopped[uid]:
                continue
            seen = lips.get((uid, i), [])
            if p.symbol in BILABIALS:
                near = [ap for t, ap in seen if abs(t - (p.start + p.duration / 2)) <= half]
                if not near:
                    unseen += 1  # the display slots around its key were skipped
                    continue
                assert min(near) <= CLOSED_PX, (s.text, p, seen)
                closures += 1
            elif p.symbol in VOWELS and p.stress == 1 and seen:
                assert max(ap for _, ap in seen) >= OPEN_PX, (s.text, p, seen)
                opens += 1
    # a bilabial is unseen when the display slot at its key was skipped: on a loaded machine the
    # face draws fewer frames than the display's, so no more are missed than the slots it skipped
    # explain, plus a fifth of them
    slots = [f["slot"] for f in frames]
    skipped = 1.0 - len(set(slots)) / (slots[-1] - slots[0] + 1)
    assert closures >= 5 and opens >= 5, (closures, opens, unseen)
    assert unseen <= (skipped + 0.2) * (closures + unseen), (closures, unseen, skipped)
    # sync error and drift
    err = np.array([f["t_presented"] - f["t_used"] for f in frames], dtype=float) * 1000 / rate
    used = np.array([f["t_used"] for f in frames], dtype=float) / rate
    p99 = float(np.percentile(err, 99))
    span = float(used[-1] - used[0])
    # drift: the trend of the error over the run, fitted to the medians of 5 s windows (robust
    # to the odd late frame), and the shift of its median from the first third to the last
    edges = np.arange(used[0], used[-1] + 5.0, 5.0)
    mids, meds = [], []
    for lo, hi in zip(edges, edges[1:], strict=False):
        sel = (used >= lo) & (used < hi)
        if sel.sum() >= 10:
            mids.append((lo + hi) / 2)
            meds.append(np.median(err[sel]))
    slope = float(np.polyfit(mids, meds, 1)[0]) if len(mids) >= 2 else 0.0  # ms per s
    third = len(err) // 3
    shift = float(np.median(err[-third:]) - np.median(err[:third]))
    # frames are on the device-clock grid, never two for one slot
    assert all(b > a for a, b in zip(slots, slots[1:], strict=False))
    return {
        "frames": len(frames),
        "fps": len(frames) / span,
        "p50_ms": float(np.median(err)),
        "p99_ms": p99,
        "max_ms": float(err.max()),
        "drift_ms": abs(slope) * span,
        "median_shift_ms": shift,
        "closures": closures,
        "opens": opens,
        "bilabials_unseen": unseen,
        "slots_skipped": skipped,
    }


def _assert_sync(figures: dict[str, float], trend: bool = False) -> None:
    """Sync error p99 ≤ SYNC_P99_MS; no drift: the error's median does not move by 1 ms from the
    first third of the run to the last and (``trend``, for runs long enough to fit one) its
    trend over the run stays under 2 ms.  (That each frame shows the very phoneme sounding at
    its device time is checked exactly, frame by frame, in :func:`_check`.)"""
    assert figures["p99_ms"] <= SYNC_P99_MS, f"sync error p99 {figures['p99_ms']:.2f} ms: {figures}"
    assert abs(figures["median_shift_ms"]) <= 1.0, figures
    if trend:
        assert figures["drift_ms"] <= 2.0, figures


def _report(tmp: Path, figures: dict[str, float]) -> None:
    line = ", ".join(
        f"{k} {v:.2f}" if isinstance(v, float) else f"{k} {v}" for k, v in figures.items()
    )
    print(f"e2e sync: {line}")
    (tmp / "figures.txt").write_text(line + "\n")


def _end_face_after(system: System, said: list[Said], timeout: float = 60) -> str:
    """Wait until the face has shown the device time half a second past the end of the last
    utterance (on a loaded machine a fixed ``--duration`` can end before slow ``say``s have
    sounded), then end it as a user does, with Ctrl-C; the face's output."""
    assert system.face is not None
    end = max(s.t0 + s.frames for s in said) + said[0].rate // 2
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and system.face.poll() is None:
        if any(f["t_used"] >= end for f in system.frames()[-5:]):
            break
        time.sleep(0.2)
    system.face.send_signal(signal.SIGINT)
    log = system.wait_face(timeout=30)
    assert system.face.returncode == 130, log  # the face's exit on Ctrl-C
    assert "Traceback" not in log, log
    return log


@pytest.mark.timeout(240)
def test_say_face_and_audio_stay_in_sync(tmp_path: Path) -> None:
    system = System(tmp_path)
    try:
        # runs until the speech has been shown (_end_face_after); the duration is a backstop
        system.start(face_seconds=180)
        rec = Recorder(system)
        # the first with `decface say`, as a user sends it; the others back to back behind it
        # through ttsd's client in this process (a `decface say` each would race its own
        # start-up, seconds on a loaded machine, against the speech before it), each recorded
        # as soon as it is queued (the device keeps only 10 s of what it played, and the next
        # synthesis can take that long on a loaded machine)
        said = [system.say(SENTENCES[0])]
        rec.add(said[0])
        for text in SENTENCES[1:]:
            (s,) = system.say_back_to_back([text])
            said.append(s)
            rec.add(s)
        rec.join()
        _end_face_after(system, said)
        figures = _check(system, said, rec.heard, system.frames())
    finally:
        system.stop()
    _report(tmp_path, figures)
    _assert_sync(figures)


@pytest.mark.timeout(120)
def test_piped_text_is_spoken_line_by_line_and_the_face_exits_when_done(tmp_path: Path) -> None:
    system = System(tmp_path)
    try:
        system.start(face_seconds=None)
        log = tmp_path / "piped.jsonl"
        out = decface(
            "face",
            "--headless",
            "--server",
            system.audio,
            "--ttsd",
            system.tts,
            "--frame-log",
            str(log),
            "--voice",
            "betty",
            timeout=90,
            stdin="Hello there.\n\nBob may come by.\n",
        )
        system.frame_log = log
        frames = system.frames()
    finally:
        system.stop()
    ids = sorted({f["utterance"] for f in frames if f["utterance"] is not None})
    assert len(ids) == 2, out
    phonemes = {f["phoneme"] for f in frames if f["utterance"] == ids[1]}
    assert {"B", "M"} <= phonemes
    # it ran until the second utterance had ended, then exited by itself
    last = max(f["t_used"] - f["t0"] for f in frames if f["utterance"] == ids[1])
    assert frames[-1]["utterance"] is None and frames[-1]["t_used"] > frames[-1]["t_read"]
    assert last > 0


@pytest.mark.long
@pytest.mark.timeout(300)
def test_a_minute_of_speech_with_a_stop_does_not_drift(tmp_path: Path) -> None:
    system = System(tmp_path)
    run_s = 58
    try:
        system.start(face_seconds=run_s + 120)  # a backstop: it ends after the speech
        start = system.now()
        rec = Recorder(system)
        said: list[Said] = []
        stopped: dict[int, int] = {}
        k = 0
        while system.now() < start + (run_s - 6) * 8000:
            # the sixth is the longest (two sentences, about 4 s), stopped half a second in: a
            # `decface say --stop` that is slow to start on a loaded machine still finds it
            # sounding.  Said through ttsd's client in this process (test_say_face_and_audio_
            # stay_in_sync runs `decface say`): a process each fell behind the speech at load 30
            (s,) = system.say_back_to_back(
                [SENTENCES[-1] if k == 5 else SENTENCES[k % len(SENTENCES)]]
            )
            k += 1
            said.append(s)
            if k == 6:  # stop one in the middle of a word
                while system.now() < s.t0 + 4000:
                    time.sleep(0.05)
                out = decface("say", "--stop", "--ttsd", system.tts, background=True)
                assert " at " in out, f"the stop found nothing sounding: {out!r}"
                stopped[s.id] = int(out.split(" at ")[1])
                time.sleep(1.0)  # the face rests before the next one
            rec.add(s)
        rec.join()
        _end_face_after(system, said)
        frames = system.frames()
        figures = _check(system, said, rec.heard, frames, stopped)
        # after the stop the face comes to rest until the next utterance starts
        ((sid, cut),) = stopped.items()
        after = [f for f in frames if cut + 1600 <= f["t_used"] < cut + 4000]
        nxt = next(x for x in said if x.t0 > cut)
        after = [f for f in after if f["t_used"] < nxt.t0]
        assert after and all(f["utterance"] is None for f in after)
    finally:
        system.stop()
    _report(tmp_path, figures)
    _assert_sync(figures, trend=True)
