"""The set-up warm-up: a new process, in another folder, finds the renderer and the
synthesizer compiled in numba's cache (what scripts/setup.sh checks after warming it)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from facesynth.warmup import CacheReport, warm_up

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.long
def test_a_new_process_elsewhere_loads_every_compiled_function_from_the_cache(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    warm_up()  # here, in this process: it may compile (a changed source); the next must not
    done = subprocess.run(
        [sys.executable, "-m", "facesynth.warmup", "--check"],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    assert "compiled now" not in done.stderr
    cache = os.environ.get("NUMBA_CACHE_DIR") or "__pycache__"
    assert f"{cache}" in done.stderr or ".cache/numba" in done.stderr
    # the texture mapper and the synthesizer's loop are among them
    count = int(done.stderr.split("): ")[1].split()[0])
    assert count >= 4, done.stderr


def test_the_report_names_what_was_compiled():
    report = CacheReport(loaded=["a.f"], compiled=["b.g"], folders={"/c"})
    assert report.describe() == (
        "numba's cache (/c): 1 compiled functions loaded from it; "
        "1 compiled now and written to it: b.g"
    )
