"""A batch manifest: one clip per line, as CSV (a header row) or JSON Lines.

Columns: ``id`` (the outputs' base name), ``text``, and optionally ``audio`` (a recording the
face speaks, aligned as ``decface render --audio`` does), ``voice``, ``rate`` (words per
minute), ``face`` (a photo or a face file of ``decface fit``), ``fps``, ``size`` (``WxH``) and
``outputs`` (any of :data:`OUTPUT_SUFFIX`, separated by spaces, commas or ``;``; in JSON a list
too).  An empty cell takes the batch's default (``decface batch --voice ...``).  Relative
``audio`` and ``face`` paths are relative to the manifest's folder.

Two kinds of problem, kept apart: a manifest that cannot be read as a whole (no ``id`` column,
an unknown column, a malformed JSON line, a missing, duplicate or unsafe id) raises
:class:`ManifestError` before anything runs; a bad value on one line (an unknown voice, empty
text, a rate out of range, an unknown output) becomes that line's :attr:`Line.problem`, which
fails its row and no other.  Pure: reads the manifest's text, nothing else.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import re
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TypeVar

from facesynth.cli_args import parse_size, positive_number
from protocol.paper import PAPER_DISPLAY_RATE_HZ, PAPER_FRAME_SIZE
from protocol.tts_ops import DEFAULT_RATE_WPM, check_rate_wpm, check_text

#: Each output a line may ask for → the suffix of ``DIR/<id><suffix>``.
OUTPUT_SUFFIX: dict[str, str] = {
    "mp4": ".mp4",
    "gif": ".gif",
    "wav": ".wav",
    "timeline": ".json",
    "rhubarb": ".tsv",
    "polly": ".jsonl",
}
#: The timeline outputs → their format name in :mod:`facesynth.lipsync_export`.
TIMELINE_FORMAT: dict[str, str] = {"timeline": "json", "rhubarb": "rhubarb-tsv", "polly": "polly"}
COLUMNS = ("id", "text", "audio", "voice", "rate", "face", "fps", "size", "outputs")
#: An id names files: letters, digits, ``.``, ``_`` and ``-``, not starting with a dot.
ID_PATTERN = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9._-]{0,199}")
JSON_SUFFIXES = (".jsonl", ".ndjson", ".json")
T = TypeVar("T")


class ManifestError(ValueError):
    """The manifest as a whole cannot be run (``decface batch`` exits 2); names the line."""


@dataclass(frozen=True)
class Defaults:
    """What an empty cell means (``decface batch``'s options)."""

    voice: str = "paul"
    rate: float = DEFAULT_RATE_WPM
    fps: float = float(PAPER_DISPLAY_RATE_HZ)
    size: tuple[int, int] = PAPER_FRAME_SIZE
    outputs: tuple[str, ...] = ("mp4",)
    face: Path | None = None


@dataclass(frozen=True)
class Line:
    """One manifest line, its values parsed and defaults applied; ``problem`` says why it
    cannot be rendered (None: it can, as far as can be told before rendering)."""

    number: int
    id: str
    text: str
    audio: Path | None
    voice: str
    rate: float
    face: Path | None
    fps: float
    size: tuple[int, int]
    outputs: tuple[str, ...]
    problem: str | None = None

    def output_names(self) -> list[str]:
        """The files this line writes, ``<id><suffix>`` in :data:`OUTPUT_SUFFIX` order."""
        return [self.id + OUTPUT_SUFFIX[o] for o in OUTPUT_SUFFIX if o in self.outputs]

    def failing(self, problem: str) -> Line:
        """This line with ``problem`` (the first one found stays)."""
        return self if self.problem else replace(self, problem=problem)


def parse_outputs(value: object) -> tuple[str, ...]:
    """``"mp4 wav"``, ``"mp4,gif"`` or ``["mp4", "wav"]`` → the outputs, in
    :data:`OUTPUT_SUFFIX` order; ValueError naming an unknown one or none at all."""
    if isinstance(value, str):
        names = [n for n in re.split(r"[\s,;|]+", value.strip().lower()) if n]
    elif isinstance(value, list) and all(isinstance(n, str) for n in value):
        names = [n.strip().lower() for n in value]
    else:
        raise ValueError(f"outputs must be names or a list of names, got {value!r}")
    unknown = [n for n in names if n not in OUTPUT_SUFFIX]
    if unknown:
        raise ValueError(f"unknown output {unknown[0]!r}; choose from {', '.join(OUTPUT_SUFFIX)}")
    if not names:
        raise ValueError("no outputs named")
    return tuple(o for o in OUTPUT_SUFFIX if o in names)


def _cell(raw: Mapping[str, object], key: str) -> object | None:
    """A cell's value, None when absent or empty."""
    value = raw.get(key)
    if value is None or (isinstance(value, str) and not value.strip()):
        return None
    return value


def parse_line(
    number: int, raw: Mapping[str, object], base: Path, defaults: Defaults, voices: Iterable[str]
) -> Line:
    """One line's cells → a :class:`Line` (a bad value: its ``problem``); the id must be
    there and safe, else ManifestError."""
    ident = _cell(raw, "id")
    if not isinstance(ident, str | int) or isinstance(ident, bool):
        raise ManifestError(f"line {number}: no id")
    ident = str(ident).strip()
    if not ID_PATTERN.fullmatch(ident):
        raise ManifestError(
            f"line {number}: id {ident!r} cannot name a file (use letters, digits, '.', '_' "
            "and '-', at most 200, not starting with a dot)"
        )
    problems: list[str] = []

    def value(key: str, parse: Callable[[object], T], default: T) -> T:
        cell = _cell(raw, key)
        if cell is None:
            return default
        try:
            return parse(cell)
        except (ValueError, TypeError, argparse.ArgumentTypeError) as exc:
            problems.append(f"{key}: {exc}")
            return default

    def path(cell: object) -> Path:
        if not isinstance(cell, str):
            raise ValueError(f"expected a file name, got {cell!r}")
        p = Path(cell).expanduser()
        return p if p.is_absolute() else base / p

    def text_of(cell: object) -> str:
        if not isinstance(cell, str):
            raise ValueError(f"expected a string, got {cell!r}")
        return check_text(cell)

    def voice_of(cell: object) -> str:
        name = str(cell).strip().lower()
        if name not in known:
            raise ValueError(f"unknown voice {cell!r}; choose from {', '.join(known)}")
        return name

    def size_of(cell: object) -> tuple[int, int]:
        return parse_size(str(cell))

    def rate_of(cell: object) -> float:
        return check_rate_wpm(float(str(cell)))

    def fps_of(cell: object) -> float:
        return positive_number(str(cell))

    known = list(voices)
    no_path: Path | None = None
    line = Line(
        number=number,
        id=ident,
        text=value("text", text_of, ""),
        audio=value("audio", path, no_path),
        voice=value("voice", voice_of, defaults.voice),
        rate=value("rate", rate_of, defaults.rate),
        face=value("face", path, defaults.face),
        fps=value("fps", fps_of, defaults.fps),
        size=value("size", size_of, defaults.size),
        outputs=value("outputs", parse_outputs, defaults.outputs),
    )
    said = bool(line.text.strip()) or line.audio is not None
    if not said and not any(p.startswith("text") for p in problems):
        problems.append("empty text: nothing to say (give text, or an audio recording)")
    return line.failing("; ".join(problems)) if problems else line


def _rows_csv(text: str) -> list[tuple[int, dict[str, object]]]:
    reader = csv.DictReader(io.StringIO(text))
    header = [h.strip().lower() for h in reader.fieldnames or []]
    if not header:
        raise ManifestError("empty manifest: no header row")
    _check_columns(header, "the header")
    reader.fieldnames = header
    rows: list[tuple[int, dict[str, object]]] = []
    for row in reader:
        if None in row:
            raise ManifestError(f"line {reader.line_num}: more cells than the header has columns")
        if not any((v or "").strip() for v in row.values()):
            continue  # a blank line
        rows.append((reader.line_num, dict(row)))
    return rows


def _rows_jsonl(text: str) -> list[tuple[int, dict[str, object]]]:
    rows: list[tuple[int, dict[str, object]]] = []
    for number, raw in enumerate(text.splitlines(), start=1):
        if not raw.strip():
            continue
        try:
            doc = json.loads(raw)
        except json.JSONDecodeError as exc:
            raise ManifestError(f"line {number}: not JSON ({exc.msg})") from None
        if not isinstance(doc, dict):
            raise ManifestError(f"line {number}: expected a JSON object, got {raw.strip()[:40]}")
        _check_columns([str(k) for k in doc], f"line {number}")
        rows.append((number, doc))
    return rows


def _check_columns(names: list[str], where: str) -> None:
    unknown = [n for n in names if n not in COLUMNS]
    if unknown:
        raise ManifestError(
            f"{where}: unknown column {unknown[0]!r}; the columns are {', '.join(COLUMNS)}"
        )
    if "id" not in names:
        raise ManifestError(f"{where}: no id column")


def parse_manifest(
    text: str,
    *,
    json_lines: bool,
    base: Path,
    voices: Iterable[str],
    defaults: Defaults = Defaults(),
) -> list[Line]:
    """Every line of a manifest's ``text`` (CSV with a header, or JSON Lines), in order;
    ManifestError when the whole cannot run (see the module's docstring)."""
    rows = _rows_jsonl(text) if json_lines else _rows_csv(text)
    known = list(voices)
    lines = [parse_line(n, raw, base, defaults, known) for n, raw in rows]
    if not lines:
        raise ManifestError("the manifest has no lines")
    seen: dict[str, int] = {}
    for line in lines:
        if line.id in seen:
            raise ManifestError(
                f"line {line.number}: id {line.id!r} again (first on line {seen[line.id]}): "
                "each line's outputs need their own name"
            )
        seen[line.id] = line.number
    return lines


def read_manifest(
    path: Path, *, voices: Iterable[str], defaults: Defaults = Defaults()
) -> list[Line]:
    """Read and parse the manifest file ``path``: JSON Lines by its suffix (``.jsonl``,
    ``.ndjson``, ``.json``) or, without a known suffix, when it starts with ``{``; else CSV."""
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise ManifestError(f"cannot read {path}: {exc}") from None
    suffix = path.suffix.lower()
    json_lines = suffix in JSON_SUFFIXES or (suffix != ".csv" and text.lstrip().startswith("{"))
    return parse_manifest(
        text, json_lines=json_lines, base=path.parent, voices=voices, defaults=defaults
    )
