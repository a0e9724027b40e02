"""Full-duplex input placement of the sound-card backend, on a quiet machine and under load.

    python3 bench/input_placement_bench.py                  # 30 tones, no load, then 4 busy loops
    python3 bench/input_placement_bench.py --tones 50 --load 0,2,4,8

Starts a private PulseAudio daemon with a null sink (bench/rig/pulse.py) and ``decface server
--device sounddevice --output pulse`` (full duplex: the input is the null sink's monitor).  Each
tone (0.2 s, 440 Hz) is played at a device time; ``record(source="input")`` of the span around
it must hold the tone at that same device time: the lag (ms, > 0: heard later than its device
time) is found by cross-correlation over +-100 ms.  With ``--load N``, N busy-loop processes run
meanwhile (the machine's cores loaded N over, as a loaded CI machine is).  Printed per load:
median, p95 and max |lag|, how often the input's placement was re-anchored, the gaps found in
the input (frames lost before PortAudio) and the ms they lost, and the target (|lag| within
5 ms).  A tone off by more than 100 ms shows as +-100.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
import trio  # noqa: E402

from bench.rig.processes import start_server, stop_processes  # noqa: E402
from bench.rig.pulse import PulseError, missing_packages, pulse_daemon  # noqa: E402

RATE = 8000
TONE = (np.sin(np.arange(1600) * 2 * np.pi * 440 / RATE) * 12000).astype("<i2")
SEARCH = 800  # frames either side (100 ms)
TARGET_MS = 5.0


def tone_lag_ms(heard: np.ndarray) -> tuple[float, float]:
    """Where :data:`TONE` is in ``heard`` (recorded from SEARCH frames before its device time):
    its lag in ms (> 0: later) by cross-correlation, and the correlation there."""
    got, ref = heard.astype(np.float64), TONE.astype(np.float64)
    lags = range(-SEARCH, SEARCH + 1)
    score = [float(np.dot(got[SEARCH + k : SEARCH + k + len(ref)], ref)) for k in lags]
    best = int(np.argmax(score))
    return lags[best] * 1000.0 / RATE, score[best]


async def measure(port: int, tones: int) -> tuple[list[float], dict]:
    from audioserver.client import AudioClient

    lags: list[float] = []
    async with AudioClient.connect("127.0.0.1", port, client_name="placement-bench") as audio:
        prev = await audio.get_time()
        for _ in range(40):  # a new PulseAudio stream may hold a while before it runs
            await trio.sleep(0.25)
            cur = await audio.get_time()
            pace = (cur.time - prev.time) / ((cur.monotonic_ns - prev.monotonic_ns) / 1e9)
            prev = cur
            if abs(pace / cur.rate - 1) < 0.1:
                break
        for _ in range(tones):
            now = await audio.get_time()
            start = now.time + now.latency + round(0.3 * now.rate)
            await audio.play(start, TONE.tobytes())
            rec = await audio.record(
                start - SEARCH, len(TONE) + 2 * SEARCH, source="input", block=True
            )
            lags.append(tone_lag_ms(np.frombuffer(rec.data, "<i2"))[0])
            await trio.sleep(0.2)
        info = await audio.query_device(0)
    return lags, info


def run_once(tones: int, load: int) -> tuple[list[float], dict]:
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(load)]
    try:
        with tempfile.TemporaryDirectory(prefix="placement-") as tmp:
            with pulse_daemon(Path(tmp)) as daemon:
                try:
                    server, address = start_server(
                        Path(tmp),
                        ("--device", "sounddevice", "--output", "pulse"),
                        env=daemon.env,
                    )
                except RuntimeError as exc:
                    raise SystemExit(f"server did not start: {exc}") from None
                try:
                    return trio.run(measure, int(address.rsplit(":", 1)[1]), tones)
                finally:
                    stop_processes([server])
    finally:
        for hog in hogs:
            hog.kill()
            hog.wait()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tones", type=int, default=30, help="tones per load (default 30)")
    parser.add_argument("--load", default="0,4", help="busy loops to run, per measurement")
    args = parser.parse_args(argv)
    missing = missing_packages()
    if missing:
        raise SystemExit(f"needs the system packages {', '.join(missing)}")
    print(
        f"input placement, {args.tones} tones per row, {os.cpu_count()} CPUs "
        f"(target |lag| <= {TARGET_MS:g} ms)"
    )
    print(
        f"  {'load':>4}  {'median':>7}  {'p95|lag|':>8}  {'max|lag|':>8}  {'within':>6}  "
        f"{'reanchors':>9}  {'gaps':>5}  {'lost ms':>7}  {'loadavg':>7}"
    )
    for load in (int(x) for x in args.load.split(",") if x):
        try:
            lags, info = run_once(args.tones, load)
        except PulseError as exc:
            raise SystemExit(str(exc)) from None
        a = np.abs(np.asarray(lags))
        within = float(np.mean(a <= TARGET_MS))
        lost_ms = info.get("input_frames_lost", 0) * 1000 / RATE
        print(
            f"  {load:>4}  {np.median(lags):+7.1f}  {np.percentile(a, 95):8.1f}  {a.max():8.1f}  "
            f"{within:6.0%}  {info.get('input_reanchors', '?'):>9}  "
            f"{info.get('input_gaps', '?'):>5}  {lost_ms:7.1f}  {os.getloadavg()[0]:7.2f}",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
