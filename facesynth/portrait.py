"""Your own portrait as the face: read a photo, find its landmarks, fit the mesh, save the face.

``decface fit PHOTO -o face.json`` and ``--face PHOTO`` on ``decface render``, ``face`` and
``up``.  The geometry is the pure core :mod:`facesynth.fit`; this module does the rest:

* **reading** any photo Pillow opens: EXIF orientation applied (``ImageOps.exif_transpose``),
  CMYK, palette, alpha and 16-bit images turned into 8-bit RGB, a decompression bomb refused
  with a message;
* **finding** the face: dlib's HOG frontal-face detector and its 68-point shape predictor
  (Kazemi & Sullivan 2014, trained on iBUG 300-W) from the ``faces`` extra
  (``pip install 'decface[faces]'``: ``dlib-bin`` and ``face_recognition_models``, which ships the
  predictor's model inside the package — nothing is downloaded at run time).  Several faces:
  the largest is used and the others are listed (``face_index`` picks another);
* **writing** the fitted face: the mesh file (the format of :mod:`facesynth.mesh`, so it can be
  inspected and corrected by hand) beside its texture and the painted mouth parts, all or
  nothing; the parts made as colourful as the photo's skin (:mod:`facesynth.portrait_colour`:
  a black-and-white photo gets grey teeth, tongue and mouth interior).

The reference landmarks (``facesynth/data/face_landmarks.json``) are this same detector's 68
points on the shipped texture; ``python3 -m facesynth.portrait --reference`` rewrites them.
"""

from __future__ import annotations

import atexit
import importlib.util
import json
import os
import shutil
import sys
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

import numpy as np
from PIL import Image, ImageOps

from facesynth import fit as fitcore
from facesynth import portrait_colour
from facesynth.datafile import read_json
from facesynth.mesh import MeshError, default_mesh_path, load_mesh
from facesynth.muscles import MuscleError

REFERENCE_LANDMARKS: Final[str] = "face_landmarks.json"
#: the shipped skin texture (the colour reference) and painted mouth parts, in the data folder
REFERENCE_TEXTURE: Final[str] = "face.png"
MOUTH_PARTS: Final[str] = "mouthparts.png"
LANDMARKS_FORMAT: Final[str] = "decface-landmarks/1"
#: the face is looked for on a copy at most this many pixels on its longer side (the HOG
#: detector's time grows with the area); the landmarks are then found on the full image
DETECT_MAX_SIDE: Final[int] = 1280
#: smaller copies are enlarged once for the detector (it finds faces from about 80 px wide);
#: when the enlarged copy shows no face, the copy itself is searched too
DETECT_UPSAMPLE_BELOW: Final[int] = 640
#: Pillow's decompression-bomb limit, raised from its default for big camera files
MAX_PIXELS: Final[int] = 200_000_000
#: the texture is made at twice the frame's size when the photo has the pixels for it
HIRES_SCALE: Final[float] = 0.5
INSTALL_HINT: Final[str] = "pip install 'decface[faces]'"


class PortraitError(ValueError):
    """A photo cannot become a face; ``kind``: ``"input"`` (unreadable), ``"no-face"``,
    ``"index"`` (no such --face-index), ``"unavailable"`` (the detector is not installed), or
    one of :class:`facesynth.fit.FitError`'s kinds."""

    def __init__(self, message: str, kind: str) -> None:
        super().__init__(message)
        self.kind = kind


@dataclass
class Portrait:
    """A photo fitted: the texture in the reference frame, the fit, and what was found."""

    texture: Image.Image
    fit: fitcore.Fit
    source: Path
    #: faces found, (x, y, w, h), largest first
    faces: list[tuple[int, int, int, int]] = field(default_factory=list)
    index: int = 0
    photo_landmarks: np.ndarray | None = None


