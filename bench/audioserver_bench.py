"""Audio server figures: get_time round trips and how many 8 kHz play streams mix cleanly.

    python3 bench/audioserver_bench.py                    # starts its own loopback server
    python3 bench/audioserver_bench.py --server HOST:PORT # or measures a running one
    python3 bench/audioserver_bench.py --seconds 5 --streams 64,128,256

1. get_time latency: 1, 16 and 128 concurrent clients, each polling at 60 Hz (a face client's
   frame rate is 30 Hz, paper §3.2; 60 Hz doubles it) from random phases; every round trip is
   timed on the client (perf_counter_ns around ``await get_time()``); p50/p99/max reported.
   Targets: p50 <= 100 us and p99 <= 500 us for one client, p99 <= 2 ms at 128.
2. play streams: K clients each keep an 8 kHz stream 0.3 s ahead of the device in 0.1 s
   plays.  Each stream is a constant LIN16 value of 8, so the mix of K streams is exactly 8K at
   every frame: a recording of the middle of the run must equal 8K at every frame (no stream
   missing anywhere), no play may report dropped frames, and no underrun/late_data event may
   arrive.  Reported: the largest K that passes.  Target: >= 128.
3. for reference, the same 60 Hz round trip through a bare trio echo server from a bare trio
   client (raw sockets, no protocol): the floor that scheduling and trio alone set on this
   machine at this load, under the get_time figures.
4. CPU per get_time on each end (``--cpu-calls`` back-to-back calls from one client): the
   client's process CPU and the server's (its threads' run time from ``/proc``), beside the
   same for the bare echo.  Unlike wall time these hardly move with the load of other
   processes, so they show what a change to either end's per-request work did.

The server runs as a subprocess (``python -m decface server --device loopback``) unless
``--server`` is given.  Many pollers in one trio loop measure that loop as much as the server
(each answer waits its turn behind the other pollers' work), so every client count above one is
measured twice by default: all pollers in one process, then spread over ``--procs`` processes
(default ``1,4``).  The stream clients run in this process (one trio loop).  Figures depend on
the machine: the server, the clients and anything else running share its cores, so each row
also prints the 1-minute load average at its end.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import os
import random
import socket
import statistics
import subprocess
import sys
import time
from collections.abc import Awaitable, Callable, Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
import trio  # noqa: E402

from audioserver.address import parse_server  # noqa: E402
from audioserver.client import AudioClient  # noqa: E402
from bench.rig.processes import server_running  # noqa: E402

POLL_HZ = 60.0
STREAM_VALUE = 8  # LIN16 value each stream plays
CHUNK_S = 0.1
LEAD_S = 0.3
#: The server the bench starts unless given ``--server``: the loopback device at 8 kHz, with
#: room for every poller.
SERVER_ARGS = ("--device", "loopback", "--sample-rate", "8000", "--max-connections", "2048")


def pct(values: list[int], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))] / 1000.0


async def poll_latency(
    host: str, port: int, clients: int, seconds: float, start_at: float | None = None
) -> list[int]:
    """Round-trip times (ns) of ``clients`` clients polling get_time at 60 Hz.

    ``start_at`` (``time.time()`` seconds): when polling begins, so that pollers in several
    processes poll over the same span."""
    samples: list[int] = []
    conns = [
        await AudioClient.connect(host, port, client_name=f"bench-poll-{i}") for i in range(clients)
    ]
    try:
        for c in conns:  # warm up each connection once
            await c.get_time()
        await poll_all([c.get_time for c in conns], seconds, start_at, samples)
    finally:
        for c in conns:
            await c.aclose()
    return samples


async def poll_all(
    round_trips: list[Callable[[], Awaitable[object]]],
    seconds: float,
    start_at: float | None,
    samples: list[int],
) -> None:
    """From ``start_at`` (``time.time()`` seconds; None: now), run each round trip at 60 Hz
    from a random phase for ``seconds``, appending each one's time (ns) to ``samples``."""
    if start_at is not None:
        await trio.sleep(max(0.0, start_at - time.time()))
    period = 1.0 / POLL_HZ

    async def poller(round_trip: Callable[[], Awaitable[object]]) -> None:
        start = trio.current_time() + random.random() * period
        end = start + seconds
        tick = start
        while tick < end:
            await trio.sleep_until(tick)
            t0 = time.perf_counter_ns()
            await round_trip()
            samples.append(time.perf_counter_ns() - t0)
            tick += period

    async with trio.open_nursery() as nursery:
        for round_trip in round_trips:
            nursery.start_soon(poller, round_trip)


