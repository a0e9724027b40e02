"""Run ``decface`` subcommands as child processes, the way a user does, for the process tests
(end to end, ``decface up``, the Tk window) and the benchmarks: one environment, one spawner,
one log watcher, one way to stop them, and the server, ttsd and a headless face each started
in one place (waiting for its banner, or its first frame)."""

from __future__ import annotations

import contextlib
import ctypes
import os
import re
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator, Sequence
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

#: The banners the daemons print once they listen (the port in group 1).
SERVER_LISTENING = r"listening on 127\.0\.0\.1:(\d+)"
TTSD_LISTENING = r"ttsd listening on 127\.0\.0\.1:(\d+)"


def decface_env(display: str | None = None, base: dict[str, str] | None = None) -> dict[str, str]:
    """This environment (or ``base``) with the repository importable, unbuffered output, and
    none of the user's AUDIOSERVER/TTSD/DISPLAY leaking in (``display`` sets DISPLAY)."""
    env = dict(os.environ if base is None else base)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    env["PYTHONUNBUFFERED"] = "1"
    for key in ("AUDIOSERVER", "TTSD", "DISPLAY"):
        env.pop(key, None)
    if display is not None:
        env["DISPLAY"] = display
    return env


def die_with_parent() -> None:
    """``preexec_fn`` for child processes: SIGTERM them when their parent dies, however it
    dies (Linux ``PR_SET_PDEATHSIG``; nothing elsewhere)."""
    with contextlib.suppress(Exception):
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)


def up_command(audio: int, tts: int, *flags: str) -> list[str]:
    """The argv of ``decface up FLAGS`` on the loopback device, its audio server on port
    ``audio`` and ttsd on ``tts``."""
    return [
        sys.executable,
        "-m",
        "decface",
        "up",
        *flags,
        "--device",
        "loopback",
        "--audio-port",
        str(audio),
        "--tts-port",
        str(tts),
    ]


def spawn_decface(
    args: Sequence[str],
    log: Path,
    display: str | None = None,
    env: dict[str, str] | None = None,
) -> subprocess.Popen:
    """Start ``decface ARGS`` with its output (both streams) going to ``log`` (``env``: the
    environment to start from, default this one); it ends when this process does."""
    return subprocess.Popen(
        [sys.executable, "-m", "decface", *args],
        cwd=ROOT,
        env=decface_env(display, env),
        stdin=subprocess.DEVNULL,
        stdout=log.open("w"),
        stderr=subprocess.STDOUT,
        preexec_fn=die_with_parent,
    )


def run_decface(
    *args: str, timeout: float = 60, stdin: str | None = None, background: bool = False
) -> str:
    """Run one ``decface`` command to completion; its standard output (raises if it fails).
    ``background``: at a lower CPU priority, as a client on another machine would not compete
    with the face for this one's cores (the test's own helpers must not skew what it measures).
    """
    res = subprocess.run(
        [sys.executable, "-m", "decface", *args],
        cwd=ROOT,
        env=decface_env(),
        input=stdin,
        capture_output=True,
        text=True,
        timeout=timeout,
        preexec_fn=_lower_priority if background else None,
    )
    if res.returncode != 0:
        raise RuntimeError(
            f"decface {' '.join(args)} failed ({res.returncode}):\n{res.stdout}\n{res.stderr}"
        )
    return res.stdout


def _lower_priority() -> None:
    os.nice(10)


