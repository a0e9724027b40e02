"""Connection flood: idle and dripping connections against the audio server, on 127.0.0.1 only.

    python3 bench/flood_bench.py                      # starts its own loopback server
    python3 bench/flood_bench.py --seconds 20 --idle 1000 --drip 200
    python3 bench/flood_bench.py --server 127.0.0.1:PORT   # a running server (loopback only)

An attacker process keeps ``--idle`` connections open that never say a word and ``--drip``
connections that send a ``hello`` one byte every ``--drip-interval`` seconds (so it never
completes in time); whatever the server drops is reopened ``--reconnect`` seconds later, so the
pressure never lets up.  Meanwhile this process, on a connection made before the flood, polls
``get_time`` at 60 Hz (a face's clock reading, twice over) and every ``--new-every`` seconds
opens a *new* connection, shakes hands and asks the time once.  Reported: every poll answered or
not, get_time p50/p99/max (client side), how many new clients were served and how long they
took, what the attacker saw (connections opened, dropped by the server).  Targets: every poll
answered, every new client served, get_time p99 <= 5 ms.

Bounded: at most ``--idle + --drip`` attacking connections at once, only to a loopback address,
and everything stops by itself after ``--seconds`` (plus the ramp-up).  The open-files limit is
raised for the attacker (each of its connections is a descriptor).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
import trio  # noqa: E402

from audioserver.address import parse_server  # noqa: E402
from bench.rig.processes import server_running  # noqa: E402
from protocol.audio_ops import AUDIO_PROTOCOL, AUDIO_PROTOCOL_VERSION  # noqa: E402
from protocol.connection import Connection, Role  # noqa: E402
from protocol.events import Hello  # noqa: E402

POLL_HZ = 60.0
TARGET_P99_MS = 5.0


def raise_nofile(needed: int) -> int:
    """Raise this process's open-files soft limit towards ``needed``; the limit now."""
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    if soft < needed:
        top = needed if hard == resource.RLIM_INFINITY else min(needed, hard)
        resource.setrlimit(resource.RLIMIT_NOFILE, (top, hard))
    return resource.getrlimit(resource.RLIMIT_NOFILE)[0]


# -- the attacker (a process of its own) ------------------------------------------------------


def _hello_bytes() -> bytes:
    conn = Connection(Role.CLIENT, protocol=AUDIO_PROTOCOL, version=AUDIO_PROTOCOL_VERSION)
    return conn.send(Hello(AUDIO_PROTOCOL, AUDIO_PROTOCOL_VERSION, "flood-drip"))


async def _attacker(
    host: str,
    port: int,
    idle: int,
    drip: int,
    seconds: float,
    reconnect: float,
    drip_interval: float,
) -> dict:
    counts = {"opened": 0, "dropped": 0, "connect_failed": 0, "bytes_dripped": 0}
    hello = _hello_bytes()
    end = trio.current_time() + seconds
    ramped = trio.Event()
    up = 0

    async def one(dripping: bool) -> None:
        nonlocal up
        first = True
        while trio.current_time() < end:
            try:
                stream = await trio.open_tcp_stream(host, port)
            except OSError:
                counts["connect_failed"] += 1
                await trio.sleep(reconnect)
                continue
            counts["opened"] += 1
            if first:
                first = False
                up += 1
                if up == idle + drip:
                    ramped.set()
            async with stream:
                with trio.move_on_at(end):
                    try:
                        if dripping:
                            sent = 0
                            while True:
                                await stream.send_all(hello[sent % len(hello) :][:1])
                                sent += 1
                                counts["bytes_dripped"] += 1
                                with trio.move_on_after(drip_interval):
                                    if not await stream.receive_some(4096):
                                        break  # dropped by the server
                        else:
                            while await stream.receive_some(4096):
                                pass
                    except (trio.BrokenResourceError, trio.ClosedResourceError, OSError):
                        pass
                    counts["dropped"] += 1
            await trio.sleep(reconnect)

    async with trio.open_nursery() as nursery:
        for i in range(idle + drip):
            nursery.start_soon(one, i >= idle)
            if i % 50 == 49:
                await trio.sleep(0.01)  # ramp up over a fraction of a second
        with trio.move_on_after(30):
            await ramped.wait()
        print(json.dumps({"ramped": True}), flush=True)
    return counts


def run_attacker(args: argparse.Namespace) -> int:
    limit = raise_nofile(args.idle + args.drip + 256)
    if limit < args.idle + args.drip + 64:
        print(
            json.dumps(
                {
                    "error": f"open-files limit {limit} is too low for "
                    f"{args.idle + args.drip} connections"
                }
            ),
            flush=True,
        )
        return 1
    host, port = parse_server(args.server)
    counts = trio.run(
        _attacker,
        host,
        port,
        args.idle,
        args.drip,
        args.seconds,
        args.reconnect,
        args.drip_interval,
    )
    print(json.dumps(counts), flush=True)
    return 0


# -- the measuring side ------------------------------------------------------------------------


