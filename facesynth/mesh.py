"""The face mesh as data: nodes, triangles, layers, named groups and texture coordinates.

Paper §4: "a simple 2D wire frame representation of the frontal view ... 200 polygons of which 50
represent the mouth and an additional 20 represent the teeth", with a fixed topology so that every
mouth shape is the same nodes in new places (§3.3).  The mesh lives in an editable JSON file
(``facesynth/data/face_mesh.json``, made by ``scripts/build_face_mesh.py``); :func:`load_mesh`
checks it thoroughly before anything uses it.

Coordinates are pixels of the paper's 512x320 reference frame (``PAPER_FRAME_SIZE``), x right,
y down.  A face of your own: ``decface fit PHOTO -o face.json`` (:mod:`facesynth.fit`), or
edit a copy of the JSON — texture coordinates given as ``null`` follow the nodes.
Every triangle is stored with a positive signed area
``(b - a) x (c - a) > 0`` in those coordinates.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Final

import numpy as np

MESH_FORMAT: Final[str] = "decface-mesh/1"
DEFAULT_MESH: Final[str] = "face_mesh.json"

#: node groups every face must name (facesynth.mouth, the muscles and the eyelids use them)
REQUIRED_GROUPS: Final[tuple[str, ...]] = (
    "outer_upper_lip",
    "outer_lower_lip",
    "inner_upper_lip",
    "inner_lower_lip",
    "mouth_corners",
    "upper_teeth",
    "lower_teeth",
    "jaw",
    "chin",
    "left_eyelid",
    "right_eyelid",
    "left_brow",
    "right_brow",
    "cheeks",
    "mid_upper_lip",
    "tongue",
    "tongue_tip",
    "upper_teeth_edge",
    "lower_teeth_edge",
)
#: layers drawn back to front; "skin" must come last (it covers everything but the lips' gap)
REQUIRED_LAYERS: Final[tuple[str, ...]] = (
    "interior",
    "lower_teeth",
    "upper_teeth",
    "tongue",
    "skin",
)
#: smallest |signed area| (px²) a triangle may have at rest
MIN_REST_AREA: Final[float] = 1e-3


class MeshError(ValueError):
    """A mesh file is malformed or geometrically invalid; the message says where."""


@dataclass(frozen=True)
class Mesh:
    """A validated face mesh (arrays are read-only)."""

    frame_size: tuple[int, int]
    nodes: np.ndarray  # (N, 2) float64, rest positions (the texture's geometry)
    triangles: np.ndarray  # (T, 3) int64, positive signed area at rest
    triangle_texture: np.ndarray  # (T,) int64 index into ``textures``
    uv: np.ndarray  # (T, 3, 2) float64 texture coordinates of each corner, 0..1 of the image
    layer_order: tuple[str, ...]
    layers: dict[str, np.ndarray]  # name -> triangle indices
    triangle_groups: dict[str, np.ndarray]
    groups: dict[str, np.ndarray]  # name -> node indices
    jaw_weight: np.ndarray  # (N,) share of the chin's vertical drop each node follows
    mouth: dict[str, Any]
    eyes: dict[str, dict[str, np.ndarray]]
    textures: tuple[Path, ...]
    interior_rgb: tuple[int, int, int]
    source: Path | None = None
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def collapsible(self) -> np.ndarray:
        """Triangles allowed to reach zero area (the lips' gap and the eye openings)."""
        return self.triangle_groups.get("collapsible", np.zeros(0, np.int64))


def signed_areas(nodes: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Signed area of every triangle (..., M) of ``nodes`` (..., N, 2), ``((b - a) x (c - a)) / 2``;
    positive = the mesh's winding.  Leading axes of ``nodes`` are poses (a batch of them)."""
    a = nodes[..., triangles[:, 0], :]
    b = nodes[..., triangles[:, 1], :]
    c = nodes[..., triangles[:, 2], :]
    return 0.5 * (
        (b[..., 0] - a[..., 0]) * (c[..., 1] - a[..., 1])
        - (b[..., 1] - a[..., 1]) * (c[..., 0] - a[..., 0])
    )


def _int_array(value: Any, name: str, n_max: int | None = None) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise MeshError(f"{name}: not a list of integers") from exc
    if arr.ndim != 1 or not np.all(np.isfinite(arr)) or np.any(arr != np.round(arr)):
        raise MeshError(f"{name}: not a flat list of integers")
    out = arr.astype(np.int64)
    if n_max is not None and out.size and (out.min() < 0 or out.max() >= n_max):
        raise MeshError(f"{name}: index out of range 0..{n_max - 1}")
    out.setflags(write=False)
    return out


def parse_mesh(doc: Any, base: Path | None = None, source: Path | None = None) -> Mesh:
    """Validate a mesh document (the parsed JSON) and build a :class:`Mesh`.

    Checks: format tag, finite node coordinates, triangle indices in range, no repeated corner,
    every triangle with a positive signed area at rest (consistent winding, nothing degenerate),
    every node used, the interior and skin layers tiling the frame, every layer and group named
    by :data:`REQUIRED_LAYERS`/:data:`REQUIRED_GROUPS` present and in range, each triangle in
    exactly one layer, and UVs finite.
    """
    if not isinstance(doc, dict):
        raise MeshError("mesh file: top level must be a JSON object")
    if doc.get("format") != MESH_FORMAT:
        raise MeshError(f"mesh file: format must be {MESH_FORMAT!r}, got {doc.get('format')!r}")
    try:
        fw, fh = (int(v) for v in doc["frame_size"])
        nodes = np.asarray(doc["nodes"], dtype=np.float64)
        tris_f = np.asarray(doc["triangles"], dtype=np.float64)
        uv_raw = doc["uv"]
        tex_idx = np.asarray(doc["triangle_texture"], dtype=np.float64)
    except (KeyError, TypeError, ValueError) as exc:
        raise MeshError(f"mesh file: missing or malformed field ({exc})") from exc
    if fw <= 0 or fh <= 0:
        raise MeshError("frame_size must be positive")
    if nodes.ndim != 2 or nodes.shape[1] != 2 or len(nodes) < 3:
        raise MeshError("nodes must be a list of [x, y] pairs")
    if not np.all(np.isfinite(nodes)):
        raise MeshError("nodes: coordinates must be finite")
    n = len(nodes)
    if tris_f.ndim != 2 or tris_f.shape[1] != 3 or len(tris_f) == 0:
        raise MeshError("triangles must be a list of [i, j, k] index triples")
    if not np.all(np.isfinite(tris_f)) or np.any(tris_f != np.round(tris_f)):
        raise MeshError("triangles: indices must be integers")
    tris = tris_f.astype(np.int64)
    if tris.min() < 0 or tris.max() >= n:
        bad = int(np.flatnonzero((tris < 0).any(1) | (tris >= n).any(1))[0])
        raise MeshError(f"triangle {bad}: node index out of range 0..{n - 1}")
    rep = (tris[:, 0] == tris[:, 1]) | (tris[:, 1] == tris[:, 2]) | (tris[:, 0] == tris[:, 2])
    if rep.any():
        raise MeshError(f"triangle {int(np.flatnonzero(rep)[0])}: repeats a node")
    area = signed_areas(nodes, tris)
    if np.any(area < MIN_REST_AREA):
        bad = int(np.flatnonzero(area < MIN_REST_AREA)[0])
        kind = "degenerate" if abs(area[bad]) < MIN_REST_AREA else "wound the wrong way"
        raise MeshError(f"triangle {bad} {tris[bad].tolist()}: {kind} (area {area[bad]:.4g})")
    used = np.zeros(n, bool)
    used[tris.ravel()] = True
    if not used.all():
        raise MeshError(f"node {int(np.flatnonzero(~used)[0])} is in no triangle")
    t = len(tris)
    uv = _parse_uv(uv_raw, nodes, tris, (fw, fh))
    if tex_idx.shape != (t,):
        raise MeshError("triangle_texture must give a texture index per triangle")
    textures_raw = doc.get("textures")
    if (
        not isinstance(textures_raw, list)
        or not textures_raw
        or not all(isinstance(p, str) for p in textures_raw)
    ):
        raise MeshError("textures must be a list of image file names")
    tex_i = _int_array(tex_idx, "triangle_texture", len(textures_raw))

    layer_order = doc.get("layer_order")
    layers_raw = doc.get("layers")
    if not isinstance(layer_order, list) or not isinstance(layers_raw, dict):
        raise MeshError("layer_order (list) and layers (object) are required")
    if list(layer_order) != list(REQUIRED_LAYERS):
        raise MeshError(f"layer_order must be {list(REQUIRED_LAYERS)}")
    layers = {
        name: _int_array(layers_raw.get(name, []), f"layer {name}", t) for name in layer_order
    }
    count = np.zeros(t, np.int64)
    for idx in layers.values():
        np.add.at(count, idx, 1)
    if np.any(count != 1):
        raise MeshError(
            f"triangle {int(np.flatnonzero(count != 1)[0])} must be in exactly one layer"
        )
    groups_raw = doc.get("groups")
    if not isinstance(groups_raw, dict):
        raise MeshError("groups must be an object of name -> node indices")
    groups = {str(k): _int_array(v, f"group {k}", n) for k, v in groups_raw.items()}
    missing = [g for g in REQUIRED_GROUPS if g not in groups or not len(groups[g])]
    if missing:
        raise MeshError(f"groups missing or empty: {', '.join(missing)}")
    if len(groups["mid_upper_lip"]) != 1:
        raise MeshError("group mid_upper_lip must name exactly one node")
    tgroups = {
        str(k): _int_array(v, f"triangle group {k}", t)
        for k, v in (doc.get("triangle_groups") or {}).items()
    }
    jaw = np.zeros(n)
    for k, v in (doc.get("jaw_weight") or {}).items():
        try:
            i, w = int(k), float(v)
        except (TypeError, ValueError) as exc:
            raise MeshError(f"jaw_weight: bad entry {k!r}: {v!r}") from exc
        if not 0 <= i < n or not 0.0 <= w <= 1.0:
            raise MeshError(f"jaw_weight: node {k} / weight {v} out of range")
        jaw[i] = w
    jaw.setflags(write=False)
    _check_tiling(nodes, tris, layers, (fw, fh))
    mouth = _parse_mouth(doc.get("mouth"), n)
    eyes = _parse_eyes(doc.get("eyes"), n)
    interior = doc.get("interior_rgb", [60, 20, 26])
    try:
        red, green, blue = (int(c) for c in interior)
    except (TypeError, ValueError) as exc:  # not numbers, or not three of them
        raise MeshError("interior_rgb must be three integers") from exc
    interior_rgb = (red, green, blue)
    base = base if base is not None else Path(".")
    for arr in (nodes, tris, uv):
        arr.setflags(write=False)
    return Mesh(
        frame_size=(fw, fh),
        nodes=nodes,
        triangles=tris,
        triangle_texture=tex_i,
        uv=uv,
        layer_order=tuple(layer_order),
        layers=layers,
        triangle_groups=tgroups,
        groups=groups,
        jaw_weight=jaw,
        mouth=mouth,
        eyes=eyes,
        textures=tuple(base / p for p in textures_raw),
        interior_rgb=interior_rgb,
        source=source,
        meta={k: doc[k] for k in ("description", "texture_provenance", "muscles") if k in doc},
    )


def _parse_uv(raw: Any, nodes: np.ndarray, tris: np.ndarray, frame: tuple[int, int]) -> np.ndarray:
    """Texture coordinates per triangle corner, as fractions of the image (0..1, v down).

    ``null`` for a triangle means "where its nodes rest": the rest position divided by the
    frame size — the photograph's triangles, so that editing a node moves its texture point
    with it and a texture of any resolution (same framing) can be swapped in.
    """
    if not isinstance(raw, list) or len(raw) != len(tris):
        raise MeshError("uv must have one entry per triangle (three [u, v] pairs, or null)")
    fw, fh = frame
    out = np.empty((len(tris), 3, 2))
    for i, entry in enumerate(raw):
        if entry is None:
            out[i] = nodes[tris[i]] / (fw, fh)
            continue
        try:
            val = np.asarray(entry, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise MeshError(f"uv of triangle {i}: not numbers") from exc
        if val.shape != (3, 2) or not np.all(np.isfinite(val)):
            raise MeshError(f"uv of triangle {i}: need three finite [u, v] pairs")
        out[i] = val
    return out


def _check_tiling(
    nodes: np.ndarray, tris: np.ndarray, layers: dict[str, np.ndarray], frame: tuple[int, int]
) -> None:
    """The interior and skin layers must tile the frame: no gap, no overlap.  The renderers rely
    on it (a pixel belongs to exactly one front triangle; see facesynth.render.texture)."""
    front = np.concatenate([layers["interior"], layers["skin"]])
    fw, fh = frame
    area = signed_areas(nodes, tris[front]).sum()
    if abs(area - fw * fh) > 1e-6 * fw * fh:
        raise MeshError(
            f"interior + skin cover {area:.1f} px², the frame is {fw * fh} px²: they "
            f"must tile the frame exactly"
        )
    t = tris[front]
    e = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
    uniq, counts = np.unique(e, axis=0, return_counts=True)
    if counts.max() > 2:
        raise MeshError("an edge is shared by more than two interior/skin triangles")
    a, b = nodes[uniq[counts == 1, 0]], nodes[uniq[counts == 1, 1]]
    on_border = (
        ((a[:, 0] == 0) & (b[:, 0] == 0))
        | ((a[:, 0] == fw) & (b[:, 0] == fw))
        | ((a[:, 1] == 0) & (b[:, 1] == 0))
        | ((a[:, 1] == fh) & (b[:, 1] == fh))
    )
    if not on_border.all():
        raise MeshError(
            "interior + skin leave a hole: an edge inside the frame has a triangle on one side only"
        )


def _parse_mouth(raw: Any, n: int) -> dict[str, Any]:
    if not isinstance(raw, dict):
        raise MeshError("mouth: model section missing")
    try:
        cols = {
            k: _int_array(raw["columns"][k], f"mouth column {k}", n)
            for k in ("outer_upper", "inner_upper", "inner_lower", "outer_lower")
        }
        u = np.asarray(raw["u"], dtype=np.float64)
        seam = np.asarray(raw["seam_y"], dtype=np.float64)
        tu = np.asarray(raw["upper_thickness"], dtype=np.float64)
        tl = np.asarray(raw["lower_thickness"], dtype=np.float64)
        cx = float(raw["center_x"])
    except (KeyError, TypeError, ValueError) as exc:
        raise MeshError(f"mouth: missing or malformed field ({exc})") from exc
    m = len(u)
    if (
        m < 3
        or any(len(c) != m for c in cols.values())
        or any(a.shape != (m,) for a in (seam, tu, tl))
    ):
        raise MeshError(
            "mouth: columns, u, seam_y and thicknesses must all have one entry per column"
        )
    if (
        not (
            np.all(np.isfinite(u))
            and np.all(np.isfinite(seam))
            and np.all(np.isfinite(tu))
            and np.all(np.isfinite(tl))
        )
        or np.any(np.diff(u) <= 0)
        or abs(u[0] + 1) > 1e-9
        or abs(u[-1] - 1) > 1e-9
    ):
        raise MeshError("mouth: u must rise from -1 to 1 and every value be finite")
    firsts = {int(c[0]) for c in cols.values()}
    lasts = {int(c[-1]) for c in cols.values()}
    if len(firsts) != 1 or len(lasts) != 1:
        raise MeshError("mouth: all four lip contours must start and end at the corner nodes")
    return {
        "columns": cols,
        "u": u,
        "seam_y": seam,
        "upper_thickness": tu,
        "lower_thickness": tl,
        "center_x": cx,
    }


def _parse_eyes(raw: Any, n: int) -> dict[str, dict[str, np.ndarray]]:
    if not isinstance(raw, dict) or not raw:
        raise MeshError("eyes: section missing")
    out = {}
    for side, spec in raw.items():
        if not isinstance(spec, dict):
            raise MeshError(f"eyes.{side}: must be an object")
        try:
            e = {
                k: _int_array(spec[k], f"eyes.{side}.{k}", n)
                for k in ("upper", "lower", "crease", "corners")
            }
        except KeyError as exc:
            raise MeshError(f"eyes.{side}: missing {exc}") from exc
        if not (len(e["upper"]) == len(e["lower"]) == len(e["crease"])):
            raise MeshError(f"eyes.{side}: upper, lower and crease need the same length")
        out[str(side)] = e
    return out


def default_mesh_path() -> Path:
    """Path of the shipped face mesh."""
    return Path(str(resources.files("facesynth") / "data" / DEFAULT_MESH))


def load_mesh(path: str | Path | None = None) -> Mesh:
    """Load and validate a mesh file (default: the shipped face).  Texture paths are resolved
    relative to the mesh file.  Raises :class:`MeshError` with the reason on any problem."""
    p = Path(path) if path is not None else default_mesh_path()
    try:
        stat = p.stat()
    except OSError as exc:
        raise MeshError(f"cannot read mesh file {p}: {exc}") from exc
    return _load_mesh(str(p), stat.st_mtime_ns, stat.st_size)


#: Mesh files a process keeps parsed (a batch worker renders one face for many lines).
MESH_CACHE = 8


@functools.lru_cache(maxsize=MESH_CACHE)
def _load_mesh(path: str, _mtime_ns: int, _size: int) -> Mesh:
    """The mesh file at ``path`` parsed once while it stays as it is (the same modification
    time and size): a :class:`Mesh` is read-only, so every caller may share it."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise MeshError(f"cannot read mesh file {p}: {exc}") from exc
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise MeshError(f"{p}: not valid JSON ({exc})") from exc
    return parse_mesh(doc, base=p.parent, source=p)
