"""Where a neural voice cuts a sentence's phonemes into the pieces it speaks one at a time.

A VITS model (:mod:`ttsd.neural`) makes a whole input at once: nothing sounds until the last
sample of it exists, and its working memory grows with its length.  So the first piece of an
utterance is short — a few words, at a word boundary, which the model speaks in a small part of
the time the first audio may take — and it is sent while the rest is made; each later piece may
be at most twice the one before (it is made while that one plays, so the speech never waits for
it) and at most :data:`MOST_PHONEMES` long (the memory bound).

Pieces are cut at word boundaries (a space in espeak-ng's IPA), preferring, in order, one after
a comma-like mark (``, ; :``: a phrase boundary, where a speaker pauses anyway); one after a
stressed word and before a word that opens on a voiceless obstruent (``p t k tʃ f θ s ʃ h``: the
sound there begins from a closure or from noise, so the seam falls in near-silence); one after
any stressed word; and only then one after an unstressed word (espeak-ng marks no stress on
function words — "the", "a", "to" — which lean on the word after them, so a seam there splits a
phrase).  Among the best, the longest piece.  A piece the cut would leave under
:data:`LEAST_PHONEMES` is not cut off: it stays with the piece before.

Lengths count espeak-ng's code points as Piper reads them (stress and length marks and spaces
included): joe speaks about 20 of them a second at its own pace.  Pure: no model, no audio.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Final

#: The longest first piece, code points (under a second of speech at joe's pace).
FIRST_PHONEMES: Final[int] = 20
#: The longest piece (about 5 s of speech: most sentences whole).  The model's working memory
#: grows with it (the daemon stayed at 307 MB with 64); each seam costs the word read ahead and
#: a call, so shorter pieces cost more (CPU per second of speech, the bench paragraph: 0.134
#: spoken in whole sentences, 0.154 in pieces of at most 64, and 0.151 against 0.166 for at
#: most 96 in a second run).
MOST_PHONEMES: Final[int] = 96
#: The shortest piece cut off (a short word or two): a shorter rest stays with its piece.
LEAST_PHONEMES: Final[int] = 8

_PHRASE_END: Final[frozenset[str]] = frozenset(",;:")
_VOICELESS_ONSET: Final[frozenset[str]] = frozenset("ptkfθsʃh")
_MARKS: Final[frozenset[str]] = frozenset("ˈˌ")


@dataclass(frozen=True, slots=True)
class Part:
    """One piece of a sentence: its ``phonemes`` (espeak-ng IPA code points), whether it
    continues the piece before (``joins_before``) and is continued by one (``joins_after``),
    and the word after it (``lookahead``, its code points) where the seam is not at a phrase
    end: the model is to read it too and its sound be dropped, so that the piece's last word
    is spoken as one inside the phrase (a model lengthens an utterance's last word by a
    quarter or more, as a speaker does before a pause)."""

    phonemes: list[str]
    joins_before: bool
    joins_after: bool
    lookahead: list[str] = field(default_factory=list)


def _rank(phonemes: list[str], space: int) -> int:
    """How good a seam the word boundary at index ``space`` is, best first: 0 after a phrase
    end; 1 after a stressed word, before a voiceless obstruent; 2 after a stressed word; 3
    after an unstressed one."""
    if space > 0 and phonemes[space - 1] in _PHRASE_END:
        return 0
    start = space
    while start > 0 and phonemes[start - 1] != " ":
        start -= 1
    if not _MARKS.intersection(phonemes[start:space]):
        return 3
    after = space + 1
    while after < len(phonemes) and phonemes[after] in _MARKS:
        after += 1
    return 1 if after < len(phonemes) and phonemes[after] in _VOICELESS_ONSET else 2


def _cut(phonemes: list[str], limit: int, least: int) -> int | None:
    """Where to cut ``phonemes`` so that the piece before is at most ``limit`` long (the
    index of a space, or None: no cut).  A cut leaves at least ``least`` on either side."""
    if len(phonemes) <= limit:
        return None
    spaces = [
        i
        for i, p in enumerate(phonemes)
        if p == " " and i >= least and len(phonemes) - i - 1 >= least
    ]
    inside = [i for i in spaces if i <= limit]
    if not inside:  # a word longer than the limit: the first boundary after it
        later = [i for i in spaces if i > limit]
        return later[0] if later else None
    return min(inside, key=lambda i: (_rank(phonemes, i), -i))


def cut_sentence(
    phonemes: list[str],
    first_limit: int,
    *,
    most: int = MOST_PHONEMES,
    least: int = LEAST_PHONEMES,
) -> list[Part]:
    """``phonemes`` (one sentence as Piper phonemizes it) as the pieces the model speaks: the
    first at most ``first_limit`` long, each later one at most twice the one before and at most
    ``most``; every code point in exactly one piece but the spaces cut at.  Pure."""
    parts: list[list[str]] = []
    ahead: list[list[str]] = []
    rest = list(phonemes)
    limit = max(least, first_limit)
    while rest:
        at = _cut(rest, limit, least)
        if at is None:
            parts.append(rest)
            ahead.append([])
            break
        parts.append(rest[:at])
        word = rest[at + 1 :]
        word = word[: word.index(" ")] if " " in word else word
        ahead.append([] if _rank(rest, at) == 0 else word)
        rest = rest[at + 1 :]
        limit = _doubled(max(at, least), most)
    last = len(parts) - 1
    return [Part(p, i > 0, i < last, a) for i, (p, a) in enumerate(zip(parts, ahead, strict=True))]


def next_limit(part: Part, most: int = MOST_PHONEMES) -> int:
    """The longest piece that may follow ``part``: twice its length, at most ``most``."""
    return _doubled(len(part.phonemes), most)


def _doubled(length: int, most: int) -> int:
    """The longest piece after one of ``length``: each at most twice the one before."""
    return min(most, 2 * length)


__all__ = [
    "FIRST_PHONEMES",
    "LEAST_PHONEMES",
    "MOST_PHONEMES",
    "Part",
    "cut_sentence",
    "next_limit",
]
