"""ttsd.api end to end (front end → tracks → Klatt synthesizer): the phoneme stream lines up
with the audio, voices have their pitch, rates their words per minute, streaming equals the
whole synthesis, and bad options are refused."""

from __future__ import annotations

import numpy as np
import pytest

from protocol.paper import PAPER_SAMPLE_RATE_WPM, PAPER_SAMPLE_SENTENCE, PAPER_TABLE1
from protocol.phones import Phone
from tests.ttsd.rate_reference import (
    RAINBOW_PASSAGE,
    speech_words_per_minute,
    words_per_minute,
)
from tests.ttsd.voice_reference import NOMINAL_PITCH
from ttsd import api
from ttsd.klatt_frame import frame_samples
from ttsd.pauses import LEAD_PAUSE_MS, PERIOD_PAUSE_MS, REFERENCE_RATE_WPM

SENTENCE = "She sells sea shells by the sea shore, and the shells she sells are surely seashells."
PARAGRAPH = (
    "The quick brown fox jumps over the lazy dog near the bank of the river while a small "
    "bird sings in the old tree and the farmer walks slowly home through the quiet green "
    "fields at the end of a long summer day"
)


#: RMS level (dB re int16 full scale) of a spoken sentence, pauses included.
SENTENCE_RMS_DBFS = (-35.0, -24.0)
#: Highest peak (dBFS) of normal speech: well clear of clipping.
PEAK_MAX_DBFS = -3.0


def dbfs(amplitude: float) -> float:
    return float(20 * np.log10(max(amplitude, 1e-9) / 32768.0))


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.asarray(x, dtype=np.float64) ** 2))) if len(x) else 0.0


def high_fraction(x: np.ndarray, rate: int, cut: float = 2000.0) -> float:
    """Share of the energy above ``cut`` Hz."""
    spec = np.abs(np.fft.rfft(np.asarray(x, np.float64) * np.hanning(len(x)))) ** 2
    f = np.fft.rfftfreq(len(x), 1.0 / rate)
    return float(spec[f >= cut].sum() / max(spec.sum(), 1e-12))


def periodicity(x: np.ndarray, rate: int) -> tuple[float, float]:
    """(peak normalized autocorrelation in 60-500 Hz lags, its F0 in Hz)."""
    x = np.asarray(x, np.float64) - np.mean(x)
    n = len(x)
    spec = np.fft.rfft(x, 2 * n)
    ac = np.fft.irfft(spec * np.conj(spec))[:n]
    if ac[0] <= 0:
        return 0.0, 0.0
    ac /= ac[0]
    lo, hi = int(rate / 500), min(n - 1, int(rate / 60))
    lag = lo + int(np.argmax(ac[lo:hi]))
    return float(ac[lag]), rate / lag


@pytest.fixture(scope="module")
def table1_speech() -> api.Synthesis:
    return api.synthesize(PAPER_SAMPLE_SENTENCE, voice="betty", rate_wpm=PAPER_SAMPLE_RATE_WPM)


def test_synthesis_shape_and_timeline(table1_speech: api.Synthesis):
    s = table1_speech
    assert s.samples.dtype == np.int16 and s.sample_rate == 8000
    assert s.voice == "betty" and s.rate_wpm == PAPER_SAMPLE_RATE_WPM
    assert len(s.samples) == s.phones[-1].end
    for a, b in zip(s.phones, s.phones[1:], strict=False):
        assert b.start == a.end  # contiguous, exact to the sample
    want = ["SI" if sym == "-" else sym.upper() for sym, _ in PAPER_TABLE1]
    assert [p.symbol for p in s.phones] == want
    tl = s.timeline_json()
    assert tl["sample_rate"] == 8000 and len(tl["phonemes"]) == len(s.phones)
    first = tl["phonemes"][1]
    assert set(first) == {
        "phoneme",
        "start",
        "duration",
        "start_sample",
        "duration_samples",
        "stress",
        "word",
    }
    assert first["start"] == pytest.approx(first["start_sample"] / 8000)
    # at the synthesizer's designed level (an /AA/ at AV = 60 dB is about -21 dBFS RMS; a
    # sentence with its pauses and consonants sits some 5-10 dB lower) and never near clipping
    level, peak = dbfs(rms(s.samples)), dbfs(float(np.max(np.abs(s.samples.astype(np.int32)))))
    assert SENTENCE_RMS_DBFS[0] < level < SENTENCE_RMS_DBFS[1], level
    assert peak < PEAK_MAX_DBFS, peak


