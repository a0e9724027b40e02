"""Lip closures placed where the sound shows them: the closing and opening landmarks of P, B
and M in a recording, which refine the forced aligner's boundaries of those phones.

The face shuts its lips for a bilabial at the phone's middle (§3.1: each phoneme's viseme is
reached half-way through it), so a closure the aligner places off by more than half its length
opens the mouth while the listener hears the lips shut.  The aligner's boundaries come from
10 ms frames and three HMM states a phone, and for a closure — near silence — it has little to go
on: it may hand part of a nasal murmur to the fricative before it, or call a voiced closure a
pause and put the B on the vowel that follows.

The sound itself marks both edges.  Closing the lips cuts the energy radiated above about 1 kHz
within a few milliseconds, and opening them (the burst of P and B, the release of M into the
next sound) restores it: the abrupt *landmarks* of Stevens' acoustic theory, detected by the
rate of change of band energy as in Liu (1996, "Landmark detection for distinctive
feature-based speech recognition", J. Acoust. Soc. Am. 100, 3417-3430).  For each run of
consecutive bilabials (one closing of the lips: "limp", "same morning"):

1. the band energy :data:`BAND_HZ` in :data:`WINDOW_S` windows every :data:`HOP_S`, in dB, and
   its rate of change ``E(t + SLOPE_S) - E(t - SLOPE_S)``;
2. the release: of the abrupt rises (a change of at least :data:`MIN_JUMP_DB` in some band) in
   a span around the run — from the aligner's start less :data:`SEARCH_S` (or the start of a
   pause before the run, which may be the closure itself) to its end plus :data:`SEARCH_S`,
   never past the middle of a neighbouring phone — the one nearest the aligner's end, placed at
   its steepest point hop to hop in the band that changes most;
3. the closure: likewise the abrupt fall nearest the aligner's start, at least
   :data:`MIN_CLOSED_S` and at most :data:`MAX_CLOSED_S` before the release; the lips open
   once, so the release is then the first rise at least :data:`MIN_CLOSED_S` after the
   closure, unless the sound falls again before the rise of step 2 (another closure): the
   model hears a stop's aspiration as part of the stop, and the vowel after it may grow
   louder again where the aligner ends the stop;
4. the sound between them must be a valley, at least :data:`MIN_JUMP_DB` below the sound on
   either side in some band, and in no band louder than on both sides
   (:data:`LOUD_PERCENTILE`: not a vowel between two stops); else the aligner's boundaries
   stand (a stop after silence, an unreleased final P, a nasal after a vowel with little
   high-frequency energy of its own).

The run then spans closure to release; the phones inside it keep their shares of it, and the
phones either side end and start there (a neighbour never shrinks below
:data:`MIN_NEIGHBOUR_S`).  Pure numpy, on the signal the model heard.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Final

import numpy as np

from protocol.phones import Phone
from ttsd.phonemes import SILENCE

#: Phonemes made with the lips closed.
BILABIALS: Final[frozenset[str]] = frozenset({"P", "B", "M"})
#: The bands whose energy the lips cut, Hz; a landmark is the largest change in any of them
#: (a fricative before M falls most above 4 kHz, a vowel after it rises most below).  Bands
#: above the Nyquist frequency are left out.
BANDS_HZ: Final[tuple[tuple[float, float], ...]] = (
    (1000.0, 2000.0),
    (2000.0, 4000.0),
    (4000.0, 8000.0),
)
#: Analysis window and hop, seconds.
WINDOW_S: Final[float] = 0.020
HOP_S: Final[float] = 0.0025
#: Half the span over which the energy's change is taken, seconds.
SLOPE_S: Final[float] = 0.010
#: Smallest change, dB, that counts as a landmark, and the depth of the closure's valley.
MIN_JUMP_DB: Final[float] = 12.0
#: No band may be louder, at this percentile of the closure's windows, than it is on both sides
#: of the closure: the lips are shut throughout.
LOUD_PERCENTILE: Final[float] = 90.0
#: How far beyond the aligner's boundaries a landmark is looked for, seconds.
SEARCH_S: Final[float] = 0.060
#: Shortest and longest lip closure, seconds.
MIN_CLOSED_S: Final[float] = 0.030
MAX_CLOSED_S: Final[float] = 0.300
#: Shortest a neighbouring phone may become, seconds.
MIN_NEIGHBOUR_S: Final[float] = 0.015


def band_energy_db(audio: np.ndarray, rate: int, start_s: float, end_s: float) -> np.ndarray:
    """Energy of each band of :data:`BANDS_HZ` below the Nyquist frequency, dB, of windows
    centred every :data:`HOP_S` from ``start_s`` to ``end_s`` (seconds into ``audio``): an array
    (windows, bands).  Windows reaching past the signal see zeros."""
    win = max(8, round(WINDOW_S * rate))
    hop = HOP_S * rate
    centres = np.arange(round(start_s / HOP_S), round(end_s / HOP_S) + 1) * hop
    first = np.rint(centres).astype(np.int64) - win // 2
    pad = np.concatenate([np.zeros(win), np.asarray(audio, dtype=np.float64), np.zeros(win)])
    frames = pad[first[:, None] + win + np.arange(win)[None, :]]
    spectrum = np.abs(np.fft.rfft(frames * np.hanning(win), axis=1)) ** 2
    freqs = np.fft.rfftfreq(win, 1.0 / rate)
    sums = [
        spectrum[:, (freqs >= lo) & (freqs < hi)].sum(axis=1)
        for lo, hi in BANDS_HZ
        if hi <= rate / 2
    ]
    return 10.0 * np.log10(np.stack(sums, axis=1) + 1.0)


def _events(values: np.ndarray, floor: float) -> np.ndarray:
    """One index for each stretch where ``values`` stays at least ``floor``: its largest."""
    above = np.concatenate([[False], values >= floor, [False]])
    edges = np.flatnonzero(above[1:] != above[:-1])
    return np.array(
        [a + int(np.argmax(values[a:b])) for a, b in zip(edges[::2], edges[1::2], strict=True)],
        dtype=np.int64,
    )


def _pinpoint(e: np.ndarray, j: int, steps: int, sign: int) -> int:
    """The steepest point, hop to hop, of the change found at ``j`` (an index of the slope,
    whose energies are ``e[j + steps]`` at its centre), in the band that changes most there:
    the coarse change (``SLOPE_S`` either side) finds a landmark; the fine one places it."""
    coarse = sign * (e[j + 2 * steps] - e[j])
    band = int(np.argmax(coarse))
    lo, hi = max(1, j), min(len(e) - 1, j + 2 * steps)
    fine = sign * (e[lo + 1 : hi + 1, band] - e[lo - 1 : hi - 1, band])
    return lo + int(np.argmax(fine)) - steps


def _landmarks(
    audio: np.ndarray, rate: int, lo_s: float, hi_s: float, start_s: float, end_s: float
) -> tuple[float, float] | None:
    """(closure, release) in seconds within [lo_s, hi_s], those nearest the aligner's
    ``start_s`` and ``end_s``, or None (module docstring)."""
    steps = round(SLOPE_S / HOP_S)
    t0 = round(lo_s / HOP_S) * HOP_S
    e = band_energy_db(audio, rate, t0 - SLOPE_S, hi_s + SLOPE_S)
    n = min(len(e) - 2 * steps, round((hi_s - t0) / HOP_S) + 1)
    if n <= 0 or e.shape[1] == 0:
        return None
    slope = (e[2 * steps :] - e[: -2 * steps])[:n]  # slope[j]: change around t0 + j * HOP_S
    level = e[steps : steps + n]
    rises = _events(slope.max(axis=1), MIN_JUMP_DB)
    falls = _events(-slope.min(axis=1), MIN_JUMP_DB)
    if not len(rises) or not len(falls):
        return None
    rise_at = int(rises[np.argmin(np.abs(t0 + rises * HOP_S - end_s))])
    rise = _pinpoint(e, rise_at, steps, 1)
    near = falls[(falls >= rise - MAX_CLOSED_S / HOP_S) & (falls <= rise - MIN_CLOSED_S / HOP_S)]
    if not len(near):
        return None
    fall_at = int(near[np.argmin(np.abs(t0 + near * HOP_S - start_s))])
    fall = _pinpoint(e, fall_at, steps, -1)
    opening = _first_opening(rises, falls, fall, rise_at)
    if opening != rise_at:
        rise = _pinpoint(e, opening, steps, 1)
    within = level[fall + steps : max(fall + steps + 1, rise - steps)]
    inside = np.median(within, axis=0)
    before, after = level[max(0, fall - steps)], level[min(n - 1, rise + steps)]
    closed_by = float(np.max(before - inside))
    opened_by = float(np.max(after - inside))
    if min(closed_by, opened_by) < MIN_JUMP_DB:
        return None
    if np.any(np.percentile(within, LOUD_PERCENTILE, axis=0) > np.maximum(before, after)):
        return None  # a louder sound inside (a vowel between two stops): not one closure
    return t0 + fall * HOP_S, t0 + rise * HOP_S


def _first_opening(rises: np.ndarray, falls: np.ndarray, fall: int, rise_at: int) -> int:
    """The rise (an index of ``rises``' events) that opens the lips closed at ``fall``: the first
    at least :data:`MIN_CLOSED_S` after it, where the lips open once between the two; the rise
    ``rise_at`` nearest the aligner's end may be later, the vowel after the release growing
    louder (the model hears a stop's aspiration as part of it: its end comes late).  When the
    sound closes again before ``rise_at`` (another closure), ``rise_at`` is kept."""
    later = rises[(rises >= fall + MIN_CLOSED_S / HOP_S) & (rises < rise_at)]
    if not len(later) or np.any((falls > later[0]) & (falls < rise_at)):
        return rise_at
    return int(later[0])


def bilabial_runs(symbols: Sequence[str]) -> list[tuple[int, int]]:
    """(first, last) indices of each maximal run of consecutive P, B and M: one closing of the
    lips each ("pup"; "limp" and "same morning", where they stay shut from one into the next)."""
    runs: list[tuple[int, int]] = []
    for n, symbol in enumerate(symbols):
        if symbol not in BILABIALS:
            continue
        if runs and runs[-1][1] == n - 1:
            runs[-1] = (runs[-1][0], n)
        else:
            runs.append((n, n))
    return runs


def refine_closures(
    phones: Sequence[Phone], audio: np.ndarray, audio_rate: int, rate: int, offset_s: float = 0.0
) -> list[Phone]:
    """``phones`` (samples at ``rate``, contiguous) with each run of bilabials moved onto its
    closing and opening landmarks in ``audio`` (at ``audio_rate``; sample 0 of the phones is
    ``offset_s`` into it).  Runs without clear landmarks, and the other phones, are unchanged."""
    out = list(phones)
    for i, k in bilabial_runs([p.symbol for p in out]):
        if 0 < i and k + 1 < len(out):
            _refine_run(out, i, k, audio, audio_rate, rate, offset_s)
    return out


def _refine_run(
    out: list[Phone], i: int, k: int, audio: np.ndarray, audio_rate: int, rate: int, offset: float
) -> None:
    """Move the run ``out[i..k]`` onto its landmarks in place, or leave it."""
    prev, nxt = out[i - 1], out[k + 1]
    start, end = out[i].start, out[k].end
    lo = prev.start if prev.symbol == SILENCE else max(prev.middle, start - SEARCH_S * rate)
    hi = min(nxt.middle, end + SEARCH_S * rate)
    found = _landmarks(audio, audio_rate, *(x / rate + offset for x in (lo, hi, start, end)))
    if found is None:
        return
    closed = round((found[0] - offset) * rate)
    opened = round((found[1] - offset) * rate)
    margin = MIN_NEIGHBOUR_S * rate
    if closed - prev.start < margin or nxt.end - opened < margin:
        return
    old = [p.start for p in out[i : k + 1]] + [end]
    new = [closed + round((s - start) * (opened - closed) / (end - start)) for s in old]
    if any(b <= a for a, b in zip(new, new[1:], strict=False)):
        return
    out[i - 1] = Phone(prev.symbol, prev.start, closed - prev.start, prev.stress, prev.word)
    for n in range(i, k + 1):
        p = out[n]
        a, b = new[n - i], new[n - i + 1]
        out[n] = Phone(p.symbol, a, b - a, p.stress, p.word)
    out[k + 1] = Phone(nxt.symbol, opened, nxt.end - opened, nxt.stress, nxt.word)


__all__ = ["BANDS_HZ", "BILABIALS", "band_energy_db", "bilabial_runs", "refine_closures"]
