"""Frames/s of the face page in headless Chromium, and where each frame's CPU time goes.

For one page size: the face page (its own ``window.decface.frameStats()``: frames drawn, the
gaps between them, the milliseconds of each stage of a frame in the page's JavaScript) and, in
the same browser, a blank WebGL page — a canvas of the face canvas' size and context that is
only cleared each frame: the floor, what presenting a WebGL canvas of that size costs here.
Beside both, the CPU time of Chromium's threads per frame drawn (``/proc`` through psutil), in
groups: the page's main thread (its JavaScript, style, layout), its compositor thread, the GPU
process' SwiftShader workers (software GL: the rasterizing of the triangles), the display
compositor (viz, drawing the page's layers each frame), the GPU process' main thread (the
command buffer), audio threads, the rest.  CPU per frame moves much less with the machine's
load than frames/s do.
"""

from __future__ import annotations

import collections
import os
import time
from typing import Any

import psutil

#: Thread groups: (process type, thread name prefix) → group, the first match.
GROUPS: tuple[tuple[str, str, str], ...] = (
    ("renderer", "chromium", "page main"),
    ("renderer", "Compositor", "page compositor"),
    ("gpu-process", "Thread<", "SwiftShader raster"),
    ("gpu-process", "VizCompositor", "display compositor"),
    ("gpu-process", "chromium", "GPU main"),
    ("", "Audio", "audio"),
    ("", "Realtime Audio", "audio"),
)
GROUP_NAMES = [g for _, _, g in GROUPS if g != "audio"] + ["audio", "other"]

#: The floor: a canvas of the face canvas' CSS size, its backing store sized as face_view.js
#: sizes it, in a WebGL2 context with the face's attributes, cleared each frame; counted by the
#: page's own FrameStats.
BLANK_PAGE = """<!doctype html><html><head><meta charset="utf-8"></head>
<body style="margin:0;background:#000">
<canvas id="c" style="display:block;width:%(w)spx;height:%(h)spx"></canvas>
<script type="module">
import { FrameStats } from "/static/frame_log.js";
import { MAX_PIXEL_RATIO } from "/static/face_view.js";
const c = document.getElementById("c");
const dpr = Math.min(MAX_PIXEL_RATIO, Math.max(1, window.devicePixelRatio || 1));
c.width = Math.round(%(w)s * dpr); c.height = Math.round(%(h)s * dpr);
const gl = c.getContext("webgl2", { antialias: false, alpha: false, depth: false,
  stencil: false, preserveDrawingBuffer: false });
const stats = new FrameStats([], 1000 / 60);
let n = 0;
function frame(ts) {
  requestAnimationFrame(frame);
  gl.clearColor((n++ %% 60) / 60, 0, 0, 1);
  gl.clear(gl.COLOR_BUFFER_BIT);
  stats.frame(ts);
}
requestAnimationFrame(frame);
window.blank = { frameCount: () => n,
  frameStats: (o = {}) => { const s = stats.summary(); if (o.reset) stats.reset(); return s; } };
</script></body></html>"""


def chromium_root() -> psutil.Process:
    """The browser process of the Chromium that this process' Playwright started."""
    for p in psutil.Process().children(recursive=True):
        try:
            cmd = p.cmdline()
        except psutil.Error:
            continue
        if cmd and "chromium" in os.path.basename(cmd[0]) and not _kind(cmd):
            return p
    raise RuntimeError("no Chromium among this process' children")


def _kind(cmd: list[str]) -> str:
    return next((a[len("--type=") :] for a in cmd if a.startswith("--type=")), "")


def thread_cpu(root: psutil.Process) -> dict[tuple[int, int], tuple[str, float]]:
    """CPU seconds so far of each of the browser's threads ((pid, tid) → its group, see
    :data:`GROUPS`, and its seconds)."""
    out: dict[tuple[int, int], tuple[str, float]] = {}
    for p in [root, *root.children(recursive=True)]:
        try:
            kind = _kind(p.cmdline()) or "browser"
            threads = p.threads()
        except psutil.Error:
            continue
        for t in threads:
            try:
                with open(f"/proc/{p.pid}/task/{t.id}/comm") as f:
                    name = f.read().strip()
            except OSError:
                continue
            group = next(
                (g for k, prefix, g in GROUPS if k in ("", kind) and name.startswith(prefix)),
                "other",
            )
            out[(p.pid, t.id)] = (group, t.user_time + t.system_time)
    return out


