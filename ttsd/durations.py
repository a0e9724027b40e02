"""Segment durations by Klatt's rules (D. H. Klatt 1979, "Synthesis by rule of segmental
durations in English sentences"; Allen, Hunnicutt & Klatt 1987, *From Text to Speech: The MITalk
System*, ch. 9) as DECtalk, their descendant, extends them; then speaking-rate scaling.

Each phone starts from its inherent and minimum durations (``data/klatt_durations.tsv``, MITalk's
Table 9-1); the rules multiply a percentage PRCNT, and

    DUR = (INHDUR - MINDUR) × PRCNT / 100 + MINDUR                         (Klatt 1979, eq. 1)

Rules (numbered as Klatt's; each factor is a constant below, named once):

2. clause-final lengthening — the vowel of the syllable before a pause ×1.4 in PRCNT; the
   consonants after it ×1.4 over their whole duration (a consonant's MINDUR is most of its
   length, so a PRCNT alone could not lengthen it: Table 1's "questions." n 83, z 90 ms);
3. non-phrase-final shortening of vowels ×0.6 (a phrase boundary spoken without a pause, as
   Table 1's "First,", is timed as inside the phrase);
4. non-word-final shortening ×0.85 of a syllable's vowel and its coda ("ques-" in "questions":
   its s 77 ms against the word-final s of "practice", 90 ms); DECtalk's monosyllable
   shortening: the stressed vowel of a one-syllable content word inside a phrase ×0.7 (Table
   1's "few" yu 186 ms, where rules 3 and 9 alone give it 213);
5. polysyllabic shortening ×0.8;
6. non-initial-consonant shortening ×0.85;
7. unstressed shortening (MINDUR halved, but not an obstruent's; vowels ×0.7, word-medial ×0.5,
   a prevocalic liquid or glide ×0.1, other consonants ×0.7);
8. emphasis ×1.4;
9. postvocalic context of vowels (open word-final syllable 1.2, voiced fricative 1.6, voiced
   plosive 1.2, nasal 0.85, voiceless plosive 0.7 and, DECtalk's, voiceless fricative 0.8;
   ``0.7 + 0.3 × factor`` away from the clause end);
10. clusters (vowel before a vowel 1.2, after one 0.7; a consonant between consonants 0.5,
    beside one 0.7; DECtalk's additions: MINDUR less a quarter for each consonant beside, a
    stop after /s/ ×0.6 more, a liquid or glide between an obstruent and its vowel ×0.7 more);
11. aspiration: a stressed vowel or sonorant right after a voiceless plosive +20 ms (DECtalk's
    increment; Klatt's is 25), except after /s/, where the plosive is unaspirated (also across a
    word boundary, as rule 10 counts clusters: Table 1's "practice questions", k 58, w 64 ms);

and DECtalk's lengthening at the fall of the hat pattern: the stressed vowel of the last
content word before a pause +25 ms (:mod:`ttsd.intonation`'s last accent; Table 1's
"questions" eh 128 ms).  Rule 1 (pause insertion) is :mod:`ttsd.pauses`'.

Speaking rate (DECtalk's way, paper §5: Table 1 is DECtalk at 165 words per minute).  The rules
give durations for Klatt's normal rate; every phone is then scaled by

    NOMINAL_RATE_WPM / rate_wpm

of its own word's rate, and the pauses (:mod:`ttsd.pauses`) follow the rate alike.  The rate is
thus a tempo, the same for every sentence, and DECtalk's words per minute are those of running
text, its pauses included: a sentence takes from its leading silence to the end of the pause
after it, as sentences follow one another.  :data:`NOMINAL_RATE_WPM` is set so that short
sentences (Harvard sentences, eight words each) come out at the requested rate, as DECtalk's do
(DECtalk 4.61 speaks Harvard lists 1-2 at 179 words per minute when asked for 180, edge silence
included); a passage of long sentences, with fewer pauses per word, comes out a little faster
(the Rainbow Passage about 5 % faster).  A sentence of long words takes longer than one of short
words at the same rate, as a speaker's does: Table 1's "First, a few practice questions." (22
phones, five words) lasts 2.07 s at 165 wpm in DECtalk, and here.
"""

from __future__ import annotations

import csv
from functools import lru_cache
from importlib import resources
from typing import Final, NamedTuple

from ttsd.phonemes import AFFRICATES, FRICATIVES, NASALS, STOPS, VOWELS
from ttsd.syllables import Seg

#: The speaking rate, words per minute, at which the rules' durations are spoken unscaled: set
#: so that short sentences with their pauses come out at the requested rate (module docstring;
#: ``tests/ttsd/test_prosody.py`` holds it, ``bench/frontend_bench.py --rate`` prints it).
NOMINAL_RATE_WPM: Final[float] = 175.0

