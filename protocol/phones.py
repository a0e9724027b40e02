"""The phoneme stream as one record, from ttsd's synthesizer to the face's mouth (paper §3.1).

"The resulting phonetic sequence is also provided to the DECface synchronization component"
(§3.1): ttsd makes :class:`Phone` records, sends them as :data:`~protocol.tts_ops.PHONEME_ENTRY`
maps (or writes them to a timeline file), and the face turns the maps back into the same records
with :func:`parse_phones`, the one validator of the stream, where they arrive.  Times are integer
samples since the utterance's first sample T0 (§3.2: t = q₁ − q₀); seconds are derived from them
with the sample rate, never stored beside them.

The timeline file is JSON, written by :func:`timeline_text` and read by :func:`parse_timeline`::

    {"sample_rate": R, "phonemes": [{"phoneme": "F", "start": s, "duration": s,
                                     "start_sample": n, "duration_samples": n,
                                     "stress": k, "word": i}, ...]}

Pure functions over values and text: no files, sockets or clocks (the callers read and write).
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from protocol.errors import ProtocolError
from protocol.schema import INT64_MAX, check_value
from protocol.tts_ops import MAX_PHONEMES, PHONEME_ALIASES, PHONEME_SYMBOLS, phonemes_field


class PhoneError(ValueError):
    """A phoneme stream that cannot be used: an entry of the wrong shape or type, an unknown
    symbol, negative, empty or overlapping times, too many entries, a malformed timeline."""


@dataclass(frozen=True, slots=True)
class Phone:
    """One phone: Table-3 ``symbol``, ``start`` and ``duration`` in samples since T0, ``stress``
    (0 none, 1 primary, 2 secondary) and ``word`` (index of its word, -1 for pauses)."""

    symbol: str
    start: int
    duration: int
    stress: int = 0
    word: int = -1

    @property
    def end(self) -> int:
        """First sample after the phone."""
        return self.start + self.duration

    @property
    def middle(self) -> float:
        """The key time (samples) at which trajectories reach this phone's viseme (§3.3)."""
        return self.start + self.duration / 2.0

    def shifted(self, offset: int) -> Phone:
        """The same phone ``offset`` samples later."""
        return Phone(self.symbol, self.start + offset, self.duration, self.stress, self.word)

    def to_json(self, sample_rate: int) -> dict[str, Any]:
        """The phone as a :data:`~protocol.tts_ops.PHONEME_ENTRY` map (the wire, a timeline
        file), its seconds derived with ``sample_rate``."""
        return {
            "phoneme": self.symbol,
            "start": self.start / sample_rate,
            "duration": self.duration / sample_rate,
            "start_sample": self.start,
            "duration_samples": self.duration,
            "stress": self.stress,
            "word": self.word,
        }


def spelling(symbol: Any) -> Any:
    """``symbol`` as a Table-3 symbol when it is another accepted spelling of one (lower case,
    ``-`` for silence: :data:`~protocol.tts_ops.PHONEME_ALIASES`); anything else as it is (so
    an error shows what was written)."""
    if not isinstance(symbol, str):
        return symbol
    sym = symbol.strip().upper()
    sym = PHONEME_ALIASES.get(sym, sym)
    return sym if sym in PHONEME_SYMBOLS else symbol


def check_phones(phones: Sequence[Phone], *, not_before: int = 0, where: str = "phonemes") -> None:
    """The stream's own rules: known symbols, start ≥ ``not_before``, duration > 0, in time
    order without overlaps, ends within 64 bits.  :class:`PhoneError` names the first phone
    that breaks one (``where[i]``)."""
    previous_end = not_before
    for i, p in enumerate(phones):
        at = f"{where}[{i}] ({p.symbol})"
        if p.symbol not in PHONEME_SYMBOLS:
            raise PhoneError(
                f"{where}[{i}]: unknown phoneme {p.symbol!r}; Table 3 symbols: "
                + " ".join(PHONEME_SYMBOLS)
            )
        if p.start < 0 or p.duration <= 0:
            raise PhoneError(
                f"{at}: start must be >= 0 and duration > 0, got start {p.start}, "
                f"duration {p.duration}"
            )
        if p.start < previous_end:
            raise PhoneError(
                f"{at} starts at sample {p.start}, before the previous phone ends at {previous_end}"
            )
        if p.end > INT64_MAX:
            raise PhoneError(f"{at} ends past sample {INT64_MAX}")
        previous_end = p.end


#: A list of entries as the validator checks it: every event's ``phonemes`` field.
_ENTRIES = phonemes_field()


