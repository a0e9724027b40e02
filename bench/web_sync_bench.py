"""Lip sync of the face in a web browser, measured from outside; and the page's speed.

    python3 bench/web_sync_bench.py                        # 8 utterances, both sizes' fps
    python3 bench/web_sync_bench.py --utterances 20 --json web.json
    python3 bench/web_sync_bench.py --mode browser         # only /?audio=browser
    python3 bench/web_sync_bench.py --mode browser --size 1280x800
    python3 bench/web_sync_bench.py --pages 20                # and 20 pages at once, each mode
    python3 bench/web_sync_bench.py --pages 20 --utterances 0 # only the 20 pages

Starts, as a user does, ``decface server --device sounddevice --output pulse`` against a private
PulseAudio daemon with a null sink (bench/rig/pulse.py; the monitor captured by ``parec`` in a
process of its own), ``decface ttsd`` and ``decface web``, and opens the page in headless
Chromium (Debian's, driven by Playwright) in ``/?audio=server`` mode: the sound comes out of the
audio server's device, and the page draws each frame for the device time it estimates by round
trips.  Sentences rich in P/B/M are spoken through ttsd one at a time (the send timed); what was
shown is the page's own ``window.decface.frameLog()`` — each frame's expected on-screen time
(``performance.timeOrigin`` + the rAF timestamp + the display delay the page states) and its
lips' aperture — mapped onto CLOCK_MONOTONIC by timed evaluations (the fastest round trip kept).
The analysis is bench/av_sync_bench.py's: each utterance found in the capture, its bilabial
releases and vowel onsets fitted against the frames; lag > 0: the sound comes after the picture.

Also: page open → ``window.decface.ready``; text (``decface.say``) → first heard sample; frames
per second the page draws at 512×320 and at 1280×800 (software GL).  Targets, printed next to
the figures: |median lag| ≤ 15 ms (server mode), page open → ready ≤ 1 s, 60 frames/s at 512×320.

``/?audio=browser`` (the page's AudioContext is the sound device): Chromium itself plays into
the private sink (``PULSE_SERVER``; the audio server runs the loopback device, which nobody
hears), the page speaks its own text (``decface.say``, as its Speak button does), and the same
analysis runs on the monitor against its frame log; the device time → heard mapping that the
analysis uses only to find each utterance is the page's own (``decface.soundState()`` readings).
Targets: |median lag| ≤ 10 ms, |lag| p95 ≤ 20 ms.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


from bench import av_sync_bench as avb  # noqa: E402
from bench import avsync as av  # noqa: E402
from bench import many_pages as many  # noqa: E402
from bench import page_speed  # noqa: E402
from bench.browser_rig import CHROMIUM, MUTED, chromium_args  # noqa: E402
from bench.rig.processes import spawn_decface, wait_for_log  # noqa: E402
from bench.rig.pulse import missing_packages  # noqa: E402
from bench.rig.system import running_system  # noqa: E402

TARGETS = {"median_ms": 15.0, "ready_ms": 1000.0, "fps_512": 60.0}
BROWSER_TARGETS = {"median_ms": 10.0, "p95_ms": 20.0, "text_ms": 250.0}


def page_clock(page: Any) -> float:
    """Offset (ns) from the page's clock to CLOCK_MONOTONIC, by the fastest of 30 evaluations."""
    return many.page_offset(page, samples=30)


#: The page sizes whose frames/s are measured (the target names the first).
SIZES = ((512, 320), (1280, 800))


def frame_rates(browser: Any, url: str, fig: dict[str, Any]) -> None:
    """Frames/s at each of SIZES, with the blank WebGL floor and the CPU per frame
    (bench/page_speed.py), into ``fig`` (``fps_512``, ``fps_1280`` and ``frame_rates``)."""
    rates = [page_speed.frame_rate(browser, url, w, h) for w, h in SIZES]
    fig["frame_rates"] = rates
    for (w, _), r in zip(SIZES, rates, strict=True):
        fig[f"fps_{w}"] = r["face"]["fps"]


