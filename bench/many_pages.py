"""Many pages at once (``bench/web_sync_bench.py --pages N``): how late each page's frames were
against the sound that was heard.

N pages open at once in one headless Chromium, each in a window of its own (a background tab
draws no frames), and each page speaks its own text at once (a sentence of
:data:`bench.av_sync_bench.SENTENCES` in one of the Klatt voices, so that no two are alike).

* ``/?audio=server``: the pages are N remote faces of the one sound card; ttsd plays their
  texts one after another on it, and every page shows every text.
* ``/?audio=browser``: each page is a sound device of its own and plays its own text at once;
  the N voices mix in the one PulseAudio sink.

Each utterance is found in the captured monitor (normalized cross-correlation with the same
text synthesized here, near where its device said it would be heard), so ``heard(u)`` — the
CLOCK_MONOTONIC instant its first sample was heard — comes from outside the page.  A frame of
the page's ``window.decface.frameLog()`` is on screen at ``time_ms`` (mapped onto
CLOCK_MONOTONIC by timed evaluations) and shows utterance time ``local_s``; its **lateness** is

    (time − heard(u)) − local_s

(ms; + = the face shows an earlier moment than the one being heard: the face is late).  A page
is **late** when the median of its frames' lateness is beyond the mode's single-page target
(|median| > 10 ms in browser mode, 15 ms in server mode) or their |lateness| p95 beyond twice it.
Also per page: frames/s while the texts were heard and the share of refreshes (60 Hz) it
missed, and in browser mode its device's underrun frames.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bench import av_sync_bench as avb
from bench import avsync as av

#: Each page's viewport.
PAGE_SIZE = (512, 320)
#: The most a page's promise (ready, say) may take (ms), and the whole wait for the sound (s).
WAIT_MS = 120_000
SOUND_WAIT_S = 180.0
#: Per mode: a page is late beyond this |median| lateness (ms; the single-page target), or
#: beyond twice it at the p95 of |lateness|.
LATE_MEDIAN_MS = {"browser": 10.0, "server": 15.0}
#: The least cross-correlation score of an utterance found in the capture: one voice alone
#: (server mode), or one of N at once in the sink (browser mode: each is about 1/sqrt(N) of the
#: mix's power, so a clean match scores about that).
MIN_SCORE_ALONE = avb.MIN_SCORE
MIN_SCORE_MIXED = 0.08
#: The Klatt voices the pages speak in, in turn.
VOICES = ("paul", "betty", "harry", "frank", "dennis", "kit", "ursula", "wendy")
AWAIT_JS = """([name, ms]) => Promise.race([
  name === "ready"  // (the page's modules may not have run yet: its load is not waited for)
    ? new Promise((resolve) => {
      const t = () => (window.decface ? resolve(window.decface.ready) : setTimeout(t, 50));
      t();
    })
    : window.said,
  new Promise((_, reject) => setTimeout(() => reject(new Error(`no ${name} in ${ms} ms`)), ms)),
])"""
SAY_JS = """([t, v, r]) => {
  window.said = window.decface.say(t, {voice: v, rate: r}).catch((e) => ({error: String(e)}));
}"""
NOW_JS = "performance.timeOrigin + performance.now()"


def say(line: str, t_start: float) -> None:
    """A progress line on stderr (the run takes minutes on a loaded machine)."""
    print(f"  [{time.monotonic() - t_start:6.1f} s] {line}", file=sys.stderr, flush=True)


def page_offset(page: Any, samples: int = 8) -> float:
    """ns from the page's clock (epoch ms: timeOrigin + now()) to CLOCK_MONOTONIC
    (mono_ns = page_ms · 1e6 + offset), by the fastest of ``samples`` timed evaluations."""
    best: tuple[int, float] | None = None
    for _ in range(samples):
        a = time.monotonic_ns()
        ms = float(page.evaluate(NOW_JS))
        b = time.monotonic_ns()
        if best is None or b - a < best[0]:
            best = (b - a, (a + b) / 2 - ms * 1e6)
    assert best is not None
    return best[1]


@dataclass
class PageRun:
    """One page of the run: what it said, its clock's offset, its frames and sound state."""

    text: str
    voice: str
    wpm: float
    said: dict[str, Any] | None = None
    offset_ns: float = 0.0
    log: list[dict[str, Any]] = field(default_factory=list)
    #: browser mode: (CLOCK_MONOTONIC ns, device frame heard) readings of the page's own clock
    heard: list[tuple[float, float]] = field(default_factory=list)
    device_rate: int = 0
    underrun: int | None = None
    stats: dict[str, Any] = field(default_factory=dict)

    @property
    def spoken(self) -> bool:
        return self.said is not None and "error" not in self.said


