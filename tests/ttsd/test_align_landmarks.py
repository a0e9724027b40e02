"""ttsd.align_landmarks: bilabial runs moved onto the closing and opening the sound shows.

The signals are built here: broadband noise (a vowel's or fricative's energy above 1 kHz) with a
stretch of low-passed murmur (a closure: nothing above 1 kHz), so the true edges are known to
the sample.
"""

from __future__ import annotations

import numpy as np
import pytest

from protocol.phones import Phone
from ttsd.align_landmarks import refine_closures

RATE = 16_000


def murmur_between(
    edges_s: tuple[float, float], total_s: float = 1.0, depth_db: float = 30.0
) -> np.ndarray:
    """White noise at -20 dBFS; in [closure, release) a 200 Hz tone (a voice bar) over the same
    noise ``depth_db`` weaker."""
    rng = np.random.default_rng(7)
    n = round(total_s * RATE)
    x = rng.normal(0.0, 3000.0, n)
    a, b = (round(t * RATE) for t in edges_s)
    t = np.arange(b - a) / RATE
    x[a:b] = 3000.0 * np.sin(2 * np.pi * 200.0 * t) + x[a:b] * 10 ** (-depth_db / 20)
    return x


def phones_ms(*spec: tuple[str, float]) -> list[Phone]:
    """Contiguous phones from (symbol, duration ms)."""
    out, start = [], 0
    for symbol, ms in spec:
        n = round(ms * RATE / 1000)
        out.append(Phone(symbol, start, n, 1, 0))
        start += n
    return out


def edges_ms(phones: list[Phone], symbol: str) -> tuple[float, float]:
    p = next(p for p in phones if p.symbol == symbol)
    return p.start * 1000 / RATE, p.end * 1000 / RATE


def test_a_late_closure_moves_onto_the_sound():
    # true closure 400..500 ms; the aligner said 440..540 (the M's middle past the release)
    audio = murmur_between((0.400, 0.500))
    phones = phones_ms(("SI", 100), ("AA", 340), ("M", 100), ("AA", 300), ("SI", 160))
    out = refine_closures(phones, audio, RATE, RATE)
    start, end = edges_ms(out, "M")
    assert start == pytest.approx(400, abs=5) and end == pytest.approx(500, abs=5)
    assert [p.symbol for p in out] == [p.symbol for p in phones]
    assert all(a.end == b.start for a, b in zip(out, out[1:], strict=False))
    assert out[0].start == 0 and out[-1].end == phones[-1].end


def test_a_pause_before_the_stop_may_be_its_closure():
    # the aligner called the closure a pause and put the B on the vowel after it
    audio = murmur_between((0.400, 0.500))
    phones = phones_ms(("SI", 100), ("AA", 280), ("SI", 170), ("B", 100), ("AA", 190), ("SI", 160))
    out = refine_closures(phones, audio, RATE, RATE)
    start, end = edges_ms(out, "B")
    assert start == pytest.approx(400, abs=5) and end == pytest.approx(500, abs=5)
    assert edges_ms(out, "SI")[0] == 0  # the leading silence is untouched


def test_a_run_of_bilabials_is_one_closure_shared_in_proportion():
    audio = murmur_between((0.400, 0.560))
    phones = phones_ms(("SI", 100), ("AA", 320), ("M", 80), ("P", 80), ("AA", 300), ("SI", 120))
    out = refine_closures(phones, audio, RATE, RATE)
    m, p = edges_ms(out, "M"), edges_ms(out, "P")
    assert m[0] == pytest.approx(400, abs=5) and p[1] == pytest.approx(560, abs=5)
    assert m[1] == p[0] and m[1] - m[0] == pytest.approx(p[1] - p[0], abs=1)