# -- reading ---------------------------------------------------------------------------------
def read_photo(path: str | Path) -> Image.Image:
    """An 8-bit RGB image of the photo, upright (EXIF orientation applied); PortraitError
    ("input") if it cannot be read."""
    p = Path(path)
    old = Image.MAX_IMAGE_PIXELS
    Image.MAX_IMAGE_PIXELS = MAX_PIXELS
    try:
        with Image.open(p) as im:
            im.load()
            img = ImageOps.exif_transpose(im)  # a new image (a copy when nothing turns)
            return to_rgb(img)
    except Image.DecompressionBombError as exc:
        raise PortraitError(f"{p}: image too large ({exc})", "input") from None
    except FileNotFoundError:
        raise PortraitError(f"{p}: no such file", "input") from None
    except (OSError, SyntaxError, ValueError) as exc:
        raise PortraitError(f"{p}: cannot read the image ({exc})", "input") from None
    finally:
        Image.MAX_IMAGE_PIXELS = old


def to_rgb(img: Image.Image) -> Image.Image:
    """8-bit RGB from any mode: 16/32-bit greys scaled (not clipped), alpha composited on
    white, CMYK and palettes converted."""
    if img.mode in ("I;16", "I;16B", "I;16L", "I;16N", "I", "F"):
        a = np.asarray(img, dtype=np.float64)
        hi = 65535.0 if img.mode.startswith("I;16") or a.max(initial=0) > 255 else 255.0
        grey = np.clip(np.round(a / hi * 255.0), 0, 255).astype(np.uint8)
        return Image.fromarray(grey).convert("RGB")
    if img.mode in ("RGBA", "LA", "PA") or (img.mode == "P" and "transparency" in img.info):
        rgba = img.convert("RGBA")
        white = Image.new("RGBA", rgba.size, (255, 255, 255, 255))
        return Image.alpha_composite(white, rgba).convert("RGB")
    return img.convert("RGB")


# -- finding ---------------------------------------------------------------------------------
def predictor_path() -> Path:
    """The 68-point model file inside the face_recognition_models package (found without
    importing it: its ``__init__`` needs setuptools' pkg_resources)."""
    spec = importlib.util.find_spec("face_recognition_models")
    if spec is None or not spec.submodule_search_locations:
        raise PortraitError(
            f"the face-landmark model is not installed ({INSTALL_HINT})", "unavailable"
        )
    path = (
        Path(list(spec.submodule_search_locations)[0])
        / "models"
        / "shape_predictor_68_face_landmarks.dat"
    )
    if not path.is_file():
        raise PortraitError(f"{path} is missing: reinstall with {INSTALL_HINT}", "unavailable")
    return path


class Detector:
    """dlib's frontal-face detector and 68-point shape predictor, loaded once."""

    _shared: Detector | None = None

    def __init__(self) -> None:
        try:
            import dlib  # an optional dependency (the portrait extra)
        except ImportError:
            raise PortraitError(
                f"the face-landmark detector (dlib) is not installed ({INSTALL_HINT})",
                "unavailable",
            ) from None
        self._dlib = dlib
        self.detector = dlib.get_frontal_face_detector()
        self.predictor = dlib.shape_predictor(str(predictor_path()))

    @classmethod
    def shared(cls) -> Detector:
        if cls._shared is None:
            cls._shared = Detector()
        return cls._shared

    def faces(self, img: Image.Image) -> list[tuple[int, int, int, int]]:
        """Faces found, (x, y, w, h) in image pixels, largest first."""
        side = max(img.size)
        k = min(1.0, DETECT_MAX_SIDE / side)
        size = (max(1, round(img.width * k)), max(1, round(img.height * k)))
        small = img if k == 1.0 else img.resize(size, Image.Resampling.BILINEAR)
        grey = np.ascontiguousarray(np.asarray(small.convert("L")))
        upsample = 1 if max(small.size) < DETECT_UPSAMPLE_BELOW else 0
        rects = self.detector(grey, upsample)
        if not rects and upsample:
            # the enlarged copy's pyramid steps past some faces that the photo's own size
            # shows (a bearded portrait, 409x512, was found only without the enlargement)
            rects = self.detector(grey, 0)
        out = [
            (round(r.left() / k), round(r.top() / k), round(r.width() / k), round(r.height() / k))
            for r in rects
        ]
        return sorted(out, key=lambda b: (-b[2] * b[3], b[0], b[1]))

    def landmarks(self, img: Image.Image, box: tuple[int, int, int, int]) -> np.ndarray:
        """The 68 points (image pixels) of the face in ``box``."""
        grey = np.ascontiguousarray(np.asarray(img.convert("L")))
        x, y, w, h = box
        shape = self.predictor(grey, self._dlib.rectangle(x, y, x + w, y + h))
        return np.array([(p.x, p.y) for p in shape.parts()], dtype=np.float64)