def speaking_rate(log: list[dict[str, Any]]) -> dict[str, float | None]:
    """Frames/s over the frame log (the sentences being spoken) and the share of gaps
    between frames longer than 1.5 refreshes of 60 Hz."""
    t = np.array([f["time_ms"] for f in log], dtype=np.float64)
    if len(t) < 2:
        return {"fps": None, "late": None}
    gaps = np.diff(t)
    return {
        "fps": 1000 * (len(t) - 1) / (t[-1] - t[0]),
        "late": float(np.mean(gaps > 1.5 * 1000 / 60)),
    }


def _launch(pw: Any, env: dict[str, str] | None = None) -> Any:
    return pw.chromium.launch(
        executable_path=CHROMIUM,
        headless=True,
        args=chromium_args(),
        ignore_default_args=MUTED,
        env=env,
    )


def startup_steps(page: Any) -> dict[str, float]:
    """The page's start-up steps (``window.decface.startup()``: ms from the navigation's start
    at which each was done)."""
    return {k: float(v) for k, v in page.evaluate("window.decface.startup()").items()}


def open_ready(browser: Any, url: str, size: tuple[int, int], fig: dict[str, Any]) -> None:
    """Page open -> ``window.decface.ready``, three fresh pages: the times and their steps."""
    ready_ms, steps = [], []
    for _ in range(3):
        p = browser.new_page(viewport={"width": size[0], "height": size[1]})
        t = time.monotonic()
        p.goto(url)
        p.evaluate("window.decface.ready")
        ready_ms.append(1000 * (time.monotonic() - t))
        steps.append(startup_steps(p))
        p.close()
    fig["ready_ms"] = ready_ms
    fig["startup_ms"] = {k: float(np.median([s[k] for s in steps if k in s])) for k in steps[-1]}


def run(
    n_utterances: int, tmp: Path, size: tuple[int, int] = (512, 320), pages: int = 0
) -> dict[str, Any]:
    import trio
    from playwright.sync_api import sync_playwright

    plan = avb.plan_utterances(n_utterances)
    fig: dict[str, Any] = {}
    # the rig's own headless face is not measured here: it ends after a few seconds, leaving
    # the CPU to the page
    with running_system("pulse", tmp, face_seconds=3) as rig:
        web_log = tmp / "web.log"
        web = spawn_decface(
            ["web", "--listen", "127.0.0.1:0", "--server", rig.audio, "--ttsd", rig.tts],
            web_log,
        )
        rig.procs.append(web)
        url = wait_for_log(web_log, r"decface web: open (\S+)", web, 60).group(1)
        with sync_playwright() as pw:
            browser = _launch(pw)
            if pages:
                pages_run = server_pages(browser, url, pages, rig.audio)
                sink_lat_pages = rig.pulse.sink_latency_us()  # type: ignore[union-attr]
                if not n_utterances:
                    rig.capture.stop()  # type: ignore[union-attr]
                    fig["pages"] = many.analyse(
                        pages_run,
                        rig.capture.chunks,  # type: ignore[union-attr]
                        pages_run.rate,
                        (sink_lat_pages or 0) / 1000,
                    )
                    browser.close()
                    return fig
            open_ready(browser, url, size, fig)  # page open -> ready, a fresh page each time
            fig["size"] = list(size)
            page = browser.new_page(viewport={"width": size[0], "height": size[1]})
            page.goto(url)
            page.evaluate("window.decface.ready")
            fig["display_delay_ms"] = page.evaluate("window.decface.displayDelayMs")
            offset_before = page_clock(page)
            t_start = time.monotonic()

            async def bounded() -> Any:
                with trio.fail_after(60 + 15 * n_utterances):
                    return await avb._drive(rig, plan, 0, True)

            rate, readings, spoken, clicks, sink_lat, info = trio.run(bounded)
            rig.capture.stop()  # type: ignore[union-attr]
            log = page.evaluate("window.decface.frameLog()")
            offset = (offset_before + page_clock(page)) / 2
            fig["page_clock_drift_ms"] = (page_clock(page) - offset_before) / 1e6
            page.close()  # alone from here: each open page draws its own frames
            fig["speaking"] = speaking_rate(log)
            frame_rates(browser, url, fig)
            browser.close()
        frames = np.array(
            [(f["time_ms"] * 1e6 + offset, float(f["aperture"])) for f in log], dtype=np.float64
        )
        session = avb.Session(
            "pulse",
            rate,
            readings,
            spoken,
            clicks,
            frames,
            rig.capture.chunks,  # type: ignore[union-attr]
            sink_lat,
            [],
            info,
            time.monotonic() - t_start,
        )
        fig["sync"] = avb.analyse(session)
        if pages:
            fig["pages"] = many.analyse(
                pages_run,
                rig.capture.chunks,  # type: ignore[union-attr]
                pages_run.rate,
                (sink_lat_pages or 0) / 1000,
            )
    return fig


