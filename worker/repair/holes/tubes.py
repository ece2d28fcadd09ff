"""Two loops bounding one band all around a cylinder or cone (or a groove's torus, ``grooves``),
filled as one patch."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from worker.repair.geometry import cross_rows, loop_edge_lengths, ranges
from worker.repair.holes.band_fit import Circle, band_surface, loop_circle
from worker.repair.holes.context import Fill, FillContext
from worker.repair.holes.edges import existing_pairs
from worker.repair.holes.grooves import TorusBand, groove_torus
from worker.repair.holes.loops import LoopPoints, cyclic_successors, fit_tolerance
from worker.repair.holes.on_surface import curved_surroundings
from worker.repair.holes.patch import patch_developed
from worker.repair.holes.rims import runs_away_from_band
from worker.repair.holes.surfaces import SurfaceFit
from worker.repair.tolerances import (
    BAND_CLEARANCE,
    TUBE_MAX_LENGTH,
    TUBE_MAX_LOOPS,
    TUBE_MAX_SIZE_RATIO,
    TUBE_MAX_TILT,
    TUBE_MIN_VERTICES,
)

# Two circles count as off one axis only beyond this many fit tolerances (a cylinder or cone
# through them passes within one tolerance of every point, so even loosely coaxial ones are fitted).
_COAXIAL_SLACK = 100.0
# ``too_tilted``'s bound on the eccentricity of a loop's section is widened this many times (its
# premise, evenly spread points, holds only roughly), and it is asked only of loops whose points
# leave no angular gap about their centre wider than this.
_TILT_SLACK = 2.0
_TILT_MAX_GAP = np.pi / 4


def tube_candidates(ctx: FillContext, loops: Sequence[np.ndarray]) -> list[tuple[int, int]]:
    """Pairs (i, j) of loops that may bound one band all around a cylinder or cone (a CAD
    part's hole or boss whose whole curved face was dropped), nearest first: each loop's best
    plane is roughly perpendicular to the line between their centroids, their sizes compare,
    neither passes a vertex or a position twice (``pinched``), they share no vertex, and each
    goes once around that line, the opposite ways (``_wind_apart``: what the two rims of a band
    do) — decided for every pair at once —, and then, pair by pair, the band between them is
    empty (``band_occupied``: not two open ends of one tube, nor of two tubes in line) and they
    are no circles off one axis (``not_coaxial``). What is left is for the fits (``fill_tube``).
    """
    verts, max_dp = ctx.vertices, ctx.max_dp_vertices
    ids = [k for k, lp in enumerate(loops) if TUBE_MIN_VERTICES <= len(lp) and 2 * len(lp) + 2 <= max_dp]
    if len(ids) < 2 or len(ids) > TUBE_MAX_LOOPS:
        return []
    ring = LoopPoints.of([loops[k] for k in ids])
    centre = np.stack([verts[loops[k]].mean(axis=0) for k in ids])
    size = np.array([np.linalg.norm(np.ptp(verts[loops[k]], axis=0)) for k in ids])
    normal = np.stack(
        [
            np.linalg.svd(verts[loops[k]] - c, full_matrices=False)[2][2]
            for k, c in zip(ids, centre, strict=True)
        ]
    )
    gap = centre[None, :, :] - centre[:, None, :]
    dist = np.linalg.norm(gap, axis=2)
    with np.errstate(invalid="ignore", divide="ignore"):
        along = np.abs(np.einsum("ijk,ik->ij", gap, normal)) / dist
    limit = np.cos(TUBE_MAX_TILT)
    simple = ~ring.repeated() & ~ring.pinched(verts)
    ok = (
        (np.abs(normal @ normal.T) > limit)
        & (along > limit)
        & (along.T > limit)
        & (
            np.maximum(size[:, None], size[None])
            < TUBE_MAX_SIZE_RATIO * np.minimum(size[:, None], size[None])
        )
        & (dist < TUBE_MAX_LENGTH * np.maximum(size[:, None], size[None]))
        & simple[:, None]
        & simple[None, :]
    )
    a, b = np.nonzero(np.triu(ok, 1))
    keep = ~_share_vertex(ring, a, b, len(verts))
    a, b = a[keep], b[keep]
    keep = _wind_apart(verts, ring, centre, a, b)
    a, b = a[keep], b[keep]
    order = np.argsort(dist[a, b], kind="stable")
    circles: dict[int, Circle | None] = {}
    pairs = []
    for x, y in zip(a[order].tolist(), b[order].tolist(), strict=True):
        first, second = verts[loops[ids[x]]], verts[loops[ids[y]]]
        if band_occupied(ctx, first, second):
            continue
        for k, p in ((x, first), (y, second)):
            if k not in circles:
                circles[k] = loop_circle(p)
        tol = fit_tolerance(np.concatenate([first, second]))
        if not (not_coaxial(circles[x], circles[y], tol) or too_tilted(circles[x], circles[y], tol)):
            pairs.append((ids[x], ids[y]))
    return pairs


def _share_vertex(ring: LoopPoints, first: np.ndarray, second: np.ndarray, nv: int) -> np.ndarray:
    """(p,) bool: loops ``first[k]`` and ``second[k]`` of ``ring`` have a vertex in common."""
    keys = []
    for side in (first, second):
        at = ranges(ring.start[side], ring.start[side] + ring.length[side])
        keys.append(np.repeat(np.arange(len(side)), ring.length[side]) * nv + ring.flat[at])
    common = np.isin(keys[0], keys[1])
    return np.bincount(keys[0][common] // nv, minlength=len(first)) > 0


def _wind_apart(
    verts: np.ndarray, ring: LoopPoints, centre: np.ndarray, first: np.ndarray, second: np.ndarray
) -> np.ndarray:
    """(p,) bool: loops ``first[k]`` and ``second[k]`` of ``ring`` (centroids ``centre``) each
    go once around the line through their centroids, the opposite ways."""
    axis = centre[second] - centre[first]
    length = np.linalg.norm(axis, axis=1)
    apart = length > 0
    axis = axis / np.where(apart, length, 1.0)[:, None]
    e0 = cross_rows(axis, np.eye(3)[np.argmin(np.abs(axis), axis=1)])
    e0 /= np.maximum(np.linalg.norm(e0, axis=1), 1e-300)[:, None]
    e1 = cross_rows(axis, e0)
    turns = []
    for side in (first, second):
        count = ring.length[side]
        pair = np.repeat(np.arange(len(side)), count)
        d = verts[ring.flat[ranges(ring.start[side], ring.start[side] + count)]] - centre[first][pair]
        angle = np.arctan2(np.einsum("ij,ij->i", d, e1[pair]), np.einsum("ij,ij->i", d, e0[pair]))
        step = angle[cyclic_successors(count)] - angle
        wrapped = np.mod(step + np.pi, 2 * np.pi) - np.pi  # as np.unwrap turns a jump of π or more
        wrapped[(wrapped == -np.pi) & (step > 0)] = np.pi
        step = np.where(np.abs(step) < np.pi, step, wrapped)
        turns.append(np.bincount(pair, weights=step, minlength=len(side)) / (2 * np.pi))
    return apart & (np.abs(np.abs(turns[0]) - 1) < 0.01) & (np.abs(turns[0] + turns[1]) < 0.01)


def band_occupied(ctx: FillContext, first: np.ndarray, second: np.ndarray) -> bool:
    """Whether vertices that input faces use lie on the band between two loops (k, 3) — the
    surface from one to the other about the line through their centroids, within
    ``BAND_CLEARANCE`` of its radius and away from both ends: then it was not dropped (the
    walls of an open tube, or of two tubes in line, are there), and the costly cylinder and
    cone fits through both loops are skipped."""
    c0, c1 = first.mean(axis=0), second.mean(axis=0)
    axis = c1 - c0
    length = float(np.linalg.norm(axis))
    if not length > 0:
        return False
    axis /= length
    r0 = float(np.linalg.norm((first - c0) - np.outer((first - c0) @ axis, axis), axis=1).mean())
    r1 = float(np.linalg.norm((second - c0) - np.outer((second - c0) @ axis, axis), axis=1).mean())
    reach = (1 + 2 * BAND_CLEARANCE) * max(r0, r1)  # every point on the band is this near the axis segment
    d = ctx.vertices[ctx.mesh.used_in_box(ctx.vertices, np.minimum(c0, c1) - reach, np.maximum(c0, c1) + reach)] - c0
    t = (d @ axis) / length
    inside = np.flatnonzero((t > BAND_CLEARANCE) & (t < 1 - BAND_CLEARANCE))
    if len(inside) == 0:
        return False
    radial = np.linalg.norm(d[inside] - np.outer(d[inside] @ axis, axis), axis=1)
    expected = r0 + (r1 - r0) * t[inside]
    return bool((np.abs(radial - expected) <= BAND_CLEARANCE * np.maximum(expected, 1e-300)).any())


def not_coaxial(first: Circle | None, second: Circle | None, tol: float) -> bool:
    """Whether two loops whose ``loop_circle`` fits are ``first`` and ``second`` are circles (within
    ``tol``) that no cylinder or cone passes through: a circle on one is a section across its
    axis, so both would be centred on the axis, square to it. Loops that are not both circles
    are left to the fits."""
    if first is None or second is None or any(c.residual > tol for c in (first, second)):
        return False
    axis = second.centre - first.centre
    length = float(np.linalg.norm(axis))
    if not length > 0:
        return False
    slack = _COAXIAL_SLACK * tol
    off = [float(np.linalg.norm(np.cross(axis / length, c.normal))) * length for c in (first, second)]
    return max(off) > slack


def too_tilted(first: Circle | None, second: Circle | None, tol: float) -> bool:
    """Whether two loops that are circles only loosely (``not_coaxial`` asks for circles within
    ``tol``) are too square to a line from one centre to the other for a cylinder or cone to pass
    within ``tol`` of both: slanted tubes side by side, whose open ends lie in parallel planes.

    A plane at angle θ to the axis of a cylinder, or of a cone of half-angle α, cuts it in a conic
    of eccentricity e = sin θ / cos α ≥ sin θ, whose axes (a ≥ b) differ by a(1 − √(1 − e²)) ≥ a e²/2.
    A loop within ρ of a circle and within tol of the surface leaves them within 2(ρ + tol) of
    each other (the second harmonic of its distance from its centre, the points all around), so
    e ≤ √(4(ρ + tol)/a) (widened ``_TILT_SLACK`` times), bounding θ. The conic's centre lies on a
    cylinder's axis and off a cone's by a·g/(1 − g²), g = tan α tan θ ≤ e / cos θ; the circle's
    centre within ρ + tol of the conic's. So the line between the two centres is within
    asin((d₀ + d₁)/L) of the axis (dᵢ each centre's largest distance off it, L their distance),
    and each loop's normal within θᵢ of the axis.
    """
    if first is None or second is None or max(first.widest_gap, second.widest_gap) > _TILT_MAX_GAP:
        return False
    axis = second.centre - first.centre
    length = float(np.linalg.norm(axis))
    if not length > 0:
        return False
    tilt, off_axis = [], 0.0
    for c in (first, second):
        slack = c.residual + tol  # the conic's axes are within this of the circle's radius
        if not c.radius > slack:
            return False
        e = _TILT_SLACK * np.sqrt(4.0 * slack / (c.radius - slack))
        if not e < 1:
            return False
        theta = float(np.arcsin(e))
        g = e / np.cos(theta)
        if not g < 1:
            return False
        tilt.append(theta)
        off_axis += (c.radius + slack) * g / (1.0 - g * g) + slack
    if off_axis >= length:
        return False
    spread = float(np.arcsin(off_axis / length))
    square = [float(np.arccos(min(1.0, abs(float(axis @ c.normal)) / length))) for c in (first, second)]
    return any(angle > t + spread for angle, t in zip(square, tilt, strict=True))


def fill_tube(ctx: FillContext, first: np.ndarray, second: np.ndarray, first_new: int) -> tuple[Fill, Fill] | None:
    """One patch on the cylinder or cone through both loops (``band_surface``; a pair of
    ``tube_candidates``), or on the torus of a groove in place of the cone (``groove_torus``), when each goes once around its axis the opposite way (the two
    boundaries of a band) and neither is a cut across a curved surface that its surroundings
    continue into the band (``runs_away_from_band``: not a wall beyond a dropped chamfer); None
    otherwise. The band is cut open along a seam from a vertex of one loop to the vertex of the
    other nearest in angle, developed (a strip for a cylinder, an annulus sector for a cone) and
    filled as ``patch_developed``. Returns the fill (faces of both loops) for ``first`` and a
    face-less one for ``second``.
    """
    pts = ctx.vertices[np.concatenate([first, second])]
    tol = fit_tolerance(pts)
    band = band_surface(ctx.vertices[first], ctx.vertices[second], tol) if tol > 0 else None
    if band is None:
        return None
    cone, distance = band
    fit: SurfaceFit | TorusBand = (groove_torus(ctx, first, second, tol) if cone.kind == "cone" else None) or cone
    turns = []
    for loop in (first, second):
        step = np.diff(np.unwrap(fit.azimuth(ctx.vertices[np.append(loop, loop[0])])))
        turns.append(step.sum() / (2 * np.pi))
    if not (abs(abs(turns[0]) - 1) < 1e-6 and abs(turns[0] + turns[1]) < 1e-6):
        return None
    a_loop, b_loop = (first, second) if turns[0] > 0 else (second, first)  # a_loop turns +2π
    theta_a = np.unwrap(fit.azimuth(ctx.vertices[np.append(a_loop, a_loop[0])]))
    theta_b = fit.azimuth(ctx.vertices[b_loop])
    j0 = int(np.argmin(np.abs(np.angle(np.exp(1j * (theta_b - theta_a[0]))))))
    b_loop = np.roll(b_loop, -j0)
    theta_b = np.unwrap(fit.azimuth(ctx.vertices[np.append(b_loop, b_loop[0])]))
    theta_b += theta_a[-1] - theta_b[0] + np.angle(np.exp(1j * (theta_b[0] - theta_a[-1])))
    polygon, angle, seam = _cut_open(ctx, fit, a_loop, b_loop, theta_a, theta_b)
    nv = len(ctx.vertices)
    ext = replace(ctx, vertices=np.concatenate([ctx.vertices, seam]))
    mid = 0.5 * (angle.min() + angle.max())
    developed = fit.turned(mid)
    uv = developed.to_plane(ext.vertices[polygon], angle - mid)
    kept = np.flatnonzero(polygon < nv)
    existing = kept[existing_pairs(ctx.mesh, polygon[kept])]
    patch = patch_developed(ext, developed, polygon, uv, existing, first_new=nv + len(seam), allow_clashes=False)
    if patch is None:
        return None
    faces, points, note = patch
    faces = np.where(faces >= nv, faces - nv + first_new, faces)
    points = np.concatenate([seam, points])
    for loop, other in ((first, second), (second, first)):  # a hole in a curved surface (a sphere's two opposite holes)
        if not runs_away_from_band(ctx, loop, other, fit) and curved_surroundings(
            ctx, loop, fit_tolerance(ctx.vertices[loop])
        ) is not None:
            return None
    method = "dp_refined_faces" if isinstance(fit, TorusBand) else f"dp_refined_{fit.kind}"
    shape = (
        f"radius {fit.radius:.4g}" if fit.kind == "cylinder"
        else f"radii {fit.major:.4g} and {fit.radius:.4g}, square to the plane at its rim" if isinstance(fit, TorusBand)
        else f"half-angle {np.degrees(fit.angle):.3g}°"
    )
    about = f"band of a {fit.kind} between two loops ({shape}, max distance {fit.residual:.2g})"
    off = distance > tol
    if off.any():
        about += f"; {int(off.sum())} loop vertices left off it, up to {distance.max():.2g} away"
    note = about + (f"; {note}" if note else "")
    partner = Fill(
        second, np.empty((0, 3), np.int64), np.empty((0, 3)), method, f"{about}: filled with its partner"
    )
    return Fill(first, faces, points, method, note), partner


def _cut_open(
    ctx: FillContext, fit: SurfaceFit | TorusBand, a_loop: np.ndarray, b_loop: np.ndarray, theta_a: np.ndarray,
    theta_b: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The band cut open from the first vertex of ``a_loop`` to the first of ``b_loop``: the polygon
    (vertex ids, the seam's new ones numbered from len(ctx.vertices)), each vertex's angle about
    the axis (unwrapped: the two sides of the seam a turn apart) and the seam's new points. A
    cylinder's or cone's seam is a straight edge on it; a torus's follows its profile arc."""
    a0, b0 = ctx.vertices[a_loop[0]], ctx.vertices[b_loop[0]]
    if isinstance(fit, TorusBand):
        step = float(loop_edge_lengths(ctx.vertices[np.concatenate([a_loop, b_loop])]).mean())
        seam, turn = fit.seam(a0, b0, (float(theta_a[-1]), float(theta_b[0])), step)
    else:
        seam, turn = np.empty((0, 3)), np.empty(0)
    ids = len(ctx.vertices) + np.arange(len(seam))
    polygon = np.concatenate([a_loop, a_loop[:1], ids, b_loop, b_loop[:1], ids[::-1]])
    back = (turn + theta_b[-1] - theta_b[0])[::-1]
    return polygon, np.concatenate([theta_a, turn, theta_b, back]), seam
