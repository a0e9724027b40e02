"""Compile once what every render runs, and check that later processes find it compiled.

The synthesizer's sample loop and the texture mapper's pixel loops are compiled by numba
(``cache=True``): the first process to run them compiles them, 25–45 s on a loaded 2-core
machine, and writes the machine code to numba's on-disk cache — beside each module
(``__pycache__``) where that folder can be written, else in the user's own cache folder
(``~/.cache/numba``), or in ``NUMBA_CACHE_DIR`` when that is set; every later process loads it
in a fraction of a second.  ``scripts/setup.sh`` runs this module so that a user's first
``decface render`` or ``decface batch`` does not pay the compile, then runs it again with
``--check`` from another folder, in a new process, to see that the cache is found:

    python3 -m facesynth.warmup            # render a short clip; say what was compiled
    python3 -m facesynth.warmup --check    # ... and exit 1 if anything had to be compiled
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

#: The packages whose compiled functions a render runs.
PACKAGES = ("facesynth", "ttsd", "pcm")


def warm_up(encoder_threads: int = 0) -> None:
    """Load and compile what every render uses: the lexicon, the voices, the synthesizer, the
    shipped face and the renderer, and the encoders (a short clip rendered and thrown away;
    ``encoder_threads`` as :class:`~facesynth.clip.ClipOptions` takes it)."""
    from facesynth.clip import ClipOptions, render_clip
    from ttsd import api as tts

    tts.preload()
    with tempfile.TemporaryDirectory(prefix="decface-warm-") as tmp:
        render_clip("Ready.", Path(tmp) / "warm.mp4", ClipOptions(encoder_threads=encoder_threads))


def compiled_functions() -> dict[str, Any]:
    """numba's compiled functions defined in :data:`PACKAGES`' modules loaded in this
    process, by qualified name."""
    from numba.core.dispatcher import Dispatcher

    found: dict[str, Any] = {}
    for name, module in list(sys.modules.items()):
        if module is None or name.split(".")[0] not in PACKAGES:
            continue
        for attr, obj in vars(module).items():
            if isinstance(obj, Dispatcher) and obj.py_func.__module__ == name:
                found[f"{name}.{attr}"] = obj
    return found


@dataclass
class CacheReport:
    """Which compiled functions this process loaded from numba's cache and which it compiled
    (a function inlined into others, or not run, is in neither), and the cache folders."""

    loaded: list[str] = field(default_factory=list)
    compiled: list[str] = field(default_factory=list)
    folders: set[str] = field(default_factory=set)

    def describe(self) -> str:
        """One line for a person."""
        where = ", ".join(sorted(self.folders)) or "none used"
        text = f"numba's cache ({where}): {len(self.loaded)} compiled functions loaded from it"
        if self.compiled:
            text += f"; {len(self.compiled)} compiled now and written to it: " + ", ".join(
                sorted(self.compiled)
            )
        return text


def cache_report() -> CacheReport:
    """What :func:`compiled_functions` found in the cache and what they compiled, so far."""
    report = CacheReport()
    for name, func in sorted(compiled_functions().items()):
        stats = func.stats
        if stats.cache_misses:
            report.compiled.append(name)
        elif stats.cache_hits:
            report.loaded.append(name)
        else:
            continue
        report.folders.add(str(stats.cache_path))
    return report


def main(argv: Sequence[str] | None = None) -> int:
    """Warm up; 0, or 1 with ``--check`` when something had to be compiled."""
    ap = argparse.ArgumentParser(prog="python3 -m facesynth.warmup", description=__doc__)
    ap.add_argument(
        "--check", action="store_true", help="exit 1 if anything was compiled, not loaded"
    )
    args = ap.parse_args(argv)
    started = time.perf_counter()
    warm_up()
    report = cache_report()
    print(
        f"decface warm-up: {time.perf_counter() - started:.1f} s; {report.describe()}",
        file=sys.stderr,
    )
    if args.check and (report.compiled or not report.loaded):
        print(
            "decface warm-up: numba's cache was not found by this process: the first render of "
            "each new process will compile (is the cache folder writable? NUMBA_CACHE_DIR?)",
            file=sys.stderr,
        )
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
