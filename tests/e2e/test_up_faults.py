"""``decface up`` owns its children: whatever ends it (SIGKILL, SIGHUP, SIGTERM, Ctrl-C, its output
pipe closed first) none of them survives and the ports are free again; a port held by something
else stops it before it starts anything, one held by a DECface daemon is reused; Ctrl-C at any
moment ends with one short line and status 130, never a traceback."""

from __future__ import annotations

import os
import select
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from bench.rig.processes import ROOT, start_server, up_command
from bench.rig.processes import accepts as _accepts
from bench.rig.processes import children as _children
from bench.rig.processes import decface_alive as _alive
from bench.rig.processes import decface_env as _env
from bench.rig.processes import free_ports as _free_ports
from bench.rig.processes import proc_stat as _proc_stat

#: Generous bounds for a loaded 2-core machine.
START_S = 90
STOP_S = 30
GONE_S = 15


def _mentioning(*ports: int) -> list[int]:
    """Live processes whose command line names one of ``ports`` (what up would have started)."""
    needles = [f"127.0.0.1:{p}".encode() for p in ports]
    out = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            cmdline = (entry / "cmdline").read_bytes()
        except OSError:
            continue
        fields = _proc_stat(int(entry.name))
        if fields and fields[0] != "Z" and any(n in cmdline for n in needles):
            out.append(int(entry.name))
    return out


