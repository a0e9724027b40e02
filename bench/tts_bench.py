#!/usr/bin/env python3
"""Speed of ttsd's synthesis: real-time factor and text-to-first-audio latency.

* real-time factor (RTF) = synthesis time / audio time for a 100-word paragraph through
  :func:`ttsd.api.synthesize` (median of ``--runs``), with the time split by stage
  (front end, parameter tracks, Klatt synthesizer);
* latency = time from calling :func:`ttsd.api.stream` to its first audio chunk (median),
  after :func:`ttsd.api.preload`.

Targets: RTF <= 0.01 (stretch 0.002), latency <= 30 ms.

A neural voice (``--voice joe``, or ``--daemon`` with any voice) is measured in the daemon, as
a user meets it: a loopback audio server and ``decface ttsd --voice VOICE`` as processes, the
paragraph through ttsd's ``synthesize`` op (RTF = time to the last audio event / audio time),
text to first audio as the time from the request to the first audio event of ``synthesize`` and
to the ``utterance`` event of ``speak`` (announced just before the first samples are played),
and the daemon's resident memory (VmRSS, and its peak VmHWM) after the runs (before the
baseline's, which load the Klatt voices into it); Klatt paul in the same daemon is the
baseline; and the same paragraph through ``ttsd.api.synthesize`` in the bench's own process
(the daemon's code without its lowered thread priority).  Also CPU seconds the daemon spent per
second of speech, and its CPU time from the
request to the first audio (all its threads; /proc's 10 ms ticks): the figures least moved by
other load on a shared machine.  Targets for joe: RTF <= 0.1 on 2 cores, first audio <= 150 ms,
<= 400 MB resident.

    python3 bench/tts_bench.py [--runs 7] [--voice paul] [--sample-rate 8000]
    python3 bench/tts_bench.py --voice joe [--runs 5]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

#: 100 words of plain prose (written for this benchmark).
PARAGRAPH = (
    "The old lighthouse stood at the edge of the harbor for more than a century. Every night "
    "the keeper climbed the narrow stairs, trimmed the wick, and watched the beam sweep across "
    "the dark water. Ships from distant ports relied on that steady light to find the channel "
    "between the rocks. When storms rolled in from the west, he stayed awake until dawn, "
    "listening to the wind and counting the waves that broke against the wall. Years later, "
    "an automatic lamp replaced him, but the people of the town still tell stories about the "
    "quiet man who never missed a single night."
)
#: A typical single sentence for the latency figure.
SENTENCE = "Please check the results before the meeting starts."


def _median_time(fn: Callable[[], object], runs: int) -> float:
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def first_audio_latency(text: str, runs: int, **kw: Any) -> float:
    """Median seconds from calling api.stream to its first AudioChunk."""
    from ttsd import api

    out = []
    for _ in range(runs):
        t0 = time.perf_counter()
        gen = api.stream(text, **kw)
        for chunk in gen:
            if isinstance(chunk, api.AudioChunk):
                out.append(time.perf_counter() - t0)
                break
        gen.close()
    return statistics.median(out)


def stage_times(text: str, runs: int, voice: str, sample_rate: int) -> dict[str, float]:
    """Median seconds per stage over the paragraph's sentences."""
    from ttsd import frontend
    from ttsd.klatt.synth import KlattSynth
    from ttsd.tracks import build_frames
    from ttsd.voices import get_voice

    v = get_voice(voice)
    sentences = frontend.split_sentences(text)
    utts = [frontend.analyze(s, voice=voice, sample_rate=sample_rate) for s in sentences]
    frames = [build_frames(u, v) for u in utts]

    def run_frontend() -> None:
        for s in sentences:
            frontend.analyze(s, voice=voice, sample_rate=sample_rate)

    def run_tracks() -> None:
        for u in utts:
            build_frames(u, v)

    def run_synth() -> None:
        synth = KlattSynth(sample_rate, v)
        for f in frames:
            synth.process(f)

    return {
        "front end": _median_time(run_frontend, runs),
        "tracks": _median_time(run_tracks, runs),
        "synthesizer": _median_time(run_synth, runs),
    }


def _memory_mb(pid: int) -> tuple[float, float]:
    """(VmRSS, VmHWM) of process ``pid``, MB."""
    fields = dict(
        line.split(":", 1) for line in Path(f"/proc/{pid}/status").read_text().splitlines()
    )
    return tuple(int(fields[k].split()[0]) / 1024 for k in ("VmRSS", "VmHWM"))  # type: ignore[return-value]


