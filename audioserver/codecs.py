"""Sample encodings on the wire: LIN16, float32, µ-law and A-law (ITU-T G.711), in numpy.

Inside the server every sample is a float32 in [-1, 1) (full scale 1.0 = 32768 in LIN16); the
codecs convert between that and the bytes a client sends or receives.  Byte order is
little-endian for LIN16 and float32 (AudioFile's ``LIN16`` on its little-endian hosts).

G.711 (ITU-T Rec. G.711, 1988, Tables 1a/2a for µ-law and 1b/2b for A-law) works on a 14-bit
(µ-law) or 13-bit (A-law) linear scale.  We keep the 16-bit left-aligned form of the ITU-T G.191
reference tools: a µ-law code decodes to 4x, an A-law code to 8x its G.711 decoder output value.
Encoding picks the code whose G.711 decision interval holds the (truncated) input, as G.191's
encoders do: negative inputs use the one's complement, so -1 and 0 share the smallest segment.
"""

from __future__ import annotations

from enum import StrEnum

import numpy as np

from pcm.convert import to_int16
from protocol.errors import ErrorCode, ProtocolError


class Encoding(StrEnum):
    """A sample encoding, named as on the wire."""

    LIN16 = "lin16"
    FLOAT32 = "float32"
    ULAW = "ulaw"
    ALAW = "alaw"

    @property
    def sample_bytes(self) -> int:
        """Bytes per sample (per channel)."""
        return _SAMPLE_BYTES[self]


_SAMPLE_BYTES = {Encoding.LIN16: 2, Encoding.FLOAT32: 4, Encoding.ULAW: 1, Encoding.ALAW: 1}


def parse_encoding(name: object) -> Encoding:
    """Return the :class:`Encoding` called ``name``; ``BadValue`` for anything else."""
    if isinstance(name, str):
        try:
            return Encoding(name)
        except ValueError:
            pass
    names = ", ".join(e.value for e in Encoding)
    raise ProtocolError(ErrorCode.BadValue, f"unknown encoding {name!r}; expected one of {names}")


# --- G.711 µ-law (Table 2a): 8 segments of 16 steps, step 2**(seg+1) on the 14-bit scale ---

_ULAW_BIAS = 33  # 14-bit scale: the µ-law segments start at 33*(2**seg) - 33.
_ULAW_CLIP = 8158  # largest 14-bit magnitude the last segment can hold (8159 - 1 before bias).


def _ulaw_decode_table() -> np.ndarray:
    codes = np.arange(256, dtype=np.int32)
    inv = codes ^ 0xFF  # G.711 transmits µ-law codes with all bits inverted
    seg = (inv >> 4) & 0x07
    step = inv & 0x0F
    magnitude = ((2 * step + _ULAW_BIAS) << seg) - _ULAW_BIAS  # 14-bit decoder output
    sign = np.where(inv & 0x80, -1, 1)
    return (sign * magnitude * 4).astype(np.int16)


# --- G.711 A-law (Table 1a): segment 0 and 1 share step 2, then step doubles per segment ---


def _alaw_decode_table() -> np.ndarray:
    codes = np.arange(256, dtype=np.int32)
    val = codes ^ 0x55  # even bits inverted on the line
    seg = (val >> 4) & 0x07
    step = val & 0x0F
    magnitude = np.where(seg == 0, 2 * step + 1, (2 * step + 33) << np.maximum(seg - 1, 0))
    sign = np.where(val & 0x80, 1, -1)  # A-law: sign bit 1 means positive
    return (sign * magnitude * 8).astype(np.int16)


#: Decoder output of every µ-law code, 16-bit left-aligned (G.191 scaling).
ULAW_DECODE: np.ndarray = _ulaw_decode_table()
#: Decoder output of every A-law code, 16-bit left-aligned (G.191 scaling).
ALAW_DECODE: np.ndarray = _alaw_decode_table()


def _segment(values: np.ndarray, first_top: int) -> np.ndarray:
    """Segment number 0..8 of non-negative ``values``: bit length beyond the first segment."""
    # values < first_top -> 0; each doubling adds one.  8 means "past the last segment".
    seg = np.zeros(values.shape, dtype=np.int32)
    top = first_top
    for _ in range(8):
        seg += values >= top
        top *= 2
    return seg


