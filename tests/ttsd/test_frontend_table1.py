"""The paper's §5 sample sentence through the front end: Table 1's phonemes, exactly, and its
durations (DECtalk's, Betty at 165 wpm) within 10 %."""

import numpy as np

from protocol.paper import PAPER_SAMPLE_RATE_WPM, PAPER_SAMPLE_SENTENCE, PAPER_TABLE1
from ttsd.frontend import analyze
from ttsd.klatt_frame import frame_samples


def _table1_utterance():
    return analyze(PAPER_SAMPLE_SENTENCE, voice="betty", rate_wpm=PAPER_SAMPLE_RATE_WPM)


def test_table1_phoneme_sequence_exact():
    utt = _table1_utterance()
    got = ["-" if p.symbol == "SI" else p.symbol.lower() for p in utt.phones]
    assert got == [sym for sym, _ in PAPER_TABLE1]


#: Table 1 is DECtalk's timing of the sentence at 165 wpm: ours within this fraction of it, the
#: whole sentence (the phones between the silences: 2.069 s) ...
TOTAL_TOLERANCE = 0.10
#: ... and each phone, the silences included (the paper's target) ...
PHONE_TOLERANCE = 0.10
#: ... and the phones' durations following Table 1's pattern (Pearson r, silences left out).
MIN_CORRELATION = 0.95


def _durations_ms():
    utt = _table1_utterance()
    got = np.array([p.duration * 1000 / utt.sample_rate for p in utt.phones])
    paper = np.array([ms for _, ms in PAPER_TABLE1], dtype=float)
    return got, paper


def test_table1_total_within_10_percent():
    got, paper = _durations_ms()
    speech = slice(1, -1)  # between the leading silence and the period pause
    assert abs(got[speech].sum() / paper[speech].sum() - 1) <= TOTAL_TOLERANCE, got[speech].sum()
    # the silences too: the leading one and the period pause at 165 wpm
    for k in (0, -1):
        assert abs(got[k] / paper[k] - 1) <= PHONE_TOLERANCE, (k, got[k], paper[k])


def test_table1_durations_follow_the_pattern():
    got, paper = _durations_ms()
    r = np.corrcoef(got[1:-1], paper[1:-1])[0, 1]
    assert r >= MIN_CORRELATION, r


def test_table1_every_phone_within_10_percent():
    got, paper = _durations_ms()
    rows = [(sym, round(g), ms) for (sym, ms), g in zip(PAPER_TABLE1, got, strict=True)]
    assert np.all(np.abs(got / paper - 1) <= PHONE_TOLERANCE), rows


def test_table1_stream_is_contiguous_and_frame_exact():
    utt = _table1_utterance()
    frame = frame_samples(utt.sample_rate)
    assert utt.phones[0].start == 0
    for a, b in zip(utt.phones, utt.phones[1:], strict=False):
        assert b.start == a.end
    for p in utt.phones:
        assert p.start % frame == 0 and p.duration % frame == 0 and p.duration > 0
        assert (p.word == -1) == (p.symbol == "SI")
        if p.symbol not in ("RR", "YU", "AE", "IX", "EH", "AX"):
            assert p.stress == 0
    stressed = {(p.symbol, p.stress) for p in utt.phones if p.stress}
    assert ("RR", 1) in stressed and ("YU", 1) in stressed and ("AE", 1) in stressed
    assert [w.text for w in utt.words] == ["First", "a", "few", "practice", "questions"]
    assert utt.words[0].punct == "," and utt.words[-1].punct == "."
    assert not utt.words[1].content and utt.words[3].content


def test_table1_f0_targets_increasing_and_betty_range():
    utt = _table1_utterance()
    samples = [s for s, _ in utt.f0_targets]
    assert samples == sorted(set(samples))
    assert samples[0] >= utt.phones[1].start and samples[-1] < utt.phones[-1].start
    hz = [f for _, f in utt.f0_targets]
    assert 110 < min(hz) < max(hz) < 320
    # the sentence ends in a fall: the last target is below betty's average of 208 Hz
    assert hz[-1] < 208
