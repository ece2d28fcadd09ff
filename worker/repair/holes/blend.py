"""A dropped plane and the blend from it down to a circle off its plane, filled as one patch.

When a CAD exporter drops a planar face together with the smooth blend (a fillet, a B-spline
round) that joined it to a curved face inside it (a spherical dimple, a hole's wall), two loops
are left: the plane's outer loop and, off its plane, the circle where the blend met the curved
face. A disc on each would leave the dimple or the hole covered twice (a pocket of no volume, or
the hole filled in). The blend is rebuilt as a surface of revolution about the circle's axis whose
profile is the circular arc that leaves the circle tangent to the curved face beside it and
meets the plane tangent to it (the round a fillet makes); the plane is filled between the outer
loop and the arc's top circle. The same holds turned inside out: a plane dropped with the fillet
that rounded its outer edge into a wall (a cylinder's or a boss's top) leaves the wall's top
circle and, inside it on the plane, the loop of a hole or a dimple in the plane; the arc then
turns in from the circle, and the plane is filled between its top circle and the inner loop.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from worker.repair.geometry import loop_edge_lengths
from worker.repair.holes.band_fit import loop_circle
from worker.repair.holes.context import Fill, FillContext
from worker.repair.holes.edges import existing_pairs
from worker.repair.holes.loops import LoopPoints, fit_tolerance
from worker.repair.holes.on_surface import curved_surroundings
from worker.repair.holes.patch import patch_developed
from worker.repair.holes.planar import flat_loops, seamed_polygon
from worker.repair.holes.polygon2d import inside
from worker.repair.holes.surface_fit import fit_surface
from worker.repair.holes.surfaces import SurfaceFit, unit
from worker.repair.tolerances import TUBE_MAX_LOOPS

# The blend's tangent at the circle must rise towards the plane at least this steeply (radians;
# a flatter one meets the plane too far out to be told from noise) and spread this little
# around the circle (the curved face beside it is coaxial with the circle).
_MIN_RISE = np.radians(10.0)
_MAX_SPREAD = np.radians(2.0)
# Rows of the blend's profile: about one per loop edge length along the arc, within these bounds.
_ROWS = (2, 24)


def blend_candidates(
    vertices: np.ndarray, loops: Sequence[np.ndarray], skip: np.ndarray, min_vertices: int
) -> list[tuple[int, int]]:
    """Pairs (outer, inner) of loops that may bound a dropped plane and a blend: the outer loop
    planar, the inner one of a smaller area off its plane (by less than the outer's size), its
    plane parallel, running the other way, inside the outer one seen along the normal, and no
    other loop there (no other face dropped in between, whose loops the planar fills take).
    Loops in ``skip`` are filled already."""
    flat, pts, normal, size, tol = _flat_loops(vertices, loops, skip, min_vertices)
    if len(flat) < 2 or len(flat) > TUBE_MAX_LOOPS:
        return []
    centre = np.stack([p.mean(axis=0) for p in pts])
    lo, hi = np.stack([p.min(axis=0) for p in pts]), np.stack([p.max(axis=0) for p in pts])
    extent = np.linalg.norm(hi - lo, axis=1)
    depth = np.abs(np.einsum("ijk,ik->ij", centre[None] - centre[:, None], normal))  # [o, i]
    o_, i_ = np.nonzero(
        (normal @ normal.T < -1 + 1e-6) & (size[None] < size[:, None])
        & (depth > 10 * tol[:, None]) & (depth < extent[:, None])
    )
    reach = (depth[o_, i_] + tol[o_])[:, None]  # the inner loop's box within the outer's, grown by this
    within = (lo[i_] >= lo[o_] - reach).all(axis=1) & (hi[i_] <= hi[o_] + reach).all(axis=1)
    firsts = np.array([lp[0] if len(lp) else -1 for lp in loops])
    pairs = []
    for o, i in zip(o_[within].tolist(), i_[within].tolist(), strict=True):
        e = np.linalg.svd(np.eye(3) - np.outer(normal[o], normal[o]))[0][:, :2]
        outer_2d = pts[o] @ e
        if not inside(outer_2d, pts[i] @ e).all():
            continue
        others = np.delete(firsts, [flat[o], flat[i]])
        q = vertices[others[others >= 0]]
        near = np.abs((q - pts[o][0]) @ normal[o]) <= 2 * depth[o, i]
        if not inside(outer_2d, q[near] @ e).any():
            pairs.append((flat[o], flat[i]))
    return pairs


def _flat_loops(
    vertices: np.ndarray, loops: Sequence[np.ndarray], skip: np.ndarray, min_vertices: int
) -> tuple[list[int], list[np.ndarray], np.ndarray, np.ndarray, np.ndarray]:
    """The ``flat_loops`` not in ``skip`` of ``min_vertices`` or more distinct vertices: (ids,
    points, unit normals (q, 3), areas (q,), tolerances (q,))."""
    ring = LoopPoints.of(loops)
    try_ = ~np.asarray(skip, dtype=bool) & (ring.length >= min_vertices) & ~ring.repeated()
    rows = flat_loops(vertices, loops, try_)
    return ([q[0] for q in rows], [q[1] for q in rows], np.array([q[2] for q in rows]).reshape(-1, 3),
            np.array([q[3] for q in rows]), np.array([q[5] for q in rows]))


def fill_blend(ctx: FillContext, outer: np.ndarray, inner: np.ndarray, first_new: int) -> tuple[Fill, Fill] | None:
    """The plane of ``outer`` and the blend down to the circle ``inner`` (a pair of
    ``blend_candidates``) as one patch on ``outer``, a face-less fill for ``inner``; or, when the
    loops do not give that, the plane of ``inner`` and the blend from it out and down to the
    circle ``outer`` (a rounded edge: a fillet from a boss's or a cylinder's wall into its top,
    dropped with the top around a hole or a dimple); None when neither is given."""
    return _blended(ctx, outer, inner, first_new, plane_outside=True) or _blended(
        ctx, outer, inner, first_new, plane_outside=False
    )


def _blended(
    ctx: FillContext, outer: np.ndarray, inner: np.ndarray, first_new: int, *, plane_outside: bool
) -> tuple[Fill, Fill] | None:
    """``fill_blend`` with the plane's loop ``outer`` and the blend's circle ``inner``
    (``plane_outside``), or the other way round: the blend then turns in from its circle."""
    flat, rim = (outer, inner) if plane_outside else (inner, outer)
    tol_o, tol_i = fit_tolerance(ctx.vertices[flat]), fit_tolerance(ctx.vertices[rim])
    plane = fit_surface(ctx.vertices[flat], tol_o, kinds=("plane",)) if tol_o > 0 else None
    circle = loop_circle(ctx.vertices[rim])
    if plane is None or circle is None or circle.residual > tol_i or abs(circle.normal @ plane.axis) < 1 - 1e-6:
        return None
    up = plane.axis * np.sign((plane.origin - circle.centre) @ plane.axis)  # towards the plane
    depth = float((plane.origin - circle.centre) @ up)
    beside = curved_surroundings(ctx, rim, tol_i)
    if beside is None:
        return None
    side = 1.0 if plane_outside else -1.0  # the blend runs out from its circle, or in
    rise = _rise_angle(ctx, rim, beside, circle.centre, up, side)
    if rise is None:
        return None
    ring = _blend_rings(ctx.vertices[rim], circle.centre, up, depth, rise, side)
    if ring is None:
        return None
    n, rows = len(rim), len(ring) // len(rim)
    band = _band_faces(rim, first_new + np.arange(len(ring)).reshape(rows, n))
    top = first_new + (rows - 1) * n + np.arange(n)
    gap = np.full((first_new - len(ctx.vertices), 3), np.nan)  # earlier fills' points: no loop here uses them
    aug = replace(ctx, vertices=np.concatenate([ctx.vertices, gap, ring]))
    made = _plane_patch(aug, plane, outer if plane_outside else top, top if plane_outside else inner, first_new + len(ring))
    if made is None:
        return None
    faces, points, note = made
    where = "down to an inner circle" if plane_outside else "out and down to an outer circle"
    about = (
        f"plane with a blend {where} (radius {circle.radius:.4g}, {depth:.3g} off the plane,"
        f" leaving it at {np.degrees(rise):.3g}° beside a {beside.kind})"
    )
    partner = Fill(inner, np.empty((0, 3), np.int64), np.empty((0, 3)), "dp_refined_faces", f"{about}: filled with its outer loop")
    fill = Fill(outer, np.concatenate([band, faces]), np.concatenate([ring, points]), "dp_refined_faces",
                about + (f"; {note}" if note else ""))
    return fill, partner


def _rise_angle(
    ctx: FillContext, loop: np.ndarray, beside: SurfaceFit, centre: np.ndarray, up: np.ndarray, side: float
) -> float | None:
    """The angle above the radial direction (outward for ``side`` 1, inward for -1) at which the
    surface ``beside`` the loop, continued across it, leaves the loop (the same all around within
    ``_MAX_SPREAD``, and at least ``_MIN_RISE`` towards the plane); None otherwise."""
    p = ctx.vertices[loop]
    d = p - centre
    radial = side * unit(d - np.outer(d @ up, up))
    normal = beside.normals(p)
    tangent = np.stack([normal @ up, -np.einsum("ij,ij->i", normal, radial)], axis=1)  # (radial, up) parts
    q = ctx.vertices[np.setdiff1d(np.unique(ctx.mesh.faces_around(loop)), loop)] - centre
    reach = (_radius_height(q, up).mean(axis=0) - _radius_height(d, up).mean(axis=0)) * [side, 1.0]  # to the faces beside
    tangent *= -np.sign(tangent @ reach)[:, None]  # continued across the loop: away from those faces
    angle = np.arctan2(tangent[:, 1], tangent[:, 0])
    if np.ptp(angle) > _MAX_SPREAD or not _MIN_RISE <= angle.mean() <= np.pi - _MIN_RISE:
        return None
    return float(angle.mean())


def _radius_height(d: np.ndarray, up: np.ndarray) -> np.ndarray:
    """(k, 2) distance from the axis ``up`` and height along it of the offsets d (k, 3)."""
    h = d @ up
    return np.column_stack([np.linalg.norm(d - np.outer(h, up), axis=1), h])


def _blend_rings(
    p: np.ndarray, centre: np.ndarray, up: np.ndarray, depth: float, rise: float, side: float
) -> np.ndarray | None:
    """The new vertices of the blend, rows of len(p) from the loop ``p`` (excluded) up to the
    plane ``depth`` above it (the last row): each loop vertex swept along the arc that leaves it
    at ``rise`` above the radial (outward for ``side`` 1, inward for -1) and turns to meet the
    plane level, tangent to it. None if the arc would pass the axis."""
    radius = depth / (1 - np.cos(rise))
    d = p - centre
    radial = side * unit(d - np.outer(d @ up, up))
    r0 = float(_radius_height(d, up)[:, 0].mean())
    # the arc's farthest towards the axis: back first (a rise past the vertical), or in to the plane
    toward_axis = radius * (1 - np.sin(rise)) * (rise > np.pi / 2) if side > 0 else radius * np.sin(rise)
    if r0 - toward_axis <= 0:
        return None
    step = float(loop_edge_lengths(p).mean())
    rows = int(np.clip(np.ceil(radius * rise / max(step, 1e-300)), *_ROWS))
    phi = rise * (1 - np.arange(1, rows + 1) / rows)
    out_r, out_h = radius * (np.sin(rise) - np.sin(phi)), radius * (np.cos(phi) - np.cos(rise))
    out_h[-1] = depth
    top_h = float(((p - centre) @ up).mean()) + depth  # the plane's height above the centre
    ring = p[None] + out_r[:, None, None] * radial[None] + out_h[:, None, None] * up
    ring[-1] += np.outer(top_h - (ring[-1] - centre) @ up, up)  # exactly on the plane
    return ring.reshape(-1, 3)


def _band_faces(loop: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """Triangles between the loop and the rows (k, n) of new vertex ids swept from it, using
    the loop's edges reversed (the fill's orientation) and each row's the way the loop runs."""
    rings = np.concatenate([loop[None], rows])
    a, b = rings[:-1], np.roll(rings[:-1], -1, axis=1)
    c, d = rings[1:], np.roll(rings[1:], -1, axis=1)
    return np.concatenate([np.stack([b, a, c], -1).reshape(-1, 3), np.stack([b, c, d], -1).reshape(-1, 3)])


def _plane_patch(ctx: FillContext, plane: SurfaceFit, outer: np.ndarray, top: np.ndarray, first_new: int):
    """The flat patch between ``outer`` and the blend's top row ``top`` (an inner loop of new
    vertices, in ``ctx.vertices``): ``patch_developed`` of the two joined by a seam."""
    polygon = seamed_polygon(ctx.vertices, plane, [outer, top])
    if polygon is None:
        return None
    if not inside(plane.to_plane(ctx.vertices[outer]), plane.to_plane(ctx.vertices[top])).all():
        return None
    old = np.flatnonzero(polygon < ctx.mesh.nv)  # input vertices
    existing = old[existing_pairs(ctx.mesh, polygon[old])]
    uv = plane.to_plane(ctx.vertices[polygon])
    return patch_developed(ctx, plane, polygon, uv, existing, first_new=first_new, allow_clashes=False)