def server_pages(browser: Any, url: str, n: int, audio: str) -> many.PagesRun:
    """``n`` server-mode pages at once (bench/many_pages.py), the sound card's clock read
    through the audio server."""
    from audioserver.blocking import BlockingAudioClient

    with BlockingAudioClient.connect(audio) as client:
        rate = int(client.get_time(0).rate)

        def device_clock() -> avb.Reading:
            r = client.get_time(0)
            return avb.Reading(r.time, r.monotonic_ns, r.latency)

        return many.drive(browser, url + "?audio=server", n, "server", device_clock, rate)


def run_browser(
    n_utterances: int,
    tmp: Path,
    ctx_rate: int | None = None,
    size: tuple[int, int] = (512, 320),
    pages: int = 0,
) -> dict[str, Any]:
    """The ``/?audio=browser`` figures: the page speaks; Chromium's sound is captured."""
    from playwright.sync_api import sync_playwright

    from bench.rig.processes import free_ports
    from bench.rig.pulse import MonitorCapture, pulse_daemon
    from facesynth.web.browser_sound import BROWSER_RATE

    plan = avb.plan_utterances(n_utterances)
    fig: dict[str, Any] = {}
    rate = BROWSER_RATE  # the sink's and the analysis' rate; the page's device runs at its own
    # the texts' references (synthesized here, to judge what was played) before any page is
    # open: synthesizing one is a burst of CPU that, on this 2-core machine, stalled the page
    # being measured between its sentences (an underrun in the silence)
    items = [(t, v, w, False) for t, v, w in plan]
    if plan:  # the warm-up sentence too, in the first sentence's voice (none with --utterances 0)
        items.insert(0, (avb.WARMUP, plan[0][1], plan[0][2], True))
    for text, voice, wpm, _ in items:
        avb._reference(text, voice, wpm, rate)
    audio, tts, webp = free_ports(3)
    procs = []
    try:
        with pulse_daemon(tmp, rate=rate) as pa:
            for name, argv, ready in (
                (
                    "server",
                    ["server", "--device", "loopback", "--listen", f"127.0.0.1:{audio}"],
                    r"listening on",
                ),
                (
                    "ttsd",
                    ["ttsd", "--listen", f"127.0.0.1:{tts}", "--server", f"127.0.0.1:{audio}"],
                    r"ttsd listening",
                ),
                (
                    "web",
                    [
                        "web",
                        "--listen",
                        f"127.0.0.1:{webp}",
                        "--server",
                        f"127.0.0.1:{audio}",
                        "--ttsd",
                        f"127.0.0.1:{tts}",
                    ],
                    r"decface web: open (\S+)",
                ),
            ):
                log = tmp / f"{name}.log"
                procs.append(spawn_decface(argv, log))
                m = wait_for_log(log, ready, procs[-1], 60)
            url = m.group(1) + "?audio=browser" + (f"&rate={ctx_rate}" if ctx_rate else "")
            if pages:  # the many pages first, in a Chromium and a capture of their own
                with sync_playwright() as pw, MonitorCapture(pa, tmp / "pages_cap.bin") as pcap:
                    browser = _launch(pw, env={**os.environ, **pa.env})
                    pages_run = many.drive(browser, url, pages, "browser")
                    sink_us = pa.sink_latency_us()
                    browser.close()
                fig["pages"] = many.analyse(pages_run, pcap.chunks, rate, (sink_us or 0) / 1000)
                if not n_utterances:
                    return fig
            with sync_playwright() as pw, MonitorCapture(pa, tmp / "browser_cap.bin") as cap:
                browser = _launch(pw, env={**os.environ, **pa.env})
                open_ready(browser, url, size, fig)
                fig["size"] = list(size)
                page = browser.new_page(viewport={"width": size[0], "height": size[1]})
                page.goto(url)
                page.evaluate("window.decface.ready")
                offset_before = page_clock(page)
                dev_rate = page.evaluate("window.decface.soundState().rate")
                fig["device_rate"] = dev_rate
                fig["context_rate"] = page.evaluate("window.decface.soundState().contextRate")
                readings: list[avb.Reading] = []
                spoken: list[avb.Spoken] = []
                sink_lat: list[int] = []

                # (device frame heard, underrun frames so far) at each reading: where the
                # underruns fell, in speech or in the silence between
                dry: list[tuple[float, int]] = []
                utterances: list[tuple[int, int]] = []  # (t0, frames), device frames

                def reading() -> None:
                    st = page.evaluate("window.decface.soundState()")
                    if st and st["heard"] is not None:
                        dry.append((float(st["heard"]), int(st["underrun"])))
                        mono = round(st["time_ms"] * 1e6 + offset_before)
                        at = round(st["heard"] * rate / dev_rate)  # in the analysis' frames
                        readings.append(avb.Reading(at, mono, 0))

                t_start = time.monotonic()
                for text, voice, wpm, warm in items:
                    reading()
                    send_ns = time.monotonic_ns()
                    said = page.evaluate(
                        "([t, v, r]) => window.decface.say(t, {voice: v, rate: r})",
                        [text, voice, wpm],
                    )
                    ref = avb._reference(text, voice, wpm, rate)[0]
                    if abs(said["frames"] * rate / dev_rate - len(ref.samples)) > 2:
                        raise RuntimeError(f"the page played {said['frames']} frames of {text!r}")
                    # t0 in the analysis' frames (the page's device runs at dev_rate)
                    moved = {"t0": round(said["t0"] * rate / dev_rate), "frames": len(ref.samples)}
                    spoken.append(avb.Spoken(text, voice, wpm, send_ns, moved, warm))
                    utterances.append((int(said["t0"]), int(said["frames"])))
                    until = time.monotonic() + said["frames"] / dev_rate + avb.GAP_S + 0.3
                    while time.monotonic() < until:
                        reading()
                        time.sleep(0.1)
                    us = pa.sink_latency_us()
                    if us is not None:
                        sink_lat.append(us)
                log = page.evaluate("window.decface.frameLog()")
                state = page.evaluate("window.decface.soundState()")
                offset = (offset_before + page_clock(page)) / 2
                fig["page_clock_drift_ms"] = (page_clock(page) - offset_before) / 1e6
                fig["underrun_frames"] = state["underrun"]
                fig["underrun_in_speech"] = underruns_in_speech(dry, utterances)
                fig["output_latency_ms"] = state["outputLatencyMs"]
                fig["display_delay_ms"] = page.evaluate("window.decface.displayDelayMs")
                fig["lead_ms"] = device_lead_ms(audio, state["device"])
                page.close()
                fig["speaking"] = speaking_rate(log)
                frame_rates(browser, url, fig)
                browser.close()
            frames = np.array(
                [(f["time_ms"] * 1e6 + offset, float(f["aperture"])) for f in log],
                dtype=np.float64,
            )
            session = avb.Session(
                "pulse",
                rate,
                readings,
                spoken,
                [],
                frames,
                cap.chunks,
                sink_lat,
                [],
                {},
                time.monotonic() - t_start,
            )
            fig["sync"] = avb.analyse(session)
    finally:
        for proc in procs[::-1]:
            proc.kill()
            proc.wait(10)
    return fig


