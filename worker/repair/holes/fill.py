"""Hole filling: minimum-weight triangulation of each remaining border loop (Barequet & Sharir §6.2).

``fill_holes`` closes every loop handed to it:

1. Each loop is triangulated by Klincsek's dynamic programme (§6.2) with the paper's weight
   F = 0.85·Area + 0.05·Perimeter + 0.10·R, R the largest/smallest edge ratio (§8), traced
   back without recursion. Chords that already are mesh edges are avoided (lexicographically:
   fewest such chords first, then least weight) so the fill makes no edge with three faces;
   when no triangulation avoids one, the note says so.
2. A loop with more than ``max_dp_vertices`` vertices is first cut by chords between roughly
   opposite loop vertices until every piece is small enough (§7: the DP is O(n³) time,
   O(n²) memory); each piece is triangulated on its own (method ``"dp_split"``).
3. A loop with at least ``fair_min_vertices`` vertices gets a patch that follows the
   surrounding surface (Liepa 2003, see ``fairing.py``): the DP triangles are refined to the
   loop's edge length (at most ``max_patch_vertices_per_loop_vertex``·l new vertices; beyond
   that the target length grows) and the new vertices solve Δ²x = 0 with the loop and its
   outer ring of neighbours fixed. Loop edges are never split, so the patch boundary is
   exactly the loop and the mesh stays watertight (method ``"dp_refined_faired"``; the note
   tells whether the loop was also split). A faired patch that leaves the loop's box by more
   than half its diagonal, or a singular system, falls back to the refined unfaired patch.
4. Before fairing, such a loop (of at most ``max_dp_vertices``) is tried on an analytic
   surface (``surface_fit.py``): a CAD tessellation's vertices lie on their faces' surfaces,
   so the loop of a dropped face lies on that face's plane, sphere, cylinder or cone. The loop
   is developed onto the plane, triangulated there by the DP with the chords that leave the
   polygon ruled out, refined and lifted onto the surface (methods ``"dp_refined_plane"``,
   ``"_sphere"``, ``"_cylinder"``, ``"_cone"``; the note names the surface). Fairing would take
   its slope from the faces around the loop, which at a CAD part's sharp edges is the wrong one.
   Two more shapes of dropped face span several loops and are filled first, as one patch: a
   whole cylinder or cone face (two loops once around one axis: a band) and a planar face with
   inner loops (cut open by seams to the outer loop); the other loops' reports say so. So is a
   planar face dropped with the blend from it down to a circle inside it, off its plane, or out
   and down to a circle around it (``blend.py``: the arc tangent to the surface beside the circle
   and to the plane). A band between two circles whose neighbours give no blend, one on a plane
   that the other lies below, is a groove: the torus square to the plane (``grooves.py``).
5. A loop that no one surface fits may run across two or three dropped faces (``multiface.py``):
   it is cut where the surface changes, each face rebuilt on its own fitted surface and the
   sharp edges where the surfaces meet (method ``"dp_refined_faces"``); the planar loops
   inside such a loop's box are offered as inner loops of its planar faces (a plate's face
   dropped with its edge face leaves its bolt holes' rims), filled with it before the small
   loops are. A loop mostly on one plane whose rest dips off it, on a face no surface fits (a
   B-spline round beside the plane), is filled on that plane, the vertices off it staying where
   they are (``fringe.py``); so is, before, a planar loop with such an inner loop, as its hole.

Small loops that share no vertex with another loop and have no existing chord are
independent; they are triangulated together, one batched DP per loop size. So are the planar
ones of ``fair_min_vertices`` up to ``SMALL_PLANAR_MAX_VERTICES`` vertices that cut across no
curved surface, each in its plane and unrefined (method ``"dp_plane"``, ``small_planar.py``):
a plane is a plane whatever its triangles, and a part with many open pieces has hundreds.

A loop that passes one position twice (a vertex, or two vertices at one place) that no
surface fits as a whole and that is large enough to be fitted is cut there into loops that
pass each position once, each filled as above on its own (``pinch.py``): a hole that touches
itself, or the sliver of an unstitched crack reaching the hole, bounds two faces, not one.

Degenerate loops: consecutive repeated indices (a zero-length border edge) are dropped, with
a note. A loop of fewer than three distinct vertices (a doubled edge a→b→a, whose two border
edges already pair up) gets no triangle; a smaller loop that passes a vertex twice is cut at
the repeated vertex into simple cycles, each triangulated by the plain DP (no refinement).
Both are reported with method ``"degenerate"`` and a note.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Sequence

import numpy as np

from worker.repair.errors import InvalidMeshError
from worker.repair.holes.batched import fill_small_batched
from worker.repair.holes.blend import blend_candidates, fill_blend
from worker.repair.holes.context import Fill, FillContext
from worker.repair.holes.edges import MeshEdges
from worker.repair.holes.fills import Fills, HoleFillResult
from worker.repair.holes.fringe import fill_fringed_group, fill_fringed_plane, fringe_groups
from worker.repair.holes.inner_loops import across_with_inner
from worker.repair.holes.loops import drop_repeats, pinched, simple_cycles
from worker.repair.holes.multiface import fill_across_faces
from worker.repair.holes.on_surface import fill_on_surface
from worker.repair.holes.patch import refine_and_fair
from worker.repair.holes.pinch import fill_pinched
from worker.repair.holes.planar import fill_planar_group, planar_groups
from worker.repair.holes.sharp_small import fill_sharp, sharp_candidates
from worker.repair.holes.small_planar import fill_small_planar
from worker.repair.holes.triangulate import triangulate_loop
from worker.repair.holes.tubes import fill_tube, tube_candidates
from worker.repair.tolerances import TUBE_MIN_VERTICES

logger = logging.getLogger(__name__)


def fill_holes(
    vertices: np.ndarray,
    faces: np.ndarray,
    loops: Sequence[np.ndarray],
    *,
    weights: tuple[float, float, float] = (0.85, 0.05, 0.10),
    max_dp_vertices: int = 400,
    fair_min_vertices: int = 12,
    max_patch_vertices_per_loop_vertex: float = 4.0,
) -> HoleFillResult:
    """Close every border loop with a triangulated patch (§6.2).

    vertices : (n, 3) float64
    faces : (m, 3) int64
    loops : sequence of (l_i,) int64 — directed simple border cycles, running the way their
        border edges run in their faces (face (a, b, c) with border edge a→b ⇒ loop a→b)
    weights, max_dp_vertices, fair_min_vertices : as ``RepairParams.hole_weights``,
        ``max_dp_hole_vertices``, ``fair_hole_min_vertices`` (the same defaults)
    max_patch_vertices_per_loop_vertex : the refined patch of a loop of l vertices gets at most
        this many·l new vertices (its target edge length grows when the loop is large)

    Fill triangles use each border edge a→b as b→a, so a consistently oriented input stays
    consistently oriented and each closed loop becomes watertight. Hole ids are loop indices.
    """
    verts = np.asarray(vertices, dtype=np.float64)
    tris = np.asarray(faces, dtype=np.int64)
    if verts.ndim != 2 or verts.shape[1] != 3 or tris.ndim != 2 or tris.shape[1] != 3:
        raise InvalidMeshError("vertices must be (n, 3) and faces (m, 3)")
    if max_dp_vertices < 3:
        raise ValueError("max_dp_vertices must be at least 3")
    clean = [np.asarray(loop, dtype=np.int64).ravel() for loop in loops]
    every = np.concatenate(clean) if clean else np.empty(0, dtype=np.int64)
    if len(every) and (every.min() < 0 or every.max() >= len(verts)):
        raise InvalidMeshError("a hole loop refers to a vertex that does not exist")

    ctx = FillContext(verts, MeshEdges(tris, len(verts), clean), weights, max_dp_vertices, fair_min_vertices,
                      max_patch_vertices_per_loop_vertex)
    fills = Fills(verts, len(clean))
    # 1. two loops bounding one band around a cylinder or cone (a dropped curved CAD face)
    for i, j in tube_candidates(ctx, clean):
        if fills.together[i] or fills.together[j]:
            continue
        tube = fill_tube(ctx, clean[i], clean[j], fills.n_points)
        if tube is not None:
            fills.add_group(ctx, [i, j], tube[0], [tube[1]])
    # 2. a planar outer loop with its inner loops (a dropped planar CAD face with holes)
    for group in planar_groups(verts, clean, fills.together, max_dp_vertices):
        made = fill_planar_group(ctx, [clean[k] for k in group], fills.n_points)
        if made is not None:
            fills.add_group(ctx, group, *made)
    # 2b. a dropped plane and the blend from it down to a circle inside it or around it, off its plane
    for rim_out, rim_in in blend_candidates(verts, clean, fills.together, TUBE_MIN_VERTICES):
        if not fills.together[[rim_out, rim_in]].any():
            blended = fill_blend(ctx, clean[rim_out], clean[rim_in], fills.n_points)
            if blended is not None:
                fills.add_group(ctx, [rim_out, rim_in], blended[0], [blended[1]])
    # 2c. a dropped plane with an inner loop dipping off it, on a face no surface fits
    for flat_out, dipping in fringe_groups(verts, clean, fills.together, fair_min_vertices):
        if not fills.together[[flat_out, dipping]].any():
            made = fill_fringed_group(ctx, clean[flat_out], clean[dipping], fills.n_points)
            if made is not None:
                fills.add_group(ctx, [flat_out, dipping], *made)
    # 3. a loop across several dropped faces with the inner loops of its planar ones
    tried: set[int] = set()
    for k, inner in across_with_inner(verts, clean, fills.together, fair_min_vertices, max_dp_vertices):
        inner = [j for j in inner if not fills.together[j]]
        if fills.together[k] or not inner:
            continue
        fill = fill_on_surface(ctx, clean[k], fills.n_points)
        across = None if fill is not None else fill_across_faces(ctx, clean[k], fills.n_points, [clean[j] for j in inner])
        if across is not None:
            fill, taken = across
            group = [k, *(inner[q] for q in taken)]
            about = "inner loop of a planar face dropped with the faces around it: filled with its outer loop"
            partners = [Fill(clean[j], np.empty((0, 3), np.int64), np.empty((0, 3)), fill.method, about) for j in group[1:]]
            fills.add_group(ctx, group, fill, partners)
        elif fill is not None:
            fills.add(ctx, k, fill)
            fills.together[k] = True  # filled: the steps below leave it
        else:
            tried.add(k)  # no surface fits it: step 7 fairs it without trying again
    # 4. small loops across a sharp edge: the surfaces beside them extended, the edge rebuilt
    for k in sharp_candidates(ctx, clean, fills.together):
        sharp = fill_sharp(ctx, clean[k], fills.n_points)
        if sharp is not None:
            fills.add(ctx, k, sharp)
            fills.together[k] = True
    # 5. small independent loops: one batched DP per loop size
    batched = fill_small_batched(ctx, clean, fills.together)
    fills.add_batched(batched.faces, batched.hole_face, batched.reports)
    # 6. small planar independent loops: one batched DP per loop size in their planes
    planar = fill_small_planar(ctx, clean, batched.done)
    fills.add_batched(planar.faces, planar.hole_face, planar.reports)
    # 7. every other loop on its own
    for hole_id, loop in enumerate(clean):
        if not planar.done[hole_id]:
            fills.add(ctx, hole_id, fill_one(ctx, loop, fills.n_points, fit=hole_id not in tried))
    return fills.result(tris)


def fill_one(ctx: FillContext, loop: np.ndarray, first_new: int, *, fit: bool = True) -> Fill:
    """The fill of one loop on its own: degenerate loops cut or skipped, then on a fitted
    surface (unless not ``fit``: tried already), else the DP (split first when large),
    refined and faired when large."""
    max_dp, fair_min = ctx.max_dp_vertices, ctx.fair_min_vertices
    given = len(loop)
    loop = drop_repeats(loop)
    notes = []
    if len(loop) < given:
        notes.append(f"dropped {given - len(loop)} repeated consecutive index(es)")
    if len(loop) < 3:
        notes.append(f"{len(loop)} distinct vertices: the border edges pair up already; no triangle added")
        return Fill(loop, np.empty((0, 3), np.int64), np.empty((0, 3)), "degenerate", "; ".join(notes))
    repeated = len(np.unique(loop)) < len(loop)
    if fair_min <= len(loop) <= max_dp:
        if fit and not repeated:
            on_surface = fill_on_surface(ctx, loop, first_new)
            if on_surface is not None:
                return on_surface
            across = fill_across_faces(ctx, loop, first_new)
            if across is not None:
                return across[0]
            fringed = fill_fringed_plane(ctx, loop, first_new)
            if fringed is not None:
                return fringed
        split = fill_pinched(ctx, loop, first_new, fill_one) if pinched(ctx.vertices[loop]) else None
        if split is not None:
            return dataclasses.replace(split, note="; ".join([*notes, split.note or ""]).strip("; ") or None)
    if repeated:
        cycles = simple_cycles(loop)
        cycle_faces = [triangulate_loop(ctx, cyc)[0] for cyc in cycles if len(cyc) >= 3]
        faces_arr = np.concatenate(cycle_faces) if cycle_faces else np.empty((0, 3), np.int64)
        notes.append(
            f"loop passes a vertex twice: cut into {len(cycles)} simple cycles "
            f"({sum(len(c) >= 3 for c in cycles)} triangulated)"
        )
        return Fill(loop, faces_arr, np.empty((0, 3)), "degenerate", "; ".join(notes))

    faces, pieces, clashes = triangulate_loop(ctx, loop)
    method = "dp"
    if pieces > 1:
        method = "dp_split"
        notes.append(f"split into {pieces} pieces of at most {max_dp} vertices before the DP")
    if clashes:
        notes.append(f"{clashes} fill chord(s) duplicate an existing edge (no triangulation avoids it)")
    points = np.empty((0, 3))
    if len(loop) >= fair_min:
        faces_r, points, fair_note = refine_and_fair(ctx, loop, faces, first_new)
        if len(points):
            faces = faces_r
            method = "dp_refined_faired"
        if fair_note:
            notes.append(fair_note)
    return Fill(loop, faces, points, method, "; ".join(notes) or None)
