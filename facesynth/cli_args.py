"""The flags several ``decface`` face commands share, each defined once: the frames' rate and
size (``render``, ``batch``), the links to the daemons and the face's look (``face``, ``web``),
and how a live face command starts (logging, ``--face``, its configuration from the flags).

Light on purpose: ``decface --help`` imports it (no trio, no renderer)."""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

from facesynth.cli_fit import face_from_args
from protocol.paper import PAPER_DISPLAY_RATE_HZ, PAPER_FRAME_SIZE
from service.cli import add_client_tls_arguments

C = TypeVar("C")

TRAJECTORIES = ("cosine", "linear", "dynamic", "dynamic-c", "coarticulation")
MAX_SIDE = 4096


def parse_size(text: str) -> tuple[int, int]:
    """``"512x320"`` → ``(512, 320)``; sizes from 16 to 4096 pixels a side."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size must look like 512x320, got {text!r}") from None
    if not (16 <= w <= MAX_SIDE and 16 <= h <= MAX_SIDE):
        raise argparse.ArgumentTypeError(f"size {w}x{h} out of range 16..{MAX_SIDE} per side")
    return w, h


def positive_number(text: str) -> float:
    """A number in (0, 1000]: frames per second (ArgumentTypeError otherwise)."""
    value = float(text)
    if not value > 0 or value > 1000:
        raise argparse.ArgumentTypeError(f"expected a number in (0, 1000], got {text!r}")
    return value


def add_frame_arguments(p: argparse.ArgumentParser, of: str = "") -> None:
    """``--fps`` and ``--size`` of rendered frames, the paper's by default (§6: 30 frames/s,
    512×320); ``of`` says whose they are in the help (``batch``: of lines without their own)."""
    w, h = PAPER_FRAME_SIZE
    p.add_argument(
        "--fps",
        type=positive_number,
        default=float(PAPER_DISPLAY_RATE_HZ),
        help=f"frames per second{of} (default {PAPER_DISPLAY_RATE_HZ})",
    )
    p.add_argument("--size", type=parse_size, default=(w, h), help=f"WxH{of} (default {w}x{h})")


def add_link_arguments(p: argparse.ArgumentParser) -> None:
    """Where a live face finds the daemons: ``--server``, ``--ttsd``, the client TLS flags and
    ``--device`` (the audio server device whose clock the face follows)."""
    p.add_argument(
        "--server",
        metavar="HOST:PORT",
        default=None,
        help="audio server (default: $AUDIOSERVER, else 127.0.0.1:1411)",
    )
    p.add_argument(
        "--ttsd",
        metavar="HOST:PORT",
        default=None,
        help="ttsd (default: $TTSD, else 127.0.0.1:1412)",
    )
    add_client_tls_arguments(p)
    p.add_argument(
        "--device", type=int, default=0, help="audio server device whose clock the face follows"
    )


def add_look_arguments(p: argparse.ArgumentParser) -> None:
    """How the mouth moves and what the face expresses: ``--trajectory`` and
    ``--expression``."""
    p.add_argument(
        "--trajectory",
        choices=TRAJECTORIES,
        default="cosine",
        help="mouth trajectory: cosine (eq. 2), linear (eq. 1), dynamic (eqs. 3-7, "
        "preset b), dynamic-c (preset c), coarticulation",
    )
    p.add_argument("--expression", default=None, help="a named expression (e.g. smile)")


def start_command(
    args: argparse.Namespace,
    command: str,
    config_from_args: Callable[[argparse.Namespace, Path | None], C],
) -> tuple[C | None, int]:
    """The start every live face command shares: logging (``-v``: what it does), the face
    (``--face``: decface fit's exit statuses) and the configuration from the flags; (config,
    0), or (None, the exit status) with the reason printed."""
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING, format=f"{command}: %(message)s"
    )
    face, status = face_from_args(args, command)
    if status:
        return None, status
    try:
        return config_from_args(args, face), 0
    except (ValueError, OSError) as exc:
        print(f"decface {command}: {exc}", file=sys.stderr)
        return None, 2
