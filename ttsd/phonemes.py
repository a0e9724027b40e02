"""The DECtalk two-character phoneme set of the paper's Table 3, and its phonetic classes.

Table 3 (Appendix) numbers 56 mouth shapes, 0 (SI) to 55 (JH); D appears twice in it (35 and
48), so the set holds 55 distinct symbols.  Symbols are upper case in code; Table 1 prints them
lower case and writes silence as ``-``.
"""

from __future__ import annotations

from typing import Final

from protocol.paper import PAPER_TABLE3
from protocol.tts_ops import PHONEME_SYMBOLS

#: Table 3 in order: (symbol, example word, viseme number), from :mod:`protocol.paper`.
TABLE3: Final[tuple[tuple[str, str, int], ...]] = PAPER_TABLE3

#: The 55 distinct symbols, in Table 3 order (the wire's phoneme enum: one derivation).
PHONEMES: Final[tuple[str, ...]] = PHONEME_SYMBOLS

#: Symbol -> viseme number in Table 3 (D -> 48).
VISEME_NUMBER: Final[dict[str, int]] = {sym: num for sym, _, num in TABLE3}

SILENCE: Final[str] = "SI"

VOWELS: Final[frozenset[str]] = frozenset(
    "IY IH EY EH AE AA AY AW AH AO OW OY UH UW RR YU AX IX IR ER AR OR UR".split()
)
GLIDES: Final[frozenset[str]] = frozenset("W Y".split())
LIQUIDS: Final[frozenset[str]] = frozenset("R LL RX LX EL".split())
NASALS: Final[frozenset[str]] = frozenset("M N NX EN".split())
SYLLABICS: Final[frozenset[str]] = frozenset("EL EN".split())
FRICATIVES: Final[frozenset[str]] = frozenset("F V TH DH S Z SH ZH HX".split())
STOPS: Final[frozenset[str]] = frozenset("P B T D K G DX TX Q".split())
AFFRICATES: Final[frozenset[str]] = frozenset("CH JH".split())
SONORANTS: Final[frozenset[str]] = VOWELS | GLIDES | LIQUIDS | NASALS
VOICED: Final[frozenset[str]] = SONORANTS | frozenset("V DH Z ZH B D G DX JH".split())
BILABIALS: Final[frozenset[str]] = frozenset("P B M".split())
#: Phonemes that are syllable nuclei (carry stress).
SYLLABIC: Final[frozenset[str]] = VOWELS | SYLLABICS
#: Vowel -> the R-coloured vowel (AR ER IR OR UR) that the vowel + R merges into: the
#: synthesizer's allophone rule and the aligner's phone map read the same table.
R_COLOURED: Final[dict[str, str]] = {
    "AA": "AR",
    "AO": "OR",
    "OW": "OR",
    "EH": "ER",
    "EY": "ER",
    "AE": "ER",
    "IH": "IR",
    "IY": "IR",
    "IX": "IR",
    "UH": "UR",
    "UW": "UR",
}


def is_phoneme(symbol: str) -> bool:
    """True when ``symbol`` is one of Table 3's symbols (upper case)."""
    return symbol in VISEME_NUMBER


assert len(TABLE3) == 56 and len(PHONEMES) == 55
_classified = VOWELS | SONORANTS | FRICATIVES | STOPS | AFFRICATES | {SILENCE}
assert _classified == set(PHONEMES), set(PHONEMES) ^ _classified
