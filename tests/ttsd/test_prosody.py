"""Prosody: speaking rate (words per minute), pauses, and the F0 contour.

wpm is DECtalk's, of running text: words / the whole utterance, its leading silence and the
pause after its last word included (``tests.ttsd.rate_reference.words_per_minute``).
"""

import numpy as np
import pytest

from tests.ttsd.rate_reference import HARVARD_LIST_3, RAINBOW_PASSAGE, words_per_minute
from ttsd.frontend import analyze
from ttsd.pauses import COMMA_PAUSE_MS, PERIOD_PAUSE_MS
from ttsd.phonemes import VOICED
from ttsd.voices import VOICES

PARAGRAPH = (
    "The birch canoe slid on the smooth planks. Glue the sheet to the dark blue background. "
    "It is easy to tell the depth of a well, but these days a chicken leg is a rare dish. "
    "Rice is often served in round bowls, and the juice of lemons makes fine punch."
)


#: The rate contract: a set of short sentences, each with its pauses, within this fraction.
RATE_TOLERANCE = 0.05
#: Running text of long sentences has fewer pauses per word and comes out faster, by at most
#: this fraction (the Rainbow Passage: 6.5 %; the comma-joined paragraph above: 9 %).
LONG_SENTENCES_FASTER = 0.12


@pytest.mark.parametrize("rate", [120, 180, 300])
def test_a_set_of_short_sentences_is_spoken_at_the_rate(rate):
    """Harvard sentences one by one, as DECtalk speaks them (179 wpm when asked for 180):
    words over the utterances, their leading silence and closing pause included."""
    words, samples = 0, 0
    for text in HARVARD_LIST_3:
        utt = analyze(text, rate_wpm=rate)
        words += len(text.split())
        samples += utt.phones[-1].end
    measured = words * 60 * utt.sample_rate / samples
    assert abs(measured - rate) <= RATE_TOLERANCE * rate, (rate, measured)


@pytest.mark.parametrize("rate", [75, 120, 180, 300, 600])
def test_running_text_of_long_sentences_keeps_the_tempo(rate):
    """The phones and the pauses both follow the rate, so words per minute are proportional
    to it at any rate; long sentences come out somewhat faster than the rate."""
    for text in (RAINBOW_PASSAGE, PARAGRAPH):
        utt = analyze(text, rate_wpm=rate)
        assert len(utt.words) >= 30
        measured = words_per_minute(utt.phones, utt.sample_rate, len(text.split()))
        assert rate <= measured <= (1 + LONG_SENTENCES_FASTER) * rate, (rate, measured)


def test_rate_outside_range_is_refused_as_an_argument_and_clamped_inline():
    for rate in (1000, 10):
        with pytest.raises(ValueError, match="75..600 words per minute"):
            analyze("Hello there, my friend.", rate_wpm=rate)
    utt = analyze("[:rate 1000] Hello there, my friend.")
    assert utt.rate_wpm == 600 and any("[:rate 1000]" in w for w in utt.warnings)
    slow = analyze("[:rate 10] Hello there, my friend.")
    assert slow.rate_wpm == 75 and slow.num_samples > utt.num_samples * 4
    assert utt.num_samples == analyze("Hello there, my friend.", rate_wpm=600).num_samples


def test_faster_rate_is_shorter_and_segments_stay_ordered():
    slow, fast = analyze(PARAGRAPH, rate_wpm=120), analyze(PARAGRAPH, rate_wpm=350)
    assert [p.symbol for p in slow.phones] == [p.symbol for p in fast.phones]
    assert fast.num_samples < 0.5 * slow.num_samples


def test_pause_durations_default_and_override():
    text = "One two three, four five six. Seven eight."
    utt = analyze(text, rate_wpm=180)
    pauses = [p.duration / 8 for p in utt.phones if p.symbol == "SI"]
    # lead, comma, period, final
    assert len(pauses) == 4
    assert abs(pauses[1] - COMMA_PAUSE_MS) <= 5 and abs(pauses[2] - PERIOD_PAUSE_MS) <= 5
    utt = analyze(text, rate_wpm=180, comma_ms=100, period_ms=300)
    pauses = [p.duration / 8 for p in utt.phones if p.symbol == "SI"]
    assert abs(pauses[1] - 100) <= 5 and abs(pauses[2] - 300) <= 5 and abs(pauses[3] - 300) <= 5
    # slower speech, longer default pauses
    slow = analyze(text, rate_wpm=90)
    slow_comma_ms = [p.duration / 8 for p in slow.phones if p.symbol == "SI"][1]
    assert abs(slow_comma_ms - 2 * COMMA_PAUSE_MS) <= 5