#: Rule 2: clause-final lengthening (the vowel's PRCNT; the coda's whole duration).
CLAUSE_FINAL: Final[float] = 1.4
#: Rule 3: non-phrase-final shortening of a vowel.
NON_PHRASE_FINAL: Final[float] = 0.6
#: Rule 4: non-word-final shortening (a syllable's vowel and coda).
NON_WORD_FINAL: Final[float] = 0.85
#: Rule 4, DECtalk's: the stressed vowel of a monosyllabic content word inside a phrase.
MONOSYLLABLE: Final[float] = 0.7
#: Rule 5: polysyllabic shortening.
POLYSYLLABIC: Final[float] = 0.8
#: Rule 6: non-initial-consonant shortening.
NON_INITIAL_CONSONANT: Final[float] = 0.85
#: Rule 7: unstressed shortening — MINDUR factor; vowels, word-medial vowels, prevocalic
#: liquids and glides, other consonants.
UNSTRESSED_MINDUR: Final[float] = 0.5
UNSTRESSED: Final[float] = 0.7
UNSTRESSED_MEDIAL: Final[float] = 0.5
UNSTRESSED_PREVOCALIC_SONORANT: Final[float] = 0.1
#: Rule 8: emphasis.
EMPHASIS: Final[float] = 1.4
#: Rule 9: postvocalic context of a vowel: an open word-final syllable, the class of the next
#: consonant; ``POSTVOCALIC_WEAK + (1 - POSTVOCALIC_WEAK) × factor`` away from the clause end.
OPEN_WORD_FINAL: Final[float] = 1.2
BEFORE_VOICED_FRICATIVE: Final[float] = 1.6
BEFORE_VOICED_PLOSIVE: Final[float] = 1.2
BEFORE_NASAL: Final[float] = 0.85
BEFORE_VOICELESS_PLOSIVE: Final[float] = 0.7
BEFORE_VOICELESS_FRICATIVE: Final[float] = 0.8
POSTVOCALIC_WEAK: Final[float] = 0.7
#: Rule 10: clusters — a vowel before a vowel, after one; a consonant between consonants,
#: beside one; DECtalk's: MINDUR factor per consonant beside, a stop after /s/, a liquid or
#: glide between an obstruent and its vowel.
VOWEL_BEFORE_VOWEL: Final[float] = 1.2
VOWEL_AFTER_VOWEL: Final[float] = 0.7
CONSONANT_BETWEEN: Final[float] = 0.5
CONSONANT_BESIDE: Final[float] = 0.7
CLUSTER_MINDUR: Final[float] = 0.75
STOP_AFTER_S: Final[float] = 0.6
SONORANT_AFTER_OBSTRUENT: Final[float] = 0.7
#: Rule 11: the aspiration after a voiceless plosive (ms; DECtalk's, Klatt's is 25).
ASPIRATION_MS: Final[float] = 20.0
#: DECtalk's lengthening of the stressed vowel at the hat pattern's fall (ms).
HAT_FALL_MS: Final[float] = 25.0

_VOICED_FRICATIVES: Final[frozenset[str]] = frozenset("V DH Z ZH JH".split())
_VOICELESS_FRICATIVES: Final[frozenset[str]] = frozenset("F TH S SH".split())
_VOICED_PLOSIVES: Final[frozenset[str]] = frozenset("B D G DX".split())
_VOICELESS_PLOSIVES: Final[frozenset[str]] = frozenset("P T K TX CH Q".split())
_ASPIRATED: Final[frozenset[str]] = frozenset("P T K".split())
_OBSTRUENTS: Final[frozenset[str]] = FRICATIVES | STOPS | AFFRICATES
_GLIDES_LIQUIDS: Final[frozenset[str]] = frozenset("W Y R LL".split())


@lru_cache(maxsize=1)
def duration_table() -> dict[str, tuple[float, float]]:
    """symbol -> (INHDUR, MINDUR) in ms, from ``ttsd/data/klatt_durations.tsv``."""
    text = resources.files("ttsd").joinpath("data/klatt_durations.tsv").read_text("utf-8")
    table: dict[str, tuple[float, float]] = {}
    rows = (line for line in text.splitlines() if line and not line.startswith("#"))
    for row in csv.reader(rows, delimiter="\t"):
        table[row[0]] = (float(row[1]), float(row[2]))
    return table


def _prev(segs: list[Seg], i: int) -> Seg | None:
    return segs[i - 1] if i > 0 else None