@pytest.mark.parametrize(
    "audio",
    [
        np.random.default_rng(3).normal(0.0, 3000.0, RATE),  # no closure in the sound at all
        np.zeros(RATE),  # digital silence
        murmur_between((0.400, 0.500), depth_db=6.0),  # a dip, not a closure
    ],
    ids=["no-landmark", "silence", "shallow"],
)
def test_without_landmarks_the_aligners_boundaries_stand(audio):
    phones = phones_ms(("SI", 100), ("AA", 340), ("M", 100), ("AA", 300), ("SI", 160))
    assert refine_closures(phones, audio, RATE, RATE) == phones


def test_a_neighbour_is_never_swallowed():
    # the aligner's pause before the B starts 5 ms before the sound's closure: the pause would
    # all but vanish
    audio = murmur_between((0.405, 0.560))
    phones = phones_ms(("SI", 100), ("AA", 300), ("SI", 100), ("B", 100), ("AA", 300), ("SI", 100))
    assert refine_closures(phones, audio, RATE, RATE) == phones


def test_the_signal_may_run_at_another_rate_and_offset():
    # audio at 16 kHz with 100 ms of padding; phones at 8 kHz
    audio = murmur_between((0.500, 0.600), total_s=1.2)
    rate = 8_000
    spec = (("SI", 100), ("AA", 340), ("M", 100), ("AA", 300), ("SI", 160))
    phones, start = [], 0
    for symbol, ms in spec:
        n = round(ms * rate / 1000)
        phones.append(Phone(symbol, start, n, 1, 0))
        start += n
    out = refine_closures(phones, audio, RATE, rate, offset_s=0.1)
    m = next(p for p in out if p.symbol == "M")
    assert m.start * 1000 / rate == pytest.approx(400, abs=5)
    assert m.end * 1000 / rate == pytest.approx(500, abs=5)


def test_a_louder_sound_between_two_closures_is_not_one_closure():
    # closures at 400..470 and 500..560 with a sound louder than either side between them; the
    # aligner's B spans both (420..580): the fall at 400 and the rise at 560 are not its edges
    audio = murmur_between((0.400, 0.560))
    audio[round(0.470 * RATE) : round(0.500 * RATE)] = np.random.default_rng(5).normal(
        0.0, 9000.0, round(0.030 * RATE)
    )
    phones = phones_ms(("SI", 100), ("AA", 320), ("B", 160), ("AA", 300), ("SI", 120))
    assert refine_closures(phones, audio, RATE, RATE) == phones


def test_a_dip_that_recovers_slowly_is_no_closure():
    # noise falls 16 dB at 400 ms, creeps back to -2 dB by 560 ms and jumps to +14 dB: both
    # edges are abrupt, but the stretch between is no valley below the sound before it
    n = RATE
    t = np.arange(n) / RATE
    gain_db = np.where(t < 0.400, 0.0, np.where(t < 0.560, -16 + 14 * (t - 0.400) / 0.160, 14.0))
    audio = np.random.default_rng(11).normal(0.0, 3000.0, n) * 10 ** (gain_db / 20)
    phones = phones_ms(("SI", 100), ("AA", 320), ("M", 160), ("AA", 300), ("SI", 120))
    assert refine_closures(phones, audio, RATE, RATE) == phones


def test_the_release_is_the_first_opening_not_the_vowel_growing_louder():
    # closure 400..460 ms, released into a weak onset that grows 14 dB louder at 520 ms (the
    # model hears a stop's aspiration as part of it: the aligner's P ends at 520, and so
    # would its middle fall past the release)
    audio = murmur_between((0.400, 0.460))
    onset = slice(round(0.460 * RATE), round(0.520 * RATE))
    audio[onset] *= 10 ** (-10 / 20)
    audio[round(0.520 * RATE) :] *= 10 ** (4 / 20)
    phones = phones_ms(("SI", 100), ("AA", 320), ("P", 100), ("IH", 300), ("SI", 180))
    out = refine_closures(phones, audio, RATE, RATE)
    start, end = edges_ms(out, "P")
    assert start == pytest.approx(400, abs=5) and end == pytest.approx(460, abs=5)