async def streams_ok(host: str, port: int, streams: int, seconds: float) -> tuple[bool, str]:
    """Play ``streams`` constant streams for ``seconds``; check the exact mix of the middle."""
    conns = [
        await AudioClient.connect(host, port, client_name=f"bench-stream-{i}")
        for i in range(streams)
    ]
    probe = conns[0]
    now = await probe.get_time()
    rate = now.rate
    chunk_frames = round(CHUNK_S * rate)
    lead = round(LEAD_S * rate)
    chunk = np.full(chunk_frames, STREAM_VALUE, dtype=np.int16).tobytes()
    start = now.time + round(0.5 * rate)  # time to get all streams going
    end = start + round(seconds * rate)
    dropped = 0
    events: list[str] = []
    await probe.subscribe(["underrun", "late_data"])

    async def streamer(c: AudioClient, phase: int) -> None:
        nonlocal dropped
        # Streams are staggered over one chunk, as independent talkers would be; all of them
        # cover [start + chunk, end], the span the exact-mix check looks at.
        t = start + phase
        stop = end + phase
        reading = await c.get_time()
        while t < stop:
            # keep LEAD_S queued ahead of the device clock
            ahead = t - reading.time
            if ahead > lead:
                await trio.sleep((ahead - lead) / rate)
            result = await c.play(t, chunk, encoding="lin16")
            dropped += result.dropped
            t += chunk_frames
            reading = await c.get_time()

    async def watch_events() -> None:
        async for event in probe.events():
            events.append(event.name)

    try:
        async with trio.open_nursery() as nursery:
            nursery.start_soon(watch_events)
            async with trio.open_nursery() as players:
                for i, c in enumerate(conns):
                    players.start_soon(streamer, c, i * chunk_frames // streams)
            # record the middle half of the run: every frame must be the full mix
            span_start = start + chunk_frames + (end - start) // 4
            span = (end - start - chunk_frames) // 2
            rec = await probe.record(span_start, span, encoding="lin16")
            await trio.sleep(0.2)  # let late events arrive
            nursery.cancel_scope.cancel()
    finally:
        for c in conns:
            await c.aclose()
    mix = np.frombuffer(rec.data, "<i2")
    expected = min(32767, STREAM_VALUE * streams)
    bad = int(np.count_nonzero(mix != expected))
    ok = dropped == 0 and bad == 0 and not events and len(mix) == span
    detail = f"dropped={dropped} frames_wrong={bad}/{len(mix)} events={len(events)}" + (
        f" ({', '.join(sorted(set(events)))})" if events else ""
    )
    return ok, detail


async def poll_echo(
    host: str, port: int, clients: int, seconds: float, start_at: float | None = None
) -> list[int]:
    """:func:`poll_latency` through the bare echo server at ``port``: the same 60 Hz pollers
    from random phases, each round trip a bare trio socket's (the floor at this client count)."""
    samples: list[int] = []
    socks = [echo_connect(port) for _ in range(clients)]
    try:
        for sock in socks:
            await echo_round_trip(sock)
        await poll_all(
            [functools.partial(echo_round_trip, sock) for sock in socks], seconds, start_at, samples
        )
    finally:
        for sock in socks:
            sock.close()
    return samples


#: What a row polls: the audio server's get_time, or the bare echo server.
POLLERS = {"get_time": poll_latency, "echo": poll_echo}


def _poll_worker(
    kind: str, host: str, port: int, clients: int, seconds: float, start_at: float
) -> list[int]:
    """One worker process's share of the pollers (run in a fresh interpreter)."""
    return trio.run(POLLERS[kind], host, port, clients, seconds, start_at)


def measure_latency(
    host: str, port: int, clients: int, seconds: float, procs: int, kind: str = "get_time"
) -> list[int]:
    """Round trips of ``clients`` pollers spread over ``procs`` client processes."""
    procs = max(1, min(procs, clients))
    if procs == 1:
        return trio.run(POLLERS[kind], host, port, clients, seconds)
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    shares = [clients // procs + (1 if i < clients % procs else 0) for i in range(procs)]
    ctx = multiprocessing.get_context("spawn")
    start_at = time.time() + 3.0 + 0.02 * clients  # every worker started and connected
    with ProcessPoolExecutor(procs, mp_context=ctx) as pool:
        futures = [
            pool.submit(_poll_worker, kind, host, port, n, seconds, start_at) for n in shares
        ]
        return [ns for f in futures for ns in f.result()]


#: A bare trio echo server (raw sockets, no protocol), for the machine's floor (see echo_floor):
#: one task per connection, answering each read with 60 bytes (a get_time answer's size).
ECHO_SERVER = """
import socket, sys, trio

async def serve(conn):
    conn.setblocking(False)
    conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    with conn:
        while True:
            try:
                data = conn.recv(65536)
            except BlockingIOError:
                await trio.lowlevel.wait_readable(conn)
                continue
            except OSError:
                return
            if not data:
                return
            conn.send(bytes(60))

async def main():
    listener = socket.socket()
    listener.bind(("127.0.0.1", 0))
    listener.listen(4096)
    listener.setblocking(False)
    print(listener.getsockname()[1], flush=True)
    async with trio.open_nursery() as nursery:
        while True:
            try:
                conn, _ = listener.accept()
            except BlockingIOError:
                await trio.lowlevel.wait_readable(listener)
                continue
            nursery.start_soon(serve, conn)

trio.run(main)
"""


def echo_connect(port: int) -> socket.socket:
    """A non-blocking connection to the bare echo server, as a get_time client's is set up."""
    sock = socket.create_connection(("127.0.0.1", port))
    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    sock.setblocking(False)
    return sock


@contextlib.contextmanager
def echo_process() -> Iterator[tuple[int, int]]:
    """Start the bare echo server; yield its port and process id."""
    proc = subprocess.Popen([sys.executable, "-c", ECHO_SERVER], stdout=subprocess.PIPE)
    try:
        assert proc.stdout is not None  # stdout=PIPE
        yield int(proc.stdout.readline()), proc.pid
    finally:
        proc.terminate()
        proc.wait(5)


@contextlib.contextmanager
def echo_server() -> Iterator[tuple[socket.socket, int]]:
    """Start the bare echo server; yield a connected non-blocking socket and its process id."""
    with echo_process() as (port, pid), echo_connect(port) as sock:
        yield sock, pid


async def echo_round_trip(sock: socket.socket) -> None:
    """One request and its answer through the bare echo server."""
    sock.send(bytes(30))
    while True:
        try:
            sock.recv(65536)
            return
        except BlockingIOError:
            await trio.lowlevel.wait_readable(sock)


async def echo_floor(seconds: float) -> list[int]:
    """Round trips (ns) at 60 Hz through a bare trio echo server from a bare trio client.

    No protocol, no server logic: what one wake-up of each side costs on this machine now, the
    floor under the get_time figures (both ends of the real path are trio processes too).
    """
    samples: list[int] = []
    tick = trio.current_time()
    with echo_server() as (sock, _):
        for _ in range(round(seconds * POLL_HZ)):
            tick += 1.0 / POLL_HZ
            await trio.sleep_until(tick)
            t0 = time.perf_counter_ns()
            await echo_round_trip(sock)
            samples.append(time.perf_counter_ns() - t0)
    return samples


def cpu_ns(pid: int) -> int | None:
    """CPU time (ns) a process's threads have run, from ``/proc`` (None where there is none)."""
    try:
        tasks = os.listdir(f"/proc/{pid}/task")
        total = 0
        for task in tasks:
            with open(f"/proc/{pid}/task/{task}/schedstat") as f:
                total += int(f.read().split()[0])
    except (OSError, ValueError, IndexError):
        return None
    return total


def _per_call_us(before: int | None, after: int | None, calls: int) -> str:
    return "n/a" if before is None or after is None else f"{(after - before) / calls / 1000:.1f}"


def _row(label: str, procs: int, lat: list[int], note: str) -> None:
    print(
        f"  {label}  {procs:>5}  {len(lat):>6}  {pct(lat, 0.5):7.1f}  {pct(lat, 0.99):7.1f}  "
        f"{max(lat) / 1000:8.1f}  {os.getloadavg()[0]:5.2f}  {note}",
        flush=True,
    )


async def get_time_cpu(host: str, port: int, server_pid: int | None, calls: int) -> tuple[str, str]:
    """Client and server CPU µs per get_time over ``calls`` back-to-back calls."""
    async with AudioClient.connect(host, port, client_name="bench-cpu") as c:
        for _ in range(min(calls, 200)):  # warm up
            await c.get_time()
        s0 = None if server_pid is None else cpu_ns(server_pid)
        c0 = time.process_time_ns()
        for _ in range(calls):
            await c.get_time()
        c1 = time.process_time_ns()
        s1 = None if server_pid is None else cpu_ns(server_pid)
    return _per_call_us(c0, c1, calls), _per_call_us(s0, s1, calls)


async def echo_cpu(calls: int) -> tuple[str, str]:
    """Client and server CPU µs per round trip of the bare trio echo (as :func:`echo_floor`)."""
    with echo_server() as (sock, pid):
        for _ in range(min(calls, 200)):  # warm up
            await echo_round_trip(sock)
        s0, c0 = cpu_ns(pid), time.process_time_ns()
        for _ in range(calls):
            await echo_round_trip(sock)
        c1, s1 = time.process_time_ns(), cpu_ns(pid)
    return _per_call_us(c0, c1, calls), _per_call_us(s0, s1, calls)


def run(host: str, port: int, args: argparse.Namespace, server_pid: int | None = None) -> None:
    print(
        f"audio server {host}:{port}; {args.seconds:g} s per measurement; "
        f"{os.cpu_count()} CPUs; load average {os.getloadavg()[0]:.2f} at the start"
    )
    print("get_time round trip (client-side, us), each client polling at 60 Hz:")
    print(
        f"  {'clients':>7}  {'procs':>5}  {'calls':>6}  {'p50':>7}  {'p99':>7}  {'max':>8}"
        f"  {'load':>5}"
    )
    # the floor is measured before and after the rows (the load may change meanwhile); each
    # row's p50 is also given as a ratio to the floor measured just before that row; a row of
    # several clients is followed by the bare echo polled the same way (its floor there)
    floors: list[list[int]] = []
    ratios: list[float] = []  # 1-client rows: p50 / the floor before it
    many: list[tuple[int, int, list[int], list[int]]] = []  # (clients, procs, ours, echo)
    with echo_process() as (echo_port, _):
        for n in args.clients:
            for procs in sorted({max(1, min(p, n)) for p in args.procs}):
                floors.append(trio.run(echo_floor, min(args.seconds, 2.0)))
                lat = measure_latency(host, port, n, args.seconds, procs)
                ratio = pct(lat, 0.5) / pct(floors[-1], 0.5)
                _row(f"{n:>7}", procs, lat, f"p50 {ratio:.2f}x the floor before it")
                if n == 1:
                    ratios.append(ratio)
                    continue
                echo = measure_latency("127.0.0.1", echo_port, n, args.seconds, procs, "echo")
                _row("   echo", procs, echo, f"bare trio echo, {n} clients")
                many.append((n, procs, lat, echo))
    floor = trio.run(echo_floor, args.seconds)
    print(
        f"  floor (bare trio echo, 1 client, no protocol): p50 {pct(floor, 0.5):.1f}  "
        f"p99 {pct(floor, 0.99):.1f}  load {os.getloadavg()[0]:.2f}; before the rows: p50 "
        + ", ".join(f"{pct(f, 0.5):.1f}" for f in floors),
        flush=True,
    )
    cpu: tuple[str, ...] | None = None
    if args.cpu_calls > 0:
        cpu = trio.run(get_time_cpu, host, port, server_pid, args.cpu_calls)
        cpu += trio.run(echo_cpu, args.cpu_calls)
        print(
            f"CPU per get_time ({args.cpu_calls} back-to-back calls, 1 client, us): "
            f"client {cpu[0]}, server {cpu[1]}; bare trio echo: client {cpu[2]}, "
            f"server {cpu[3]}; load {os.getloadavg()[0]:.2f}",
            flush=True,
        )
    print("targets:")
    if ratios:
        print(
            f"  1 client, get_time p50 / the bare echo's: {statistics.median(ratios):.2f}x "
            f"(median of {len(ratios)} row(s): {', '.join(f'{r:.2f}' for r in ratios)}; "
            "target <= 1.3x)"
        )
    for n, procs, lat, echo in many:
        print(
            f"  {n} clients over {procs} process(es), p99: get_time {pct(lat, 0.99) / 1000:.2f} ms "
            f"(target <= 5 ms), bare echo {pct(echo, 0.99) / 1000:.2f} ms; p50 "
            f"{pct(lat, 0.5) / 1000:.2f} ms vs {pct(echo, 0.5) / 1000:.2f} ms"
        )
    if cpu is not None:
        print(
            f"  CPU per call, us: client {cpu[0]} (echo {cpu[2]}), server {cpu[1]} (echo {cpu[3]})",
            flush=True,
        )
    if not args.streams:
        return
    print(
        f"play streams (8 kHz LIN16, {CHUNK_S:g} s plays kept {LEAD_S:g} s ahead), exact-mix check:"
    )
    best = 0
    for k in args.streams:
        ok, detail = trio.run(streams_ok, host, port, k, args.seconds)
        print(f"  {k:>5} streams: {'ok  ' if ok else 'FAIL'}  {detail}", flush=True)
        if not ok:
            break
        best = k
    print(f"largest clean stream count: {best} (target >= 128)")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--server",
        default=None,
        metavar="HOST:PORT",
        help="measure this server instead of starting one",
    )
    parser.add_argument("--seconds", type=float, default=3.0, help="duration per measurement")
    parser.add_argument(
        "--clients", default="1,16,128", help="comma-separated client counts for the get_time test"
    )
    parser.add_argument(
        "--procs",
        default="1,4",
        help="comma-separated counts of client processes the pollers are "
        "spread over; each client count is measured with each",
    )
    parser.add_argument(
        "--streams",
        default="32,64,128,192,256",
        help="comma-separated stream counts, tried in order until one fails",
    )
    parser.add_argument(
        "--cpu-calls",
        type=int,
        default=3000,
        help="back-to-back get_time calls whose CPU per call is measured on each end (0: skip)",
    )
    args = parser.parse_args(argv)
    args.clients = [int(x) for x in args.clients.split(",") if x]
    args.streams = [int(x) for x in args.streams.split(",") if x]
    args.procs = [int(x) for x in args.procs.split(",") if x] or [1]
    if args.server:
        host, port = parse_server(args.server)
        run(host, port, args)
    else:
        with server_running(SERVER_ARGS) as (host, port, pid):
            run(host, port, args, pid)
    return 0


if __name__ == "__main__":
    sys.exit(main())