def reference_landmarks() -> np.ndarray:
    """The detector's 68 points on the shipped texture (frame pixels)."""
    path = default_mesh_path().parent / REFERENCE_LANDMARKS
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise PortraitError(f"cannot read {path}: {exc}", "input") from exc
    if not isinstance(doc, dict) or doc.get("format") != LANDMARKS_FORMAT:
        raise PortraitError(f"{path}: format must be {LANDMARKS_FORMAT!r}", "input")
    return fitcore.check_landmarks(doc.get("points"), str(path))


def reference_document() -> dict[str, Any]:
    """The shipped mesh file as parsed JSON."""
    return json.loads(default_mesh_path().read_text(encoding="utf-8"))


def fit_photo(
    path: str | Path,
    face_index: int | None = None,
    log: Callable[[str], None] | None = None,
    detector: Detector | None = None,
) -> Portrait:
    """Fit the mesh to the face in the photo at ``path``; PortraitError on any problem.
    ``log`` gets a line when several faces were found (which one is used)."""
    src = Path(path)
    img = read_photo(src)
    det = detector or Detector.shared()
    faces = det.faces(img)
    if not faces:
        raise PortraitError(
            f"{src}: no frontal face found (a profile or a strongly turned "
            f"head is not found either; the face should look at the camera and "
            f"be at least about 80 px wide)",
            "no-face",
        )
    if face_index is not None and not 0 <= face_index < len(faces):
        raise PortraitError(
            f"{src}: --face-index {face_index}: {len(faces)} face"
            f"{'s' if len(faces) > 1 else ''} found (0 = the largest)",
            "index",
        )
    index = face_index or 0
    if len(faces) > 1 and log is not None:
        listed = ", ".join(f"{k}: {w}x{h} at ({x}, {y})" for k, (x, y, w, h) in enumerate(faces))
        how = "as asked" if face_index is not None else "the largest; --face-index N picks another"
        log(f"{src}: {len(faces)} faces found ({listed}); using face {index} ({how})")
    points = det.landmarks(img, faces[index])
    try:
        result = fitcore.fit_mesh(
            points,
            reference_document(),
            reference_landmarks(),
            read_json(None, "muscles.json", MuscleError),
        )
    except fitcore.FitError as exc:
        raise PortraitError(f"{src}: {exc}", exc.kind) from None
    texture = frame_texture(img, result)
    return Portrait(
        texture=texture, fit=result, source=src, faces=faces, index=index, photo_landmarks=points
    )


def frame_texture(img: Image.Image, result: fitcore.Fit) -> Image.Image:
    """The photo resampled into the reference frame by the fit's similarity (twice the frame's
    size when the photo has the pixels); outside the photo, its mean border colour."""
    mesh = result.mesh
    w, h = (int(v) for v in mesh["frame_size"])
    k = 2 if result.scale <= HIRES_SCALE else 1
    m = np.vstack([result.to_frame, [0.0, 0.0, 1.0]])
    # output pixel centre (X + 0.5) / k in frame pixels, back to the photo's pixel grid
    out_to_frame = np.array([[1 / k, 0, 0.5 / k], [0, 1 / k, 0.5 / k], [0, 0, 1]])
    inv = np.linalg.inv(m) @ out_to_frame
    inv[:2, 2] -= 0.5
    a = np.asarray(img)
    edge = np.concatenate([a[0], a[-1], a[:, 0], a[:, -1]]).mean(0)
    fill = tuple(int(round(v)) for v in edge)
    return img.transform(
        (w * k, h * k),
        Image.Transform.AFFINE,
        tuple(inv[:2].ravel()),
        resample=Image.Resampling.BICUBIC,
        fillcolor=fill,
    )


