"""The mouth parts of a fitted face are as colourful as its photo (facesynth.portrait_colour)."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from facesynth import fit as F
from facesynth import portrait as P
from facesynth import portrait_colour as C
from facesynth.mesh import default_mesh_path

DATA = default_mesh_path().parent
SHIPPED = DATA / "face.png"


def shipped_parts() -> np.ndarray:
    return np.asarray(Image.open(DATA / "mouthparts.png").convert("RGB"))


def luma(a: np.ndarray) -> np.ndarray:
    return a[..., :3].astype(np.float64) @ np.array(C.LUMA)


# -- the pure core ----------------------------------------------------------------------------
def test_scaling_keeps_luma_and_alpha_and_scales_chroma() -> None:
    rng = np.random.default_rng(7)
    rgba = rng.integers(0, 256, (40, 50, 4), dtype=np.uint8)
    for f in (0.0, 0.3, 0.5, 1.0):
        out = C.scale_chroma(rgba, f)
        assert out.dtype == np.uint8 and out.shape == rgba.shape
        np.testing.assert_array_equal(out[..., 3], rgba[..., 3])  # alpha exactly
        assert np.abs(luma(out) - luma(rgba)).max() <= 0.5 + 1e-9  # luma up to rounding
        # chroma scaled by f (up to the rounding of each channel: under 1 level)
        assert np.abs(C.chroma(out) - f * C.chroma(rgba)).max() < 1.0, f
    np.testing.assert_array_equal(C.scale_chroma(rgba, 1.0), rgba)
    grey = C.scale_chroma(rgba, 0.0)
    assert (grey[..., 0] == grey[..., 1]).all() and (grey[..., 1] == grey[..., 2]).all()
    rgb = rgba[..., :3].copy()
    np.testing.assert_array_equal(C.scale_chroma(rgb, 0.5), C.scale_chroma(rgba, 0.5)[..., :3])
    for bad in (-0.1, 1.5):
        with pytest.raises(ValueError, match="outside"):
            C.scale_chroma(rgb, bad)
    with pytest.raises(ValueError, match="8-bit"):
        C.scale_chroma(rgb.astype(np.float32), 0.5)


def test_the_painted_parts_go_grey_keeping_their_brightness() -> None:
    parts = shipped_parts()
    assert C.chroma(parts).max() > 40  # the red interior is saturated as painted
    grey = C.scale_chroma(parts, 0.0)
    assert (grey.max(axis=2) - grey.min(axis=2)).max() == 0
    assert np.abs(luma(grey) - luma(parts)).max() <= 0.5 + 1e-9


def test_the_factor_is_the_ratio_clamped_and_rounded() -> None:
    assert C.parts_factor(0.0, 26.0) == 0.0
    assert C.parts_factor(13.0, 26.0) == pytest.approx(0.5)
    assert C.parts_factor(26.0 * 0.999, 26.0) == 1.0  # within the step of 1: as painted
    assert C.parts_factor(52.0, 26.0) == 1.0  # never more colourful than painted
    assert C.parts_factor(5.0, 0.0) == 1.0  # no reference chroma: nothing to compare


def test_the_skin_region_is_inside_the_jaw_and_brows_less_eyes_and_lips() -> None:
    ref = P.reference_landmarks()
    mask = C.skin_mask(ref, (320, 512))
    nose, chin = ref[F.NOSE_TIP], ref[8]
    assert mask[int(nose[1]) - 8, int(nose[0])]  # the nose's bridge is skin
    assert not mask[5, 5] and not mask[int(chin[1]) + 5, int(chin[0])]  # outside the jaw
    lips = ref[list(F.MARKUP["outer_lips"])].mean(axis=0)
    eye = ref[list(F.MARKUP["left_eye"])].mean(axis=0)
    assert not mask[int(lips[1]), int(lips[0])] and not mask[int(eye[1]), int(eye[0])]
    # the same region at twice the size: the same share of the frame
    double = C.skin_mask(ref, (640, 1024), 2.0)
    assert abs(double.sum() / 4 - mask.sum()) < 0.01 * mask.sum()
    assert 5000 < mask.sum() < 40000


def test_skin_chroma_measures_only_the_skin() -> None:
    ref = P.reference_landmarks()
    tex = np.asarray(Image.open(SHIPPED).convert("RGB")).copy()
    before = C.skin_chroma(tex, ref, 512)
    assert before > 10  # a colour portrait
    outside = ~C.skin_mask(ref, tex.shape[:2])
    tex[outside] = (255, 0, 0)  # a red background and hair change nothing
    assert C.skin_chroma(tex, ref, 512) == pytest.approx(before)
    assert C.skin_chroma(np.asarray(Image.open(SHIPPED).convert("L").convert("RGB")), ref, 512) < 1
