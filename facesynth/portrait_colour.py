"""The painted mouth parts in a portrait's colours: as colourful as its skin (pure core).

A fitted face takes its skin from the photo but its teeth, tongue and mouth interior from the
painted ``mouthparts.png`` (:mod:`facesynth.fit`, step 3: a closed-mouth photo still opens).
Those are painted for the shipped colour portrait — a red interior, a pink tongue — so in a
black-and-white photo the open mouth is a saturated red hole in a grey face and looks pasted
on.  Here the parts are made as colourful, relative to the shipped texture, as the photo is:

* **measure**: the mean chroma of the skin — inside the jaw line and the brows of the 68
  landmarks, less the eyes and the lips (:data:`SKIN_OUTLINE`, :data:`SKIN_HOLES`) — on the
  fitted texture and on the shipped one (its reference landmarks);
* **scale**: the parts' chroma by the ratio, clamped to [0, 1] (:func:`parts_factor`): a
  monochrome photo gets neutral grey parts, a photo as colourful as the shipped one or more
  gets them as painted (they are never made more saturated than painted);
* each pixel keeps its luma, and an alpha channel is kept as it is (:func:`scale_chroma`).

Chroma is measured in the space the scaling acts in: Y'CbCr of the 8-bit values with the BT.601
luma weights (:data:`LUMA`, those Pillow's ``convert("L")`` uses), chroma = |(Cb, Cr)|.  Moving
a pixel toward its own luma, ``Y + f (RGB - Y)``, keeps Y exactly and multiplies Cb and Cr by f,
so the parts' chroma is f times the painted one (up to rounding), the result stays in gamut
for 0 <= f <= 1, and f = 0 gives R = G = B.  (CIELAB chroma would need a gamut clip that moves
the luminance, for no visible gain on a factor that is mostly 0 or 1.)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np

from facesynth.fit import MARKUP

#: BT.601 luma weights of R, G, B (Pillow's RGB -> L)
LUMA: Final[tuple[float, float, float]] = (0.299, 0.587, 0.114)
#: Cb = (B - Y) / (2 (1 - w_B)), Cr = (R - Y) / (2 (1 - w_R)): both span -0.5 .. 0.5 of the range
CB_SCALE: Final[float] = 1.0 / (2.0 * (1.0 - LUMA[2]))
CR_SCALE: Final[float] = 1.0 / (2.0 * (1.0 - LUMA[0]))
#: the factor is rounded to this step: a 1 % change of chroma is invisible, and the shipped
#: portrait fitted back (its resampled skin measures 0.999 of itself) keeps its parts as painted
FACTOR_STEP: Final[float] = 0.01
#: the skin region's outline in landmark indices: the jaw line, then the brows back across
SKIN_OUTLINE: Final[tuple[int, ...]] = (
    *MARKUP["jaw"],
    *reversed(MARKUP["right_brow"]),
    *reversed(MARKUP["left_brow"]),
)
#: not skin: eyes (whites, irises) and lips are left out of the measure
SKIN_HOLES: Final[tuple[tuple[int, ...], ...]] = (
    MARKUP["left_eye"],
    MARKUP["right_eye"],
    MARKUP["outer_lips"],
)


@dataclass(frozen=True)
class PartsColour:
    """How a portrait's mouth parts are coloured: ``factor`` scales their chroma; ``skin`` and
    ``reference`` are the mean skin chroma of the photo's texture and of the shipped one."""

    factor: float
    skin: float
    reference: float

    @property
    def desaturated(self) -> bool:
        return self.factor < 1.0

    def describe(self) -> str:
        """The provenance line's addition."""
        how = (
            f"chroma scaled by {self.factor:.2f} (desaturated)"
            if self.desaturated
            else "colours as painted"
        )
        return (
            f"{how}: the photo's mean skin chroma {self.skin:.2f} against the shipped "
            f"texture's {self.reference:.2f} (Y'CbCr, 8-bit levels)"
        )