# -- writing ---------------------------------------------------------------------------------
def parts_colour(portrait: Portrait) -> portrait_colour.PartsColour:
    """How colourful the portrait's mouth parts are to be: its skin's chroma against the
    shipped texture's (each inside its own landmarks)."""
    frame_width = float(portrait.fit.mesh["frame_size"][0])
    data = default_mesh_path().parent
    with Image.open(data / REFERENCE_TEXTURE) as ref:
        reference = np.asarray(ref.convert("RGB"))
    return portrait_colour.parts_colour(
        np.asarray(portrait.texture.convert("RGB")),
        portrait.fit.landmarks,
        reference,
        reference_landmarks(),
        frame_width,
    )


def write_parts(dst: Path, colour: portrait_colour.PartsColour) -> None:
    """The shipped mouth parts at ``dst``: copied as they are when kept as painted, else with
    their chroma scaled (PNG, alpha kept)."""
    src = default_mesh_path().parent / MOUTH_PARTS
    if not colour.desaturated:
        shutil.copyfile(src, dst)
        return
    with Image.open(src) as im:
        im.load()
        mode = "RGBA" if "A" in im.getbands() or "transparency" in im.info else "RGB"
        parts = np.asarray(im.convert(mode))
    scaled = portrait_colour.scale_chroma(parts, colour.factor)
    Image.fromarray(scaled, mode).save(dst, format="PNG", optimize=True)


def face_document(
    portrait: Portrait,
    texture_name: str,
    parts_name: str,
    colour: portrait_colour.PartsColour | None = None,
) -> dict[str, Any]:
    """The mesh document of a fitted portrait, its textures named, its provenance said
    (``colour``: how its mouth parts were coloured; :func:`parts_colour` when None)."""
    colour = colour if colour is not None else parts_colour(portrait)
    doc = dict(portrait.fit.mesh)
    fitr = portrait.fit
    doc["description"] = (
        f"2D frontal face mesh fitted to {portrait.source.name} by decface fit "
        f"(the shipped mesh carried over by 68 landmarks); 512x320 "
        f"reference-frame pixels, x right, y down."
    )
    doc["textures"] = [texture_name, parts_name]
    doc["texture_provenance"] = {
        texture_name: f"{portrait.source.name}, resampled into the reference frame "
        f"(scale {fitr.scale:.4g}, rotated {-fitr.roll_deg:.2f} degrees)",
        parts_name: "painted procedurally by scripts/build_face_mesh.py (teeth, tongue, mouth "
        f"interior); {colour.describe()}",
    }
    doc["landmarks"] = {
        "scheme": "iBUG 300-W 68 points, frame pixels",
        "points": [[round(float(x), 2), round(float(y), 2)] for x, y in fitr.landmarks],
        "photo_points": None
        if portrait.photo_landmarks is None
        else [[round(float(x), 2), round(float(y), 2)] for x, y in portrait.photo_landmarks],
        "photo_to_frame": [[round(float(v), 8) for v in row] for row in fitr.to_frame],
        "face_index": portrait.index,
        "faces_found": len(portrait.faces),
        "turn_ratio": round(fitr.turn_ratio, 3),
    }
    return doc


