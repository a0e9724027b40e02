"""``decface align`` / :mod:`ttsd.align`: forced alignment of recorded speech.

Our own synthesizer is the recording (every phoneme boundary known exactly); the bad inputs —
silence, noise, a missing file, a file that is not WAV, a too long one, a transcript of another
sentence — must each give a clear message and exit status and leave no output file."""

from __future__ import annotations

import json
import statistics

import numpy as np
import pytest

pytest.importorskip("pocketsphinx")

from decface.cli import main
from facesynth.timing import load_timeline
from protocol.paper import PAPER_SAMPLE_SENTENCE
from tests.wavfiles import write_wav
from ttsd import api
from ttsd.align import AlignError, align, read_wav
from ttsd.align_phones import to_arpabet, word_phones
from ttsd.phonemes import is_phoneme

OTHER_SENTENCE = "Two blue fish swam in the tank."


@pytest.fixture(scope="module")
def speech():
    return api.synthesize(PAPER_SAMPLE_SENTENCE, voice="paul", sample_rate=16000)


def word_starts(phones) -> dict[int, int]:
    starts: dict[int, int] = {}
    for p in phones:
        if p.word >= 0:
            starts.setdefault(p.word, p.start)
    return starts


def test_alignment_recovers_the_synthesizers_boundaries(speech):
    result = align(speech.samples, speech.sample_rate, PAPER_SAMPLE_SENTENCE)
    phones = result.phones
    # a timeline: contiguous Table-3 phones over the whole recording
    assert phones[0].start == 0 and phones[-1].end == len(speech.samples)
    assert all(
        a.end == b.start and b.duration > 0 for a, b in zip(phones, phones[1:], strict=False)
    )
    assert all(is_phoneme(p.symbol) for p in phones)
    assert not result.recognized and result.transcript.lower().startswith("first a few")
    # every word starts within 40 ms of where the synthesizer put it, most within 15 ms
    true, got = word_starts(speech.phones), word_starts(phones)
    assert sorted(got) == sorted(true) == list(range(5))
    errors = [abs(got[w] - true[w]) / 16 for w in true]
    assert max(errors) <= 40 and statistics.median(errors) <= 15, errors
    # the lips close for the P of "practice" while the synthesizer's P sounds
    true_p = next(p for p in speech.phones if p.symbol == "P")
    got_p = next(p for p in phones if p.symbol == "P")
    assert true_p.start <= got_p.start + got_p.duration / 2 < true_p.end


def test_any_rate_and_channel_count(tmp_path, speech):
    from scipy.signal import resample_poly

    x = resample_poly(speech.samples / 32768.0, 441, 160)  # 16 kHz -> 44.1 kHz
    stereo = np.stack([x, 0.5 * x], axis=1)
    path = tmp_path / "stereo24.wav"
    write_wav(path, stereo, 44100, channels=2, width=3)
    rec = read_wav(path)
    assert rec.sample_rate == 44100 and rec.channels == 2 and rec.samples.dtype == np.int16
    assert len(rec.samples) == len(x)
    assert np.allclose(rec.samples / 32768.0, 0.75 * x, atol=2e-4)
    result = align(rec.samples, rec.sample_rate, PAPER_SAMPLE_SENTENCE)
    assert result.sample_rate == 44100 and result.phones[-1].end == len(x)
    true = word_starts(speech.phones)
    got = word_starts(result.phones)
    assert all(abs(got[w] / 44100 - true[w] / 16000) <= 0.04 for w in true)


def test_phone_map():
    # the transcript's pronunciation gives the DECtalk symbols and stress, and the within-word
    # allophones (R-coloured vowels, syllabics, postvocalic liquids) apply
    got = word_phones(["D", "AA", "R", "K"], ("D", "AA", "R", "K"), (0, 1, 0, 0))
    assert [(m.symbol, m.stress, m.count) for m in got] == [("D", 0, 1), ("AR", 1, 2), ("K", 0, 1)]
    got = word_phones(["B", "AA", "T", "AH", "L"], cmu="B AA1 T AH0 L")
    assert [m.symbol for m in got] == ["B", "AA", "T", "EL"]
    assert [m.symbol for m in word_phones(["K", "Y", "UW", "T"])] == ["K", "YU", "T"]
    assert [m.symbol for m in word_phones(["AH", "B", "AH", "V"], cmu="AH0 B AH1 V")] == [
        "AX",
        "B",
        "AH",
        "V",
    ]
    assert to_arpabet(["YU", "EL", "Q", "AR", "DX"]) == ["Y", "UW", "AH", "L", "AA", "R", "D"]


def test_reads_8_bit_and_float_wav(tmp_path):
    from scipy.io import wavfile

    t = np.arange(8000) / 8000
    tone = 0.5 * np.sin(2 * np.pi * 200 * t)
    write_wav(tmp_path / "u8.wav", tone, 8000, width=1)
    wavfile.write(tmp_path / "f32.wav", 8000, tone.astype(np.float32))
    for name in ("u8.wav", "f32.wav"):
        rec = read_wav(tmp_path / name)
        assert rec.sample_rate == 8000 and len(rec.samples) == 8000
        assert np.allclose(rec.samples / 32768.0, tone, atol=1e-2), name


# --- the command ----------------------------------------------------------------------------


def run_align(capsys, *args) -> tuple[int, str, str]:
    rc = main(["align", *map(str, args)])
    out, err = capsys.readouterr()
    return rc, out, err


