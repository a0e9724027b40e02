"""``decface batch``: every line of a manifest rendered on a dask.distributed cluster."""

from __future__ import annotations

import argparse
import os
import signal
import sys
from pathlib import Path

from facesynth.cli_args import add_frame_arguments
from service.cli import words_per_minute

EPILOG = (
    "exit status: 0 every line written (or skipped: done before, inputs unchanged); 1 some "
    "lines failed (results.csv says why; the others are written); 2 a manifest that cannot be "
    "run as a whole, a bad option, or a cluster that cannot be started or reached; 130 "
    "interrupted (what was done is kept; run it again to finish)."
)


#: Failed lines named on standard error (all of them are in results.csv).
MAX_ERRORS_SHOWN = 20


def _workers(text: str) -> int:
    value = int(text)
    if not 1 <= value <= 1024:
        raise argparse.ArgumentTypeError(f"--workers must be 1..1024, got {text!r}")
    return value


def _outputs(text: str) -> tuple[str, ...]:
    from facesynth.batch.manifest import parse_outputs

    try:
        return parse_outputs(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def default_workers() -> int:
    """The cores this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``decface batch`` to the ``decface`` parser."""
    p = sub.add_parser(
        "batch",
        help="render every line of a manifest (CSV or JSON Lines) on a dask.distributed cluster",
        description="Render each line of MANIFEST (CSV with a header row, or JSON Lines) as "
        "DIR/<id>.mp4 (and .gif, .wav, .json timeline, .tsv Rhubarb cues, .jsonl Polly marks as "
        "its outputs column asks), with a row per line in DIR/results.csv (id, status, "
        "seconds, outputs, error).  Columns: id, text, and optionally audio (a recording to "
        "speak, aligned to text), voice, rate, face (a photo or a decface fit face file), fps, "
        "size, outputs (mp4 gif wav timeline rhubarb polly).  Relative paths are relative to "
        "the manifest.  Run it again to finish or update a batch: lines whose inputs have not "
        "changed since they succeeded are skipped.",
        epilog=EPILOG,
    )
    p.add_argument("manifest", type=Path, metavar="MANIFEST", help="the lines: .csv or .jsonl")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="DIR", help="output folder")
    where = p.add_mutually_exclusive_group()
    where.add_argument(
        "--workers",
        type=_workers,
        default=None,
        metavar="N",
        help="worker processes of the local cluster, one thread each (default: the number of "
        "cores)",
    )
    where.add_argument(
        "--scheduler",
        metavar="tcp://HOST:8786",
        help="run on an existing dask cluster (dask scheduler / dask worker, with decface "
        "installed on the workers) instead of a local one",
    )
    p.add_argument("--voice", default="paul", help="voice for lines without one (default paul)")
    p.add_argument("--rate", type=words_per_minute, default=None, help="words per minute default")
    add_frame_arguments(p, of=" of lines without their own")
    p.add_argument(
        "--outputs", type=_outputs, default=("mp4",), help="outputs default (mp4; e.g. 'mp4 wav')"
    )
    p.add_argument("--face", type=Path, help="face default: a photo or a decface fit face file")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Handle ``decface batch``."""
    # here: the batch modules load dask, the renderer and the synthesizer's tables
    from facesynth.batch.linetime import TimeSplit
    from facesynth.batch.manifest import Defaults, ManifestError, read_manifest
    from facesynth.batch.progress import Progress
    from facesynth.batch.run import NOT_RUN, ClusterError, ClusterOptions, run_batch
    from protocol.tts_ops import DEFAULT_RATE_WPM
    from ttsd.api import list_voices

    def say(line: str) -> None:
        print(f"decface batch: {line}", file=sys.stderr, flush=True)

    voices = list_voices()
    if args.voice.lower() not in voices:
        say(f"unknown voice {args.voice!r}; choose from {', '.join(voices)}")
        return 2
    defaults = Defaults(
        voice=args.voice.lower(),
        rate=DEFAULT_RATE_WPM if args.rate is None else args.rate,
        fps=args.fps,
        size=args.size,
        outputs=args.outputs,
        face=args.face,
    )
    try:
        lines = read_manifest(args.manifest, voices=voices, defaults=defaults)
    except ManifestError as exc:
        say(f"{args.manifest}: {exc}")
        return 2
    if args.output.exists() and not args.output.is_dir():
        say(f"{args.output} is not a folder")
        return 2
    options = ClusterOptions(workers=args.workers or default_workers(), scheduler=args.scheduler)
    progress = None if args.quiet else Progress(len(lines))
    # a `kill` stops the batch as Ctrl-C does: the cluster stopped, what is done kept
    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        summary = run_batch(lines, args.output, options, progress=progress, log=say)
    except ClusterError as exc:
        say(str(exc))
        return 2
    except OSError as exc:
        say(f"{args.output}: {exc}")
        return 2
    finally:
        signal.signal(signal.SIGTERM, previous)
    errors = [r for r in summary.rows if r.status == "error" and r.error != NOT_RUN]
    for row in errors[:MAX_ERRORS_SHOWN]:
        say(f"{row.id}: {row.error}")
    if len(errors) > MAX_ERRORS_SHOWN:
        say(f"... and {len(errors) - MAX_ERRORS_SHOWN} more failed lines (results.csv)")
    ok, skipped = summary.count("ok"), summary.count("skipped")
    not_run = len(summary.rows) - ok - skipped - len(errors)
    rate = ok / summary.run_s if summary.run_s > 0 else 0.0
    say(
        f"{len(summary.rows)} lines: {ok} written, {skipped} skipped, {len(errors)} failed"
        + (f", {not_run} not run" if not_run else "")
        + f" ({args.output / 'results.csv'}); workers ready in {summary.startup_s:.2f} s, "
        f"lines run in {summary.run_s:.2f} s ({rate:.2f} lines/s)"
    )
    if summary.line_times:
        where = "with the scheduler in it" if args.scheduler is None else "the client alone"
        n = len(summary.line_times)
        say(
            TimeSplit.of(summary.line_times).describe()
            + f"; this process ({where}) {summary.driver_cpu_s / n:.3f}, its main thread "
            f"{summary.main_thread_cpu_s / n:.3f}; {summary.staged_lines} of {n} lines written "
            "into the folder by their workers"
        )
    if summary.interrupted:
        say("interrupted: the lines written are kept; run the same command again to finish")
        return 130
    return 1 if errors else 0