async def _measure(host: str, port: int, args: argparse.Namespace) -> dict:
    from audioserver.client import AudioClient

    rtts: list[float] = []
    poll_failures: list[str] = []
    new_ms: list[float] = []
    new_failures: list[str] = []
    async with AudioClient.connect(host, port, client_name="flood-poller") as poller:
        await poller.get_time()
        cmd = [
            sys.executable,
            __file__,
            "--attack",
            "--server",
            f"{host}:{port}",
            "--idle",
            str(args.idle),
            "--drip",
            str(args.drip),
            "--seconds",
            str(args.seconds + 5),
            "--reconnect",
            str(args.reconnect),
            "--drip-interval",
            str(args.drip_interval),
        ]
        attack = await trio.lowlevel.open_process(cmd, stdout=subprocess.PIPE)
        assert attack.stdout is not None  # stdout=PIPE
        try:
            out = b""
            with trio.fail_after(60):
                while b"\n" not in out:
                    chunk = await attack.stdout.receive_some(4096)
                    if not chunk:
                        raise SystemExit("the attacker ended before ramping up")
                    out += chunk
            first = json.loads(out.split(b"\n")[0])
            if "error" in first:
                raise SystemExit(f"attacker: {first['error']}")
            end = trio.current_time() + args.seconds

            async def poll() -> None:
                period = 1.0 / POLL_HZ
                due = trio.current_time()
                while trio.current_time() < end:
                    t = time.perf_counter_ns()
                    try:
                        with trio.fail_after(1.0):
                            await poller.get_time()
                        rtts.append((time.perf_counter_ns() - t) / 1e6)
                    except Exception as exc:  # noqa: BLE001 - counted, reported
                        poll_failures.append(f"{type(exc).__name__}: {exc}")
                    due += period
                    await trio.sleep_until(due)

            async def newcomers() -> None:
                while trio.current_time() < end:
                    t = time.perf_counter_ns()
                    try:
                        with trio.fail_after(5.0):
                            async with AudioClient.connect(
                                host, port, client_name="flood-new"
                            ) as c:
                                await c.get_time()
                        new_ms.append((time.perf_counter_ns() - t) / 1e6)
                    except Exception as exc:  # noqa: BLE001 - counted, reported
                        new_failures.append(f"{type(exc).__name__}: {exc}")
                    await trio.sleep(args.new_every)

            async with trio.open_nursery() as nursery:
                nursery.start_soon(poll)
                nursery.start_soon(newcomers)
            rest = out.split(b"\n", 1)[1]
            with trio.fail_after(30):
                async for chunk in attack.stdout:
                    rest += chunk
            counts = json.loads(rest.strip().splitlines()[-1]) if rest.strip() else {}
        finally:
            if attack.returncode is None:
                attack.kill()
            with trio.CancelScope(shield=True):
                await attack.wait()
    return {
        "rtts": rtts,
        "poll_failures": poll_failures,
        "new_ms": new_ms,
        "new_failures": new_failures,
        "attacker": counts,
    }


def _quantiles(values: list[float]) -> str:
    if not values:
        return "none"
    a = np.asarray(values)
    return f"p50 {np.quantile(a, 0.5):.3f}  p99 {np.quantile(a, 0.99):.3f}  max {a.max():.3f}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--server",
        default=None,
        metavar="HOST:PORT",
        help="a running audio server on a loopback address",
    )
    parser.add_argument("--seconds", type=float, default=20.0, help="measuring time (s)")
    parser.add_argument("--idle", type=int, default=1000, help="connections that never speak")
    parser.add_argument(
        "--drip", type=int, default=200, help="connections that drip a hello one byte at a time"
    )
    parser.add_argument(
        "--drip-interval",
        type=float,
        default=1.0,
        metavar="S",
        help="seconds between two dripped bytes (default 1)",
    )
    parser.add_argument(
        "--reconnect",
        type=float,
        default=1.0,
        metavar="S",
        help="an attacker connection dropped by the server reopens after S s",
    )
    parser.add_argument(
        "--new-every",
        type=float,
        default=0.25,
        metavar="S",
        help="a new client connects every S seconds (default 0.25)",
    )
    parser.add_argument("--attack", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if not 0 < args.seconds <= 600 or not 0 <= args.idle + args.drip <= 5000:
        parser.error("--seconds must be within (0, 600] and --idle + --drip at most 5000")
    if args.server is not None:
        host, _ = parse_server(args.server)
        if host not in ("127.0.0.1", "localhost", "::1"):
            parser.error("the flood is only ever aimed at a loopback address")
    if args.attack:
        return run_attacker(args)

    with contextlib.ExitStack() as stack:
        host, port = (
            parse_server(args.server) if args.server else stack.enter_context(server_running())[:2]
        )
        load = os.getloadavg()[0]
        print(
            f"flood against the audio server at {host}:{port}: {args.idle} idle + "
            f"{args.drip} dripping connections (reopened {args.reconnect:g} s after a drop), "
            f"{args.seconds:g} s; {os.cpu_count()} CPUs; load {load:.2f} at the start",
            flush=True,
        )
        res = trio.run(_measure, host, port, args)
    rtts, polls_failed = res["rtts"], res["poll_failures"]
    new_ms, new_failed = res["new_ms"], res["new_failures"]
    attacker = res["attacker"]
    p99 = float(np.quantile(np.asarray(rtts), 0.99)) if rtts else float("inf")
    print(
        f"get_time at {POLL_HZ:g} Hz on an established connection: {len(rtts)} answered, "
        f"{len(polls_failed)} failed; ms: {_quantiles(rtts)}"
    )
    print(
        f"new clients (connect + handshake + get_time): {len(new_ms)} served, "
        f"{len(new_failed)} failed; ms: {_quantiles(new_ms)}"
    )
    print(
        f"attacker: {attacker.get('opened', 0)} connections opened, "
        f"{attacker.get('dropped', 0)} dropped by the server, "
        f"{attacker.get('connect_failed', 0)} connects failed, "
        f"{attacker.get('bytes_dripped', 0)} bytes dripped"
    )
    print(f"load average at the end {os.getloadavg()[0]:.2f}")
    for what in polls_failed[:3] + new_failed[:3]:
        print(f"  failure: {what}")
    ok = not polls_failed and not new_failed and p99 <= TARGET_P99_MS
    print(
        f"targets (every poll answered, every new client served, get_time p99 <= "
        f"{TARGET_P99_MS:g} ms): {'met' if ok else 'NOT met'}"
    )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
