"""Texts that check ttsd's speaking rate (:data:`ttsd.durations.NOMINAL_RATE_WPM`), and words
per minute as ttsd defines it: DECtalk's, words over running text with its pauses."""

from __future__ import annotations

from collections.abc import Sequence

from protocol.phones import Phone

#: Harvard sentences, list 3 (IEEE 1969, "IEEE recommended practice for speech quality
#: measurements"; public domain): short sentences, spoken one by one as a set.
HARVARD_LIST_3 = (
    "The boy was there when the sun rose.",
    "A rod is used to catch pink salmon.",
    "The source of the huge river is the clear spring.",
    "Kick the ball straight and follow through.",
    "Help the woman get back to her feet.",
    "A pot of tea helps to pass the evening.",
    "Smoky fires lack flame and heat.",
    "The soft cushion broke the man's fall.",
    "The salt breeze came across from the sea.",
    "The girl at the booth sold fifty bonds.",
)

#: The Rainbow Passage's first paragraph (G. Fairbanks 1960, *Voice and Articulation
#: Drillbook*), the standard reading passage of speech science: 98 words in six sentences.
RAINBOW_PASSAGE = (
    "When the sunlight strikes raindrops in the air, they act as a prism and form a rainbow. "
    "The rainbow is a division of white light into many beautiful colors. These take the shape "
    "of a long round arch, with its path high above, and its two ends apparently beyond the "
    "horizon. There is, according to legend, a boiling pot of gold at one end. People look, but "
    "no one ever finds it. When a man looks for something beyond his reach, his friends say he "
    "is looking for the pot of gold at the end of the rainbow."
)


def words_per_minute(phones: Sequence[Phone], sample_rate: int, words: int) -> float:
    """``words`` / the whole utterance, its leading silence and the pause after its last word
    included: running text, as sentences follow one another (DECtalk's measure)."""
    return words * 60.0 * sample_rate / (phones[-1].end - phones[0].start)


def speech_words_per_minute(phones: Sequence[Phone], sample_rate: int, words: int) -> float:
    """``words`` / the time from the first word's first phone to the last word's last phone
    (the pauses between words count, the silence before and after does not): faster than
    :func:`words_per_minute`, the more so the shorter the text."""
    speech = [p for p in phones if p.symbol != "SI"]
    return words * 60.0 * sample_rate / (speech[-1].end - speech[0].start)
