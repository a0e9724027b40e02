"""Texture-mapped rendering (paper §4.1): per-triangle affine mapping, bilinear sampling.

As in the paper's incremental scanline mapper, the texture coordinate (u, v) of a pixel is an
affine function of its position: it starts at the span's first pixel and steps by a constant
(du/dx, dv/dx) along the scanline, and the texture is sampled bilinearly.  This module decides
what to draw and keeps the frame; the pixel loops are compiled (:mod:`facesynth.render.scanline`).

Layers: the lips' gap ("interior") and the skin tile the frame exactly (checked when the face is
loaded, :func:`facesynth.mesh.parse_mesh`).  Teeth and tongue lie behind the skin, so they can only
show where the interior is; a pixel of an interior triangle takes the front-most teeth/tongue
triangle that covers it, or the interior.

Speed — what changes between frames: a triangle whose nodes did not move keeps its pixels.  The
triangles that did move cover the same region before and after (its outline is made of edges
between nodes that stayed put), so re-drawing exactly those triangles repaints everything that can
have changed, and nothing else.  While the face talks that is the lower face and the eyelids.
That holds while the outline of the whole mesh stays (for the shipped and fitted faces it is the
frame's edge); a frame that moves one of its nodes — the face shifted or scaled — is drawn from
scratch, so nothing it uncovers keeps a stale pixel.
A frame where a triangle turned over (possible only with wild muscle offsets) is drawn from
scratch by the painter's algorithm, and so is the frame after it.

Lip edges: the inner lip line, where the dark mouth interior meets the lips, is the one edge in
the frame across which the colour jumps (everywhere else neighbouring triangles sample one
continuous photograph).  Pixels on either side of it are replaced by the 3x3 box mean of the
frame — a one-pixel blend that stands in for coverage anti-aliasing.  To keep that exact under
the incremental redraw, whenever the interior or a lip triangle moves, all of them are redrawn
(the mouth is a few thousand pixels), so the blend always starts from freshly sampled pixels.
"""

from __future__ import annotations

import functools
import os

import numpy as np
from PIL import Image

from facesynth.render import scanline