def cpu_between(
    before: dict[tuple[int, int], tuple[str, float]],
    after: dict[tuple[int, int], tuple[str, float]],
) -> collections.defaultdict[str, float]:
    """CPU seconds by group from one :func:`thread_cpu` to the next: the threads alive at the
    second (one that began in between counts whole; one that ended in between is lost)."""
    out: collections.defaultdict[str, float] = collections.defaultdict(float)
    for key, (group, seconds) in after.items():
        out[group] += seconds - (before[key][1] if key in before else 0.0)
    return out


def _measure(page: Any, root: psutil.Process, api: str, seconds: float) -> dict[str, Any]:
    page.evaluate(f"{api}.frameStats({{reset: true}})")
    cpu0, n0 = thread_cpu(root), page.evaluate(f"{api}.frameCount()")
    time.sleep(seconds)
    n1, cpu1 = page.evaluate(f"{api}.frameCount()"), thread_cpu(root)
    stats = page.evaluate(f"{api}.frameStats()")
    frames = max(1, n1 - n0)
    spent = cpu_between(cpu0, cpu1)
    cpu = {g: 1000 * spent[g] / frames for g in GROUP_NAMES}
    cpu["total"] = sum(cpu.values())
    return {
        "fps": stats["fps"],
        "late": stats["late"],
        "gap_ms": stats["gap_ms"],
        "stages_ms": {k: v["mean_ms"] for k, v in stats["stages"].items()},
        "cpu_ms_per_frame": cpu,
    }


def frame_rate(
    browser: Any, url: str, width: int, height: int, seconds: float = 5.0
) -> dict[str, Any]:
    """The face page at ``url`` in a ``width``×``height`` viewport, and the blank WebGL page
    with a canvas of the same size, one after the other in ``browser``."""
    root = chromium_root()
    page = browser.new_page(viewport={"width": width, "height": height})
    try:
        page.goto(url)
        page.evaluate("window.decface.ready")
        css = page.evaluate(
            "(() => { const r = document.getElementById('face').getBoundingClientRect();"
            " return [r.width, r.height]; })()"
        )
        backing = page.evaluate(
            "(() => { const c = document.getElementById('face'); return [c.width, c.height]; })()"
        )
        time.sleep(1.0)  # past the start-up
        face = _measure(page, root, "window.decface", seconds)
    finally:
        page.close()
    blank_url = url.split("?")[0].rstrip("/") + "/blank-webgl-floor"
    page = browser.new_page(viewport={"width": width, "height": height})
    try:
        html = BLANK_PAGE % {"w": css[0], "h": css[1]}
        page.route(
            blank_url,
            lambda route, _request=None: route.fulfill(body=html, content_type="text/html"),
        )
        page.goto(blank_url)
        page.wait_for_function("window.blank !== undefined")
        time.sleep(1.0)
        blank = _measure(page, root, "window.blank", seconds)
    finally:
        page.close()
    return {
        "viewport": [width, height],
        "canvas_css": css,
        "canvas": backing,
        "face": face,
        "blank": blank,
        "load": os.getloadavg()[0],
    }


def report(mode: str, rates: list[dict[str, Any]]) -> list[str]:
    """Lines for the bench's output."""
    lines = [
        f"  frames/s in headless Chromium (software GL), /?audio={mode}; CPU ms per frame "
        "drawn by thread, face | blank WebGL page of the same canvas size:"
    ]
    for r in rates:
        f, b = r["face"], r["blank"]
        cpu = ", ".join(
            f"{g} {f['cpu_ms_per_frame'][g]:.1f}|{b['cpu_ms_per_frame'][g]:.1f}"
            for g in [*GROUP_NAMES, "total"]
            if f["cpu_ms_per_frame"][g] >= 0.05 or b["cpu_ms_per_frame"][g] >= 0.05
        )
        stages = ", ".join(f"{k} {v:.2f}" for k, v in f["stages_ms"].items() if v is not None)
        lines += [
            f"    {r['viewport'][0]}x{r['viewport'][1]} (canvas {r['canvas'][0]}x"
            f"{r['canvas'][1]}): face {f['fps']:.1f} frames/s ({_pct(f['late'])} of frames "
            f"late by a refresh or more; gap p95 {_ms(f['gap_ms']['p95'])} ms), blank WebGL "
            f"{b['fps']:.1f} ({_pct(b['late'])} late); load {r['load']:.1f}",
            f"      CPU ms/frame: {cpu}",
            f"      the page's JavaScript per frame (ms): {stages}",
        ]
    return lines


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.0f}%"


def _ms(x: float | None) -> str:
    return "-" if x is None else f"{x:.1f}"
