#!/usr/bin/env python3
"""Contact sheet of visemes on several portraits, each fitted by ``decface fit``'s code.

One row per portrait: the fitted mesh over the photo (wireframe on texture), then the
face at rest and speaking a few Table 3 shapes, cropped to the eyes and mouth.

    python3 scripts/portrait_sheet.py                     # the portraits of docs/img/README.md
    python3 scripts/portrait_sheet.py me.jpg you.png -o sheet.png

Needs the detector: ``pip install 'decface[faces]'``.  Without ``-o`` it writes
``docs/img/portraits.png``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from facesynth.face import FaceModel  # noqa: E402
from facesynth.portrait import fit_photo, write_face  # noqa: E402
from facesynth.render import Renderer  # noqa: E402
from facesynth.visemes import TABLE  # noqa: E402

CROP = (176, 96, 336, 320)  # eyes to chin, reference-frame pixels (fitted faces sit there too)
SCALE = 2
SHAPES = ("SI", "M", "F", "AA", "IY", "UW", "TH", "OW")
#: the portraits cropped into the repository (docs/img/README.md says where each came from)
PORTRAITS = ROOT / "docs" / "img" / "portraits"


def default_portraits() -> list[tuple[str, Path]]:
    """The public-domain portraits of docs/img/README.md: two that installed packages carry,
    the others cropped into docs/img/portraits/."""
    from matplotlib import cbook

    return [
        ("Eileen Collins (NASA)", ROOT / "facesynth" / "data" / "face.png"),
        (
            "Grace Hopper (US Navy)",
            Path(cbook.get_sample_data("grace_hopper.jpg", asfileobj=False)),
        ),
        ("Charles Barkla", PORTRAITS / "barkla.jpg"),
        ("Dmitri Mendeleev", PORTRAITS / "mendeleev.jpg"),
        ("Henry Moseley", PORTRAITS / "moseley.jpg"),
    ]


def label(img: Image.Image, text: str) -> Image.Image:
    d = ImageDraw.Draw(img)
    d.rectangle((0, 0, 7 * len(text) + 6, 13), fill=(0, 0, 0))
    d.text((3, 1), text, fill=(255, 255, 0))
    return img


def crop(frame: np.ndarray) -> Image.Image:
    x0, y0, x1, y1 = (v * SCALE for v in CROP)
    return Image.fromarray(frame[y0:y1, x0:x1]).resize(
        (CROP[2] - CROP[0], CROP[3] - CROP[1]), Image.Resampling.LANCZOS
    )


def row(name: str, photo: Path, work: Path) -> list[Image.Image]:
    portrait = fit_photo(photo, log=print)
    face = FaceModel.load(write_face(portrait, work / f"{len(list(work.iterdir()))}.json")[-1])
    size = (face.frame_size[0] * SCALE, face.frame_size[1] * SCALE)
    tex = Renderer(face, size=size, mode="texture")
    wire = Renderer(face, size=size, mode="wireframe")
    rest = face.rest_nodes
    over = np.maximum(tex.render(rest), wire.render(rest))
    tiles = [label(crop(over), name)]
    tiles += [label(crop(tex.render(face.pose(TABLE.shape(s)))), s) for s in SHAPES]
    return tiles


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "photos",
        nargs="*",
        type=Path,
        help="portraits (default: the documented public-domain ones)",
    )
    ap.add_argument("-o", "--output", type=Path, default=ROOT / "docs" / "img" / "portraits.png")
    args = ap.parse_args(argv)
    portraits = [(p.stem, p) for p in args.photos] or default_portraits()
    with tempfile.TemporaryDirectory() as tmp:
        rows = [row(name, photo, Path(tmp)) for name, photo in portraits]
    w, h = rows[0][0].size
    sheet = Image.new("RGB", (w * len(rows[0]), h * len(rows)), (40, 40, 40))
    for r, tiles in enumerate(rows):
        for c, tile in enumerate(tiles):
            sheet.paste(tile, (c * w, r * h))
    sheet.save(args.output, optimize=True)
    print(f"wrote {args.output} ({len(rows)} portraits x {len(SHAPES)} shapes)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