def load_atlas(paths: tuple) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stack the mesh's textures vertically into one float32 RGB atlas.

    Returns ``(atlas (H, W, 3) float32, v_offset per texture, (width, height) per texture)``;
    two replicated rows separate the images so bilinear sampling at an image's edge never reads
    its neighbour.
    """
    images: list[np.ndarray] = []
    for p in paths:
        try:
            with Image.open(p) as im:
                images.append(np.asarray(im.convert("RGB"), dtype=np.float32))
        except OSError as exc:
            raise ValueError(f"cannot read texture {p}: {exc}") from exc
    width = max(im.shape[1] for im in images)
    blocks, offsets, v = [], [], 0
    for image in images:
        pad_w = width - image.shape[1]
        if pad_w:
            image = np.concatenate([image, np.repeat(image[:, -1:], pad_w, axis=1)], axis=1)
        block = np.concatenate([image, image[-1:], image[-1:]], axis=0)
        offsets.append(v)
        blocks.append(block)
        v += block.shape[0]
    sizes = np.array([(im.shape[1], im.shape[0]) for im in images], np.float64)
    return (
        np.ascontiguousarray(np.concatenate(blocks, axis=0)),
        np.array(offsets, np.float64),
        sizes,
    )


#: Texture sets whose packed texels a process keeps (a batch worker renders one face for
#: many lines, a few at most).
TEXEL_CACHE = 4


def packed_texels(paths: tuple) -> tuple[np.ndarray, int, int, np.ndarray, np.ndarray]:
    """The textures at ``paths`` as the pixel loops read them — ``(texels, atlas width, atlas
    height, v_offset per texture, (width, height) per texture)`` — read, decoded and packed
    once per process while the files stay as they are (the same paths, modification times and
    sizes): a renderer made for each clip of a batch does not decode the same images and pack
    the same 2 MB again.  The arrays are shared: nobody writes them."""
    try:
        key = tuple((os.fspath(p), os.stat(p).st_mtime_ns, os.stat(p).st_size) for p in paths)
    except OSError:
        key = ()  # a missing texture: load_atlas says which, uncached
    if not key:
        return _pack(tuple(paths))
    return _packed(key)


@functools.lru_cache(maxsize=TEXEL_CACHE)
def _packed(
    key: tuple[tuple[str, int, int], ...],
) -> tuple[np.ndarray, int, int, np.ndarray, np.ndarray]:
    return _pack(tuple(path for path, _, _ in key))


def _pack(paths: tuple) -> tuple[np.ndarray, int, int, np.ndarray, np.ndarray]:
    atlas, offsets, tex_sizes = load_atlas(paths)
    texels = scanline.pack_texels(np.clip(np.round(atlas), 0, 255).astype(np.uint8))
    return texels, atlas.shape[1], atlas.shape[0], offsets, tex_sizes


class TextureRasterizer:
    """Holds the frame and the atlas between frames; see the module docstring."""

    def __init__(
        self,
        triangles: np.ndarray,
        uv: np.ndarray,
        triangle_texture: np.ndarray,
        layers: list[np.ndarray],
        textures: tuple,
        size: tuple[int, int],
        background: tuple[int, int, int] = (0, 0, 0),
        edge_triangles: np.ndarray | None = None,
    ) -> None:
        """``edge_triangles``: the lip triangles that border the interior (layer 0); with them
        the inner lip line is softened (see the module docstring)."""
        if len(layers) < 2:
            raise ValueError("need at least the interior and the skin layer")
        self.triangles = np.asarray(triangles, np.int64)
        self.layers = [np.asarray(i, np.int64) for i in layers]
        self.size = size
        self.texels, self.atlas_w, self.atlas_h, offsets, tex_sizes = packed_texels(textures)
        # texture fractions → atlas pixels
        uv = np.array(uv, dtype=np.float64) * tex_sizes[triangle_texture][:, None, :]
        uv[:, :, 1] += offsets[triangle_texture][:, None]
        self.uv = uv
        w, h = size
        self.background = np.array(background, np.uint8)
        self.frame = np.empty((h, w, 3), np.uint8)
        self.prev: np.ndarray | None = None
        n_tri = len(self.triangles)
        self.interior = self.layers[0]
        self.back = self.layers[1:-1]
        self.front = np.concatenate([self.layers[0], self.layers[-1]])
        # nodes on the outline of what the front layers cover (the frame's edge, for the
        # shipped and fitted faces): while they stay, the covered region stays
        edges = np.sort(self.triangles[self.front][:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
        unique, count = np.unique(edges, axis=0, return_counts=True)
        self.outline = np.unique(unique[count == 1])
        self.is_front = np.zeros(n_tri, bool)
        self.is_front[self.front] = True
        self.is_interior = np.zeros(n_tri, bool)
        self.is_interior[self.interior] = True
        self.is_back = np.zeros(n_tri, bool)
        for idx in self.back:
            self.is_back[idx] = True
        # teeth and tongue, back to front; every layer back to front for the painter
        self.back_all = np.concatenate([np.zeros(0, np.int64), *self.back])
        self.painter_order = np.concatenate(self.layers)
        self.coef = np.zeros((n_tri, 2, 3))
        self.is_mouth = np.zeros(n_tri, bool)  # interior + lips: redrawn together, softened
        self.soften = edge_triangles is not None and len(edge_triangles) > 0
        if self.soften:
            self.is_mouth[np.asarray(edge_triangles, np.int64)] = True
            self.is_mouth[self.interior] = True

    def reset(self) -> None:
        """Forget the cached frame: the next render redraws everything."""
        self.prev = None

    # -- frames ------------------------------------------------------------------------------
    def render(self, xy: np.ndarray) -> np.ndarray:
        """Render node positions ``xy`` (N, 2) already in output pixels; returns the internal
        frame (callers copy)."""
        tri_xy = xy[self.triangles]
        if self.prev is None:
            moved_t = np.ones(len(self.triangles), bool)
        else:
            moved_n = np.any(xy != self.prev, axis=1)
            if not moved_n.any():
                return self.frame
            if moved_n[self.outline].any():  # what the mesh covers changed: start afresh
                self.prev = None
                moved_t = np.ones(len(self.triangles), bool)
            else:
                moved_t = moved_n[self.triangles].any(axis=1)
        if (moved_t & self.is_back).any():
            moved_t = moved_t | self.is_interior  # teeth moved: redraw what shows them
        if self.soften and (moved_t & self.is_mouth).any():
            moved_t = moved_t | self.is_mouth  # the blend must start from fresh pixels
        moved = np.flatnonzero(moved_t)
        scanline.affine_maps(tri_xy, self.uv, moved, self.coef)
        # a turned-over front triangle breaks the tiling: draw this frame and the next whole
        if scanline.turned_over(tri_xy, self.front):
            self._painter(tri_xy)
            self.prev = None
            return self.frame
        clear = self.prev is None
        self.prev = xy.copy()
        self._draw_front(tri_xy, moved[self.is_front[moved]], clear)
        return self.frame

    def _draw_front(self, tri_xy: np.ndarray, tris: np.ndarray, clear: bool) -> None:
        """Repaint the pixels of front triangles ``tris`` (and what shows through them), on
        the background when ``clear``."""
        scanline.draw_front(
            self.frame,
            tri_xy,
            self.coef,
            tris,
            self.is_interior,
            self.is_mouth,
            self.back_all,
            self.texels,
            self.atlas_w,
            self.atlas_h,
            self.soften,
            self.background,
            clear,
        )

    def _painter(self, tri_xy: np.ndarray) -> None:
        """Whole frame, back to front, every layer (used when the tiling cannot be trusted)."""
        scanline.draw_painter(
            self.frame,
            tri_xy,
            self.coef,
            self.painter_order,
            self.background,
            self.texels,
            self.atlas_w,
            self.atlas_h,
        )
