"""Many short lines: a shell loop of ``decface render`` against ``decface batch``.

    python3 bench/batch_bench.py                       # 200 lines: loop, --workers 1, --workers 2
    python3 bench/batch_bench.py --lines 20            # a quick look
    python3 bench/batch_bench.py --loop-lines 40       # time the loop on the first 40 lines only
    python3 bench/batch_bench.py --ceiling-lines 0     # without the two-process ceiling

The same manifest of short lines (a second or so of speech each, one MP4 per line) is rendered
three ways, each a real command timed by the wall clock from start to exit:

1. the baseline a user has today: a bash ``while read`` loop running ``decface render`` once
   per line (each process pays its start-up: imports, the lexicon, the voices, numba's
   cache, the face); with ``--loop-lines N`` only the first N lines, its lines/s applying
   to all of them since each line is an independent process;
2. ``decface batch --workers 1`` and 3. ``decface batch --workers 2`` (a LocalCluster of that
   many single-threaded worker processes), each into an empty folder.

Figures: lines/s over the whole command (start-up included) and over the lines alone (the
"lines run in" phase ``decface batch`` reports, after its workers are ready); the speed-up of
each over the loop; the scaling efficiency of 2 workers (rate₂ / (2 · rate₁)); and the
scheduler's overhead per line: workers × the lines phase − the seconds the workers spent
rendering (``results.csv``), divided by the lines — the time a worker was not rendering, which
covers the scheduling, the trip of each task and its files, and the driver's writing; and the
CPU seconds each command used (its processes' user + system time) per line and over its wall
time, the cores it actually got.

Where a batch line's time went on its worker (``decface batch`` measures it per line: the
line's thread on a core, waiting for a core, and blocked — neither, which is what something
serial would show — and the CPU of the worker's process and of the driver): from these, the
CPU a line costs while the lines run (lines per CPU-second) and what the lines phase would
run at on an otherwise idle machine — each worker's lines back to back at their CPU and
blocked time, no faster than the cores allow for the CPU they cost — a projection, printed as
one, beside the measured rate.

The machine's own ceiling for two workers, in the same run (``--ceiling-lines``): the line's
own render (``run_job``, what a batch worker runs for a line, readied the same way) called
back to back in one plain process, then in two at once — no dask, no driver, no scheduler —
lines/s and each line's time on a core.  What two cores here give two such processes is what
``--workers 2`` over ``--workers 1`` can reach at best: where the line itself slows when both
cores are busy (caches and memory shared by the two cores, the host's other guests), no
batch engine wins it back.  The batch's ratio is printed against that ceiling, and where the
rest of its cores went, per line: the line's thread on a core, the rest of its worker's
process, the driver's main thread (committing the files, the journal), the driver's other
threads (the local cluster's scheduler and nannies, the client), and the time the line's
thread waited for a core.

On a machine that other work shares, the CPU left to the batch varies: quote the figures with
the load average this prints.  And where the kernel groups processes by session
(``sched_autogroup_enabled``, most desktop and many server kernels), it shares the cores
between the busy *sessions* first: a batch's processes together get one session's share
however many workers it has, so two workers run no faster than one while any other session is
busy.  The bench probes the share its own session gets (a spinning process per core for a
second, before and after the runs): below 2 cores on 2, the 1.8x target cannot be met there.
"""

from __future__ import annotations

import argparse
import csv
import multiprocessing
import multiprocessing.queues
import multiprocessing.synchronize
import os
import queue
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

#: Short lines, as a game's or a course's dialogue has them (a second or so of speech each).
PHRASES = (
    "Hello there.",
    "Where are we going?",
    "Follow me.",
    "That was close.",
    "I need a moment.",
    "Look over there!",
    "Thank you, friend.",
    "We should rest.",
    "Is anyone home?",
    "Take this key.",
)
SUMMARY = re.compile(r"workers ready in ([\d.]+) s, lines run in ([\d.]+) s")
SPLIT = re.compile(
    r"a line took ([\d.]+) s on its worker: ([\d.]+) s on a core"
    r"(?:, ([\d.]+) s waiting for a core, ([\d.]+) s blocked)?"
    r"; the worker used ([\d.]+) CPU s per line; this process \([^)]*\) ([\d.]+), "
    r"its main thread ([\d.]+)"
)
AUTOGROUP = Path("/proc/sys/kernel/sched_autogroup_enabled")


