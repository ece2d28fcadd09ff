"""A z-buffer on numpy: the nearest face at every pixel centre, with no loop over faces.

Each face is cut into one horizontal span per pixel row it crosses; the spans expand into
pixels (one ``np.repeat``), each with the depth of the face's plane there, and the nearest
wins (``np.minimum.at``). Work is proportional to the rows crossed plus the pixels covered,
so long slivers (CAD triangulations) cost what they cover, not their bounding box.
Pixel (i, j) covers [j, j+1) × [i, i+1) and is sampled at its centre.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Pixels expanded per batch: bounds the temporary arrays (about 60 bytes each).
_BATCH_PIXELS = 1 << 21


@dataclass(frozen=True)
class Raster:
    """face : (h, w) int64, the nearest face at each pixel (-1: none); depth : (h, w) float64 (inf: none)."""

    face: np.ndarray
    depth: np.ndarray


def rasterize(xy: np.ndarray, depth: np.ndarray, faces: np.ndarray, shape: tuple[int, int]) -> Raster:
    """Rasterize triangles given in pixel coordinates.

    xy : (n, 2) float64, x right and y down, in pixels; depth : (n,) float64, smaller is nearer;
    faces : (m, 3) int64; shape : (h, w). Faces with no area on screen (seen edge-on) cover no pixel.
    """
    h, w = shape
    zbuf = np.full(h * w, np.inf)
    fbuf = np.full(h * w, -1, dtype=np.int64)
    if len(faces) == 0:
        return Raster(fbuf.reshape(h, w), zbuf.reshape(h, w))
    p = xy[faces]  # (m, 3, 2)
    z = depth[faces]  # (m, 3)
    a, b, c = p[:, 0], p[:, 1], p[:, 2]
    area2 = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    xmin, xmax = _min3(a[:, 0], b[:, 0], c[:, 0]), _max3(a[:, 0], b[:, 0], c[:, 0])
    y0 = np.maximum(np.ceil(_min3(a[:, 1], b[:, 1], c[:, 1]) - 0.5), 0)
    y1 = np.minimum(np.floor(_max3(a[:, 1], b[:, 1], c[:, 1]) - 0.5), h - 1)
    keep = (np.abs(area2) > 1e-12) & (y1 >= y0) & (xmax >= 0.5) & (xmin <= w - 0.5)
    ids = np.flatnonzero(keep)
    if len(ids) == 0:
        return Raster(fbuf.reshape(h, w), zbuf.reshape(h, w))
    # depth plane z = gx·x + gy·y + g0 of each face (Cramer on the three corners)
    pa, pb, pc, za, zb, zc, ar = a[ids], b[ids], c[ids], z[ids, 0], z[ids, 1], z[ids, 2], area2[ids]
    gx = ((zb - za) * (pc[:, 1] - pa[:, 1]) - (zc - za) * (pb[:, 1] - pa[:, 1])) / ar
    gy = ((zc - za) * (pb[:, 0] - pa[:, 0]) - (zb - za) * (pc[:, 0] - pa[:, 0])) / ar
    g0 = za - gx * pa[:, 0] - gy * pa[:, 1]
    zlo, zhi = _min3(za, zb, zc), _max3(za, zb, zc)  # clamp: the plane of a sliver extrapolates badly
    rows = (y1[ids] - y0[ids] + 1).astype(np.int64)
    corners = p[ids]
    # batches of faces whose bounding boxes (an upper bound of their pixels) fit the budget
    boxes = np.cumsum(rows * np.minimum(np.ceil(xmax[ids] - xmin[ids]) + 1, w).astype(np.int64))
    start = 0
    while start < len(ids):
        stop = max(int(np.searchsorted(boxes, (boxes[start - 1] if start else 0) + _BATCH_PIXELS, "right")),
                   start + 1)
        _spans(corners[start:stop], rows[start:stop], y0[ids[start:stop]], ids[start:stop],
               gx[start:stop], gy[start:stop], g0[start:stop], zlo[start:stop], zhi[start:stop], w, zbuf, fbuf)
        start = stop
    return Raster(fbuf.reshape(h, w), zbuf.reshape(h, w))


def _spans(corners: np.ndarray, rows: np.ndarray, y0: np.ndarray, face_ids: np.ndarray, gx: np.ndarray,
           gy: np.ndarray, g0: np.ndarray, zlo: np.ndarray, zhi: np.ndarray, w: int,
           zbuf: np.ndarray, fbuf: np.ndarray) -> None:
    """The rows of a batch of faces → their spans → their pixels, merged into the buffers."""
    local = np.repeat(np.arange(len(rows)), rows)  # the face of each (face, row) pair
    first = np.cumsum(rows) - rows
    y = y0[local] + (np.arange(len(local)) - first[local])
    yc = y + 0.5
    cx = corners[local, :, 0]  # (r, 3)
    cy = corners[local, :, 1]
    lo = np.full(len(local), np.inf)
    hi = np.full(len(local), -np.inf)
    for i, j in ((0, 1), (1, 2), (2, 0)):  # the three edges
        ya, yb, xa, xb = cy[:, i], cy[:, j], cx[:, i], cx[:, j]
        crosses = (np.minimum(ya, yb) <= yc) & (yc <= np.maximum(ya, yb)) & (ya != yb)
        t = np.divide(yc - ya, yb - ya, out=np.zeros_like(yc), where=crosses)
        x = np.where(crosses, xa + t * (xb - xa), np.nan)
        lo = np.fmin(lo, x)
        hi = np.fmax(hi, x)
    xs = np.maximum(np.ceil(lo - 0.5), 0)
    xe = np.minimum(np.floor(hi - 0.5), w - 1)
    width = np.where(np.isfinite(xs) & np.isfinite(xe) & (xe >= xs), xe - xs + 1, 0).astype(np.int64)
    span = np.flatnonzero(width)
    if len(span) == 0:
        return
    width, xs, face = width[span], xs[span], local[span]
    yc = yc[span]
    # depth at the span's first and last pixel centres (clamped: a sliver's plane extrapolates badly)
    z_first = np.clip(gx[face] * (xs + 0.5) + gy[face] * yc + g0[face], zlo[face], zhi[face])
    z_last = np.clip(gx[face] * (xs + width - 0.5) + gy[face] * yc + g0[face], zlo[face], zhi[face])
    step = (z_last - z_first) / np.maximum(width - 1, 1)
    base = y[span].astype(np.int64) * w + xs.astype(np.int64)
    total = int(width.sum())
    owner = np.repeat(np.arange(len(span)), width)
    offset = np.arange(total) - np.repeat(np.cumsum(width) - width, width)
    pix = base[owner] + offset
    zz = z_first[owner] + step[owner] * offset
    np.minimum.at(zbuf, pix, zz)
    win = np.flatnonzero(zz <= zbuf[pix])
    fbuf[pix[win]] = face_ids[face[owner[win]]]


def _min3(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    return np.minimum(np.minimum(a, b), c)  # elementwise: faster than a reduction over an axis of 3


def _max3(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    return np.maximum(np.maximum(a, b), c)