def underruns_in_speech(dry: list[tuple[float, int]], utterances: list[tuple[int, int]]) -> int:
    """Underrun frames that came, between two readings (device frame heard, underrun frames
    so far), while an utterance sounded (its [T0, T0 + frames) in device frames met the
    readings' span): a gap heard in the speech, not in the silence between."""
    frames = 0
    for (h0, u0), (h1, u1) in zip(dry, dry[1:], strict=False):
        if u1 > u0 and any(h0 < t0 + n and h1 >= t0 for t0, n in utterances):
            frames += u1 - u0
    return frames


def device_lead_ms(audio_port: int, device: int) -> float:
    """The lead (ms) a browser-mode page's device has now (the adaptive lead)."""
    from audioserver.blocking import BlockingAudioClient

    with BlockingAudioClient.connect(f"127.0.0.1:{audio_port}") as client:
        info = client.list_devices()[device]
    return 1000 * float(info["lead_frames"]) / float(info["rate"])


def report_startup(fig: dict[str, Any]) -> str:
    steps = sorted(fig.get("startup_ms", {}).items(), key=lambda kv: kv[1])
    return "  start-up steps (median ms from navigation): " + ", ".join(
        f"{k} {v:.0f}" for k, v in steps
    )


def report_browser(fig: dict[str, Any]) -> str:
    sync = fig["sync"]
    lag = sync["lag"]
    return "\n".join(
        [
            "web page, /?audio=browser (the page's AudioContext is the sound device: Chromium's "
            f"sound in a PulseAudio null sink; device at {fig['device_rate']} Hz, played by the "
            f"worklet at the AudioContext's {fig['context_rate']} Hz; output "
            f"latency {fig['output_latency_ms']:.1f} ms "
            f"as the page reads it; display delay {fig['display_delay_ms']:.1f} ms)",
            f"  lag (heard time - frame time, + = sound later) over {sync['utterances']} "
            f"utterances ({sync['utterances_missed']} not found), {lag['count']} events: "
            f"median {av_f(lag['median_ms'])} ms (target |median| <= "
            f"{BROWSER_TARGETS['median_ms']:g}), |lag| p95 {av_f(lag['p95_abs_ms'])} ms "
            f"(target <= {BROWSER_TARGETS['p95_ms']:g}), max {av_f(lag['max_abs_ms'])} ms",
            f"  text -> first heard sample (decface.say -> heard): median "
            f"{av_f(sync['text_to_heard']['median_ms'])} ms (target <= "
            f"{BROWSER_TARGETS['text_ms']:g}), p95 {av_f(sync['text_to_heard']['p95_ms'])} ms",
            f"  page open -> ready (audio running): median {np.median(fig['ready_ms']):.0f} ms "
            f"(target <= {TARGETS['ready_ms']:g}; "
            f"{', '.join(f'{x:.0f}' for x in fig['ready_ms'])}); underrun frames "
            f"{fig['underrun_frames']} ({fig.get('underrun_in_speech', '-')} of them while "
            f"speech sounded); adaptive lead at the end {fig['lead_ms']:.0f} ms",
            report_startup(fig),
            *frames_report("browser", fig),
        ]
    )