@dataclass
class PagesRun:
    """What the run produced, for :func:`analyse`."""

    mode: str
    pages: list[PageRun]
    #: server mode: the sound card's clock readings (device frame, CLOCK_MONOTONIC ns)
    readings: list[avb.Reading] = field(default_factory=list)
    rate: int = 0
    open_s: float = 0.0
    wall_s: float = 0.0


def plan(n: int) -> list[tuple[str, str, float]]:
    """Page i's (text, voice, words per minute)."""
    sentences = avb.SENTENCES
    return [
        (sentences[i % len(sentences)], VOICES[i % len(VOICES)], avb.RATE_WPM) for i in range(n)
    ]


def drive(
    browser: Any,
    url: str,
    n: int,
    mode: str,
    device_clock: Callable[[], avb.Reading] | None = None,
    device_rate: int = 0,
) -> PagesRun:
    """Open ``n`` pages of ``url`` (its ``?audio=`` is ``mode``), have each say its own text at
    once, wait until every text was heard, and take each page's frame log.  ``device_clock``
    (server mode): a reading of the sound card's clock, which runs at ``device_rate`` Hz."""
    t_start = time.monotonic()
    runs = [PageRun(*p) for p in plan(n)]
    pages = [
        browser.new_page(viewport={"width": PAGE_SIZE[0], "height": PAGE_SIZE[1]}) for _ in runs
    ]
    try:
        for page in pages:  # all load at once: each goto waits only for the response
            page.goto(url, wait_until="commit")
        for page in pages:
            page.evaluate(AWAIT_JS, ["ready", WAIT_MS])
        say(f"{n} pages ready", t_start)
        run = PagesRun(mode, runs, rate=device_rate, open_s=time.monotonic() - t_start)
        for page, r in zip(pages, runs, strict=True):
            r.offset_ns = page_offset(page)

        # the clocks are read all along (a loaded machine may play a text before its page hears
        # it was accepted; a device clock may jump): each text is looked for near a reading
        def read(page: Any, r: PageRun) -> None:
            if device_clock is not None:
                run.readings.append(device_clock())
            else:
                _read_page(page, r)

        for page, r in zip(pages, runs, strict=True):
            page.evaluate(SAY_JS, [r.text, r.voice, r.wpm])
            read(page, r)
        for page, r in zip(pages, runs, strict=True):
            r.said = page.evaluate(AWAIT_JS, ["said", WAIT_MS])
            read(page, r)
        say(f"{n} texts accepted", t_start)
        if mode == "server":
            assert device_clock is not None
            _wait_server(run, device_clock)
        else:
            _wait_browser(run, pages)
        say("all heard", t_start)
        time.sleep(0.3)  # the last frames of the last words
        for page, r in zip(pages, runs, strict=True):
            r.log = page.evaluate("window.decface.frameLog()")
            r.stats = page.evaluate("window.decface.frameStats()")
            r.offset_ns = (r.offset_ns + page_offset(page)) / 2
            if mode == "browser":
                r.underrun = int(page.evaluate("window.decface.soundState().underrun"))
    finally:
        for page in pages:
            page.close()
    run.wall_s = time.monotonic() - t_start
    return run


def _said(run: PagesRun) -> list[dict[str, Any]]:
    """The replies of the pages whose text was accepted."""
    return [r.said for r in run.pages if r.said is not None and "error" not in r.said]


def _wait_server(run: PagesRun, device_clock: Callable[[], avb.Reading]) -> None:
    """Until the last text has been heard on the sound card (its clock's readings kept)."""
    rate = run.rate
    end = max((int(s["t0"]) + int(s["frames"]) for s in _said(run)), default=0)
    until = time.monotonic() + SOUND_WAIT_S
    while time.monotonic() < until:
        reading = device_clock()
        run.readings.append(reading)
        if reading.time > end + rate // 4:
            return
        time.sleep(0.2)