def test_cli_writes_the_timeline(tmp_path, capsys, speech):
    wav, out = tmp_path / "first.wav", tmp_path / "first.json"
    write_wav(wav, speech.samples / 32768.0, 16000)
    rc, stdout, err = run_align(capsys, wav, PAPER_SAMPLE_SENTENCE, "-o", out)
    assert rc == 0, err
    assert "5 words" in stdout
    phones, rate = load_timeline(out)  # the face reads it as it reads decface synth's
    assert rate == 16000 and phones[-1].end == len(speech.samples)
    meta = json.loads(out.read_text())["metadata"]
    assert meta["transcript_from"] == "text" and len(meta["words"]) == 5
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([wav.name, out.name])


def test_cli_without_text_says_it_rests_on_a_recognition(tmp_path, capsys, speech):
    wav, out = tmp_path / "first.wav", tmp_path / "first.json"
    write_wav(wav, speech.samples / 32768.0, 16000)
    rc, _, err = run_align(capsys, wav, "-o", out)
    assert rc == 0, err
    assert "rests on a speech recognition" in err
    meta = json.loads(out.read_text())["metadata"]
    assert meta["transcript_from"] == "recognition" and "recognition" in meta["note"]
    assert meta["transcript"]


def _no_output(tmp_path, out) -> None:
    assert not out.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temp file left


@pytest.mark.parametrize(
    "case",
    ["silence", "noise", "missing", "not-wav", "damaged", "too-long", "mismatch", "empty-text"],
)
def test_cli_bad_input_gives_a_clear_message_and_writes_nothing(tmp_path, capsys, speech, case):
    wav, out = tmp_path / "in.wav", tmp_path / "out.json"
    text = PAPER_SAMPLE_SENTENCE
    rng = np.random.default_rng(3)
    status, words = {
        "silence": (3, "silent"),
        "noise": (3, "no speech"),
        "missing": (2, "no such file"),
        "not-wav": (2, "not a WAV file"),
        "damaged": (2, "WAV"),
        "too-long": (2, "at most 600 s"),
        "mismatch": (4, "does not match"),
        "empty-text": (2, "no words"),
    }[case]
    if case == "silence":
        write_wav(wav, np.zeros(16000), 16000)
    elif case == "noise":
        write_wav(wav, 0.1 * rng.standard_normal(32000), 16000)
    elif case == "not-wav":
        wav.write_text("this is a transcript, not a recording\n" * 20)
    elif case == "damaged":
        wav.write_bytes(b"RIFF\x24\x00\x00\x00WAVEfmt ")
    elif case == "too-long":
        write_wav(wav, np.zeros(601 * 4000), 4000, width=1)
    elif case == "mismatch":
        write_wav(wav, speech.samples / 32768.0, 16000)
        text = OTHER_SENTENCE
    elif case == "empty-text":
        write_wav(wav, speech.samples / 32768.0, 16000)
        text = "... !!"
    rc, _, err = run_align(capsys, wav, text, "-o", out)
    assert rc == status, err
    assert err.startswith("decface align: ") and words in err, err
    assert "Traceback" not in err
    _no_output(tmp_path, out)


def test_a_mismatch_can_be_forced(tmp_path, capsys, speech):
    wav, out = tmp_path / "in.wav", tmp_path / "out.json"
    write_wav(wav, speech.samples / 32768.0, 16000)
    # one word wrong still aligns; another sentence only with --force (if a path exists)
    rc, _, err = run_align(capsys, wav, "First, a few practice answers.", "-o", out)
    assert rc == 0, err
    rc, _, err = run_align(
        capsys, wav, "Her purse was full of useless trash.", "-o", out, "--force"
    )
    assert rc in (0, 4), err


def test_align_refuses_bad_arguments(speech):
    with pytest.raises(AlignError, match="sample rate"):
        align(speech.samples, 100, "hello")
    with pytest.raises(AlignError, match="too short"):
        align(speech.samples[:100], 16000, "hello")


#: Word-final stops before a vowel or a pause, the model's habit at 8 kHz: it put a 30 ms P on
#: the vowel's end and called the closure after it a pause, so the lips opened during it.
FINAL_STOPS = [
    "The loss of the second ship was hard to take.",
    "The rope will bind the seven books at once.",
    "The frog will hop over the log.",
]


@pytest.mark.parametrize("rate", [8000, 11025, 16000])
def test_every_closure_carries_its_stop(rate):
    from bench.align_bench import CLOSURES, carries, covers
    from ttsd.align_landmarks import bilabial_runs

    for text in FINAL_STOPS:
        syn = api.synthesize(text, voice="paul", sample_rate=rate)
        phones = align(syn.samples, rate, text).phones
        runs = bilabial_runs([p.symbol for p in syn.phones])
        assert runs
        for i, k in runs:
            start, end = syn.phones[i].start, syn.phones[k].end
            shown = [(p.symbol, p.start, p.end) for p in phones if p.end > start and p.start < end]
            assert carries(phones, start, end), (text, rate, start, end, shown)
            assert covers(phones, start, end), (text, rate, start, end, shown)
            # and the face's closed-lips instant (a bilabial's middle) lies in the closure
            assert any(p.symbol in CLOSURES and start <= p.middle < end for p in phones), shown


def test_a_released_stop_keeps_its_middle_before_the_release():
    # harry at 8 kHz, "catch pink": the model hears the P's aspiration as part of the P and
    # ends it on the vowel's onset; the lips' opening is the burst, not that later rise
    text = "A rod is used to catch pink salmon."
    syn = api.synthesize(text, voice="harry", rate_wpm=180, sample_rate=8000)
    phones = align(syn.samples, 8000, text).phones
    truth = next(p for p in syn.phones if p.symbol == "P")
    got = next(p for p in phones if p.symbol == "P")
    assert truth.start <= got.middle < truth.end, (truth, got)