def _next(segs: list[Seg], i: int) -> Seg | None:
    return segs[i + 1] if i + 1 < len(segs) else None


class Context(NamedTuple):
    """What the rules need to know about each segment's surroundings, per segment."""

    #: a nucleus comes earlier in its syllable (the segment is in the coda)
    in_coda: list[bool]
    #: its word runs on to a pause or the end (so its phrase-final syllable is clause-final)
    before_pause: list[bool]
    #: it is the stressed vowel of the last content word before a pause (the hat's fall)
    last_accent: list[bool]


def context(segs: list[Seg]) -> Context:
    """:class:`Context` of every segment, in one linear pass each way (rescanning per segment
    was quadratic in the word length: a 40k-letter token took over a minute)."""
    n = len(segs)
    in_coda = [False] * n
    for i in range(1, n):
        s, p = segs[i], segs[i - 1]
        if not s.syllabic and p.word == s.word and p.syl == s.syl:
            in_coda[i] = p.syllabic or in_coda[i - 1]
    before_pause = [True] * n
    last_accent = [False] * n
    accent_seen = False
    for i in range(n - 1, -1, -1):
        s = segs[i]
        if i < n - 1:
            q = segs[i + 1]
            if q.word == s.word and not q.is_pause:
                before_pause[i] = before_pause[i + 1]
            else:
                before_pause[i] = q.is_pause
        if s.is_pause:
            accent_seen = False
        elif not accent_seen and s.syllabic and s.stress == 1 and s.content:
            last_accent[i] = accent_seen = True
    return Context(in_coda, before_pause, last_accent)


def _postvocalic(s: Seg, nxt: Seg | None, clause_final: bool) -> float:
    """Rule 9's factor for the vowel ``s`` followed by ``nxt``."""
    if nxt is None or nxt.is_pause or nxt.word != s.word:
        ctx = OPEN_WORD_FINAL if s.syl == s.nsyl - 1 else 1.0
    elif nxt.symbol in _VOICED_FRICATIVES:
        ctx = BEFORE_VOICED_FRICATIVE
    elif nxt.symbol in _VOICED_PLOSIVES:
        ctx = BEFORE_VOICED_PLOSIVE
    elif nxt.symbol in NASALS:
        ctx = BEFORE_NASAL
    elif nxt.symbol in _VOICELESS_PLOSIVES:
        ctx = BEFORE_VOICELESS_PLOSIVE
    elif nxt.symbol in _VOICELESS_FRICATIVES:
        ctx = BEFORE_VOICELESS_FRICATIVE
    else:
        ctx = 1.0
    if not clause_final:
        ctx = POSTVOCALIC_WEAK + (1 - POSTVOCALIC_WEAK) * ctx
    return ctx


class Percent(NamedTuple):
    """What the rules make of one segment: DUR = ((INHDUR - MINDUR × ``min_factor``) ×
    ``prcnt`` + MINDUR × ``min_factor``) × ``whole`` + ``add_ms``."""

    prcnt: float
    min_factor: float
    add_ms: float
    whole: float