def parse_phones(items: Any, *, not_before: int = 0, where: str = "phonemes") -> list[Phone]:
    """Records from a list of :data:`~protocol.tts_ops.PHONEME_ENTRY` maps, as they arrive (an
    event, a timeline file): at most :data:`~protocol.tts_ops.MAX_PHONEMES` of them, each map
    checked against the declared fields, then the stream (:func:`check_phones`; ``not_before``
    is where the phones already known end).  Raises :class:`PhoneError`, naming the first bad
    entry, for anything malformed: a list is taken whole or not at all."""
    if type(items) is list and len(items) <= MAX_PHONEMES:
        items = [
            dict(item, phoneme=spelling(item["phoneme"]))
            if type(item) is dict and "phoneme" in item
            else item
            for item in items
        ]
    try:
        entries = check_value(_ENTRIES, items, where)
    except ProtocolError as exc:
        raise PhoneError(exc.message) from None
    phones = [
        Phone(e["phoneme"], e["start_sample"], e["duration_samples"], e["stress"], e["word"])
        for e in entries
    ]
    check_phones(phones, not_before=not_before, where=where)
    return phones


def timeline_json(
    phones: Iterable[Phone], sample_rate: int, metadata: Mapping[str, Any] | None = None
) -> dict[str, Any]:
    """The timeline as a JSON-ready dict: ``{"sample_rate": R, "phonemes": [entry, ...]}``, and
    ``metadata`` (where the timing came from) when there is some."""
    doc: dict[str, Any] = {
        "sample_rate": sample_rate,
        "phonemes": [p.to_json(sample_rate) for p in phones],
    }
    if metadata is not None:
        doc["metadata"] = dict(metadata)
    return doc


def timeline_text(
    phones: Iterable[Phone], sample_rate: int, metadata: Mapping[str, Any] | None = None
) -> str:
    """The timeline file's text (:func:`timeline_json` as JSON): one phoneme entry a line, and
    one metadata key a line (a ``words`` list one word a line), for diffs and greps."""
    lines = ",\n".join("  " + json.dumps(p.to_json(sample_rate)) for p in phones)
    text = f'{{"sample_rate": {sample_rate}, "phonemes": [\n{lines}\n]'
    if metadata is not None:
        items = [f"  {json.dumps(k)}: {json.dumps(v)}" for k, v in metadata.items() if k != "words"]
        if "words" in metadata:
            words = ",\n".join("   " + json.dumps(w) for w in metadata["words"])
            items.append(f'  "words": [\n{words}\n  ]')
        text += ',\n"metadata": {\n' + ",\n".join(items) + "\n}"
    return text + "}\n"


def _samples_from_seconds(item: Any, rate: int | None) -> Any:
    """An entry that gives only seconds (``start``/``duration``, as hand-made timelines do) with
    its samples filled in from the file's sample rate; any other item as it is."""
    if (
        rate is None
        or type(item) is not dict
        or "start_sample" in item
        or "duration_samples" in item
        or "start" not in item
        or "duration" not in item
    ):
        return item
    start, duration = item["start"], item["duration"]
    if not all(type(v) in (int, float) for v in (start, duration)):
        return item  # the validator says what is wrong with them
    first = round(start * rate)
    return dict(item, start_sample=first, duration_samples=round((start + duration) * rate) - first)


def parse_timeline(text: str, where: str = "timeline") -> tuple[list[Phone], int | None]:
    """Read a timeline file's text: (phones, sample rate or None).

    Besides what :func:`timeline_text` writes, it takes a bare list of entries, or an object
    holding them under ``phones``, ``phonemes`` or ``timeline``; entries that give only seconds
    when the file has a ``sample_rate``.  Raises :class:`PhoneError` naming ``where``.
    """
    try:
        doc = json.loads(text)
    except (ValueError, RecursionError) as exc:  # ValueError: also ints of too many digits
        raise PhoneError(f"{where}: not JSON ({exc})") from None
    rate = None
    items = doc
    if isinstance(doc, dict):
        rate = doc.get("sample_rate")
        if rate is not None and (type(rate) is not int or rate <= 0):
            raise PhoneError(f"{where}: sample_rate must be a positive integer, got {rate!r}")
        for key in ("phones", "phonemes", "timeline"):
            if isinstance(doc.get(key), list):
                items = doc[key]
                break
        else:
            raise PhoneError(f"{where}: no 'phonemes' list in the timeline object")
    if not isinstance(items, list):
        raise PhoneError(f"{where}: expected a timeline object or a list of phonemes")
    if len(items) <= MAX_PHONEMES:
        items = [_samples_from_seconds(item, rate) for item in items]
    return parse_phones(items, where=f"{where}: phonemes"), rate