@dataclass
class Run:
    """One way of rendering the lines, timed."""

    name: str
    lines: int
    wall_s: float
    workers: int = 0
    startup_s: float = 0.0
    lines_s: float = 0.0
    render_s: float = 0.0
    #: CPU seconds the command and its processes used (user + system)
    cpu_s: float = 0.0
    #: per line, on its worker: wall, its thread on a core, waiting for one, blocked; the
    #: worker process's CPU; the driver's CPU while the lines ran
    line_s: float = 0.0
    on_core_s: float = 0.0
    waiting_s: float = 0.0
    blocked_s: float = 0.0
    worker_cpu_s: float = 0.0
    driver_cpu_s: float = 0.0
    #: of the driver's CPU per line, its main thread's (the rest: the scheduler's, the
    #: nannies' and the client's event loop)
    main_thread_cpu_s: float = 0.0

    @property
    def rate(self) -> float:
        """Lines per second, start to exit."""
        return self.lines / self.wall_s

    @property
    def steady_rate(self) -> float:
        """Lines per second once the workers are ready (the loop: its only rate)."""
        return self.lines / self.lines_s if self.lines_s else self.rate

    @property
    def cores(self) -> float:
        """Cores the run had on average (its CPU seconds over its wall seconds)."""
        return self.cpu_s / self.wall_s

    @property
    def line_cpu_s(self) -> float:
        """CPU seconds a line costs while the lines run: its worker's and the driver's."""
        return self.worker_cpu_s + self.driver_cpu_s

    def idle_rate(self, cores: int) -> float:
        """Lines/s of the lines phase projected for an otherwise idle machine of ``cores``:
        each worker runs its lines back to back, a line taking its thread's CPU and blocked
        time; all of them together no faster than the cores give the CPU a line costs — its
        thread's, and the rest of its worker's and the driver's (their monitoring, paid per
        second more than per line: scaled from the line's measured wall time to that)."""
        busy = self.on_core_s + self.blocked_s
        rest = self.line_cpu_s - self.on_core_s
        idle_cpu = self.on_core_s + rest * min(1.0, busy / self.line_s)
        return min(self.workers / busy, cores / idle_cpu)

    @property
    def startup_cpu_s(self) -> float:
        """CPU seconds the command used besides its lines: its start-up and its end."""
        return self.cpu_s - self.lines * self.line_cpu_s

    @property
    def overhead_ms(self) -> float:
        """Per line: worker time not spent rendering, during the lines phase."""
        return 1e3 * (self.workers * self.lines_s - self.render_s) / self.lines


def write_manifest(path: Path, n: int) -> list[tuple[str, str]]:
    rows = [(f"line{i:04d}", PHRASES[i % len(PHRASES)]) for i in range(n)]
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["id", "text"])
        w.writerows(rows)
    return rows


def decface_env() -> dict[str, str]:
    path = os.environ.get("PYTHONPATH")
    return {**os.environ, "PYTHONPATH": f"{ROOT}{os.pathsep}{path}" if path else str(ROOT)}


