"""The audio server (loopback), ttsd and ``decface web`` as child processes on free ports, and
headless Chromium driven by Playwright (Debian's /usr/bin/chromium, never a download)."""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest

from bench.browser_rig import CHROMIUM, MUTED, chromium_args
from bench.rig.processes import free_ports, spawn_decface, wait_for_log


@dataclass
class WebSystem:
    tmp: Path
    ports: list[int] = field(default_factory=list)
    procs: dict[str, subprocess.Popen] = field(default_factory=dict)
    url: str = ""
    web_args: tuple[str, ...] = ()
    web_host: str = "127.0.0.1"

    def start(self, *names: str) -> None:
        audio, tts, web = self.ports
        argv = {
            "server": ["server", "--device", "loopback", "--listen", f"127.0.0.1:{audio}"],
            "ttsd": ["ttsd", "--listen", f"127.0.0.1:{tts}", "--server", f"127.0.0.1:{audio}"],
            "web": [
                "web",
                "--listen",
                f"{self.web_host}:{web}",
                "--server",
                f"127.0.0.1:{audio}",
                "--ttsd",
                f"127.0.0.1:{tts}",
                *self.web_args,
            ],
        }
        ready = {
            "server": r"listening on",
            "ttsd": r"ttsd listening",
            "web": r"decface web: open (\S+)",
        }
        for name in names:
            log = self.tmp / f"{name}.log"
            proc = spawn_decface(argv[name], log)
            self.procs[name] = proc
            m = wait_for_log(log, ready[name], proc, timeout=60)
            if name == "web":
                self.url = m.group(1)

    def kill(self, name: str) -> None:
        proc = self.procs.pop(name)
        proc.kill()
        proc.wait(timeout=10)

    def stop(self) -> None:
        for name in list(self.procs)[::-1]:
            self.kill(name)


@contextmanager
def web_system(tmp: Path, *web_args: str, web_host: str = "127.0.0.1") -> Iterator[WebSystem]:
    sys_ = WebSystem(tmp, free_ports(3), web_args=web_args, web_host=web_host)
    try:
        sys_.start("server", "ttsd", "web")
        yield sys_
    finally:
        sys_.stop()


@contextmanager
def chromium(env: dict[str, str] | None = None) -> Iterator[Any]:
    """A headless Chromium (Playwright, Debian's binary, sound not muted); skip if missing."""
    if not os.path.exists(CHROMIUM):
        pytest.skip(f"{CHROMIUM} is not installed (scripts/setup.sh --test installs it)")
    sync_api = pytest.importorskip("playwright.sync_api")
    profile = tempfile.mkdtemp(prefix="decface-chromium-")
    try:
        with sync_api.sync_playwright() as pw:
            ctx = pw.chromium.launch_persistent_context(
                profile,
                executable_path=CHROMIUM,
                headless=True,
                args=chromium_args(),
                ignore_default_args=MUTED,
                env=env,
                viewport={"width": 512, "height": 320},
            )
            try:
                yield ctx
            finally:
                ctx.close()
    finally:
        shutil.rmtree(profile, ignore_errors=True)


@contextmanager
def chromium_browser(env: dict[str, str] | None = None) -> Iterator[Any]:
    """A headless Chromium as :func:`chromium`, whose ``new_page()`` opens each page in a
    context (a window) of its own — so that every page is in front and draws its frames (a
    background tab of one window draws none); skip if missing."""
    if not os.path.exists(CHROMIUM):
        pytest.skip(f"{CHROMIUM} is not installed (scripts/setup.sh --test installs it)")
    sync_api = pytest.importorskip("playwright.sync_api")
    with sync_api.sync_playwright() as pw:
        browser = pw.chromium.launch(
            executable_path=CHROMIUM,
            headless=True,
            args=chromium_args(),
            ignore_default_args=MUTED,
            env=env,
        )
        try:
            yield browser
        finally:
            browser.close()