def _cpu_s(pid: int) -> float:
    """CPU seconds (user + system, all threads) process ``pid`` has used."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


async def _daemon_runs(
    address: str, voice: str, runs: int, sample_rate: int, pid: int
) -> dict[str, float]:
    """RTF and first-audio figures of ``voice`` through the daemon at ``address`` (process
    ``pid``): medians, and the fastest first audio (the least disturbed by other load)."""
    import trio

    from ttsd.client import TtsClient

    host, port = address.rsplit(":", 1)
    out: dict[str, list[float]] = {
        "rtf": [],
        "cpu_rtf": [],
        "synth_first": [],
        "synth_first_cpu": [],
        "speak_first": [],
    }
    async with (
        TtsClient.connect(host, int(port), client_name="bench") as tts,
        TtsClient.connect(host, int(port), client_name="bench-face") as face,
    ):
        await tts.synthesize("Ready.", voice=voice, sample_rate=sample_rate)  # warm
        for _ in range(runs):
            t0, cpu0 = time.perf_counter(), _cpu_s(pid)
            got = await tts.synthesize(PARAGRAPH, voice=voice, sample_rate=sample_rate)
            audio_s = len(got.samples) / sample_rate
            out["rtf"].append((time.perf_counter() - t0) / audio_s)
            out["cpu_rtf"].append((_cpu_s(pid) - cpu0) / audio_s)
        for _ in range(max(runs, 9)):
            # the first audio event, seen as it arrives (on_chunk runs while the reply streams)
            first: list[float] = []

            def on_chunk(name: str, _body: dict[str, Any], first: list[float] = first) -> None:
                if name == "audio" and not first:
                    first += [time.perf_counter(), _cpu_s(pid)]

            t0, cpu0 = time.perf_counter(), _cpu_s(pid)
            await tts.synthesize(SENTENCE, voice=voice, sample_rate=sample_rate, on_chunk=on_chunk)
            out["synth_first"].append(first[0] - t0)
            out["synth_first_cpu"].append(first[1] - cpu0)
        await face.subscribe()
        announced: dict[int, float] = {}

        async def listen() -> None:
            async for name, body in face.events():
                if name == "utterance":
                    announced[body["id"]] = time.perf_counter()

        async with trio.open_nursery() as nursery:
            nursery.start_soon(listen)
            for _ in range(max(runs, 9)):
                t0 = time.perf_counter()
                reply = await tts.speak(SENTENCE, voice=voice)  # returns once it has played
                with trio.fail_after(5):
                    while reply["id"] not in announced:
                        await trio.sleep(0.01)
                out["speak_first"].append(announced[reply["id"]] - t0)
            nursery.cancel_scope.cancel()
    figures = {k: statistics.median(v) for k, v in out.items()}
    figures["synth_first_min"] = min(out["synth_first"])
    figures["speak_first_min"] = min(out["speak_first"])
    return figures


def daemon_bench(voice: str, runs: int, sample_rate: int, baseline: str = "paul") -> None:
    """The daemon figures of ``voice`` (and of ``baseline`` in the same daemon)."""
    import tempfile

    import trio

    from bench.rig.processes import start_server, start_ttsd, stop_processes

    words = len(PARAGRAPH.split())
    with tempfile.TemporaryDirectory(prefix="decface-tts-bench-") as tmp_name:
        tmp = Path(tmp_name)
        procs = []
        try:
            srv, audio = start_server(tmp)
            procs.append(srv)
            t0 = time.perf_counter()
            tts, address = start_ttsd(tmp, audio, ["--voice", voice], timeout=120)
            procs.append(tts)
            start_s = time.perf_counter() - t0
            rss_start, _ = _memory_mb(tts.pid)
            figures = {voice: trio.run(_daemon_runs, address, voice, runs, sample_rate, tts.pid)}
            rss, peak = _memory_mb(tts.pid)  # before the baseline loads the Klatt voices
            if baseline != voice:
                figures[baseline] = trio.run(
                    _daemon_runs, address, baseline, runs, sample_rate, tts.pid
                )
            rss_both, peak_both = _memory_mb(tts.pid)
        finally:
            stop_processes(procs)
    load = os.getloadavg()
    print(
        f"ttsd --voice {voice} (a process, loopback audio server), {sample_rate} Hz, "
        f"{os.cpu_count()} cores, load average {load[0]:.1f} {load[1]:.1f}"
    )
    print(f"daemon start (model loaded, warmed): {start_s:.1f} s, resident {rss_start:.0f} MB")
    for v, f in figures.items():
        print(
            f"{v:8s} paragraph ({words} words): RTF {f['rtf']:.3f}, CPU-s per audio-s "
            f"{f['cpu_rtf']:.3f} (medians of {runs}); text to first audio: synthesize "
            f"{f['synth_first'] * 1e3:.0f} ms (fastest {f['synth_first_min'] * 1e3:.0f}; "
            f"daemon CPU {f['synth_first_cpu'] * 1e3:.0f} ms), "
            f"speak {f['speak_first'] * 1e3:.0f} ms (fastest {f['speak_first_min'] * 1e3:.0f})"
        )
    print(
        f"ttsd resident after the {voice} runs: {rss:.0f} MB (peak {peak:.0f} MB); "
        f"after the {baseline} runs too: {rss_both:.0f} MB (peak {peak_both:.0f} MB)"
    )
    wall, cpu = in_process_rtf(voice, runs, sample_rate)
    print(
        f"{voice} in this process (ttsd.api.synthesize, no daemon, the synthesis thread not "
        f"lowered in priority): RTF {wall:.3f}, CPU-s per audio-s {cpu:.3f} (medians of {runs})"
    )
    print("targets (joe): RTF <= 0.1, first audio <= 150 ms, <= 400 MB resident")


def in_process_rtf(voice: str, runs: int, sample_rate: int) -> tuple[float, float]:
    """The paragraph through :func:`ttsd.api.synthesize` here: (RTF, CPU-s per audio-s),
    medians.  The daemon runs the same code in a worker thread at a lower priority
    (``DaemonConfig.synth_nice``), which other load on a shared machine then slows."""
    from ttsd import api

    api.preload(voice)
    walls, cpus = [], []
    for _ in range(runs):
        t0, c0 = time.perf_counter(), os.times()
        speech = api.synthesize(PARAGRAPH, voice=voice, sample_rate=sample_rate)
        c1 = os.times()
        walls.append((time.perf_counter() - t0) / speech.duration_s)
        cpus.append((c1.user + c1.system - c0.user - c0.system) / speech.duration_s)
    return statistics.median(walls), statistics.median(cpus)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=7)
    ap.add_argument("--voice", default="paul")
    ap.add_argument("--sample-rate", type=int, default=8000)
    ap.add_argument(
        "--daemon", action="store_true", help="measure in the daemon (a neural voice always is)"
    )
    args = ap.parse_args(argv)
    from ttsd import api, neural

    if args.daemon or neural.is_neural(args.voice):
        daemon_bench(args.voice.strip().lower(), args.runs, args.sample_rate)
        return 0

    t0 = time.perf_counter()
    api.preload()
    preload_s = time.perf_counter() - t0
    words = len(PARAGRAPH.split())
    speech = api.synthesize(PARAGRAPH, voice=args.voice, sample_rate=args.sample_rate)
    audio_s = speech.duration_s
    synth_s = _median_time(
        lambda: api.synthesize(PARAGRAPH, voice=args.voice, sample_rate=args.sample_rate), args.runs
    )
    stages = stage_times(PARAGRAPH, args.runs, args.voice, args.sample_rate)
    kw = dict(voice=args.voice, sample_rate=args.sample_rate)
    lat_sentence = first_audio_latency(SENTENCE, max(args.runs, 15), **kw)
    lat_paragraph = first_audio_latency(PARAGRAPH, max(args.runs, 15), **kw)

    print(f"preload: {preload_s * 1e3:.0f} ms")
    print(
        f"paragraph: {words} words, {audio_s:.2f} s of audio at {args.sample_rate} Hz, "
        f"voice {args.voice}"
    )
    print(f"synthesis time (median of {args.runs}): {synth_s * 1e3:.1f} ms")
    print(f"real-time factor: {synth_s / audio_s:.4f}   (target <= 0.01, stretch 0.002)")
    for name, sec in stages.items():
        print(f"  {name:12s} {sec * 1e3:7.1f} ms   RTF {sec / audio_s:.4f}")
    print(
        f"text-to-first-audio latency (median): sentence {lat_sentence * 1e3:.1f} ms, "
        f"paragraph {lat_paragraph * 1e3:.1f} ms   (target <= 30 ms)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
