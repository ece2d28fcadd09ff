"""Inner loops of the planar faces of a loop across several dropped faces (``multiface``): a
plate's face dropped with its edge face leaves the rims of its bolt holes as loops of their own,
which belong to the plate's face (as in ``planar``), not under discs of their own.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from worker.repair.holes.loops import LoopPoints, fit_tolerance
from worker.repair.holes.polygon2d import inside
from worker.repair.holes.surface_fit import plane_within
from worker.repair.holes.surfaces import SurfaceFit
from worker.repair.tolerances import TUBE_MIN_VERTICES


def inner_loops(
    verts: np.ndarray, fit: SurfaceFit, polygon: np.ndarray, inner: Sequence[np.ndarray], used: list[int], tol: float
) -> list[int]:
    """Which loops of ``inner`` (not ``used``) are inner loops of the planar region ``polygon``
    on ``fit``: on its plane within ``tol``, inside it and running the other way."""
    if fit.kind != "plane" or not len(inner):
        return []
    uv = fit.to_plane(verts[polygon])
    area = signed_area(uv)
    taken = []
    for q, lp in enumerate(inner):
        p = verts[lp]
        if q in used or fit.distance(p).max() > tol:
            continue
        inner_uv = fit.to_plane(p)
        if signed_area(inner_uv) * area < 0 and inside(uv, inner_uv).all():
            taken.append(q)
    return taken


def signed_area(uv: np.ndarray) -> float:
    return 0.5 * float(np.sum(uv[:, 0] * np.roll(uv[:, 1], -1) - np.roll(uv[:, 0], -1) * uv[:, 1]))


def across_with_inner(
    verts: np.ndarray, loops: Sequence[np.ndarray], skip: np.ndarray, low: int, high: int
) -> list[tuple[int, list[int]]]:
    """Loops of ``low`` to ``high`` vertices (none twice, not in ``skip``) that no plane fits, each
    with the planar loops of at least ``TUBE_MIN_VERTICES`` (a rim around something) within its
    box: they may run across several dropped faces, and the planar loops be inner loops of
    those: ``fill_across_faces`` is asked to close them together."""
    ring = LoopPoints.of(loops)
    ok = ~np.asarray(skip, dtype=bool) & (ring.length >= TUBE_MIN_VERTICES) & ~ring.repeated()
    if not ok.any():
        return []
    at = np.flatnonzero(ok)
    filled = np.flatnonzero(ring.length > 0)  # reduceat's segments run to the next start given
    pts = verts[ring.flat]
    where = np.searchsorted(filled, at)
    lo = np.minimum.reduceat(pts, ring.start[filled])[where]
    hi = np.maximum.reduceat(pts, ring.start[filled])[where]
    planar: dict[int, bool] = {}

    def is_planar(k: int) -> bool:
        if k not in planar:
            p = verts[loops[k]]
            planar[k] = plane_within(p, fit_tolerance(p))
        return planar[k]

    found = []
    for r in np.flatnonzero((ring.length[at] >= low) & (ring.length[at] <= high)).tolist():
        tol = fit_tolerance(verts[loops[at[r]]])
        if tol == 0 or is_planar(int(at[r])):
            continue
        within = np.flatnonzero((lo >= lo[r] - tol).all(axis=1) & (hi <= hi[r] + tol).all(axis=1))
        flat = [int(at[w]) for w in within.tolist() if w != r and is_planar(int(at[w]))]
        if flat:
            found.append((int(at[r]), flat))
    return found