def ulaw_encode(pcm16: np.ndarray) -> np.ndarray:
    """Encode int16 samples to G.711 µ-law codes (uint8)."""
    x = np.asarray(pcm16, dtype=np.int32) >> 2  # 14-bit
    negative = x < 0
    magnitude = np.where(negative, ~x, x)
    magnitude = np.minimum(magnitude, _ULAW_CLIP) + _ULAW_BIAS
    seg = _segment(magnitude, 64)  # 33..63 -> segment 0 (steps of 2), 64..127 -> 1, ...
    step = (magnitude >> (seg + 1)) & 0x0F
    code = (seg << 4) | step | np.where(negative, 0x80, 0)
    return (code ^ 0xFF).astype(np.uint8)


def alaw_encode(pcm16: np.ndarray) -> np.ndarray:
    """Encode int16 samples to G.711 A-law codes (uint8)."""
    x = np.asarray(pcm16, dtype=np.int32) >> 3  # 13-bit
    negative = x < 0
    magnitude = np.where(negative, ~x, x)  # 0..4095
    seg = _segment(magnitude, 32)  # 0..31 -> segment 0, 32..63 -> 1, 64..127 -> 2, ...
    seg = np.minimum(seg, 7)
    shift = np.maximum(seg, 1)
    step = (magnitude >> shift) & 0x0F
    code = (seg << 4) | step | np.where(negative, 0, 0x80)
    return (code ^ 0x55).astype(np.uint8)


def ulaw_decode(codes: np.ndarray) -> np.ndarray:
    """Decode µ-law codes (uint8) to int16 (16-bit left-aligned)."""
    return ULAW_DECODE[np.asarray(codes, dtype=np.uint8)]


def alaw_decode(codes: np.ndarray) -> np.ndarray:
    """Decode A-law codes (uint8) to int16 (16-bit left-aligned)."""
    return ALAW_DECODE[np.asarray(codes, dtype=np.uint8)]


# --- float32 <-> int16 -----------------------------------------------------------------------


def float_to_int16(samples: np.ndarray) -> np.ndarray:
    """Full-scale float (1.0 = 32768) to int16, rounded to nearest and clipped
    (:func:`pcm.convert.to_int16`)."""
    return to_int16(samples)


def int16_to_float(pcm16: np.ndarray) -> np.ndarray:
    """int16 to float32, exactly (x / 32768)."""
    return np.asarray(pcm16, dtype=np.float32) * np.float32(1.0 / 32768.0)


# --- bytes <-> float32 frames ----------------------------------------------------------------


def decode(data: bytes, encoding: Encoding, channels: int) -> np.ndarray:
    """Decode wire bytes into a float32 array of shape ``(frames, channels)``.

    Raises ``ProtocolError``: ``BadLength`` when the byte count is not a whole number of frames,
    ``BadValue`` for NaN or infinite float32 samples.
    """
    if channels < 1:
        raise ProtocolError(ErrorCode.BadValue, f"channels must be >= 1, got {channels}")
    frame_bytes = encoding.sample_bytes * channels
    if len(data) % frame_bytes:
        raise ProtocolError(
            ErrorCode.BadLength,
            f"{len(data)} bytes of {encoding.value} is not a whole number of "
            f"{channels}-channel frames ({frame_bytes} bytes each)",
        )
    if encoding is Encoding.LIN16:
        samples = int16_to_float(np.frombuffer(data, dtype="<i2"))
    elif encoding is Encoding.FLOAT32:
        samples = np.frombuffer(data, dtype="<f4").astype(np.float32)
        if not np.all(np.isfinite(samples)):
            bad = int(np.count_nonzero(~np.isfinite(samples)))
            raise ProtocolError(
                ErrorCode.BadValue, f"float32 data holds {bad} NaN or infinite samples"
            )
    elif encoding is Encoding.ULAW:
        samples = int16_to_float(ulaw_decode(np.frombuffer(data, dtype=np.uint8)))
    else:
        samples = int16_to_float(alaw_decode(np.frombuffer(data, dtype=np.uint8)))
    return samples.reshape(-1, channels)


def encode(samples: np.ndarray, encoding: Encoding) -> bytes:
    """Encode float32 frames (any shape; channels interleaved in C order) to wire bytes."""
    flat = np.asarray(samples, dtype=np.float32).reshape(-1)
    if encoding is Encoding.FLOAT32:
        return flat.astype("<f4").tobytes()
    pcm = float_to_int16(flat)
    if encoding is Encoding.LIN16:
        return pcm.astype("<i2").tobytes()
    if encoding is Encoding.ULAW:
        return ulaw_encode(pcm).tobytes()
    return alaw_encode(pcm).tobytes()