def children_cpu_s() -> float:
    """CPU seconds used so far by this process's children that have ended (and theirs)."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _spin(seconds: float) -> None:
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        pass


def session_cores(seconds: float = 1.0) -> float:
    """Cores this process's session gets now: a spinning process per core for ``seconds``,
    their CPU time over the wall time (the share the kernel gives a busy session)."""
    n = os.cpu_count() or 1
    ctx = multiprocessing.get_context("fork")
    t, cpu = time.perf_counter(), children_cpu_s()
    procs = [ctx.Process(target=_spin, args=(seconds,)) for _ in range(n)]
    for proc in procs:
        proc.start()
    for proc in procs:
        proc.join()
    return (children_cpu_s() - cpu) / (time.perf_counter() - t)


def autogroup() -> bool:
    """Whether the kernel shares the cores between sessions first (autogroup)."""
    try:
        return AUTOGROUP.read_text().strip() == "1"
    except OSError:
        return False


def shell_loop(rows: list[tuple[str, str]], folder: Path) -> Run:
    """The rows rendered by a bash loop, one ``decface render`` each."""
    folder.mkdir(parents=True)
    listing = folder / "lines.tsv"
    listing.write_text("".join(f"{i}\t{t}\n" for i, t in rows))
    script = (
        "while IFS=$'\\t' read -r id text; do "
        f'"{sys.executable}" -m decface render "$text" -o "{folder}/$id.mp4" --quiet >/dev/null '
        '|| exit 1; done < "$1"'
    )
    t, cpu = time.perf_counter(), children_cpu_s()
    subprocess.run(["bash", "-c", script, "loop", str(listing)], check=True, env=decface_env())
    wall = time.perf_counter() - t
    cpu = children_cpu_s() - cpu
    made = len(list(folder.glob("*.mp4")))
    if made != len(rows):
        raise SystemExit(f"the loop wrote {made} clips of {len(rows)}")
    return Run("shell loop of decface render", len(rows), wall, cpu_s=cpu)


def batch(manifest: Path, folder: Path, workers: int, lines: int) -> Run:
    """The manifest rendered by ``decface batch --workers N``."""
    command = [sys.executable, "-m", "decface", "batch", str(manifest), "-o", str(folder)]
    command += ["--workers", str(workers), "--quiet"]
    t, cpu = time.perf_counter(), children_cpu_s()
    done = subprocess.run(command, env=decface_env(), stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - t
    cpu = children_cpu_s() - cpu
    if done.returncode != 0:
        raise SystemExit(f"decface batch --workers {workers} failed:\n{done.stderr}")
    found = SUMMARY.search(done.stderr)
    split = SPLIT.search(done.stderr)
    if not found or not split:
        raise SystemExit(f"no summary from decface batch:\n{done.stderr}")
    with (folder / "results.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    if len(rows) != lines or any(r["status"] != "ok" for r in rows):
        raise SystemExit(f"decface batch --workers {workers}: not every line ok")
    return Run(
        f"decface batch --workers {workers}",
        lines,
        wall,
        workers=workers,
        startup_s=float(found.group(1)),
        lines_s=float(found.group(2)),
        render_s=sum(float(r["seconds"]) for r in rows),
        cpu_s=cpu,
        line_s=float(split.group(1)),
        on_core_s=float(split.group(2)),
        waiting_s=float(split.group(3) or 0.0),
        blocked_s=float(split.group(4) or 0.0),
        worker_cpu_s=float(split.group(5)),
        driver_cpu_s=float(split.group(6)),
        main_thread_cpu_s=float(split.group(7)),
    )


@dataclass
class Plain:
    """The line's own render back to back in ``processes`` plain processes at once."""

    processes: int
    lines: int
    wall_s: float
    cpu_s: float
    on_core_s: float
    waiting_s: float

    @property
    def rate(self) -> float:
        """Lines per second, all the processes together."""
        return self.lines / self.wall_s


