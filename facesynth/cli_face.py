"""``decface`` subcommands: the live face client (face)."""

from __future__ import annotations

import argparse
import os
import stat
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from audioserver.address import parse_server
from facesynth.cli_args import add_link_arguments, add_look_arguments, parse_size, start_command
from facesynth.cli_fit import add_face_arguments
from protocol.paper import PAPER_DISPLAY_RATE_HZ, PAPER_FRAME_SIZE
from protocol.tts_ops import RATE_WPM_MAX, RATE_WPM_MIN
from service.cli import client_tls_from_args, pause_ms, words_per_minute
from service.tokens import read_token

if TYPE_CHECKING:  # the face client loads trio and the renderer: not on decface --help's path
    from facesynth.face_config import FaceConfig


def _fps(text: str) -> float:
    value = float(text)
    if not 0 < value <= 240:
        raise argparse.ArgumentTypeError(f"--fps must be within (0, 240], got {text!r}")
    return value


def _seconds(text: str) -> float:
    value = float(text)
    if not 0 < value <= 10 * 86400:
        raise argparse.ArgumentTypeError(f"expected a positive number of seconds, got {text!r}")
    return value


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``decface face`` to the ``decface`` parser."""
    w, h = PAPER_FRAME_SIZE
    p = sub.add_parser(
        "face",
        help="the live talking face, synchronized to the audio server's clock",
        description="Show the face, its mouth locked to the speech that ttsd plays on the audio "
        "server (paper §3.2, §3.4).  Text piped to standard input is spoken line by "
        "line: echo 'Hello there.' | decface face",
    )
    add_link_arguments(p)
    p.add_argument(
        "--token-file",
        metavar="F",
        default=None,
        help="token for non-loopback servers (default: $DECFACE_TOKEN_FILE)",
    )
    p.add_argument("--mode", choices=("texture", "wireframe"), default="texture")
    add_look_arguments(p)
    p.add_argument("--size", type=parse_size, default=(w, h), help=f"WxH (default {w}x{h})")
    p.add_argument(
        "--fps",
        type=_fps,
        default=float(PAPER_DISPLAY_RATE_HZ),
        help=f"target display rate (default {PAPER_DISPLAY_RATE_HZ}, the paper's)",
    )
    p.add_argument("--headless", action="store_true", help="render without a display")
    p.add_argument(
        "--frame-log",
        metavar="F.jsonl",
        type=Path,
        default=None,
        help="write one JSON line per displayed frame (device times, phoneme, lips)",
    )
    p.add_argument(
        "--save-frames",
        metavar="DIR",
        type=Path,
        default=None,
        help="headless: save frames as PNG files in DIR",
    )
    p.add_argument(
        "--save-every",
        type=int,
        default=1,
        metavar="N",
        help="with --save-frames, keep every N-th frame",
    )
    p.add_argument(
        "--duration",
        type=_seconds,
        default=None,
        metavar="S",
        help="stop after S seconds of device time",
    )
    p.add_argument(
        "--stay", action="store_true", help="keep running after piped text has been spoken"
    )
    p.add_argument("--voice", default=None, help="voice for piped text")
    p.add_argument(
        "--rate",
        type=words_per_minute,
        default=None,
        metavar="WPM",
        help=f"rate for piped text, words per minute ({RATE_WPM_MIN:g}-{RATE_WPM_MAX:g})",
    )
    p.add_argument("--comma", type=pause_ms, default=None, metavar="MS", help="comma pause (ms)")
    p.add_argument("--period", type=pause_ms, default=None, metavar="MS", help="period pause (ms)")
    add_face_arguments(p)
    p.add_argument("-v", "--verbose", action="store_true", help="log what the face does")
    p.set_defaults(handler=run_face_command)


def config_from_args(args: argparse.Namespace, face: Path | None = None) -> FaceConfig:
    """A :class:`facesynth.face_config.FaceConfig` from the ``decface face`` flags (``face``: the
    mesh file ``--face`` resolved to)."""
    # here, not at the top: both load trio, which decface --help does not need
    from facesynth.face_config import FaceConfig
    from ttsd.client import parse_address

    if args.save_every < 1:
        raise ValueError("--save-every must be >= 1")
    return FaceConfig(
        server=parse_server(args.server),
        ttsd=parse_address(args.ttsd),
        token=read_token(args.token_file),
        tls=client_tls_from_args(args),
        device=args.device,
        mode=args.mode,
        trajectory=args.trajectory,
        size=tuple(args.size),
        fps=args.fps,
        expression=args.expression,
        frame_log=args.frame_log,
        duration_s=args.duration,
        speak_stdin=_stdin_is_text(),
        stay=args.stay,
        voice=args.voice,
        rate_wpm=args.rate,
        comma_ms=args.comma,
        period_ms=args.period,
        face=face,
    )


def _stdin_is_text() -> bool:
    """True when standard input is a pipe, a file or a terminal (lines to speak), not
    /dev/null or closed (a daemon's or a container's standard input)."""
    try:
        mode = os.fstat(sys.stdin.fileno()).st_mode
        tty = sys.stdin.isatty()
    except (AttributeError, OSError, ValueError):
        return False
    return stat.S_ISFIFO(mode) or stat.S_ISREG(mode) or tty


def run_face_command(args: argparse.Namespace) -> int:
    """``decface face``."""
    config, status = start_command(args, "face", config_from_args)
    if config is None:
        return status
    from audioserver.client_base import AudioServerError  # (trio, as above)
    from ttsd.client import TtsError

    try:
        if not args.headless:
            window = _window_runner()
            if window is not None:
                return int(window(config) or 0)
            print(
                "decface face: no display available (needs Tk and $DISPLAY); running headless",
                file=sys.stderr,
            )
        from facesynth.headless import HeadlessSink, run_headless  # (trio, as above)

        stats = run_headless(config, HeadlessSink(args.save_frames, args.save_every))
    except (AudioServerError, TtsError) as exc:
        print(f"decface face: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    if stats.frames:
        print(
            f"face: {stats.frames} frames, {stats.skipped} slots skipped, "
            f"{stats.late} shown over 5 ms late, "
            f"sync error p50 {stats.sync_error_ms(0.5):.2f} ms, "
            f"p99 {stats.sync_error_ms(0.99):.2f} ms",
            file=sys.stderr,
        )
    return 0


def _window_runner() -> Callable[[FaceConfig], int] | None:
    """The Tk window's entry point ``facesynth.tk_app.run_window(config)`` when Tk is
    installed and can open a window on $DISPLAY, else None."""
    if not os.environ.get("DISPLAY"):
        return None
    try:  # tkinter is optional (a Python may be built without it)
        from facesynth import tk_app
    except ImportError:
        return None
    return tk_app.run_window if tk_app.display_available() else None
