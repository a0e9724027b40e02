"""The mouth parts of a fitted face are as colourful as its photo (facesynth.portrait_colour).

Most of these need no detector: the shipped texture fitted back by its own reference landmarks
is a portrait like any other (its grey copy a black-and-white one).  The Hopper ones go through
the detector, as ``decface fit`` does.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from facesynth import fit as F
from facesynth import portrait as P
from facesynth import portrait_colour as C
from facesynth.mesh import default_mesh_path

DATA = default_mesh_path().parent
SHIPPED = DATA / P.REFERENCE_TEXTURE


def shipped_parts() -> np.ndarray:
    return np.asarray(Image.open(DATA / P.MOUTH_PARTS).convert("RGB"))


def luma(a: np.ndarray) -> np.ndarray:
    return a[..., :3].astype(np.float64) @ np.array(C.LUMA)


def shipped_portrait(texture: Image.Image) -> P.Portrait:
    """The shipped face fitted back onto itself, with ``texture`` as its photo."""
    ref = P.reference_landmarks()
    return P.Portrait(
        texture=texture, fit=F.fit_mesh(ref, P.reference_document(), ref), source=Path("x.png")
    )


def written_parts(portrait: P.Portrait, out: Path) -> tuple[np.ndarray, str]:
    """The mouth parts write_face wrote, and their provenance line."""
    written = P.write_face(portrait, out)
    doc = json.loads(written[-1].read_text())
    return np.asarray(Image.open(written[1])), doc["texture_provenance"][written[1].name]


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


# -- writing a face ---------------------------------------------------------------------------
def test_a_grey_copy_of_the_shipped_portrait_gets_grey_parts(tmp_path) -> None:
    grey = Image.open(SHIPPED).convert("L").convert("RGB")
    parts, said = written_parts(shipped_portrait(grey), tmp_path / "grey.json")
    assert parts.shape == shipped_parts().shape  # RGB in, RGB out
    assert int((parts.max(axis=2).astype(int) - parts.min(axis=2)).max()) <= 1
    assert np.abs(luma(parts) - luma(shipped_parts())).max() <= 1.0
    assert "desaturated" in said and "scaled by 0.00" in said, said


def test_the_shipped_portrait_keeps_its_parts_as_painted(tmp_path) -> None:
    colour = Image.open(SHIPPED).convert("RGB")
    parts, said = written_parts(shipped_portrait(colour), tmp_path / "colour.json")
    np.testing.assert_array_equal(parts, shipped_parts())
    assert "as painted" in said and "desaturated" not in said, said


def test_a_half_coloured_photo_gets_half_coloured_parts(tmp_path) -> None:
    full = np.asarray(Image.open(SHIPPED).convert("RGB"))
    half = Image.fromarray(C.scale_chroma(full, 0.5))
    portrait = shipped_portrait(half)
    assert P.parts_colour(portrait).factor == pytest.approx(0.5, abs=0.011)
    parts, said = written_parts(portrait, tmp_path / "half.json")
    ratio = C.chroma(parts).mean() / C.chroma(shipped_parts()).mean()
    assert ratio == pytest.approx(0.5, abs=0.03) and "scaled by 0.5" in said, (ratio, said)


def test_the_parts_alpha_channel_is_kept(tmp_path, monkeypatch) -> None:
    rgb = shipped_parts()
    alpha = (np.arange(rgb.shape[0] * rgb.shape[1]) % 256).reshape(rgb.shape[:2])
    rgba = np.dstack([rgb, alpha]).astype(np.uint8)  # every alpha level
    src = tmp_path / "parts-rgba.png"
    Image.fromarray(rgba, "RGBA").save(src)
    monkeypatch.setattr(P, "MOUTH_PARTS", str(src))  # an absolute name: the data folder's own
    grey = Image.open(SHIPPED).convert("L").convert("RGB")
    parts, _ = written_parts(shipped_portrait(grey), tmp_path / "grey.json")
    assert parts.shape == rgba.shape
    np.testing.assert_array_equal(parts[..., 3], rgba[..., 3])
    assert (parts[..., 0] == parts[..., 1]).all() and (parts[..., 1] == parts[..., 2]).all()


@pytest.mark.parametrize("fails", ["oserror", "unexpected"])
def test_write_face_stays_all_or_nothing(tmp_path, monkeypatch, fails) -> None:
    grey = shipped_portrait(Image.open(SHIPPED).convert("L").convert("RGB"))
    out = tmp_path / "face" / "me.json"
    out.parent.mkdir()
    if fails == "oserror":

        def broken(dst: Path, colour: C.PartsColour) -> None:
            dst.write_bytes(b"half a png")
            raise OSError("disk full")

        monkeypatch.setattr(P, "write_parts", broken)
        with pytest.raises(P.PortraitError, match="disk full"):
            P.write_face(grey, out)
    else:

        def odd(image: np.ndarray, factor: float) -> np.ndarray:
            raise ValueError("a bug")

        monkeypatch.setattr(C, "scale_chroma", odd)
        with pytest.raises(ValueError, match="a bug"):
            P.write_face(grey, out)
    assert list(out.parent.iterdir()) == []  # no face, no texture, no temporary left


# -- through the detector ---------------------------------------------------------------------
@pytest.fixture(scope="module")
def hopper() -> Path:
    pytest.importorskip("dlib", reason="the portrait detector: pip install 'decface[faces]'")
    from matplotlib import cbook

    return Path(cbook.get_sample_data("grace_hopper.jpg", asfileobj=False))


def test_a_colour_photo_keeps_the_painted_colours(hopper, tmp_path) -> None:
    portrait = P.fit_photo(hopper)
    colour = P.parts_colour(portrait)
    assert colour.skin > 0.5 * colour.reference  # a colour portrait
    parts, _ = written_parts(portrait, tmp_path / "hopper.json")
    ratio = C.chroma(parts).mean() / C.chroma(shipped_parts()).mean()
    assert ratio == pytest.approx(1.0, abs=0.03), (colour, ratio)


def test_a_grey_converted_photo_gets_grey_parts(hopper, tmp_path) -> None:
    grey = tmp_path / "hopper-grey.png"
    Image.open(hopper).convert("L").save(grey)
    portrait = P.fit_photo(grey)
    assert P.parts_colour(portrait).factor == 0.0
    parts, said = written_parts(portrait, tmp_path / "grey.json")
    assert int((parts.max(axis=2).astype(int) - parts.min(axis=2)).max()) <= 1
    assert "desaturated" in said