def frames_report(mode: str, fig: dict[str, Any]) -> list[str]:
    """The frames/s lines of one mode."""
    sp = fig["speaking"]
    spoken = (
        "-"
        if sp["fps"] is None or sp["late"] is None
        else f"{sp['fps']:.1f} frames/s, {100 * sp['late']:.0f}% of them late"
    )
    return [
        f"  frames/s drawn: {fig['fps_512']:.1f} at 512x320 (target {TARGETS['fps_512']:g} "
        f"steady), {fig['fps_1280']:.1f} at 1280x800; while the sentences were spoken "
        f"(512x320): {spoken}",
        *page_speed.report(mode, fig["frame_rates"]),
    ]


def report(fig: dict[str, Any]) -> str:
    sync = fig["sync"]
    lag = sync["lag"]
    lines = [
        "web page, /?audio=server (sound from the audio server's PulseAudio null sink; the page "
        f"states a display delay of {fig['display_delay_ms']:.1f} ms)",
        f"  lag (heard time - frame time, + = sound later) over {sync['utterances']} utterances "
        f"({sync['utterances_missed']} not found), {lag['count']} events: "
        f"median {av_f(lag['median_ms'])} ms (target |median| <= {TARGETS['median_ms']:g}), "
        f"|lag| p95 {av_f(lag['p95_abs_ms'])} ms, max {av_f(lag['max_abs_ms'])} ms",
        f"  text -> first heard sample (ttsd speak sent -> heard): median "
        f"{av_f(sync['text_to_heard']['median_ms'])} ms, p95 "
        f"{av_f(sync['text_to_heard']['p95_ms'])} ms",
        f"  page open -> ready: median {np.median(fig['ready_ms']):.0f} ms "
        f"(target <= {TARGETS['ready_ms']:g}; {', '.join(f'{x:.0f}' for x in fig['ready_ms'])})",
        report_startup(fig),
        *frames_report("server", fig),
    ]
    return "\n".join(lines)