def chroma(rgb: np.ndarray) -> np.ndarray:
    """Each pixel's chroma |(Cb, Cr)| (8-bit levels) of an (..., 3 or 4) array; alpha ignored."""
    a = np.asarray(rgb, dtype=np.float64)[..., :3]
    y = a @ np.array(LUMA)
    return np.hypot(CB_SCALE * (a[..., 2] - y), CR_SCALE * (a[..., 0] - y))


def _inside(polygon: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Even-odd rule: which of the points (x, y) lie inside the closed polygon."""
    inside = np.zeros(np.broadcast(x, y).shape, dtype=bool)
    x0, y0 = polygon[-1]
    for x1, y1 in polygon:
        if y0 != y1:
            crosses = (y0 > y) != (y1 > y)
            at = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
            inside ^= crosses & (x < at)
        x0, y0 = x1, y1
    return inside


def skin_mask(landmarks: np.ndarray, shape: tuple[int, int], scale: float = 1.0) -> np.ndarray:
    """The skin pixels of an image ``shape`` = (height, width) whose pixel (X, Y) covers frame
    pixels [X / scale, (X + 1) / scale): inside :data:`SKIN_OUTLINE`, outside
    :data:`SKIN_HOLES`; ``landmarks`` are the 68 points in frame pixels."""
    pts = np.asarray(landmarks, dtype=np.float64)
    h, w = shape
    x = ((np.arange(w) + 0.5) / scale)[None, :]
    y = ((np.arange(h) + 0.5) / scale)[:, None]
    mask = _inside(pts[list(SKIN_OUTLINE)], x, y)
    for hole in SKIN_HOLES:
        mask &= ~_inside(pts[list(hole)], x, y)
    return mask


def skin_chroma(texture: np.ndarray, landmarks: np.ndarray, frame_width: float) -> float:
    """The mean chroma of the skin of ``texture`` (H, W, 3), a frame ``frame_width`` pixels wide
    drawn at W / frame_width pixels per frame pixel; 0 when no pixel is skin."""
    t = np.asarray(texture)
    mask = skin_mask(landmarks, (t.shape[0], t.shape[1]), t.shape[1] / frame_width)
    c = chroma(t)[mask]
    return float(c.mean()) if c.size else 0.0


def parts_factor(skin: float, reference: float) -> float:
    """The mouth parts' chroma factor: ``skin / reference`` clamped to [0, 1] and rounded to
    :data:`FACTOR_STEP`; 1 (as painted) when the reference has no chroma to compare with."""
    if reference <= 0.0:
        return 1.0
    ratio = min(1.0, max(0.0, skin / reference))
    return float(round(ratio / FACTOR_STEP) * FACTOR_STEP)


def parts_colour(
    texture: np.ndarray,
    landmarks: np.ndarray,
    reference_texture: np.ndarray,
    reference_landmarks: np.ndarray,
    frame_width: float,
) -> PartsColour:
    """The mouth parts' colouring for a fitted texture, against the shipped texture."""
    skin = skin_chroma(texture, landmarks, frame_width)
    ref = skin_chroma(reference_texture, reference_landmarks, frame_width)
    return PartsColour(factor=parts_factor(skin, ref), skin=skin, reference=ref)


def scale_chroma(image: np.ndarray, factor: float) -> np.ndarray:
    """An 8-bit (H, W, 3 or 4) image with each pixel's chroma scaled by ``factor`` in [0, 1] and
    its luma kept (``Y + factor (RGB - Y)``, rounded); a fourth (alpha) channel is copied as is."""
    if not 0.0 <= factor <= 1.0:
        raise ValueError(f"chroma factor {factor} is outside [0, 1]")
    a = np.asarray(image)
    if a.dtype != np.uint8 or a.ndim != 3 or a.shape[2] not in (3, 4):
        raise ValueError(f"expected an 8-bit RGB or RGBA image, got {a.dtype} {a.shape}")
    rgb = a[..., :3].astype(np.float64)
    y = (rgb @ np.array(LUMA))[..., None]
    out = a.copy()
    out[..., :3] = np.clip(np.rint(y + factor * (rgb - y)), 0, 255).astype(np.uint8)
    return out
