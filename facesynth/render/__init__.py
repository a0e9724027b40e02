"""Renderers: a posed face → a numpy uint8 RGB frame (paper §4.1, §7).

>>> from facesynth import articulation
>>> from facesynth.face import FaceModel
>>> from facesynth.render import Renderer
>>> face = FaceModel.load()
>>> r = Renderer(face, size=(512, 320), mode="texture")
>>> frame = r.render(face.pose(articulation.NEUTRAL))
>>> frame.shape, frame.dtype
((320, 512, 3), dtype('uint8'))

``mode="texture"`` maps the photograph onto the mesh (teeth, tongue and the mouth interior are
layers behind the lips); ``mode="wireframe"`` draws the edges.  Nodes are in the mesh's reference
frame (512x320) and are scaled to ``size``.  Consecutive frames share work: only what moved is
redrawn (see :mod:`facesynth.render.texture`).
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from facesynth.face import FaceModel
from facesynth.render.overlay import LinearMuscle, draw_muscles
from facesynth.render.texture import TextureRasterizer
from facesynth.render.wireframe import WireframeRasterizer

MODES = ("texture", "wireframe")
MAX_SIDE = 8192


class Renderer:
    """Draws posed faces of one :class:`FaceModel` at one output size."""

    def __init__(
        self,
        model: FaceModel,
        size: tuple[int, int] = (512, 320),
        mode: str = "texture",
        overlay_muscles: bool = False,
        background: tuple[int, int, int] = (0, 0, 0),
    ) -> None:
        if mode not in MODES:
            raise ValueError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
        try:
            w, h = (int(v) for v in size)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"size must be (width, height), got {size!r}") from exc
        if not (0 < w <= MAX_SIDE and 0 < h <= MAX_SIDE):
            raise ValueError(f"size must be positive and at most {MAX_SIDE}, got {size!r}")
        self.model = model
        self.size = (w, h)
        self.mode = mode
        self.overlay_muscles = bool(overlay_muscles)
        fw, fh = model.frame_size
        self.scale = np.array([w / fw, h / fh])
        order = [model.layers[name] for name in model.layer_order]
        tg = model.mesh.triangle_groups
        empty = np.zeros(0, np.int64)
        lip_tris = np.concatenate([tg.get("upper_lip", empty), tg.get("lower_lip", empty)]).astype(
            np.int64
        )
        if mode == "texture":
            self._impl: TextureRasterizer | WireframeRasterizer = TextureRasterizer(
                model.triangles,
                model.uv,
                model.triangle_texture,
                order,
                model.textures,
                self.size,
                background=background,
                edge_triangles=lip_tris,
            )
            # draw the rest face now, so the first frame shown is an update, not a full redraw
            self._impl.render(model.rest_nodes * self.scale)
        else:
            lips = np.concatenate([lip_tris, model.layers["interior"]]).astype(np.int64)
            hidden = np.concatenate(
                [model.groups.get(g, np.zeros(0, np.int64)) for g in ("border", "collar")]
            ).astype(np.int64)
            self._impl = WireframeRasterizer(
                model.triangles,
                model.layers,
                lips,
                tg.get("eyes", np.zeros(0, np.int64)),
                self.size,
                hidden_nodes=hidden,
            )

    def render(
        self, nodes: np.ndarray, *, muscles: Iterable[LinearMuscle] | None = None
    ) -> np.ndarray:
        """The frame (H, W, 3) uint8 for node positions ``nodes`` (N, 2) in mesh coordinates.

        With ``overlay_muscles`` the given ``muscles`` (objects with ``.attachment`` and
        ``.insertion``) are drawn on top (they are ignored without it); when none are given,
        the face's own six (``FaceModel.muscles``) are drawn.
        """
        xy = np.asarray(nodes, dtype=np.float64)
        n = self.model.num_nodes
        if xy.shape != (n, 2):
            raise ValueError(f"nodes must have shape ({n}, 2), got {xy.shape}")
        if not np.all(np.isfinite(xy)):
            raise ValueError("nodes must be finite")
        frame = self._impl.render(xy * self.scale)
        if isinstance(self._impl, TextureRasterizer):
            frame = frame.copy()  # the rasterizer keeps its frame for the next call
        if self.overlay_muscles:
            ms = list(muscles if muscles is not None else self.model.muscles)
            if ms:
                draw_muscles(frame, ms, tuple(self.scale))
        return frame

    def reset(self) -> None:
        """Drop cached state; the next frame is drawn from scratch."""
        if isinstance(self._impl, TextureRasterizer):
            self._impl.reset()


def mouth_aperture(model: FaceModel, nodes: np.ndarray) -> float:
    """Vertical gap (pixels of the reference frame) between the inner lips at mid mouth."""
    xy = np.asarray(nodes, dtype=np.float64)
    cols = model.mesh.mouth["columns"]
    mid = len(cols["inner_upper"]) // 2
    return float(xy[cols["inner_lower"][mid], 1] - xy[cols["inner_upper"][mid], 1])


__all__ = ["Renderer", "mouth_aperture", "MODES"]