def _plain_process(
    manifest: str,
    lines: int,
    ready: multiprocessing.synchronize.Barrier,
    done: multiprocessing.queues.Queue[tuple[float, float, float, float]],
) -> None:
    """One plain process: readied as a batch worker is (its plugin's set-up), then the first
    ``lines`` lines of ``manifest`` rendered by ``run_job`` back to back, its files staged in
    a folder of its own as a worker stages them in the batch's; what it took, to ``done``."""
    from facesynth.batch.jobs import Gatherer
    from facesynth.batch.manifest import read_manifest
    from facesynth.batch.run import output_token
    from facesynth.batch.worker import BatchWorkerPlugin, run_job
    from ttsd.api import list_voices

    BatchWorkerPlugin().setup(None)
    gatherer = Gatherer()
    jobs = [gatherer.job(line) for line in read_manifest(Path(manifest), voices=list_voices())]
    jobs = (jobs * (1 + lines // len(jobs)))[:lines]
    with tempfile.TemporaryDirectory(prefix="batch-bench-plain-") as tmp:
        with output_token(Path(tmp)) as into:
            ready.wait(timeout=600)  # a sibling that died breaks it: this one fails too
            t, cpu = time.perf_counter(), time.process_time()
            outcomes = [run_job(job, None, into) for job in jobs]
            wall, cpu = time.perf_counter() - t, time.process_time() - cpu
    if not all(o.ok and o.time for o in outcomes):
        raise SystemExit(f"a plain render failed: {[o.error for o in outcomes if not o.ok]}")
    on_core = sum(o.time.on_core_s for o in outcomes if o.time)
    waiting = sum(max(0.0, o.time.waiting_s) for o in outcomes if o.time)
    done.put((wall, cpu, on_core, waiting))


def plain(manifest: Path, processes: int, lines: int) -> Plain:
    """The first ``lines`` lines rendered by each of ``processes`` plain processes started
    together (spawned, as dask's nanny starts its workers), once all are ready."""
    ctx = multiprocessing.get_context("spawn")
    ready = ctx.Barrier(processes)
    done: multiprocessing.queues.Queue[tuple[float, float, float, float]] = ctx.Queue()
    procs = [
        ctx.Process(target=_plain_process, args=(str(manifest), lines, ready, done))
        for _ in range(processes)
    ]
    for proc in procs:
        proc.start()
    got: list[tuple[float, float, float, float]] = []
    while len(got) < len(procs):  # a process that fails puts nothing: stop, do not wait forever
        try:
            got.append(done.get(timeout=1.0))
        except queue.Empty:
            failed = [proc.exitcode for proc in procs if proc.exitcode]
            if failed:
                for proc in procs:
                    proc.kill()
                raise SystemExit(f"a plain process failed ({failed[0]})") from None
    for proc in procs:
        proc.join()
        if proc.exitcode:
            raise SystemExit(f"a plain process failed ({proc.exitcode})")
    return Plain(
        processes,
        processes * lines,
        max(g[0] for g in got),
        sum(g[1] for g in got),
        sum(g[2] for g in got),
        sum(g[3] for g in got),
    )


def _task_bytes(manifest: Path) -> tuple[int, int]:
    """The size of one line's task as it travels to a worker (the function, by reference,
    its Job and the output folder: pickle, as dask sends them), and of the outcome that comes
    back from a worker that staged its files in the folder."""
    import pickle

    from facesynth.batch.jobs import Gatherer, OutputFolder
    from facesynth.batch.linetime import LineTime
    from facesynth.batch.manifest import read_manifest
    from facesynth.batch.worker import Outcome, run_job
    from ttsd.api import list_voices

    line = read_manifest(manifest, voices=list_voices())[0]
    job = Gatherer().job(line)
    into = OutputFolder(str(manifest.parent.resolve()), ".decface-batch-partial-x.token", "0" * 32)
    name = line.output_names()[0]
    outcome = Outcome(
        job.id,
        job.digest,
        True,
        0.25,
        staged={name: f".{name}-partial-abcdefgh.mp4"},
        worker_pid=os.getpid(),
        time=LineTime(0.25, 0.24, 0.0, 0.25),
    )
    return (
        len(pickle.dumps((run_job, job, None, into), protocol=5)),
        len(pickle.dumps(outcome, protocol=5)),
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--lines", type=int, default=200, help="lines in the manifest (200)")
    ap.add_argument(
        "--loop-lines", type=int, default=None, help="lines the shell loop renders (all)"
    )
    ap.add_argument(
        "--ceiling-lines",
        type=int,
        default=40,
        help="lines each plain process renders for the two-process ceiling (40; 0: none)",
    )
    ap.add_argument("--keep", type=Path, help="keep the outputs in this folder")
    args = ap.parse_args()
    n = args.lines
    loop_n = min(n, args.loop_lines or n)
    work = Path(tempfile.mkdtemp(prefix="batch-bench-")) if args.keep is None else args.keep
    work.mkdir(parents=True, exist_ok=True)
    try:
        rows = write_manifest(work / "lines.csv", n)
        load = os.getloadavg()
        cores = os.cpu_count() or 1
        share = session_cores()
        print(
            f"{n} lines of {len(PHRASES)} short phrases; {cores} cores; "
            f"load average {load[0]:.1f} {load[1]:.1f} {load[2]:.1f}; this session gets "
            f"{share:.2f} cores now"
            + (
                " (the kernel shares cores between sessions first: autogroup)"
                if autogroup()
                else ""
            ),
            flush=True,
        )
        runs = [shell_loop(rows[:loop_n], work / "loop")]
        print(f"  loop done ({loop_n} lines, {runs[0].wall_s:.1f} s)", flush=True)
        for workers in (1, 2):
            runs.append(batch(work / "lines.csv", work / f"batch{workers}", workers, n))
            print(f"  --workers {workers} done ({runs[-1].wall_s:.1f} s)", flush=True)
        ceiling: list[Plain] = []
        if args.ceiling_lines > 0:
            for procs in (1, 2):
                ceiling.append(plain(work / "lines.csv", procs, args.ceiling_lines))
                print(f"  {procs} plain process{'es' if procs > 1 else ''} done", flush=True)
        loop, one, two = runs
        print(
            f"\n{'':34} {'lines':>5} {'wall s':>7} {'lines/s':>8} {'steady':>7} "
            f"{'x loop':>7} {'start s':>7} {'ovh ms':>7} {'cores':>5} {'CPU s/line':>10}"
        )
        for r in runs:
            ovh = f"{r.overhead_ms:7.1f}" if r.workers else f"{'':7}"
            start = f"{r.startup_s:7.1f}" if r.workers else f"{'':7}"
            print(
                f"{r.name:34} {r.lines:5d} {r.wall_s:7.1f} {r.rate:8.2f} {r.steady_rate:7.2f} "
                f"{r.rate / loop.rate:7.2f} {start} {ovh} {r.cores:5.2f} {r.cpu_s / r.lines:10.2f}"
            )
        steady = two.steady_rate / one.steady_rate
        print(
            f"\n--workers 2 / --workers 1: {two.rate / one.rate:.2f}x over the whole command, "
            f"{steady:.2f}x once the workers are ready "
            f"(scaling efficiency {two.steady_rate / (2 * one.steady_rate):.0%}; target >= 1.8x)"
        )
        if ceiling:
            p1, p2 = ceiling
            top = p2.rate / p1.rate
            print(
                f"the machine's two-process ceiling (the line's own render, run_job, back to back "
                f"in plain processes, no dask): {p1.rate:.2f} lines/s in 1, {p2.rate:.2f} in 2 "
                f"= {top:.2f}x; --workers 2 / --workers 1 once ready is {steady / top:.0%} of it"
            )
        print(
            f"cores the runs got (CPU s / wall s): {one.cores:.2f} with 1 worker, "
            f"{two.cores:.2f} with 2; CPU s per line {one.cpu_s / n:.2f} and {two.cpu_s / n:.2f}"
        )
        print(
            f"start-up (workers ready): {one.startup_s:.1f} s with 1 worker, {two.startup_s:.1f} s "
            f"with 2; CPU s besides the lines (start-up and end, all processes) "
            f"{one.startup_cpu_s:.1f} and {two.startup_cpu_s:.1f}"
        )
        print(
            "\nwhere a line's cores went, ms per line: the line's thread on a core | the rest of "
            "its worker's process | the driver's main thread (commit, journal) | the driver's "
            "other threads (scheduler, nannies, client) = CPU per line; and the line's thread "
            "waiting for a core, blocked"
        )
        for r in (one, two):
            print(
                f"  --workers {r.workers}: {1e3 * r.on_core_s:4.0f} | "
                f"{1e3 * (r.worker_cpu_s - r.on_core_s):3.0f} | {1e3 * r.main_thread_cpu_s:3.0f} | "
                f"{1e3 * (r.driver_cpu_s - r.main_thread_cpu_s):3.0f} = "
                f"{1e3 * r.line_cpu_s:4.0f}; waiting {1e3 * r.waiting_s:4.0f}, blocked "
                f"{1e3 * r.blocked_s:3.0f}; {1 / r.line_cpu_s:.2f} lines per CPU-second"
            )
        for c in ceiling:
            print(
                f"  {c.processes} plain process{'es' if c.processes > 1 else '  '}: "
                f"{1e3 * c.on_core_s / c.lines:4.0f} | "
                f"{1e3 * (c.cpu_s - c.on_core_s) / c.lines:3.0f} |   - |   - = "
                f"{1e3 * c.cpu_s / c.lines:4.0f}; waiting {1e3 * c.waiting_s / c.lines:4.0f}"
            )
        idle1, idle2 = one.idle_rate(cores), two.idle_rate(cores)
        print(
            f"projected for an otherwise idle {cores}-core machine (not measured): "
            f"{idle1:.2f} and {idle2:.2f} lines/s once ready, --workers 2 / --workers 1 "
            f"{idle2 / idle1:.2f}x"
        )
        print(f"decface batch --workers 2 / shell loop: {two.rate / loop.rate:.1f}x (target >= 5x)")
        print(
            f"scheduler overhead per line: {one.overhead_ms:.1f} ms (1 worker), "
            f"{two.overhead_ms:.1f} ms (2 workers) (target <= 50 ms)"
        )
        clips = sorted((work / "batch2").glob("*.mp4"))
        task, back = _task_bytes(work / "lines.csv")
        print(
            f"bytes per line: {task} to its worker (the pickled task), {back} back (its "
            f"outcome); its MP4, {sum(p.stat().st_size for p in clips) / len(clips) / 1e3:.0f} kB, "
            "written by the worker into the folder (a worker that cannot see it sends it back)"
        )
        load = os.getloadavg()
        print(
            f"load average at the end {load[0]:.1f} {load[1]:.1f} {load[2]:.1f}; this session "
            f"gets {session_cores():.2f} cores of {cores} now (below {cores}: the machine is "
            "not idle and the wall-clock ratios measure its other work too)"
        )
    finally:
        if args.keep is None:
            shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
