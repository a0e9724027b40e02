"""bench/web_sync_bench.py's own arithmetic (no browser)."""

from __future__ import annotations

from bench.web_sync_bench import underruns_in_speech


def test_underruns_are_told_apart_by_whether_speech_sounded() -> None:
    utterances = [(1000, 500), (3000, 500)]  # [1000, 1500) and [3000, 3500)
    dry = [
        (0.0, 0),
        (800.0, 40),  # 40 frames dry before the first utterance: silence
        (1200.0, 40),
        (1400.0, 70),  # 30 in the first utterance
        (2000.0, 70),
        (2600.0, 100),  # 30 in the silence between
        (3100.0, 110),  # 10 in a span that reaches into the second utterance
    ]
    assert underruns_in_speech(dry, utterances) == 40
    assert underruns_in_speech(dry, []) == 0
    assert underruns_in_speech([], utterances) == 0
