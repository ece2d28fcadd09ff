"""The hole reports: what each fill closed, with its loop's size and place, and the holes found but not filled."""

from __future__ import annotations

import numpy as np

from worker.repair.geometry import corner_areas, loop_perimeters
from worker.repair.holes.context import Fill
from worker.repair.report import HoleReport


def fill_area(verts: np.ndarray, fill: Fill, first_new: int) -> float:
    """Total area of a fill's triangles; indices >= first_new are the fill's own new points."""
    if len(fill.faces) == 0:
        return 0.0
    old = fill.faces < first_new
    t = np.empty(fill.faces.shape + (3,))
    t[old] = verts[fill.faces[old]]
    t[~old] = fill.points[fill.faces[~old] - first_new]
    return float(corner_areas(t).sum())


def hole_report(hole_id: int, verts: np.ndarray, fill: Fill, area: float) -> HoleReport:
    loop = fill.loop
    pts = verts[loop] if len(loop) else np.zeros((1, 3))
    perimeter = float(loop_perimeters(pts)) if len(loop) > 1 else 0.0
    return HoleReport(
        id=hole_id,
        vertices=len(loop),
        perimeter=perimeter,
        fill_area=area,
        triangles_added=len(fill.faces),
        vertices_added=len(fill.points),
        method=fill.method,
        centroid=tuple(float(x) for x in pts.mean(axis=0)),
        bbox_min=tuple(float(x) for x in pts.min(axis=0)),
        bbox_max=tuple(float(x) for x in pts.max(axis=0)),
        note=fill.note,
    )


def detected_hole_report(hole_id: int, vertices: np.ndarray, loop: np.ndarray) -> HoleReport:
    """The report of a hole found but not filled (analysis only)."""
    p = vertices[loop]
    return HoleReport(
        id=hole_id, vertices=len(loop), perimeter=float(loop_perimeters(p)), fill_area=0.0, triangles_added=0,
        centroid=tuple(p.mean(axis=0)), bbox_min=tuple(p.min(axis=0)), bbox_max=tuple(p.max(axis=0)),
        note="detected only (analyze)",
    )
