#!/usr/bin/env python3
"""Speed of ttsd's front end (text -> phoneme stream with durations and F0): preload time, the
first request after preload against later ones, and analyze() latency for one sentence and a
100-word paragraph (medians).  The daemon's text-to-first-audio budget is 30 ms in all.

    python3 bench/frontend_bench.py [--runs 50]
    python3 bench/frontend_bench.py --table1 --rate [SENTENCES.txt ...]

``--table1`` prints the paper's Table 1 (Betty at 165 wpm, "First, a few practice questions.")
against ttsd's durations, phone by phone, and the whole sentence; ``--rate`` the measured
speaking rate of sets of sentences (a text file, one sentence a line, each spoken by itself;
default ``bench/align_tune.txt``) asked for 120, 180 and 300 wpm: words over the utterances,
their leading silence and closing pause included (DECtalk's words per minute, of running
text), and between the first and last phones of each sentence.  Neither times anything.

``--lts`` also measures letter-to-sound accuracy on the 5% of cmudict that
:mod:`tools.lts_train` holds out: the rules are retrained without those words (about 30 s) and
each held-out word is pronounced by the rules alone and by :func:`ttsd.lexicon.lookup`
(dictionary parts, then rules) with the words taken out of the dictionary.
"""

from __future__ import annotations

import argparse
import random
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from bench.tts_bench import PARAGRAPH, SENTENCE  # noqa: E402

_FIRST_CALL = (
    "import time, sys\n"
    "t0 = time.perf_counter()\n"
    "from ttsd import frontend\n"
    "t1 = time.perf_counter()\n"
    "frontend.preload()\n"
    "t2 = time.perf_counter()\n"
    "frontend.analyze(sys.argv[1])\n"
    "t3 = time.perf_counter()\n"
    "frontend.analyze(sys.argv[1])\n"
    "t4 = time.perf_counter()\n"
    "print(t1 - t0, t2 - t1, t3 - t2, t4 - t3)\n"
)


def _ms(seconds: float) -> str:
    return f"{1000 * seconds:.2f} ms"


def latency(runs: int) -> None:
    from ttsd import frontend

    text = "On the 21st, Dr. Smith paid $5.50 at 10:30 am for 3 GPUs."
    cold = [
        float(x)
        for x in subprocess.run(
            [sys.executable, "-c", _FIRST_CALL, text],
            capture_output=True,
            text=True,
            check=True,
            cwd=REPO,
        ).stdout.split()
    ]
    print(
        f"import {_ms(cold[0])}, preload {_ms(cold[1])}; after preload: first analyze "
        f"{_ms(cold[2])}, second {_ms(cold[3])}"
    )
    frontend.preload()
    for name, txt in (
        ("sentence", SENTENCE),
        ("100-word paragraph", PARAGRAPH),
        ("its first sentence", frontend.split_sentences(PARAGRAPH)[0]),
    ):
        times = []
        for _ in range(runs):
            t0 = time.perf_counter()
            frontend.analyze(txt)
            times.append(time.perf_counter() - t0)
        print(
            f"analyze {name}: median {_ms(statistics.median(times))}, "
            f"max {_ms(max(times))} ({runs} runs)"
        )