def test_stream_starts_line_up_with_the_audio(table1_speech: api.Synthesis):
    s, rate = table1_speech, table1_speech.sample_rate
    x = s.samples.astype(np.float64)
    speech_rms = rms(x[s.phones[1].start : s.phones[-1].start])
    margin = 80  # 10 ms: filter ringing and 5 ms parameter interpolation at each edge
    for i, p in enumerate(s.phones):
        seg = (
            x[p.start + margin : p.end - margin] if p.duration > 3 * margin else x[p.start : p.end]
        )
        if p.symbol == "SI":
            assert rms(seg) < 0.01 * speech_rms, i
        elif p.symbol in ("S", "SH", "CH"):
            fric = x[p.start + p.duration // 2 - 120 : p.start + p.duration // 2 + 120]
            assert high_fraction(fric, rate) > 0.6, (i, p.symbol)
        elif p.symbol in ("RR", "AE", "EH", "YU", "IX", "AX") and p.duration >= 480:
            mid = x[p.start + p.duration // 4 : p.end - p.duration // 4]
            peak, _ = periodicity(mid, rate)
            assert peak > 0.5, (i, p.symbol)
            assert high_fraction(mid, rate) < 0.3, (i, p.symbol)
        elif p.symbol in ("P", "T", "K"):
            # closure silence, then the burst: energy in the last 10 ms >> the closure's
            closure = x[p.start + 80 : p.start + p.duration // 2]
            release = x[p.end - 80 : p.end + 40]
            assert rms(closure) < 0.05 * speech_rms, (i, p.symbol)
            assert rms(release) > 10 * max(rms(closure), 1.0), (i, p.symbol)


@pytest.mark.parametrize("voice", sorted(NOMINAL_PITCH))
def test_voice_median_f0_near_nominal(voice: str):
    s = api.synthesize(SENTENCE, voice=voice)
    x = s.samples.astype(np.float64)
    f0s = []
    for p in s.phones:
        if p.symbol in ("IY", "EH", "AX", "AA", "AY", "AO", "ER", "UW", "IX") and p.duration >= 400:
            mid = x[p.start + p.duration // 4 : p.end - p.duration // 4]
            peak, f0 = periodicity(mid, s.sample_rate)
            if peak > 0.5:
                f0s.append(f0)
    assert len(f0s) >= 5
    nominal = NOMINAL_PITCH[voice]
    assert abs(np.median(f0s) - nominal) <= 0.10 * nominal, (voice, np.median(f0s), f0s)


@pytest.mark.parametrize("wpm", [120, 180, 250, 350])
def test_words_per_minute(wpm: int):
    """Running text keeps the rate, its pauses counted (the Rainbow Passage's long sentences
    a little faster, within 10 %); a text without a pause has no pauses to spend it on, and
    its words come faster: the rate is a tempo."""
    s = api.synthesize(RAINBOW_PASSAGE, rate_wpm=wpm)
    measured = words_per_minute(s.phones, s.sample_rate, len(RAINBOW_PASSAGE.split()))
    assert wpm <= measured <= 1.1 * wpm, (wpm, measured)
    run_on = api.synthesize(PARAGRAPH, rate_wpm=wpm)
    spoken = [p for p in run_on.phones if p.symbol != "SI"]
    assert len({p.word for p in spoken}) == len(PARAGRAPH.split())
    measured = speech_words_per_minute(run_on.phones, run_on.sample_rate, len(PARAGRAPH.split()))
    assert wpm < measured <= 1.4 * wpm, (wpm, measured)


HARVARD_1_4 = (
    "The birch canoe slid on the smooth planks. Glue the sheet to the dark blue background. "
    "It's easy to tell the depth of a well. These days a chicken leg is a rare dish."
)


@pytest.mark.parametrize("wpm", [120, 180, 300])
def test_multi_sentence_text_keeps_its_rate_and_its_sentence_final_pauses(wpm: int):
    """Spoken sentence by sentence, the text keeps its rate (running text of short words, its
    pauses counted: within 10 % for four sentences, whose words decide; the rate of a larger
    set is held to 5 % in test_prosody) and the pauses between the sentences stay whole."""
    s = api.synthesize(HARVARD_1_4, rate_wpm=wpm)
    measured = words_per_minute(s.phones, s.sample_rate, len(HARVARD_1_4.split()))
    assert abs(measured - wpm) <= 0.1 * wpm, (wpm, measured)
    gaps, run = [], 0
    for p in s.phones[1:]:  # silence between speech: sentence end + next sentence's lead
        if p.symbol == "SI":
            run += p.duration
        elif run:
            gaps.append(run * 1000 / s.sample_rate)
            run = 0
    pause = (PERIOD_PAUSE_MS + LEAD_PAUSE_MS) * REFERENCE_RATE_WPM / wpm
    frame_ms = 1000 * frame_samples(s.sample_rate) / s.sample_rate
    assert len(gaps) == 3 and all(abs(g - pause) <= frame_ms for g in gaps), (gaps, pause)


def test_synthesis_is_deterministic_and_its_silence_clean():
    a, b = api.synthesize(HARVARD_1_4), api.synthesize(HARVARD_1_4)
    assert np.array_equal(a.samples, b.samples)
    lead = a.phones[0]
    assert lead.symbol == "SI" and not np.any(a.samples[lead.start : lead.end])  # no dither


def test_stream_equals_synthesize_and_chunks_are_short():
    text = "First, a few practice questions. Then the quiet man walked home."
    whole = api.synthesize(text, voice="paul")
    phones: list[Phone] = []
    audio: list[np.ndarray] = []
    next_start = 0
    seen_phones_for: set[int] = set()
    for chunk in api.stream(text, voice="paul"):
        if isinstance(chunk, api.PhonesChunk):
            phones.extend(chunk.phones)
            seen_phones_for.add(chunk.sentence)
            if chunk.phones:
                assert chunk.phones[0].start == next_start
        else:
            assert chunk.sentence in seen_phones_for  # phones come before their audio
            assert chunk.start == next_start
            assert 0 < len(chunk.samples) <= 0.05 * chunk.sample_rate
            next_start = chunk.end
            audio.append(chunk.samples)
    assert len(seen_phones_for) == 2
    assert phones == whole.phones
    assert np.array_equal(np.concatenate(audio), whole.samples)


@pytest.mark.parametrize("rate", [11025, 16000])
def test_other_sample_rates(rate: int):
    s = api.synthesize("Glue the sheet to the dark blue background.", sample_rate=rate)
    assert s.sample_rate == rate and len(s.samples) == s.phones[-1].end
    assert rms(s.samples) > 100


def test_bad_options_are_refused():
    for kwargs in (
        {"voice": "nobody"},
        {"rate_wpm": 10},
        {"rate_wpm": float("nan")},
        {"sample_rate": 1234},
        {"sample_rate": 8000.5},
        {"comma_ms": -5},
        {"period_ms": 1e9},
    ):
        with pytest.raises(ValueError):
            api.synthesize("hello", **kwargs)
    with pytest.raises(TypeError):
        api.synthesize(b"hello")  # type: ignore[arg-type]
    gen = api.stream("hello", voice="nobody")
    with pytest.raises(ValueError):
        next(gen)


def test_empty_and_garbage_text():
    empty = api.synthesize("")
    assert len(empty.samples) == 0 and empty.phones == []
    junk = api.synthesize("\x00\x01\x02 ☃☃ ###")
    assert len(junk.samples) == (junk.phones[-1].end if junk.phones else 0)
    assert len(junk.samples) < 8000 * 10


def test_list_voices_and_preload():
    # the eight Klatt voices, then the neural joe (installed or not: voice_maps says which)
    assert api.list_voices()[:8] == list(NOMINAL_PITCH) and "joe" in api.list_voices()
    kinds = {v["name"]: v["kind"] for v in api.voice_maps()}
    assert all(kinds[n] == "klatt" for n in NOMINAL_PITCH) and kinds["joe"] == "neural"
    api.preload()


def test_megabyte_text_is_refused_before_any_output():
    from protocol.tts_ops import MAX_TEXT_CHARS, SpeechOptionError

    gen = api.stream("The cat sat on the mat. " * 45_000)  # ~1 MB
    with pytest.raises(SpeechOptionError, match=f"the limit is {MAX_TEXT_CHARS} characters"):
        next(gen)


def test_user_lexicon_passes_through(tmp_path):
    lex = tmp_path / "lex.txt"
    lex.write_text("tomato  T AH0 M AA1 T OW2\n")
    mine = api.synthesize("tomato", user_lexicon=lex)
    plain = api.synthesize("tomato")
    assert "AA" in [p.symbol for p in mine.phones]  # the user's pronunciation was used
    assert [p.symbol for p in mine.phones] != [p.symbol for p in plain.phones]
    assert len(mine.samples) == mine.phones[-1].end
