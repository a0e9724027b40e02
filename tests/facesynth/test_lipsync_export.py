"""Timeline exports in the published formats: Rhubarb Lip Sync's TSV and JSON mouth cues and
Amazon Polly's viseme speech marks, checked against the formats' documented rules
(tests/facesynth/lipsync_formats.py) and hand-written example files, not against our own tables."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from facesynth.lipsync_export import (
    POLLY_VISEME,
    RHUBARB_SHAPE,
    export_timeline,
    format_for_path,
    mouth_cues,
)
from protocol.phones import Phone, parse_phones, parse_timeline
from tests.facesynth.lipsync_formats import (
    POLLY_EN_US_TABLE,
    RHUBARB_DOCUMENTED,
    check_polly_marks,
    check_rhubarb_json,
    check_rhubarb_tsv,
)
from ttsd.phonemes import PHONEMES

DATA = Path(__file__).parent / "data"
RATE = 8000

PHONES = parse_phones(
    [
        {"phoneme": "SI", "start_sample": 0, "duration_samples": 400},
        {"phoneme": "M", "start_sample": 400, "duration_samples": 400},
        {"phoneme": "B", "start_sample": 800, "duration_samples": 400},
        {"phoneme": "AA", "start_sample": 1200, "duration_samples": 800},
        {"phoneme": "F", "start_sample": 2000, "duration_samples": 400},
        {"phoneme": "SI", "start_sample": 2400, "duration_samples": 400},
    ]
)


def test_the_format_checks_accept_the_documented_examples():
    rows = check_rhubarb_tsv((DATA / "rhubarb_example.tsv").read_text())
    doc = check_rhubarb_json((DATA / "rhubarb_example.json").read_text())
    assert [(c["start"], c["value"]) for c in doc["mouthCues"]] == rows[:-1]
    assert rows[-1] == (doc["metadata"]["duration"], "X")
    marks = check_polly_marks((DATA / "polly_example.jsonl").read_text())
    assert [m["value"] for m in marks] == ["sil", "p", "a", "p", "sil"]


@pytest.mark.parametrize(
    "broken",
    [
        "0.00\tX\n0.08\tA\n",  # no end line
        "0.00\tX\n0.08\tA\n0.52\tA\n",  # the end line is not X
        "0.01\tX\n0.08\tA\n0.52\tX\n",  # does not start at 0.00
        "0.00\tX\n0.083\tA\n0.52\tX\n",  # off the 0.01 s grid
        "0.00\tX\n0.08\tA\n0.08\tD\n0.52\tX\n",  # times do not rise
        "0.00\tX\n0.08\tQ\n0.52\tX\n",  # not a mouth shape
        "0.00 X\n0.52 X\n",  # not tab-separated
    ],
)
def test_the_rhubarb_tsv_check_fails_on_what_breaks_the_format(broken):
    with pytest.raises(AssertionError):
        check_rhubarb_tsv(broken)


def _example_json() -> dict:
    return json.loads((DATA / "rhubarb_example.json").read_text())


@pytest.mark.parametrize(
    "breakage", ["gap", "short", "start", "grid", "shape", "key", "meta", "repeat"]
)
def test_the_rhubarb_json_check_fails_on_what_breaks_the_format(breakage):
    doc = _example_json()
    cues = doc["mouthCues"]
    if breakage == "gap":
        cues[2]["start"] = 0.15
    elif breakage == "short":
        doc["metadata"]["duration"] = 0.60
    elif breakage == "start":
        cues[0]["start"] = 0.01
    elif breakage == "grid":
        cues[1]["end"] = cues[2]["start"] = 0.145
    elif breakage == "shape":
        cues[1]["value"] = "a"
    elif breakage == "key":
        cues[1]["shape"] = cues[1].pop("value")
    elif breakage == "meta":
        del doc["metadata"]["soundFile"]
    else:
        cues[2]["value"] = "A"
    with pytest.raises(AssertionError):
        check_rhubarb_json(json.dumps(doc))


@pytest.mark.parametrize(
    "line",
    [
        '{"time": 12.5, "type": "viseme", "value": "p"}',
        '{"time": 12, "type": "word", "value": "p"}',
        '{"time": 12, "type": "viseme", "value": "P"}',
        '{"time": 12, "type": "viseme"}',
        '["time", 12]',
        '{"time": 5, "type": "viseme", "value": "p"}',  # time going back
    ],
)
def test_the_polly_check_fails_on_what_breaks_the_format(line):
    good = (DATA / "polly_example.jsonl").read_text()
    with pytest.raises(AssertionError):
        check_polly_marks(good + line + "\n")


def test_rhubarb_tsv_and_json_follow_the_format():
    tsv = export_timeline(PHONES, RATE, "rhubarb-tsv")
    assert check_rhubarb_tsv(tsv) == [
        (0.0, "X"),
        (0.05, "A"),
        (0.15, "D"),
        (0.25, "G"),
        (0.3, "X"),
        (0.35, "X"),
    ]
    doc = check_rhubarb_json(export_timeline(PHONES, RATE, "rhubarb-json", sound_file="x.wav"))
    assert doc["metadata"] == {"soundFile": "x.wav", "duration": 0.35}
    assert doc["mouthCues"][1] == {"start": 0.05, "end": 0.15, "value": "A"}  # M B merged


def test_rhubarb_cues_cover_the_recording_on_its_grid():
    # phones off the 0.01 s grid, one shorter than a step, a lead-in before the first and a
    # tail after the last: cues still start at 0, tile the recording and end at its end
    phones = [Phone("M", 1203, 333), Phone("T", 1536, 40), Phone("AA", 1576, 1001)]
    total = 4567
    for fmt in ("rhubarb-tsv", "rhubarb-json"):
        text = export_timeline(phones, RATE, fmt, total_samples=total)
        check = check_rhubarb_tsv if fmt == "rhubarb-tsv" else check_rhubarb_json
        check(text)
    cues = mouth_cues(phones, RATE, total)
    assert [c["value"] for c in cues] == ["X", "A", "D", "X"]  # the 5 ms T is below the grid
    assert cues[1]["start"] == 0.15 and cues[-1]["end"] == 0.57  # truncated, as Rhubarb does


def test_polly_marks_follow_the_format():
    marks = check_polly_marks(export_timeline(PHONES, RATE, "polly"))
    assert [m["value"] for m in marks] == ["sil", "p", "p", "a", "f", "sil"]
    assert [m["time"] for m in marks] == [0, 50, 100, 150, 250, 300]


def test_a_synthesized_sentence_exports_in_every_format(speech):
    phones, total, rate = speech.phones, len(speech.samples), speech.sample_rate
    doc = check_rhubarb_json(export_timeline(phones, rate, "rhubarb-json", total_samples=total))
    rows = check_rhubarb_tsv(export_timeline(phones, rate, "rhubarb-tsv", total_samples=total))
    assert rows[-1][0] == doc["metadata"]["duration"] == int(total * 100 / rate) / 100
    marks = check_polly_marks(export_timeline(phones, rate, "polly"))
    assert len(marks) == len(phones)
    for p, mark in zip(phones, marks, strict=True):
        assert mark["time"] == round(1000 * p.start / rate)
        if p.symbol in ("P", "B", "M"):  # "Bob may map it.": the lips shut on each
            assert mark["value"] == "p"
            mid = p.middle / rate
            cue = next(c for c in doc["mouthCues"] if c["start"] <= mid < c["end"])
            assert cue["value"] == "A", (p, cue)


def test_shapes_and_visemes_are_the_documented_ones():
    assert set(RHUBARB_SHAPE) == set(PHONEMES) == set(POLLY_VISEME)
    wrong = {
        s: (RHUBARB_SHAPE[s], want)
        for s, want in RHUBARB_DOCUMENTED.items()
        if RHUBARB_SHAPE[s] != want
    }
    assert wrong == {}, "Rhubarb shapes differ from its README's"
    wrong = {
        s: (POLLY_VISEME[s], want)
        for s, want in POLLY_EN_US_TABLE.items()
        if POLLY_VISEME[s] != want
    }
    assert wrong == {}, "Polly visemes differ from its en-US table"


def test_our_json_is_the_timeline_file_and_reads_back():
    assert parse_timeline(export_timeline(PHONES, RATE, "json")) == (PHONES, RATE)


def test_format_choice():
    assert format_for_path("a.tsv") == "rhubarb-tsv"
    assert format_for_path("a.jsonl") == "polly"
    assert format_for_path("a.rhubarb.json") == "rhubarb-json"
    assert format_for_path("a.json") == "json"
    assert format_for_path("a.json", "polly") == "polly"
    with pytest.raises(ValueError, match="unknown timeline format"):
        export_timeline(PHONES, RATE, "srt")
    with pytest.raises(ValueError, match="unknown timeline format"):
        format_for_path("a.json", "srt")