def rule_percent(segs: list[Seg], i: int, ctx: Context | None = None) -> Percent:
    """:class:`Percent` of segment ``i`` by rules 2–11 and the hat-fall lengthening (module
    docstring).  ``ctx`` is :func:`context` of ``segs`` (computed here when not given)."""
    c = ctx if ctx is not None else context(segs)
    s = segs[i]
    prev, nxt = _prev(segs, i), _next(segs, i)
    p = 1.0
    min_factor = 1.0
    add = 0.0
    whole = 1.0
    syllabic = s.syllabic
    word_initial = prev is None or prev.word != s.word
    word_final_syl = s.syl == s.nsyl - 1
    in_coda = c.in_coda[i]
    clause_final = s.phrase_final and c.before_pause[i]
    if syllabic:
        p *= CLAUSE_FINAL if clause_final else NON_PHRASE_FINAL  # rules 2 and 3
        if not word_final_syl:
            p *= NON_WORD_FINAL  # rule 4
        if s.nsyl > 1:
            p *= POLYSYLLABIC  # rule 5
        elif s.content and s.syl_stress > 0 and not s.phrase_final:
            p *= MONOSYLLABLE  # rule 4, DECtalk's
    else:
        if clause_final and in_coda:
            whole = CLAUSE_FINAL  # rule 2 over the rhyme
        if in_coda and not word_final_syl:
            p *= NON_WORD_FINAL  # rule 4 over the rhyme
        if not word_initial:
            p *= NON_INITIAL_CONSONANT  # rule 6
    if s.syl_stress == 0 and not in_coda:  # rule 7: unstressed shortening
        # (applied to nuclei and onsets; a coda keeps its length, as DECtalk's Table 1 shows
        # for "questions": n 83, z 90 ms in an unstressed final syllable)
        # AX and IX are the reduced vowels themselves: in content words their table minimum
        # is already the unstressed one; in function words ("the", "a", "of") it is halved
        # like the rest (measured: Harvard-sentence WER 32.7 -> 30.8 % closed, 68.6 -> 64.2 %
        # open).  An obstruent keeps its MINDUR (DECtalk: unstressed segments are more
        # compressible except obstruents; Table 1's unstressed-onset ch is 115 ms)
        if s.symbol in _OBSTRUENTS or (s.symbol in ("AX", "IX") and s.content):
            min_factor = 1.0
        else:
            min_factor = UNSTRESSED_MINDUR
        if syllabic:
            p *= UNSTRESSED_MEDIAL if 0 < s.syl < s.nsyl - 1 else UNSTRESSED
        elif (
            s.symbol in _GLIDES_LIQUIDS
            and nxt is not None
            and nxt.word == s.word
            and nxt.symbol in VOWELS
        ):
            p *= UNSTRESSED_PREVOCALIC_SONORANT
        else:
            p *= UNSTRESSED
    if s.emphasis and syllabic:
        p *= EMPHASIS  # rule 8
    if syllabic:
        p *= _postvocalic(s, nxt, clause_final)  # rule 9
    # rule 10: clusters (across word boundaries, not across pauses)
    before = prev if prev is not None and not prev.is_pause else None
    after = nxt if nxt is not None and not nxt.is_pause else None
    if syllabic:
        if after is not None and after.symbol in VOWELS:
            p *= VOWEL_BEFORE_VOWEL
        if before is not None and before.symbol in VOWELS:
            p *= VOWEL_AFTER_VOWEL
    else:
        pc = before is not None and not before.syllabic
        nc = after is not None and not after.syllabic
        if pc and nc:
            p *= CONSONANT_BETWEEN
        elif nc or pc:
            p *= CONSONANT_BESIDE
        min_factor *= CLUSTER_MINDUR ** (int(pc) + int(nc))
        if before is not None and pc and not nc:
            if before.symbol == "S" and s.symbol in STOPS:
                p *= STOP_AFTER_S
            elif (
                s.symbol in _GLIDES_LIQUIDS
                and before.symbol in _OBSTRUENTS
                and after is not None
                and after.symbol in VOWELS
            ):
                p *= SONORANT_AFTER_OBSTRUENT
    # rule 11: a stressed vowel or sonorant after a voiceless plosive, itself not after /s/
    if (
        s.syl_stress > 0
        and (s.symbol in VOWELS or s.symbol in _GLIDES_LIQUIDS)
        and prev is not None
        and prev.word == s.word
        and prev.symbol in _ASPIRATED
        and not (i >= 2 and segs[i - 2].symbol == "S")
    ):
        add = ASPIRATION_MS
    if c.last_accent[i]:
        add += HAT_FALL_MS
    return Percent(p, min_factor, add, whole)


def klatt_durations(segs: list[Seg]) -> None:
    """Fill ``dur_ms`` of every non-pause segment by rules 2–11 (normal rate)."""
    table = duration_table()
    ctx = context(segs)
    for i, s in enumerate(segs):
        if s.is_pause:
            s.dur_ms = s.pause_ms
            continue
        inh, mn = table[s.symbol]
        r = rule_percent(segs, i, ctx)
        mn *= r.min_factor
        s.dur_ms = ((inh - mn) * r.prcnt + mn) * r.whole + r.add_ms


def scale_to_rate(segs: list[Seg]) -> None:
    """Scale every non-pause segment from Klatt's normal rate to its word's ``rate_wpm``
    (module docstring); the pauses already have their durations at that rate."""
    for s in segs:
        if not s.is_pause:
            s.dur_ms *= NOMINAL_RATE_WPM / s.rate_wpm


def quantize(durations_ms: list[float], sample_rate: int, frame: int) -> list[int]:
    """Durations in samples, whole multiples of ``frame``, by cumulative rounding: each
    boundary is the frame nearest the exact cumulative time, so the total never drifts by more
    than half a frame.  Every phone gets at least one frame."""
    out: list[int] = []
    cum = 0.0
    prev_b = 0
    for d in durations_ms:
        cum += d * sample_rate / 1000.0
        b = int(round(cum / frame)) * frame
        if b <= prev_b:
            b = prev_b + frame
        out.append(b - prev_b)
        prev_b = b
    return out