def _wait_browser(run: PagesRun, pages: list[Any]) -> None:
    """Until each page has played its own text on its own device (each device its own clock),
    with readings of each page's clock (the device frame heard at a page time)."""
    waiting = {i for i, r in enumerate(run.pages) if r.spoken}
    until = time.monotonic() + SOUND_WAIT_S
    while waiting and time.monotonic() < until:
        for i in sorted(waiting):
            r = run.pages[i]
            heard = _read_page(pages[i], r)
            assert r.said is not None
            if heard is not None and heard > int(r.said["t0"]) + int(r.said["frames"]):
                waiting.discard(i)
        time.sleep(0.2)


def _read_page(page: Any, r: PageRun) -> float | None:
    """A reading of a browser-mode page's clock (kept in ``r.heard``): the device frame heard."""
    st = page.evaluate("window.decface.soundState()")
    if not st or st["heard"] is None:
        return None
    r.device_rate = int(st["rate"])
    r.heard.append((st["time_ms"] * 1e6 + r.offset_ns, float(st["heard"])))
    return float(st["heard"])


def _expected_browser(r: PageRun, t0: int) -> int | None:
    """CLOCK_MONOTONIC ns at which device frame ``t0`` of the page's device was to be heard,
    by the page's reading nearest it."""
    if not r.heard or not r.device_rate:
        return None
    mono, heard = min(r.heard, key=lambda mh: abs(mh[1] - t0))
    return round(mono + (t0 - heard) * 1e9 / r.device_rate)


def analyse(
    run: PagesRun, chunks: list[tuple[int, bytes]], rate: int, sink_ms: float
) -> dict[str, Any]:
    """The figures of a run (ms): each utterance found in the capture (``chunks`` of the sink's
    monitor at ``rate`` Hz; ``sink_ms`` added: the heard time), each page's frames against the
    utterances it showed."""
    cap = av.capture_from_chunks(chunks, rate)
    heard_cap = av.Capture(cap.samples, rate, cap.t0_ns + round(sink_ms * 1e6))
    mapper = avb._Mapper(run.readings, run.rate) if run.readings else None
    mixed = run.mode == "browser"
    # each utterance: where it was heard, and its length (s)
    heard: dict[int, tuple[int, float]] = {}
    found: list[dict[str, Any]] = []
    for r in run.pages:
        if not r.spoken:
            continue
        assert r.said is not None
        utt, t0 = int(r.said["utterance"]), int(r.said["t0"])
        speech = avb._reference(r.text, r.voice, r.wpm, rate)[0]
        if mapper is not None:
            expected: int | None = mapper.nearest(t0)
        else:
            expected = _expected_browser(r, t0)
        score = 0.0
        start = 0
        if expected is not None:
            half = round((avb.SEARCH_S + 0.3) * 1e9)
            win = heard_cap.window(
                expected - half, expected + half + len(speech.samples) * 10**9 // rate
            )
            try:
                start, score = av.locate(
                    win, speech.samples, rate, near_ns=expected, search_s=avb.SEARCH_S
                )
            except ValueError:
                score = 0.0
        ok = score >= (MIN_SCORE_MIXED if mixed else MIN_SCORE_ALONE)
        found.append(
            {
                "t0": t0,
                "frames": int(r.said["frames"]),
                "expected_ns": expected,
                "utterance": utt,
                "score": score,
                "found": ok,
                "heard_minus_expected_ms": (start - expected) / 1e6 if ok and expected else None,
            }
        )
        if ok:
            heard[utt] = (start, len(speech.samples) / rate)
    late_median = LATE_MEDIAN_MS[run.mode]
    per_page: list[dict[str, Any]] = []
    for r in run.pages:
        own = {int(r.said["utterance"])} if mixed and r.spoken and r.said else set(heard)
        rows = [
            f
            for f in r.log
            if f["utterance"] is not None
            and int(f["utterance"]) in own
            and int(f["utterance"]) in heard
        ]
        late = np.array(
            [
                (f["time_ms"] * 1e6 + r.offset_ns - heard[int(f["utterance"])][0]) / 1e6
                - 1000 * f["local_s"]
                for f in rows
                if 0 <= f["local_s"] <= heard[int(f["utterance"])][1]
            ],
            dtype=np.float64,
        )
        spans = [heard[u] for u in own if u in heard]
        fps, missed = _rate_while(r.log, r.offset_ns, spans)
        page: dict[str, Any] = {
            "spoken": r.spoken,
            "frames": int(len(late)),
            "late_median_ms": float(np.median(late)) if len(late) else math.nan,
            "late_p95_abs_ms": float(np.percentile(np.abs(late), 95)) if len(late) else math.nan,
            "fps": fps,
            "missed_refreshes": missed,
            "underrun_frames": r.underrun,
        }
        page["late"] = bool(
            not len(late)
            or abs(page["late_median_ms"]) > late_median
            or page["late_p95_abs_ms"] > 2 * late_median
        )
        per_page.append(page)
    shown = [p for p in per_page if p["frames"]]
    return {
        "mode": run.mode,
        "pages": len(run.pages),
        "spoken": sum(r.spoken for r in run.pages),
        "errors": [r.said.get("error") for r in run.pages if r.said and "error" in r.said],
        "utterances_found": sum(u["found"] for u in found),
        "utterances": found,
        "late_pages": sum(p["late"] for p in per_page),
        "late_median_threshold_ms": late_median,
        "worst_median_ms": max((abs(p["late_median_ms"]) for p in shown), default=math.nan),
        "worst_p95_ms": max((p["late_p95_abs_ms"] for p in shown), default=math.nan),
        "per_page": per_page,
        "open_s": run.open_s,
        "wall_s": run.wall_s,
    }


