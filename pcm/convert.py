"""Sample conversions: channels mixed down, rate changed, floats quantized to int16.

Pure functions over numpy arrays.  Float samples are full scale 1.0 unless a docstring says
otherwise; the same functions serve int16-scale floats, since every step is linear.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np


def mix_down(frames: np.ndarray) -> np.ndarray:
    """(frames, channels) or mono samples → float64 mono: the channels' mean."""
    x = np.asarray(frames, dtype=np.float64)
    return x.mean(axis=1) if x.ndim == 2 else x


#: The anti-aliasing filter of :func:`resample`: scipy.signal.resample_poly's own default, a
#: Kaiser-windowed sinc (β = 5) reaching this many zero crossings either side, counted at
#: the higher of the two rates' factors.
KAISER_BETA = 5.0
ZERO_CROSSINGS = 10


def resample(mono: np.ndarray, rate: int, to_rate: int) -> np.ndarray:
    """Mono samples at ``rate`` Hz → float64 at ``to_rate`` Hz: polyphase filtering at the
    exact ratio (``scipy.signal.resample_poly``), ``ceil(n × to_rate / rate)`` samples, with
    no delay (sample 0 stays at time 0).  A whole-number ratio up (a clip's 8 kHz speech to
    its MP4's 48 kHz sound) is the same filter computed here (:func:`upsample`), which spares
    a process scipy.signal's import (~1.5 CPU s, more than a short clip's render)."""
    x = np.asarray(mono, dtype=np.float64)
    if x.ndim != 1:
        raise ValueError(
            f"resample takes mono samples, shape (frames,), not {x.shape}: mix_down first"
        )
    if rate <= 0 or to_rate <= 0:
        raise ValueError(f"sample rates must be positive, got {rate} and {to_rate} Hz")
    if rate == to_rate or not len(x):
        return x.copy()
    ratio = Fraction(int(to_rate), int(rate))
    if ratio.denominator == 1:
        return upsample(x, ratio.numerator)
    from scipy.signal import resample_poly  # here: ~1.5 s to import, only when resampling

    return np.asarray(resample_poly(x, ratio.numerator, ratio.denominator), dtype=np.float64)


def upsample(x: np.ndarray, factor: int) -> np.ndarray:
    """``x`` at ``factor`` times its rate, as ``scipy.signal.resample_poly(x, factor, 1)``
    gives it (the same filter, the same samples to rounding): the low-pass
    :data:`ZERO_CROSSINGS` × ``factor`` taps either side of its centre, applied one phase
    at a time — output sample ``q × factor + r`` is ``x`` convolved with every
    ``factor``-th tap from ``r`` — so that no zero stuffed between the samples is
    multiplied."""
    x = np.asarray(x, dtype=np.float64)
    half = ZERO_CROSSINGS * factor
    taps = 2 * half + 1
    h = np.sinc((np.arange(taps) - half) / factor) * np.kaiser(taps, KAISER_BETA)
    h *= factor / h.sum()  # unit gain at 0 Hz, times the factor the zeros take away
    full = np.zeros((len(x) + 2 * ZERO_CROSSINGS + 1) * factor)
    for r in range(factor):
        phase = np.convolve(x, h[r::factor])
        full[r : r + factor * len(phase) : factor] = phase
    return full[half : half + len(x) * factor]


def to_int16(samples: np.ndarray, scale: float = 32768.0) -> np.ndarray:
    """Float samples (full scale 1.0, or ``scale=1`` for int16-scale floats) → int16, rounded
    and clipped."""
    x = np.asarray(samples, dtype=np.float64) * scale
    return np.clip(np.rint(x), -32768, 32767).astype(np.int16)