def lts_accuracy() -> None:
    from tools import lts_train
    from ttsd import lexicon, lts_rules
    from ttsd.phonemes import SYLLABIC
    from ttsd.pronunciation import Pronunciation

    entries = lts_train._entries()
    random.Random(1993).shuffle(entries)  # lts_train.main's split
    held = entries[: len(entries) // 20]
    t0 = time.perf_counter()
    rules = lts_train.train(lts_train.align_all(entries[len(entries) // 20 :]))
    print(
        f"rules retrained without the {len(held)} held-out words in "
        f"{time.perf_counter() - t0:.0f} s"
    )
    lexicon.preload()
    held_words = {w for w, _ in held}
    saved = lexicon._cmu, lts_rules._rules
    cmu = saved[0] if saved[0] is not None else {}  # (preload loaded it)
    lexicon._cmu = {w: p for w, p in cmu.items() if w not in held_words}
    lts_rules._rules = rules

    def tokens(p: Pronunciation) -> list[str]:
        return [
            ph + str(st) if ph in SYLLABIC else ph
            for ph, st in zip(p.phonemes, p.stress, strict=True)
        ]

    def bare(t: list[str]) -> list[str]:
        return [x.rstrip("012") for x in t]

    counts = {"rules": [0, 0], "parts+rules": [0, 0]}
    try:
        for word, truth in held:
            for name, p in (
                ("rules", lts_rules.letter_to_sound(word)),
                ("parts+rules", lexicon.lookup(word)),
            ):
                t = tokens(p)
                counts[name][0] += bare(t) == bare(truth)
                counts[name][1] += t == truth
    finally:
        lexicon._cmu, lts_rules._rules = saved
    n = len(held)
    for name, (phon, full) in counts.items():
        print(
            f"held-out words, {name}: phonemes exact {100 * phon / n:.1f}%, "
            f"with stress {100 * full / n:.1f}%"
        )


def table1() -> None:
    from protocol.paper import PAPER_SAMPLE_RATE_WPM, PAPER_SAMPLE_SENTENCE, PAPER_TABLE1
    from ttsd.frontend import analyze

    utt = analyze(PAPER_SAMPLE_SENTENCE, voice="betty", rate_wpm=PAPER_SAMPLE_RATE_WPM)
    print(f"Table 1, betty at {PAPER_SAMPLE_RATE_WPM:g} wpm: phone, ours ms, paper ms, ratio")
    within, ours_speech, paper_speech = 0, 0.0, 0.0
    for i, (p, (sym, ms)) in enumerate(zip(utt.phones, PAPER_TABLE1, strict=True)):
        got = p.duration * 1000 / utt.sample_rate
        ok = abs(got / ms - 1) <= 0.10
        within += ok
        if 0 < i < len(PAPER_TABLE1) - 1:
            ours_speech += got
            paper_speech += ms
        flag = "" if ok else "  (off by over 10 %)"
        print(f"  {sym:3s} {got:6.0f} {ms:5d}  x{got / ms:.3f}{flag}")
    print(
        f"Table 1: speech {ours_speech / 1000:.3f} s against the paper's "
        f"{paper_speech / 1000:.3f} s (x{ours_speech / paper_speech:.3f}); "
        f"{within} of {len(PAPER_TABLE1)} phones within 10 % (silences included)"
    )


def rate(files: list[Path]) -> None:
    from ttsd.frontend import analyze

    for path in files:
        sentences = [line.strip() for line in path.read_text().splitlines() if line.strip()]
        for wpm in (120, 180, 300):
            words, whole, speech = 0, 0, 0
            for text in sentences:
                utt = analyze(text, rate_wpm=wpm)
                spoken = [p for p in utt.phones if p.symbol != "SI"]
                words += len(text.split())
                whole += utt.phones[-1].end - utt.phones[0].start
                speech += spoken[-1].end - spoken[0].start
                sample_rate = utt.sample_rate
            running = words * 60 * sample_rate / whole
            print(
                f"rate {path.name} ({len(sentences)} sentences, {words} words) at {wpm} wpm: "
                f"{running:.1f} wpm with the pauses (x{running / wpm:.3f}), "
                f"{words * 60 * sample_rate / speech:.1f} between the edges"
            )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=50)
    parser.add_argument("--lts", action="store_true", help="also measure LTS accuracy (~40 s)")
    parser.add_argument("--table1", action="store_true", help="Table 1's durations, phone by phone")
    parser.add_argument(
        "--rate",
        nargs="*",
        type=Path,
        metavar="SENTENCES",
        help="the measured speaking rate of these sentence files (default bench/align_tune.txt)",
    )
    args = parser.parse_args()
    if args.table1 or args.rate is not None:
        if args.table1:
            table1()
        if args.rate is not None:
            rate(args.rate or [REPO / "bench" / "align_tune.txt"])
        return
    latency(args.runs)
    if args.lts:
        lts_accuracy()


if __name__ == "__main__":
    main()