def _rate_while(
    log: list[dict[str, Any]], offset_ns: float, spans: list[tuple[int, float]]
) -> tuple[float | None, float | None]:
    """Frames/s of the page's frames on screen from the first heard start to the last end, and
    the share of gaps between them longer than 1.5 refreshes of 60 Hz."""
    if not spans:
        return None, None
    lo = min(s for s, _ in spans)
    hi = max(s + d * 1e9 for s, d in spans)
    t = np.array([f["time_ms"] * 1e6 + offset_ns for f in log], dtype=np.float64)
    t = t[(t >= lo) & (t <= hi)]
    if len(t) < 2:
        return None, None
    gaps = np.diff(t) / 1e6
    return float(1000 * (len(t) - 1) / ((t[-1] - t[0]) / 1e6)), float(
        np.mean(gaps > 1.5 * 1000 / 60)
    )


def report(fig: dict[str, Any]) -> str:
    """The lines the benchmark prints."""
    pp = fig["per_page"]
    med = np.array([p["late_median_ms"] for p in pp], dtype=np.float64)
    fps = np.array([p["fps"] if p["fps"] is not None else math.nan for p in pp], dtype=np.float64)
    missed = np.array(
        [p["missed_refreshes"] if p["missed_refreshes"] is not None else math.nan for p in pp]
    )
    und = [p["underrun_frames"] for p in pp if p["underrun_frames"] is not None]
    thr = fig["late_median_threshold_ms"]
    lines = [
        f"  {fig['pages']} pages at once, /?audio={fig['mode']}, each its own text "
        f"({fig['spoken']} spoken, {fig['utterances_found']} found in the capture"
        + (f"; refused: {', '.join(fig['errors'][:3])}" if fig["errors"] else "")
        + f"; all open and ready in {fig['open_s']:.1f} s)",
        f"    lateness (frame on screen - the moment heard, + = face late): late pages "
        f"{fig['late_pages']} of {fig['pages']} (target 0; late: |median| > {thr:g} ms or "
        f"p95 > {2 * thr:g} ms); worst page |median| {fig['worst_median_ms']:.1f} ms, "
        f"p95 {fig['worst_p95_ms']:.1f} ms; median of pages "
        f"{_nan(np.nanmedian, med):+.1f} ms",
        f"    frames/s per page while heard: median {_nan(np.nanmedian, fps):.1f}, least "
        f"{_nan(np.nanmin, fps):.1f}; refreshes missed median "
        f"{100 * _nan(np.nanmedian, missed):.0f}%, "
        f"most {100 * _nan(np.nanmax, missed):.0f}%"
        + (
            f"; pages with underruns {sum(1 for u in und if u)} (most {max(und)} frames)"
            if und
            else ""
        ),
        "    per page (median/p95 ms, fps): "
        + ", ".join(
            f"{p['late_median_ms']:+.0f}/{p['late_p95_abs_ms']:.0f}/{p['fps'] or 0:.0f}" for p in pp
        ),
    ]
    return "\n".join(lines)


def _nan(f: Callable[[Any], Any], a: np.ndarray) -> float:
    return float(f(a)) if np.isfinite(a).any() else math.nan
