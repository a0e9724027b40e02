#!/usr/bin/env python3
"""Accuracy of ``decface align`` (:mod:`ttsd.align`) on speech whose every phoneme boundary is
known: ttsd's own synthesizer (:func:`ttsd.api.synthesize`, whose phone starts are exact to the
sample), for each sentence of a file and each of the eight voices.

    python3 bench/align_bench.py SENTENCES.txt [--voices paul,betty] [--sample-rates 8000,16000]
                                 [--rate 180] [-v]

Each sentence is synthesized, aligned to its own text with ``ttsd.align.align`` exactly as
``decface align`` does, and the aligned phone sequence is matched to the true one:

* **matching**: a Levenshtein alignment of the two symbol sequences (substitution 1, insertion
  and deletion 1, a pair costs 0 when both symbols fall in the same class: AX=AH, IX=IH,
  RX=R, LX=EL=LL, EN=N, DX=TX=T=D, AR=AA, OR=AO, ER=EH, IR=IH, UR=UH; every other symbol is
  its own class).  The true allophones DECtalk speaks (flaps, glottal stops, syllabics) need not
  be what the model's dictionary spells, hence the classes.
* **boundary error**: for every pair of the matching that costs 0, |aligned start − true start|
  in ms, except starts at sample 0 (the first phone of both, trivially equal).  A phone's start
  is the boundary with the phone before it, so silences' starts measure the ends of speech.
  ``coverage`` is the share of true phone starts (sample 0 excepted) that such pairs measure.
  Printed: median and 90th percentile.
* **closures**: a closure is a maximal run of consecutive true P, B and M phones — one closing
  of the lips ("pup", and "same morning" or "limp", where the lips stay shut from one bilabial
  into the next).  It counts as *inside* when every phone of the run is paired by the matching
  with an aligned P, B or M whose middle — the instant the face's trajectories reach the
  closed-lips viseme (:attr:`protocol.phones.Phone.middle`) — lies in the run's true
  span [start of its first phone, end of its last), and that *carries its stop*: no aligned
  silence has its middle in the true span — a 30 ms P followed by a 60 ms pause has its middle
  inside the closure, yet the lips open for the pause while the closure lasts.  A true
  bilabial left unpaired, or paired with another phone, puts its run outside.  Also printed:
  ``half``, the share of runs that aligned P, B and M cover for at least half of the true span
  (:data:`MIN_COVER`), and ``whole``, the share of runs whose paired phones lie entirely within
  the true span (stricter tests than the face needs).

Each sentence is synthesized and aligned at every rate of ``--sample-rates`` (default 8, 11.025
and 16 kHz: ``decface synth`` writes 8 kHz by default, the model hears 16 kHz); a row per voice
and rate, and one per rate over all voices.

Targets: median <= 20 ms, p90 <= 40 ms, closures inside 100 %.  The aligner's
constants were set on ``bench/align_tune.txt`` (Harvard list 3), not on the sentences a figure
is quoted for.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

if TYPE_CHECKING:
    from protocol.phones import Phone

#: Symbols that count as the same phone when the two sequences are matched.
CLASS: dict[str, str] = {
    "AX": "AH",
    "IX": "IH",
    "RX": "R",
    "LX": "LL",
    "EL": "LL",
    "EN": "N",
    "DX": "T",
    "TX": "T",
    "D": "T",
    "AR": "AA",
    "OR": "AO",
    "ER": "EH",
    "IR": "IH",
    "UR": "UH",
}
CLOSURES = frozenset({"P", "B", "M"})
#: Share of a closure's true span that aligned bilabials must cover.
MIN_COVER = 0.5
#: Sample rates a run measures by default, Hz.
SAMPLE_RATES = (8000, 11025, 16000)
TARGETS = {"median": 20.0, "p90": 40.0, "closures": 100.0}


def phone_class(symbol: str) -> str:
    """The matching class of a Table-3 symbol."""
    return CLASS.get(symbol, symbol)


def match(true: list[str], aligned: list[str]) -> list[tuple[int, int]]:
    """Index pairs (true, aligned) of a minimum-cost Levenshtein alignment (module docstring);
    insertions and deletions are left out."""
    n, m = len(true), len(aligned)
    cost = [[0] * (m + 1) for _ in range(n + 1)]
    for i in range(n + 1):
        cost[i][0] = i
    for j in range(m + 1):
        cost[0][j] = j
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            sub = 0 if phone_class(true[i - 1]) == phone_class(aligned[j - 1]) else 1
            cost[i][j] = min(cost[i - 1][j - 1] + sub, cost[i - 1][j] + 1, cost[i][j - 1] + 1)
    pairs = []
    i, j = n, m
    while i > 0 and j > 0:
        sub = 0 if phone_class(true[i - 1]) == phone_class(aligned[j - 1]) else 1
        if cost[i][j] == cost[i - 1][j - 1] + sub:
            pairs.append((i - 1, j - 1))
            i, j = i - 1, j - 1
        elif cost[i][j] == cost[i - 1][j] + 1:
            i -= 1
        else:
            j -= 1
    return pairs[::-1]


@dataclass
class Tally:
    """Errors and closures of one voice (or all)."""

    errors_ms: list[float] = field(default_factory=list)
    boundaries: int = 0
    closures: int = 0
    inside: int = 0
    half: int = 0
    whole: int = 0
    failed: list[str] = field(default_factory=list)
    audio_s: float = 0.0
    align_s: float = 0.0

    def add(self, other: Tally) -> None:
        self.errors_ms += other.errors_ms
        self.boundaries += other.boundaries
        self.closures += other.closures
        self.inside += other.inside
        self.half += other.half
        self.whole += other.whole
        self.failed += other.failed
        self.audio_s += other.audio_s
        self.align_s += other.align_s

    def row(self, name: str, sample_rate: int | None) -> str:
        e = sorted(self.errors_ms)
        med = statistics.median(e) if e else float("nan")
        p90 = e[min(len(e) - 1, int(0.9 * len(e)))] if e else float("nan")
        cov = 100.0 * len(e) / max(self.boundaries, 1)
        inside = 100.0 * self.inside / max(self.closures, 1)
        half = 100.0 * self.half / max(self.closures, 1)
        whole = 100.0 * self.whole / max(self.closures, 1)
        rtf = self.align_s / max(self.audio_s, 1e-9)
        return (
            f"{name:8s} {sample_rate or 'all':>5} {med:7.1f} {p90:7.1f} {len(e):6d} {cov:6.1f} %  "
            f"{inside:6.1f} % ({self.inside}/{self.closures})  {half:6.1f} %  {whole:6.1f} %  "
            f"{rtf:5.2f}  {len(self.failed)}"
        )


def closure_runs(phones: Sequence[Phone]) -> int:
    """How many maximal runs of P/B/M the phones hold."""
    from ttsd.align_landmarks import bilabial_runs

    return len(bilabial_runs([p.symbol for p in phones]))


def carries(aligned: Sequence[Phone], start: int, end: int) -> bool:
    """Whether the aligned phones keep the lips shut over the closure [start, end): no
    silence has its middle inside it."""
    return not any(p.symbol == "SI" and start <= p.middle < end for p in aligned)


def covers(aligned: Sequence[Phone], start: int, end: int) -> bool:
    """Whether aligned bilabials cover :data:`MIN_COVER` of the closure [start, end)."""
    cover = sum(
        max(0, min(end, p.end) - max(start, p.start)) for p in aligned if p.symbol in CLOSURES
    )
    return cover >= MIN_COVER * (end - start)


def score(true: Sequence[Phone], aligned: Sequence[Phone], rate: int) -> Tally:
    """Compare one sentence's aligned phones with the true ones (module docstring)."""
    from ttsd.align_landmarks import bilabial_runs

    t = Tally()
    pairs = match([p.symbol for p in true], [p.symbol for p in aligned])
    paired = dict(pairs)
    t.boundaries = sum(1 for p in true if p.start > 0)
    for i, j in pairs:
        a, b = true[i], aligned[j]
        if phone_class(a.symbol) == phone_class(b.symbol) and a.start > 0:
            t.errors_ms.append(1000.0 * abs(b.start - a.start) / rate)
    for i, k in bilabial_runs([p.symbol for p in true]):
        start, end = true[i].start, true[k].end
        got = [aligned[paired[n]] if n in paired else None for n in range(i, k + 1)]
        t.closures += 1
        found = [b for b in got if b is not None and b.symbol in CLOSURES]
        if len(found) == len(got):
            t.inside += all(start <= b.start + b.duration / 2 < end for b in found) and carries(
                aligned, start, end
            )
            t.half += covers(aligned, start, end)
            t.whole += all(start <= b.start and b.end <= end for b in found)
    return t


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sentences", type=Path, help="a text file, one sentence per line")
    ap.add_argument("--voices", help="comma-separated voices (default: the eight Klatt voices)")
    ap.add_argument("--rate", type=float, default=180.0, help="words per minute (default 180)")
    ap.add_argument(
        "--sample-rates",
        default=",".join(str(r) for r in SAMPLE_RATES),
        help="comma-separated synthesis rates, Hz (default 8000,11025,16000)",
    )
    ap.add_argument("-v", "--verbose", action="store_true", help="one line per sentence")
    args = ap.parse_args(argv)

    from ttsd import api
    from ttsd.align import AlignError, align

    if not args.sentences.is_file():
        print(f"no sentence file {args.sentences}", file=sys.stderr)
        return 2
    try:
        rates = [int(r) for r in args.sample_rates.split(",")]
    except ValueError:
        print(f"--sample-rates: not a list of integers: {args.sample_rates!r}", file=sys.stderr)
        return 2
    sentences = [s.strip() for s in args.sentences.read_text().splitlines() if s.strip()]
    # the Klatt voices: a neural voice's phones are its model's estimate, not exact to the sample
    klatt = [v["name"] for v in api.voice_maps() if v["kind"] == "klatt"]
    voices = args.voices.split(",") if args.voices else klatt
    print(
        f"{len(sentences)} sentences x {len(voices)} voices, {args.rate:g} wpm, "
        f"{', '.join(str(r) for r in rates)} Hz"
    )
    print(
        f"{'voice':8s} {'Hz':>5s} {'median':>7s} {'p90':>7s} {'n':>6s} {'cover':>8s}  "
        f"{'closures inside':>22s}  {'half':>8s}  {'whole':>8s}  {'rtf':>5s}  failed"
    )
    total = Tally()
    for sample_rate in rates:
        at_rate = Tally()
        for voice in voices:
            tally = Tally()
            for k, text in enumerate(sentences):
                syn = api.synthesize(text, voice=voice, rate_wpm=args.rate, sample_rate=sample_rate)
                t0 = time.perf_counter()
                try:
                    result = align(syn.samples, syn.sample_rate, text)
                except AlignError as exc:
                    tally.failed.append(f"{voice} {sample_rate} Hz {k + 1}: {exc}")
                    tally.boundaries += sum(1 for p in syn.phones if p.start > 0)
                    tally.closures += closure_runs(syn.phones)
                    continue
                one = score(syn.phones, result.phones, syn.sample_rate)
                one.align_s = time.perf_counter() - t0
                one.audio_s = syn.duration_s
                if args.verbose:
                    e = sorted(one.errors_ms)
                    print(
                        f"  {voice} {sample_rate} {k + 1:2d} median {statistics.median(e):5.1f} "
                        f"max {e[-1]:5.1f}  closures {one.inside}/{one.closures}  "
                        f"score {result.score:.0f}  {text}"
                    )
                    print("     true:    " + " ".join(p.symbol for p in syn.phones))
                    print("     aligned: " + " ".join(p.symbol for p in result.phones))
                tally.add(one)
            print(tally.row(voice, sample_rate))
            at_rate.add(tally)
        print(at_rate.row("all", sample_rate))
        total.add(at_rate)
    print(total.row("all", None))
    for f in total.failed:
        print(f"failed: {f}")
    e = sorted(total.errors_ms)
    med = statistics.median(e) if e else float("nan")
    p90 = e[min(len(e) - 1, int(0.9 * len(e)))] if e else float("nan")
    inside = 100.0 * total.inside / max(total.closures, 1)
    print(
        f"targets: median {med:.1f} <= {TARGETS['median']:g} ms "
        f"{'met' if med <= TARGETS['median'] else 'MISSED'}; p90 {p90:.1f} <= "
        f"{TARGETS['p90']:g} ms {'met' if p90 <= TARGETS['p90'] else 'MISSED'}; closures "
        f"{inside:.1f} % {'met' if inside >= TARGETS['closures'] else 'MISSED'}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