def test_klatt_rules_shape_durations():
    utt = analyze("The cat sat on the mat. The bead, the beat.", rate_wpm=180)
    vowels = {}
    for p in utt.phones:
        vowels.setdefault(p.symbol, []).append(p.duration)
    # clause-final lengthening: "mat." vowel longer than "sat" vowel (same context otherwise);
    # aspiration after K (rule 11): "cat" longer than "sat"
    cat, sat, mat = vowels["AE"]
    assert mat > sat * 1.25 and cat > sat
    # postvocalic voicing: "bead" IY longer than "beat" IY (both before a pause)
    bead, beat = vowels["IY"]
    assert bead > beat


def _contour(utt):
    t = np.array([a for a, _ in utt.f0_targets], float)
    f = np.array([b for _, b in utt.f0_targets], float)
    return t, f


def test_f0_final_fall_question_rise_and_continuation_rise():
    for voice in ("paul", "betty"):
        stmt = analyze("You are going home.", voice=voice)
        ques = analyze("You are going home?", voice=voice)
        _, fs = _contour(stmt)
        _, fq = _contour(ques)
        assert fs[-1] < np.median(fs) * 0.9  # fall
        assert fq[-1] > np.median(fq) * 1.1  # rise
    utt = analyze("When it rains, we stay home.")
    t, f = _contour(utt)
    comma = next(p for p in utt.phones if p.symbol == "SI" and p.start > 0)
    before = f[t < comma.start]
    assert before[-1] > before[-3]  # rising into the comma


def test_f0_accents_on_stressed_syllables_of_content_words():
    utt = analyze("The dog ran to the park.")
    t, f = _contour(utt)

    def mean_in(word_index):
        w = utt.words[word_index]
        a, b = utt.phones[w.phone_start].start, utt.phones[w.phone_end - 1].end
        return f[(t >= a) & (t < b)].mean()

    assert mean_in(1) > mean_in(0) and mean_in(1) > mean_in(3)  # "dog" above "the", "to"
    assert utt.words[0].content is False and utt.words[1].content is True


def test_f0_declines_and_targets_are_ordered_inside_voiced_phones():
    utt = analyze(PARAGRAPH)
    samples = [s for s, _ in utt.f0_targets]
    assert samples == sorted(set(samples))
    voiced = [(p.start, p.end) for p in utt.phones if p.symbol in VOICED]
    for s in samples:
        assert any(a <= s < b for a, b in voiced)


@pytest.mark.parametrize("name", sorted(VOICES))
def test_f0_median_is_the_voice_average(name):
    utt = analyze(PARAGRAPH, voice=name)
    t, f = _contour(utt)
    values = []
    for p in utt.phones:
        if p.symbol in VOICED:
            values.extend(np.interp(np.arange(p.start, p.end, 40), t, f))
    nominal = VOICES[name].average_pitch_hz
    assert abs(np.median(values) - nominal) <= 0.05 * nominal
    assert f.max() - f.min() > 0.25 * nominal  # it is not a monotone


@pytest.mark.parametrize("rate", [120, 350])
def test_sentence_by_sentence_keeps_the_rate_of_the_whole(rate):
    """Spoken sentence by sentence (as a daemon streams), the text keeps its rate: each
    sentence is timed by the rate alone, the pauses between sentences included."""
    from ttsd.frontend import split_sentences

    parts = split_sentences(PARAGRAPH)
    assert len(parts) == 4
    words, samples = 0, 0
    for part in parts:
        utt = analyze(part, rate_wpm=rate)
        words += len(utt.words)
        samples += utt.num_samples
    whole = analyze(PARAGRAPH, rate_wpm=rate)
    expected = words_per_minute(whole.phones, whole.sample_rate, len(whole.words))
    # each part has its own leading silence where the whole has one: a little slower
    assert 0.97 * expected <= words * 60 * whole.sample_rate / samples <= expected


@pytest.mark.parametrize(
    "text", ["I went home, then I slept.", "When it rains, we stay home.", "You are going home?"]
)
def test_boundary_rise_on_an_accented_final_syllable(text):
    # the continuation rise put its low point before the accent peak, so F0 fell from the
    # peak of "home," to the pause: the last half of the final syllable must rise
    utt = analyze(text)
    t, f = _contour(utt)
    i_pause = next(k for k, p in enumerate(utt.phones) if p.symbol == "SI" and p.start > 0)
    last = max(k for k in range(i_pause) if utt.phones[k].symbol in VOICED)
    nucleus = max(k for k in range(i_pause) if utt.phones[k].stress == 1)
    v = utt.phones[nucleus]
    mid = np.interp(v.start + 0.6 * v.duration, t, f)
    end = np.interp(utt.phones[last].end - 1, t, f)
    assert end > mid * 1.05