def _default_signals() -> None:
    """The child starts with SIGINT and SIGHUP at their defaults whatever the test runner has
    (a nohup'd runner ignores SIGHUP), and in a session of its own, as a terminal's job: a
    signal to its process group reaches it and the face, as a Ctrl-C does."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGHUP, signal.SIG_DFL)
    os.setsid()


class Up:
    """``decface up --headless --device loopback [FLAGS]`` on free ports, its output read from a
    pipe."""

    def __init__(
        self, audio: int | None = None, tts: int | None = None, flags: tuple[str, ...] = ()
    ) -> None:
        free = _free_ports(2)
        self.audio = audio or free[0]
        self.tts = tts or free[1]
        self.proc = subprocess.Popen(
            up_command(self.audio, self.tts, "--headless", *flags),
            cwd=ROOT,
            env=_env(),
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            preexec_fn=_default_signals,
        )
        self.text = ""
        self.kids: list[int] = []

    def read(self, timeout: float = 0.1) -> None:
        """Append whatever up has written within ``timeout`` to :attr:`text`."""
        if self.proc.stdout is None or self.proc.stdout.closed:
            return
        fd = self.proc.stdout.fileno()
        end = time.monotonic() + timeout
        while True:
            ready, _, _ = select.select([fd], [], [], max(0.0, end - time.monotonic()))
            if not ready:
                return
            chunk = os.read(fd, 65536)
            if not chunk:
                return
            self.text += chunk.decode(errors="replace")

    def wait_for(self, needle: str, timeout: float = START_S) -> None:
        deadline = time.monotonic() + timeout
        while needle not in self.text:
            assert self.proc.poll() is None or needle in self.text, self.text
            assert time.monotonic() < deadline, f"no {needle!r}:\n{self.text}"
            self.read()

    def started(self) -> Up:
        self.wait_for("Ctrl-C stops everything")
        self.kids = _children(self.proc.pid)
        return self

    def finish(self, timeout: float = STOP_S) -> int:
        """Wait for up to exit (reading its output); its status."""
        deadline = time.monotonic() + timeout
        while self.proc.poll() is None:
            if time.monotonic() > deadline:
                self.proc.kill()
                raise AssertionError(f"decface up did not stop:\n{self.text}")
            self.read()
        self.read(0.5)
        return self.proc.returncode

    def assert_all_gone(self, timeout: float = GONE_S) -> None:
        """Every child dies within ``timeout`` and both ports are free again."""
        deadline = time.monotonic() + timeout
        while [k for k in self.kids if _alive(k)] and time.monotonic() < deadline:
            time.sleep(0.05)
        left = [k for k in self.kids if _alive(k)]
        assert not left, f"left running: {left}\n{self.text}"
        assert not _accepts(self.audio) and not _accepts(self.tts), self.text

    def cleanup(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        for k in self.kids:
            if _alive(k):
                os.kill(k, signal.SIGKILL)
        if self.proc.stdout is not None:
            self.proc.stdout.close()


@pytest.fixture
def up():
    made: list[Up] = []

    def start(**kw) -> Up:
        made.append(Up(**kw))
        return made[-1]

    yield start
    for u in made:
        u.cleanup()


# -- whatever ends it, the children die with it --------------------------------------------------
STOPS = {  # signal -> up's exit status (None: up cannot say, it was killed)
    "sigkill": (signal.SIGKILL, None),
    "sighup": (signal.SIGHUP, 129),
    "sigterm": (signal.SIGTERM, 0),
    "sigint": (signal.SIGINT, 130),
}


@pytest.mark.parametrize("how", list(STOPS))
def test_children_die_with_up(up, how):
    sig, expected = STOPS[how]
    u = up().started()
    assert len(u.kids) == 3 and all(_alive(k) for k in u.kids), (u.kids, u.text)
    os.kill(u.proc.pid, sig)
    status = u.finish()
    u.assert_all_gone()
    if expected is None:
        assert status == -signal.SIGKILL
    else:
        assert status == expected, u.text
        assert "Traceback" not in u.text, u.text
        last = u.text.strip().splitlines()[-1]
        assert "face stopped, ttsd stopped, audio server stopped" in last, u.text


def test_ctrl_c_after_the_output_pipe_closed(up):
    """``decface up 2>&1 | tee up.log`` and Ctrl-C: tee dies with the pipe's read end first; the
    status lines up then writes fail, and the shutdown goes on regardless."""
    u = up().started()
    u.proc.stdout.close()
    os.killpg(u.proc.pid, signal.SIGINT)  # the terminal's Ctrl-C: up and the face
    assert u.finish() == 130
    u.assert_all_gone()


def test_ctrl_c_while_speaking(up):
    u = up().started()
    res = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "decface",
            "say",
            "--ttsd",
            f"127.0.0.1:{u.tts}",
            "This sentence is long enough to still be sounding when the user presses control C.",
        ],
        cwd=ROOT,
        env=_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
    )
    try:
        assert res.wait(timeout=60) == 0, res.stdout.read()
        os.killpg(u.proc.pid, signal.SIGINT)
        assert u.finish() == 130, u.text
    finally:
        if res.poll() is None:
            res.kill()
        res.stdout.close()
    u.assert_all_gone()
    assert "Traceback" not in u.text and "ExceptionGroup" not in u.text, u.text
    assert (
        u.text.strip().splitlines()[-1]
        == "decface up: interrupted; face stopped, ttsd stopped, audio server stopped"
    ), u.text


def test_ctrl_c_while_starting(up):
    """Ctrl-C once the audio server is up, while ttsd starts: one line, status 130, nothing
    left running."""
    u = up()
    u.wait_for("audio server running")
    u.kids = _children(u.proc.pid)
    os.killpg(u.proc.pid, signal.SIGINT)
    assert u.finish() == 130, u.text
    u.assert_all_gone()
    assert "Traceback" not in u.text, u.text
    assert u.text.strip().splitlines()[-1].startswith("decface up: interrupted;"), u.text


# -- ports: free, ours, or someone else's ---------------------------------------------------------
@pytest.mark.parametrize("which", ["audio", "tts"])
def test_a_port_held_by_something_else_starts_nothing(up, which):
    with socket.socket() as squatter:
        squatter.bind(("127.0.0.1", 0))
        squatter.listen()  # accepts connections, never says a word
        port = squatter.getsockname()[1]
        u = up(**{which: port})
        status = u.finish(timeout=60)
        assert status != 0, u.text
        lines = [ln for ln in u.text.splitlines() if ln.strip()]
        assert len(lines) == 1 and f"127.0.0.1:{port}" in lines[0], u.text
        assert "not a DECface" in lines[0] and "running" not in u.text, u.text
        assert not _mentioning(u.audio, u.tts), u.text


def _server(tmp_path: Path, device: str = "loopback") -> tuple[subprocess.Popen, int]:
    """``decface server`` on a free port (the rig's :func:`start_server`); (process, port)."""
    proc, address = start_server(tmp_path, ("--device", device), timeout=START_S)
    return proc, int(address.rsplit(":", 1)[1])


def test_a_running_decface_server_is_reused(up, tmp_path):
    server, audio = _server(tmp_path)
    (tts,) = _free_ports(1)
    try:
        u = up(audio=audio, tts=tts).started()
        assert f"reusing the audio server already running at 127.0.0.1:{audio}" in u.text
        assert "audio server running" not in u.text, u.text
        assert len(u.kids) == 2, (u.kids, u.text)  # ttsd and the face, no second server
        os.killpg(u.proc.pid, signal.SIGINT)
        assert u.finish() == 130, u.text
        assert "face stopped, ttsd stopped" in u.text and "audio server stopped" not in u.text
        deadline = time.monotonic() + GONE_S
        while [k for k in u.kids if _alive(k)] and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not [k for k in u.kids if _alive(k)], u.text
        assert not _accepts(tts)
        assert server.poll() is None and _accepts(audio)  # not ours to stop
    finally:
        server.terminate()
        server.wait(timeout=STOP_S)


def test_a_daemon_of_the_other_protocol_is_refused(up, tmp_path):
    """A DECface audio server on the ttsd port is not a ttsd: one line, nothing started."""
    server, tts = _server(tmp_path, device="null")
    (audio,) = _free_ports(1)
    try:
        u = up(audio=audio, tts=tts)
        assert u.finish(timeout=60) == 1, u.text
        lines = [ln for ln in u.text.splitlines() if ln.strip()]
        assert len(lines) == 1, u.text
        assert f"127.0.0.1:{tts} is held by a DECface daemon that is not the ttsd" in lines[0]
        assert not _accepts(audio) and not [p for p in _mentioning(audio)]
    finally:
        server.terminate()
        server.wait(timeout=STOP_S)


# -- in-process: the pieces -------------------------------------------------------------------
def test_interrupt_while_importing_is_one_line(monkeypatch, capsys):
    from decface import cli

    def importing():
        raise KeyboardInterrupt

    monkeypatch.delenv("DECFACE_UP_CHILD", raising=False)
    monkeypatch.setattr(cli, "build_parser", importing)
    assert cli.main(["up", "--headless"]) == 130
    assert capsys.readouterr().err == "decface up: interrupted\n"


def test_interrupt_inside_an_exception_group_is_one_line(monkeypatch, capsys):
    """Ctrl-C while speaking: trio hands several interrupted tasks up as one group."""
    import argparse

    from decface import cli

    def speaking(args):
        raise BaseExceptionGroup(
            "nursery", [KeyboardInterrupt(), BaseExceptionGroup("inner", [KeyboardInterrupt()])]
        )

    parser = argparse.ArgumentParser()
    parser.set_defaults(handler=speaking)
    monkeypatch.delenv("DECFACE_UP_CHILD", raising=False)
    monkeypatch.setattr(cli, "build_parser", lambda: parser)
    assert cli.main([]) == 130
    assert capsys.readouterr().err == "decface: interrupted\n"
    monkeypatch.setenv("DECFACE_UP_CHILD", "1")  # under up, up reports the stop
    assert cli.main([]) == 130
    assert capsys.readouterr().err == ""


def test_a_group_without_an_interrupt_still_raises(monkeypatch):
    import argparse

    from decface import cli

    def failing(args):
        raise ExceptionGroup("nursery", [ValueError("a"), ValueError("b")])

    parser = argparse.ArgumentParser()
    parser.set_defaults(handler=failing)
    monkeypatch.setattr(cli, "build_parser", lambda: parser)
    with pytest.raises(ExceptionGroup):
        cli.main([])


def test_the_watchdog_fallback_kills_what_it_watches():
    """Where there is no parent-death signal, a watchdog kills the children once up's end of
    its pipe closes (as it does however up ends); a child up reaped itself is left alone."""
    from decface.up_children import Watchdog

    dog = Watchdog(grace=1.0)
    kept = subprocess.Popen(["sleep", "60"], start_new_session=True)
    watched = subprocess.Popen(["sleep", "60"], start_new_session=True)
    try:
        dog.watch(kept.pid)
        dog.watch(watched.pid)
        dog.forget(kept.pid)
        dog.close()
        assert watched.wait(timeout=GONE_S) == -signal.SIGTERM
        assert dog.proc.wait(timeout=GONE_S) == 0
        assert kept.poll() is None
    finally:
        for p in (kept, watched):
            if p.poll() is None:
                p.kill()
                p.wait()


def test_the_parent_death_signal_is_set_in_the_child():
    """The preexec_fn sets PR_SET_PDEATHSIG to SIGTERM (read back with PR_GET_PDEATHSIG)."""
    from decface.up_children import parent_death_preexec

    if not sys.platform.startswith("linux"):
        pytest.skip("Linux only")
    code = (
        "import ctypes, signal; v = ctypes.c_int(); "
        "ctypes.CDLL(None).prctl(2, ctypes.byref(v), 0, 0, 0); print(v.value)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        preexec_fn=parent_death_preexec(),
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert out.stdout.strip() == str(int(signal.SIGTERM)), out