def write_face(portrait: Portrait, out: str | Path) -> list[Path]:
    """Write the fitted face: ``OUT.json`` (the mesh), ``OUT.png`` (its texture) and
    ``OUT-mouthparts.png`` (as colourful as the photo's skin: :func:`parts_colour`), all or
    nothing.  Returns the paths written."""
    out = Path(out)
    if out.suffix.lower() != ".json":
        raise PortraitError(f"{out}: the face file must end in .json", "input")
    folder = out.parent if str(out.parent) else Path(".")
    if not folder.is_dir():
        raise PortraitError(f"{folder}: no such folder", "input")
    texture = out.with_suffix(".png")
    parts = out.with_name(out.stem + "-mouthparts.png")
    final = [texture, parts, out]
    temps = [p.with_name(f".{p.name}.{os.getpid()}.tmp") for p in final]
    try:
        colour = parts_colour(portrait)
        doc = face_document(portrait, texture.name, parts.name, colour)
        portrait.texture.save(temps[0], format="PNG", optimize=True)
        write_parts(temps[1], colour)
        temps[2].write_text(json.dumps(doc, separators=(",", ":")) + "\n", encoding="utf-8")
        load_mesh(temps[2])  # what we write must load (texture names are checked at render)
        for tmp, dst in zip(temps, final, strict=True):
            os.replace(tmp, dst)
    except (OSError, MeshError) as exc:
        raise PortraitError(f"cannot write {out}: {exc}", "input") from exc
    finally:  # after the renames none is left; after any failure, none may stay
        for tmp in temps:
            tmp.unlink(missing_ok=True)
    return final


_TEMP: list[tempfile.TemporaryDirectory] = []


def _cleanup() -> None:
    for tmp in _TEMP:
        tmp.cleanup()


def resolve_face(
    spec: str | Path | None, face_index: int | None = None, log: Callable[[str], None] | None = None
) -> Path | None:
    """What ``--face`` names, as a mesh file path: a ``.json`` face file is checked and
    returned; a photo is fitted and written to a temporary folder that lives as long as this
    process.  None stays None (the shipped face).  PortraitError / MeshError on problems."""
    if spec is None:
        if face_index is not None:
            raise PortraitError("--face-index needs --face PHOTO", "input")
        return None
    p = Path(spec)
    if p.suffix.lower() == ".json":
        if face_index is not None:
            raise PortraitError("--face-index applies to a photo, not a face file", "input")
        mesh = load_mesh(p)
        for t in mesh.textures:
            if not t.is_file():
                raise MeshError(f"{p}: texture {t} is missing")
        return p
    portrait = fit_photo(p, face_index, log)
    tmp = tempfile.TemporaryDirectory(prefix="decface-face-")
    _TEMP.append(tmp)
    if len(_TEMP) == 1:
        atexit.register(_cleanup)
    return write_face(portrait, Path(tmp.name) / "face.json")[-1]


def _write_reference() -> None:
    """Rewrite facesynth/data/face_landmarks.json from the shipped texture."""
    import dlib  # noqa: F401  (fail early without the extra)

    data = default_mesh_path().parent
    img = read_photo(data / "face.png")
    det = Detector()
    faces = det.faces(img)
    if len(faces) != 1:
        raise SystemExit(f"expected one face on the shipped texture, found {len(faces)}")
    pts = det.landmarks(img, faces[0])
    doc = {
        "format": LANDMARKS_FORMAT,
        "description": "The 68 iBUG 300-W landmarks that decface fit's detector (dlib's HOG "
        "face detector and 68-point shape predictor from face_recognition_models) "
        "finds on face.png, in pixels of the 512x320 reference frame; the mesh is "
        "carried from these onto a new portrait's. Rewrite with python3 -m "
        "facesynth.portrait --reference.",
        "points": [[float(x), float(y)] for x, y in pts],
    }
    (data / REFERENCE_LANDMARKS).write_text(json.dumps(doc) + "\n", encoding="utf-8")
    print(f"wrote {data / REFERENCE_LANDMARKS}")


if __name__ == "__main__":
    if sys.argv[1:] == ["--reference"]:
        _write_reference()
    else:
        raise SystemExit("usage: python3 -m facesynth.portrait --reference")