def av_f(x: Any) -> str:
    return "-" if x is None else f"{x:+.1f}"


def print_mode(fig: dict[str, Any], single: Callable[[dict[str, Any]], str]) -> None:
    """A mode's figures: the single page's (``single``), then the many pages'."""
    if "sync" in fig:
        print(single(fig))
    if "pages" in fig:
        print(many.report(fig["pages"]))


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--utterances",
        type=int,
        default=8,
        help="the single page's utterances (0 with --pages: only the many pages' figures)",
    )
    ap.add_argument("--json", type=Path, help="write the figures to this file")
    ap.add_argument(
        "--context-rate",
        type=int,
        help="browser mode: the page's device rate (default 16000, ttsd's own)",
    )
    ap.add_argument(
        "--mode", choices=("both", "server", "browser"), default="both", help="which page mode"
    )
    ap.add_argument(
        "--size",
        default="512x320",
        help="the measured page's viewport, WxH (e.g. 1280x800; default 512x320)",
    )
    ap.add_argument(
        "--pages",
        type=int,
        default=0,
        help="also N pages at once in each mode, each speaking its own text (e.g. 20): each "
        "page's lateness against the sound heard (bench/many_pages.py)",
    )
    args = ap.parse_args(argv)
    missing = missing_packages(capture=True)
    if missing or not os.path.exists(CHROMIUM):
        print(f"skipped: needs {', '.join(missing) or CHROMIUM}")
        return 0
    w, _, h = args.size.partition("x")
    size = (int(w), int(h))
    fig: dict[str, Any] = {}
    if args.mode in ("both", "server"):
        with tempfile.TemporaryDirectory(prefix="web_sync_") as tmp:
            fig["server"] = run(args.utterances, Path(tmp), size, args.pages)
        print_mode(fig["server"], report)
    if args.mode in ("both", "browser"):
        with tempfile.TemporaryDirectory(prefix="web_sync_browser_") as tmp:
            fig["browser"] = run_browser(
                args.utterances, Path(tmp), args.context_rate, size, args.pages
            )
        print_mode(fig["browser"], report_browser)
    if args.json:
        args.json.write_text(json.dumps(avb._jsonable(fig), indent=1) + "\n")
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs")
    return 0


__all__ = ["av", "main"]

if __name__ == "__main__":
    sys.exit(main())
