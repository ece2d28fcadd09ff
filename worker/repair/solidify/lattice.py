"""The body-centred cubic lattice manifold3d's level set samples, and the field on it.

``Manifold.level_set`` calls the field once per lattice point, from Python: a corner grid
``origin + spacing·i`` (i in [0, size)) and a centre grid ``origin + spacing·(i − ½)`` (i in
[0, size]), with ``size = ⌊extent / edge + 1⌋`` and ``spacing = extent / (size − 1)`` per axis
(manifold's ``sdf.cpp``). The field is computed here for all of them at once with numpy; the
callable handed to manifold only looks values up (``lookup``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from worker.repair.solidify.distance import SurfaceDistance

# The field is clipped to this many spacings either side of the offset: both ends of a lattice
# edge that crosses it (at most one spacing long) keep their exact values.
BAND_SPACINGS = 1.0


@dataclass(frozen=True)
class Lattice:
    """The grids manifold derives from bounds lo, hi : (3,) float64 and an edge length: size :
    (3,) int64 corner points per axis, spacing : (3,) float64."""

    lo: np.ndarray
    hi: np.ndarray
    edge: float

    @property
    def size(self) -> np.ndarray:
        return np.maximum(((self.hi - self.lo) / self.edge + 1.0).astype(np.int64), 2)

    @property
    def spacing(self) -> np.ndarray:
        return (self.hi - self.lo) / (self.size - 1)

    @property
    def origin(self) -> np.ndarray:
        return self.lo

    @property
    def points(self) -> int:
        """Lattice points the level set evaluates: both grids."""
        return int(np.prod(self.size) + np.prod(self.size + 1))

    @property
    def bounds(self) -> list[float]:
        return [*map(float, self.lo), *map(float, self.hi)]

    def axes(self, centre: bool) -> list[np.ndarray]:
        """The coordinates of one grid along each axis, as manifold computes them."""
        if centre:
            return [self.origin[a] + self.spacing[a] * (np.arange(self.size[a] + 1) - 0.5) for a in range(3)]
        return [self.origin[a] + self.spacing[a] * np.arange(self.size[a], dtype=np.float64) for a in range(3)]


@dataclass(frozen=True)
class Field:
    """The level-set field on both grids (positive inside): corner (size) and centre (size + 1)
    arrays, float64; ``band`` counts the points whose distance was measured exactly."""

    corner: np.ndarray
    centre: np.ndarray
    band: int


def offset_field(lattice: Lattice, distance: SurfaceDistance, offset: float, *, fill_enclosed: bool) -> Field:
    """offset − (distance to the surface), clipped to ±BAND_SPACINGS spacings.

    fill_enclosed : points farther than ``offset`` from the surface that cannot be reached from
        the lattice's boundary without coming closer are inside too (the wrap: cavities filled).
    """
    clamp = BAND_SPACINGS * float(lattice.spacing.max())
    (corner, band_c), (centre, band_m) = (_values(lattice, distance, offset, clamp, c) for c in (False, True))
    if fill_enclosed:
        corner, centre = _fill_enclosed(corner, centre, fill=clamp)
    return Field(corner, centre, band_c + band_m)


def _values(lattice: Lattice, distance: SurfaceDistance, offset: float, clamp: float,
            centre: bool) -> tuple[np.ndarray, int]:
    """One grid's field and how many of its points were measured exactly.

    A distance transform to the grid points that hold a surface sample bounds each point's
    distance d within e − r − delta ≤ d ≤ e + r (e: the transform, r: half a cell diagonal);
    only points where that leaves the clipped value open are measured.
    """
    axes = lattice.axes(centre)
    shape = tuple(len(a) for a in axes)
    cell = np.array([np.rint((distance.tree.data[:, a] - axes[a][0]) / lattice.spacing[a]) for a in range(3)])
    occupied = np.zeros(shape, dtype=bool)
    occupied[tuple(np.clip(cell.astype(np.int64).T, 0, np.array(shape) - 1).T)] = True
    e = ndimage.distance_transform_edt(~occupied, sampling=lattice.spacing)
    r = float(np.linalg.norm(lattice.spacing)) / 2
    field = np.where(e + r < offset - clamp, clamp, -clamp)
    exact = np.nonzero((e + r >= offset - clamp) & (e - r - distance.delta <= offset + clamp))
    pts = np.stack([axes[a][exact[a]] for a in range(3)], axis=1)
    field[exact] = np.clip(offset - distance(pts, offset + clamp), -clamp, clamp)
    return field, len(pts)


def _fill_enclosed(corner: np.ndarray, centre: np.ndarray, *, fill: float) -> tuple[np.ndarray, np.ndarray]:
    """Points outside the offset (field < 0) that the lattice boundary cannot reach through
    other such points get ``fill`` (inside). Reachability is flooded on the corner grid (6-
    neighbours); a centre point is reached when one of its eight corners is."""
    free = corner < 0
    labels, _ = ndimage.label(free)
    rim = np.unique(np.concatenate([labels[0].ravel(), labels[-1].ravel(), labels[:, 0].ravel(),
                                    labels[:, -1].ravel(), labels[:, :, 0].ravel(), labels[:, :, -1].ravel()]))
    outside = np.isin(labels, rim[rim > 0])
    padded = np.pad(outside, 1, constant_values=True)
    n = centre.shape
    reached = np.zeros(n, dtype=bool)
    for dx in (0, 1):
        for dy in (0, 1):
            for dz in (0, 1):
                reached |= padded[dx:dx + n[0], dy:dy + n[1], dz:dz + n[2]]
    return np.where(free & ~outside, fill, corner), np.where((centre < 0) & ~reached, fill, centre)


def lookup(lattice: Lattice, field: Field) -> Callable[[float, float, float], float]:
    """The callable for ``Manifold.level_set``: the field's value at a lattice point, by index.

    Doubled coordinates + 1 are odd on the corner grid and even on the centre grid.
    """
    sx, sy, sz = map(float, 2.0 / lattice.spacing)
    # (x − origin)·2/spacing is within rounding of an integer ≥ −1; + 1.5 and truncation round it, + 1
    bx, by, bz = (1.5 - float(o) * s for o, s in zip(lattice.origin, (sx, sy, sz), strict=True))
    _, cy, cz = map(int, field.corner.shape)
    _, my, mz = map(int, field.centre.shape)
    corner = np.ascontiguousarray(field.corner).reshape(-1).data  # a memoryview: Python floats, fast
    centre = np.ascontiguousarray(field.centre).reshape(-1).data

    def value(x: float, y: float, z: float) -> float:
        i, j, k = int(x * sx + bx), int(y * sy + by), int(z * sz + bz)
        if i & 1:
            return corner[((i >> 1) * cy + (j >> 1)) * cz + (k >> 1)]
        return centre[((i >> 1) * my + (j >> 1)) * mz + (k >> 1)]

    return value