def wait_for_log(log: Path, pattern: str, proc: subprocess.Popen, timeout: float = 30) -> re.Match:
    """Wait until ``pattern`` appears in ``log``; raise if ``proc`` ends or time runs out."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        m = re.search(pattern, log.read_text()) if log.exists() else None
        if m:
            return m
        if proc.poll() is not None:
            raise RuntimeError(
                f"{log.name}: process ended ({proc.returncode}):\n{log.read_text()[-3000:]}"
            )
        time.sleep(0.05)
    raise RuntimeError(f"{log.name}: no {pattern!r} within {timeout} s:\n{log.read_text()[-3000:]}")


def stop_processes(procs: Sequence[subprocess.Popen], timeout: float = 10.0) -> None:
    """SIGTERM each (last started first), then SIGKILL what has not ended in ``timeout``."""
    for p in reversed(procs):
        if p.poll() is None:
            p.terminate()
    deadline = time.monotonic() + timeout
    for p in procs:
        try:
            p.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def start_server(
    tmp: Path,
    device_args: Sequence[str] = ("--device", "loopback"),
    env: dict[str, str] | None = None,
    timeout: float = 30,
) -> tuple[subprocess.Popen, str]:
    """``decface server`` on a free port, its log ``tmp/server.log``; (process, HOST:PORT)."""
    log = tmp / "server.log"
    proc = spawn_decface(["server", "--listen", "127.0.0.1:0", *device_args], log, env=env)
    return proc, _listening(proc, log, SERVER_LISTENING, timeout)


@contextlib.contextmanager
def server_running(
    args: Sequence[str] = ("--device", "loopback"),
) -> Iterator[tuple[str, int, int]]:
    """``decface server ARGS`` on a free port for the length of a ``with`` block (its log in a
    temporary folder, shown if it fails to start); yields (host, port, its process id)."""
    with tempfile.TemporaryDirectory(prefix="decface-server-") as tmp:
        proc, address = start_server(Path(tmp), args)
        try:
            host, port = address.rsplit(":", 1)
            yield host, int(port), proc.pid
        finally:
            stop_processes([proc])


def start_ttsd(
    tmp: Path, audio: str, args: Sequence[str] = (), timeout: float = 90
) -> tuple[subprocess.Popen, str]:
    """``decface ttsd`` on a free port speaking on ``audio``, its log ``tmp/ttsd.log``;
    (process, HOST:PORT)."""
    log = tmp / "ttsd.log"
    proc = spawn_decface(["ttsd", "--listen", "127.0.0.1:0", "--audioserver", audio, *args], log)
    return proc, _listening(proc, log, TTSD_LISTENING, timeout)


def _listening(proc: subprocess.Popen, log: Path, banner: str, timeout: float) -> str:
    """``127.0.0.1:PORT`` once ``proc`` logs ``banner``; ``proc`` stopped if it never does."""
    try:
        port = wait_for_log(log, banner, proc, timeout).group(1)
    except BaseException:
        stop_processes([proc])
        raise
    return f"127.0.0.1:{port}"


def start_face(
    tmp: Path,
    audio: str,
    tts: str,
    seconds: float,
    args: Sequence[str] = (),
    frame_log: Path | None = None,
    timeout: float = 90,
) -> subprocess.Popen:
    """A headless ``decface face`` for ``seconds`` writing its frame log (default
    ``tmp/frames.jsonl``), its output in ``tmp/face.log``; returns once its first frame is
    logged."""
    frame_log = frame_log or tmp / "frames.jsonl"
    log = tmp / "face.log"
    proc = spawn_decface(
        [
            "face",
            "--headless",
            "--server",
            audio,
            "--ttsd",
            tts,
            "--frame-log",
            str(frame_log),
            "--duration",
            f"{seconds:.1f}",
            *args,
        ],
        log,
    )
    deadline = time.monotonic() + timeout
    while not (frame_log.exists() and frame_log.stat().st_size > 0):
        if proc.poll() is not None or time.monotonic() > deadline:
            stop_processes([proc])
            raise RuntimeError(f"the face did not start:\n{log.read_text()[-3000:]}")
        time.sleep(0.05)
    return proc


def free_ports(n: int) -> list[int]:
    """``n`` distinct TCP ports free on 127.0.0.1 right now."""
    socks = [socket.socket() for _ in range(n)]
    try:
        for s in socks:
            s.bind(("127.0.0.1", 0))
        return [s.getsockname()[1] for s in socks]
    finally:
        for s in socks:
            s.close()


def accepts(port: int, timeout: float = 0.5) -> bool:
    """True when something accepts TCP connections on 127.0.0.1:``port``."""
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=timeout):
            return True
    except OSError:
        return False


def proc_stat(pid: int) -> list[str] | None:
    """The fields of ``/proc/PID/stat`` after the command name (state first), or None when
    there is no such process."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None


def children(pid: int) -> list[int]:
    """Direct children of ``pid`` (from /proc)."""
    out = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            fields = proc_stat(int(entry.name))
            if fields is not None and int(fields[1]) == pid:
                out.append(int(entry.name))
    return out


def decface_alive(pid: int) -> bool:
    """True while ``pid`` runs a decface command and is not a zombie (the cmdline check keeps a
    reused pid from being taken for one)."""
    fields = proc_stat(pid)
    try:
        cmdline = Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return False
    return fields is not None and fields[0] != "Z" and b"decface" in cmdline
