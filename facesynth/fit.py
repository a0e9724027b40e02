"""Fitting the face mesh to a portrait: 68 facial landmarks in, a face mesh out (pure core).

The paper's face (§4) is one 2D frontal wire frame, texture mapped from one photograph (§4.1),
its topology fixed so that every mouth shape is the same nodes in new places (§3.3).  A new
portrait keeps that topology: the reference mesh (``facesynth/data/face_mesh.json``, fitted by
hand to the NASA portrait) is *carried over* onto the new face, so the viseme table, the jaw
weights, the eyelids and the muscles' node groups all stay as they are.

Input: the 68 points of the iBUG 300-W markup (jaw line, brows, nose, eyes, outer and inner lips;
:data:`MARKUP`) found in the photograph by a landmark detector (:mod:`facesynth.portrait` runs
one), and the same 68 points found by the same detector on the reference texture
(``facesynth/data/face_landmarks.json``) — so a detector's habits cancel out.

1. **Similarity** (scale, rotation, shift; no reflection): the least-squares map (Umeyama 1991)
   of the photo's brow, nose and eye points onto the reference's.  It takes the photo into
   the paper's 512x320 reference frame (``PAPER_FRAME_SIZE``) with the face where the reference
   face is, upright and at its size: that is the new texture, and the mouth model's millimetre
   scale (``facesynth.mouth.DEFAULT_PX_PER_MM``) holds for it.
2. **Pose check**: a face turned to one side puts the nose tip off the middle of the jaw line
   (:data:`MIN_TURN_RATIO`); a face whose eyes are closer than :data:`MIN_EYE_DISTANCE_PX` in
   the photo has too few pixels to animate.
3. **Warp**: a thin-plate spline (Bookstein 1989) of the landmarks' displacements from the
   reference's, pinned at the frame border, moves every skin node; teeth and tongue are not
   warped but moved with the mouth (they are painted, not taken from the photo, so a
   closed-mouth portrait still opens onto teeth, tongue and the mouth interior).
4. **Mouth model and texture**: the lips' gap and the eyes' openings are kept at least
   :data:`MIN_OPENING_PX` wide (a closed mouth is a closed gap, and triangles may not be
   degenerate at rest), the mouth model's seam and lip thicknesses are read off the new contours
   as ``scripts/build_face_mesh.py`` reads them off the reference, and the lips sample the photo
   where they now rest.

The result is checked by :func:`facesynth.mesh.parse_mesh` like any mesh file; a warp that folds
the mesh is a :class:`FitError`, never a broken face.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any, Final

import numpy as np
from scipy.interpolate import RBFInterpolator

from facesynth.mesh import MeshError, parse_mesh

#: points of the iBUG 300-W 68-point markup, by feature (0-based; "left"/"right" as seen in the
#: image)
MARKUP: Final[dict[str, tuple[int, ...]]] = {
    "jaw": tuple(range(0, 17)),
    "left_brow": tuple(range(17, 22)),
    "right_brow": tuple(range(22, 27)),
    "nose_bridge": tuple(range(27, 31)),
    "nostrils": tuple(range(31, 36)),
    "left_eye": tuple(range(36, 42)),
    "right_eye": tuple(range(42, 48)),
    "outer_lips": tuple(range(48, 60)),
    "inner_lips": tuple(range(60, 68)),
}
LANDMARKS: Final[int] = 68
NOSE_TIP: Final[int] = 30
#: the markup's left-right mirror: point i of a mirrored image is point MIRROR[i] of the original
MIRROR: Final[tuple[int, ...]] = (
    *range(16, -1, -1),
    *range(26, 16, -1),
    27,
    28,
    29,
    30,
    35,
    34,
    33,
    32,
    31,
    45,
    44,
    43,
    42,
    47,
    46,
    39,
    38,
    37,
    36,
    41,
    40,
    54,
    53,
    52,
    51,
    50,
    49,
    48,
    59,
    58,
    57,
    56,
    55,
    64,
    63,
    62,
    61,
    60,
    67,
    66,
    65,
)
#: the lips' contours as landmark chains from corner to corner (the outer corners, 48 and 54,
#: are the mesh's mouth corners, shared by all four)
#: (keyed by the mesh's mouth columns)
LIP_CONTOURS: Final[dict[str, tuple[int, ...]]] = {
    "outer_upper": (48, 49, 50, 51, 52, 53, 54),
    "inner_upper": (48, 60, 61, 62, 63, 64, 54),
    "inner_lower": (48, 60, 67, 66, 65, 64, 54),
    "outer_lower": (48, 59, 58, 57, 56, 55, 54),
}
#: each eye's upper and lower lid margin as landmark chains from corner to corner
EYE_CONTOURS: Final[dict[str, tuple[tuple[int, ...], tuple[int, ...]]]] = {
    "left": ((36, 37, 38, 39), (36, 41, 40, 39)),
    "right": ((42, 43, 44, 45), (42, 47, 46, 45)),
}
#: points the similarity is fitted to: brows, nose and eyes (the mouth and the jaw line move as
#: the face speaks or smiles; they are the warp's to follow)
STABLE: Final[tuple[int, ...]] = tuple(range(17, 48))

#: the photo's eyes (centres) must be at least this far apart, in photo pixels: the reference
#: face's are about 70 frame pixels apart, so a smaller face would be enlarged more than 2.3x
MIN_EYE_DISTANCE_PX: Final[float] = 30.0
#: nose tip to the nearer jaw side over nose tip to the farther one, in the upright frame: 1 for
#: a frontal face, about 0.5 for a head turned some 20 degrees (nose tip about as far in front
#: of the jaw sides as they are from the middle); below this the one 2D frontal view of §4 no
#: longer fits the face
MIN_TURN_RATIO: Final[float] = 0.5
#: smallest opening (px) kept between the inner lips and between the eyelids at rest
MIN_OPENING_PX: Final[float] = 0.6
#: smallest lip thickness (px) at rest, between the outer and inner contours
MIN_LIP_PX: Final[float] = 1.5
#: the lips' inner edges sample the photograph up to this far (px) inside the lip, at most a
#: quarter of the lip's thickness (as the reference mesh does, so teeth showing in a smiling
#: photo do not band closed lips)
LIP_UV_INSET_PX: Final[float] = 1.5
#: smoothing of the thin-plate spline (scipy's RBFInterpolator): the landmarks' own jitter of
#: a pixel or so is not worth bending the mesh for
WARP_SMOOTHING: Final[float] = 1.0
#: pins along the frame border, per side (the border nodes stay where they are)
BORDER_PINS: Final[int] = 9


class FitError(ValueError):
    """The landmarks do not give a face the mesh can be fitted to; ``kind`` says why:
    ``"landmarks"`` (malformed), ``"turned"``, ``"small"`` or ``"fold"``."""

    def __init__(self, message: str, kind: str) -> None:
        super().__init__(message)
        self.kind = kind


@dataclass(frozen=True)
class Fit:
    """A fitted face.

    ``mesh`` is the mesh document (the JSON of :mod:`facesynth.mesh`, textures still named as
    the reference's); ``to_frame`` the 2x3 similarity from photo pixels to frame pixels;
    ``landmarks`` the 68 points in frame pixels; ``scale`` and ``roll_deg`` the similarity's
    scale (frame px per photo px) and the rotation it undid; ``turn_ratio`` the pose measure of
    :data:`MIN_TURN_RATIO`; ``eye_distance_px`` the eyes' distance in the photo.
    """

    mesh: dict[str, Any]
    to_frame: np.ndarray
    landmarks: np.ndarray
    scale: float
    roll_deg: float
    turn_ratio: float
    eye_distance_px: float


def check_landmarks(points: Any, what: str = "landmarks") -> np.ndarray:
    """A finite (68, 2) float array, or :class:`FitError`."""
    try:
        arr = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError):
        raise FitError(f"{what}: expected {LANDMARKS} [x, y] points", "landmarks") from None
    if arr.shape != (LANDMARKS, 2) or not np.all(np.isfinite(arr)):
        raise FitError(
            f"{what}: expected {LANDMARKS} finite [x, y] points, got shape {arr.shape}", "landmarks"
        )
    return arr


def similarity(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """The 2x3 matrix of the similarity (uniform scale, rotation, shift; no reflection) that maps
    ``src`` onto ``dst`` (both (K, 2)) with the least squared error (Umeyama 1991)."""
    mu_s, mu_d = src.mean(0), dst.mean(0)
    s, d = src - mu_s, dst - mu_d
    var = (s * s).sum() / len(src)
    if var <= 0:
        raise FitError("landmarks: all points coincide", "landmarks")
    cov = d.T @ s / len(src)
    u, sig, vt = np.linalg.svd(cov)
    fix = np.diag([1.0, np.sign(np.linalg.det(u) * np.linalg.det(vt)) or 1.0])
    rot = u @ fix @ vt
    scale = float(np.trace(np.diag(sig) @ fix) / var)
    m = np.empty((2, 3))
    m[:, :2] = scale * rot
    m[:, 2] = mu_d - m[:, :2] @ mu_s
    return m


def apply(m: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Points (K, 2) through a 2x3 affine matrix."""
    return np.asarray(points, dtype=np.float64) @ m[:, :2].T + m[:, 2]


def eye_centres(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centres of the left and right eye (as seen) of a 68-point set."""
    return points[list(MARKUP["left_eye"])].mean(0), points[list(MARKUP["right_eye"])].mean(0)


def turn_ratio(frame_points: np.ndarray) -> float:
    """Nose tip to the nearer jaw side over nose tip to the farther one (1 = frontal), from
    points in an upright frame."""
    jaw = frame_points[list(MARKUP["jaw"])]
    tip = frame_points[NOSE_TIP, 0]
    left = tip - jaw[:4, 0].mean()
    right = jaw[-4:, 0].mean() - tip
    if left <= 0 or right <= 0:
        return 0.0
    return float(min(left, right) / max(left, right))


def fit_mesh(
    photo_points: Any,
    reference_mesh: dict[str, Any],
    reference_points: Any,
    reference_muscles: dict[str, Any] | None = None,
) -> Fit:
    """Fit ``reference_mesh`` (a mesh document) to a face whose 68 landmarks in its photograph
    are ``photo_points``; ``reference_points`` are the same landmarks on the reference mesh's
    texture, in frame pixels.  ``reference_muscles`` (the document of ``muscles.json``), when
    given, is carried over too — attachments and insertions through the same warp — into the
    fitted mesh's ``"muscles"`` section.  Raises :class:`FitError`; the inputs are not
    modified."""
    photo = check_landmarks(photo_points, "photo landmarks")
    ref = check_landmarks(reference_points, "reference landmarks")
    le, re = eye_centres(photo)
    eye_px = float(np.hypot(*(re - le)))
    if eye_px < MIN_EYE_DISTANCE_PX:
        raise FitError(
            f"the face is too small to animate: its eyes are {eye_px:.0f} px apart "
            f"in the photo, at least {MIN_EYE_DISTANCE_PX:.0f} are needed",
            "small",
        )
    if re[0] <= le[0]:
        raise FitError(
            "landmarks: the right eye (as seen) is not right of the left one", "landmarks"
        )
    m = similarity(photo[list(STABLE)], ref[list(STABLE)])
    frame = apply(m, photo)
    ratio = turn_ratio(frame)
    if ratio < MIN_TURN_RATIO:
        side = (
            "its left" if frame[NOSE_TIP, 0] > frame[list(MARKUP["jaw"]), 0].mean() else "its right"
        )
        raise FitError(
            f"the head is turned too far (to {side}; nose-to-jaw ratio {ratio:.2f}, "
            f"a frontal face is 1, at least {MIN_TURN_RATIO} is needed): use a "
            f"frontal portrait",
            "turned",
        )
    scale = float(np.hypot(m[0, 0], m[1, 0]))
    roll = float(np.degrees(np.arctan2(m[1, 0], m[0, 0])))
    doc = carry_over(reference_mesh, ref, frame)
    if reference_muscles is not None:
        doc["muscles"] = carry_muscles(
            reference_muscles, ref, frame, tuple(int(v) for v in doc["frame_size"])
        )
    try:
        parse_mesh(doc)
    except MeshError as exc:
        raise FitError(
            f"the landmarks fold the mesh ({exc}): is the face frontal and unoccluded?", "fold"
        ) from exc
    return Fit(
        mesh=doc,
        to_frame=m,
        landmarks=frame,
        scale=scale,
        roll_deg=roll,
        turn_ratio=ratio,
        eye_distance_px=eye_px,
    )


def _warp(ref: np.ndarray, target: np.ndarray, frame_size: tuple[int, int]) -> RBFInterpolator:
    """The thin-plate spline displacement field taking ``ref`` to ``target`` (frame pixels),
    zero along the frame border."""
    w, h = frame_size
    xs, ys = np.linspace(0, w, BORDER_PINS), np.linspace(0, h, BORDER_PINS)
    border = np.concatenate(
        [
            np.c_[xs, np.zeros_like(xs)],
            np.c_[xs, np.full_like(xs, h)],
            np.c_[np.zeros_like(ys[1:-1]), ys[1:-1]],
            np.c_[np.full_like(ys[1:-1], w), ys[1:-1]],
        ]
    )
    src = np.concatenate([ref, border])
    disp = np.concatenate([target - ref, np.zeros_like(border)])
    return RBFInterpolator(src, disp, kernel="thin_plate_spline", smoothing=WARP_SMOOTHING)


def carry_muscles(
    muscles: dict[str, Any], ref: np.ndarray, frame: np.ndarray, frame_size: tuple[int, ...]
) -> dict[str, Any]:
    """The muscle document with every attachment and insertion moved by the warp that moves
    the skin (Waters' muscles are defined on the face: §4's expression controls stay where the
    face's features went)."""
    doc = copy.deepcopy(muscles)
    try:
        specs = doc["muscles"]
        pts = np.array([[m["attachment"], m["insertion"]] for m in specs], dtype=np.float64)
    except (KeyError, TypeError, ValueError) as exc:
        raise FitError(f"reference muscles: malformed ({exc})", "landmarks") from exc
    w, h = frame_size
    flat = pts.reshape(-1, 2)
    moved = flat + _warp(ref, frame, (w, h))(flat)
    for m, (a, b) in zip(specs, moved.reshape(-1, 2, 2), strict=True):
        m["attachment"] = [round(float(a[0]), 2), round(float(a[1]), 2)]
        m["insertion"] = [round(float(b[0]), 2), round(float(b[1]), 2)]
    doc["description"] = (
        "The six muscles of the reference face carried onto this one by "
        "decface fit's warp. " + str(doc.get("description", ""))
    )
    return doc


def carry_over(
    reference_mesh: dict[str, Any], ref: np.ndarray, frame: np.ndarray
) -> dict[str, Any]:
    """The reference mesh document moved onto the face whose landmarks (frame pixels) are
    ``frame``; the reference's are ``ref``.  Steps 3 and 4 of the module docstring."""
    doc = copy.deepcopy(reference_mesh)
    w, h = (int(v) for v in doc["frame_size"])
    nodes = np.asarray(doc["nodes"], dtype=np.float64)
    groups = {k: np.asarray(v, dtype=np.int64) for k, v in doc["groups"].items()}
    mouth = doc["mouth"]
    cols = {k: np.asarray(v, dtype=np.int64) for k, v in mouth["columns"].items()}
    parts = np.concatenate([groups["upper_teeth"], groups["lower_teeth"], groups["tongue"]])
    on_border = (nodes[:, 0] == 0) | (nodes[:, 0] == w) | (nodes[:, 1] == 0) | (nodes[:, 1] == h)
    moved = np.ones(len(nodes), bool)
    moved[parts] = False
    moved &= ~on_border
    out = nodes.copy()
    out[moved] += _warp(ref, frame, (w, h))(nodes[moved])

    ou, iu, il, ol = (cols[k] for k in ("outer_upper", "inner_upper", "inner_lower", "outer_lower"))
    inner = slice(1, -1)  # the corners are shared by all four contours
    # the lips' and lids' contours follow the landmarks' own contours (a warp alone bends the
    # space between them, and would leave a closed mouth open)
    corners = out[[ou[0], ou[-1]], 0]
    u = np.asarray(mouth["u"], dtype=np.float64)
    xs = corners[0] + (u + 1.0) / 2.0 * (corners[1] - corners[0])
    for c in (ou, iu, il, ol):
        out[c[inner], 0] = xs[inner]
    lips = {name: (cols[name][inner], chain) for name, chain in LIP_CONTOURS.items()}
    _snap(out, nodes, ref, frame, lips, ("inner_upper", "inner_lower"))
    for side, eye in doc["eyes"].items():
        up, lo, cr = (np.asarray(eye[k], dtype=np.int64) for k in ("upper", "lower", "crease"))
        # a blink moves each upper-lid node straight down onto the lower one (facesynth.mouth):
        # the lids' columns stay vertical, as in the reference
        x = 0.5 * (out[up, 0] + out[lo, 0])
        out[up, 0] = out[lo, 0] = out[cr, 0] = x
        lids = {"upper": (up, EYE_CONTOURS[side][0]), "lower": (lo, EYE_CONTOURS[side][1])}
        _snap(out, nodes, ref, frame, lids, ("upper", "lower"))
    # the lips' gap: at least MIN_OPENING_PX, opened about its middle
    yu, yl = out[iu[inner], 1], out[il[inner], 1]
    mid = 0.5 * (yu + yl)
    gap = np.maximum(yl - yu, MIN_OPENING_PX)
    out[iu[inner], 1], out[il[inner], 1] = mid - gap / 2, mid + gap / 2
    out[ou[inner], 1] = np.minimum(out[ou[inner], 1], out[iu[inner], 1] - MIN_LIP_PX)
    out[ol[inner], 1] = np.maximum(out[ol[inner], 1], out[il[inner], 1] + MIN_LIP_PX)
    for eye in doc["eyes"].values():
        up, lo, crease = (np.asarray(eye[k], dtype=np.int64) for k in ("upper", "lower", "crease"))
        mid = 0.5 * (out[up, 1] + out[lo, 1])
        gap = np.maximum(out[lo, 1] - out[up, 1], MIN_OPENING_PX)
        out[up, 1], out[lo, 1] = mid - gap / 2, mid + gap / 2
        out[crease, 1] = np.minimum(out[crease, 1], out[up, 1] - MIN_OPENING_PX)

    # teeth and tongue: moved with the mouth, not warped (they keep their painted shape)
    cx_ref = 0.5 * (nodes[ou[0], 0] + nodes[ou[-1], 0])
    cx = 0.5 * (out[ou[0], 0] + out[ou[-1], 0])
    j = len(ou) // 2
    seam_ref = float(mouth["seam_y"][j])
    seam = lip_seams(out, ou, iu, il, ol)[0]
    out[parts, 0] += cx - cx_ref
    out[parts, 1] += seam[j] - seam_ref

    doc["nodes"] = [[round(float(x), 3), round(float(y), 3)] for x, y in out]
    seam, tu, tl = lip_seams(out, ou, iu, il, ol)
    mouth["center_x"] = round(float(cx), 3)
    mouth["seam_y"] = [round(float(v), 2) for v in seam]
    mouth["upper_thickness"] = [round(float(v), 2) for v in tu]
    mouth["lower_thickness"] = [round(float(v), 2) for v in tl]
    _lip_uv(doc, out, iu, il, ou, ol, (w, h))
    return doc


def _contour_y(points: np.ndarray, chain: tuple[int, ...], x: np.ndarray) -> np.ndarray:
    """The landmark polyline ``chain`` (ordered along x) read at ``x``."""
    p = points[list(chain)]
    order = np.argsort(p[:, 0], kind="stable")
    return np.interp(x, p[order, 0], p[order, 1])


def _snap(
    out: np.ndarray,
    nodes: np.ndarray,
    ref: np.ndarray,
    frame: np.ndarray,
    contours: dict[str, tuple[np.ndarray, tuple[int, ...]]],
    pair: tuple[str, str],
) -> None:
    """Put each contour's nodes on its landmark polyline, keeping the reference mesh's own
    offset from the reference landmarks' polyline; the offsets of the two sides of an opening
    (``pair``) shrink with the opening, so that a closed mouth or eye stays closed."""
    ia, ca = contours[pair[0]]
    cb = contours[pair[1]][1]
    gap_ref = _contour_y(ref, cb, nodes[ia, 0]) - _contour_y(ref, ca, nodes[ia, 0])
    gap_new = _contour_y(frame, cb, out[ia, 0]) - _contour_y(frame, ca, out[ia, 0])
    shrink = np.clip(gap_new / np.maximum(gap_ref, 1e-6), 0.0, 1.0)
    for name, (idx, chain) in contours.items():
        offset = nodes[idx, 1] - _contour_y(ref, chain, nodes[idx, 0])
        if name in pair:
            offset = offset * shrink
        out[idx, 1] = _contour_y(frame, chain, out[idx, 0]) + offset


def lip_seams(
    nodes: np.ndarray, ou: np.ndarray, iu: np.ndarray, il: np.ndarray, ol: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The mouth model's seam (where the lips meet) and lip thicknesses per column, read off
    the rest contours (node indices per mouth column); ``scripts/build_face_mesh.py`` reads
    the reference's with it too."""
    yu, yi, yl, yo = (nodes[c, 1] for c in (ou, iu, il, ol))
    seam = yi + 0.3 * (yl - yi)
    return seam, seam - yu, yo - yl + 0.25 * (yl - yi)


def _lip_uv(
    doc: dict[str, Any],
    nodes: np.ndarray,
    iu: np.ndarray,
    il: np.ndarray,
    ou: np.ndarray,
    ol: np.ndarray,
    frame_size: tuple[int, int],
) -> None:
    """The lips' texture coordinates: where their nodes rest, the inner edges inset."""
    w, h = frame_size
    inset = np.zeros(len(nodes))
    inner = slice(1, -1)
    inset[iu[inner]] = -np.minimum(
        LIP_UV_INSET_PX, 0.25 * (nodes[iu[inner], 1] - nodes[ou[inner], 1])
    )
    inset[il[inner]] = np.minimum(
        LIP_UV_INSET_PX, 0.25 * (nodes[ol[inner], 1] - nodes[il[inner], 1])
    )
    tris = doc["triangles"]
    for t in doc["triangle_groups"]["upper_lip"] + doc["triangle_groups"]["lower_lip"]:
        doc["uv"][t] = [
            [round(float(nodes[i, 0] / w), 6), round(float((nodes[i, 1] + inset[i]) / h), 6)]
            for i in tris[t]
        ]
