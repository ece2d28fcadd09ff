"""The entry: resolve one mesh's intersections, or a Boolean operation of several solids, as the paper's
recipe: arrange the input faces (arrangement.py: broad phase, faceIntersect, cuts), then select the
faces of each result (selection.py), several results from one arrangement ("The results of several
distinct Boolean operations can thus be produced simultaneously").

resolve_intersections retries at another tolerance where the first gives no closed result (the
file's coordinate resolution against round-off); every failure returns the input, with the reason.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from .arrangement import Arrangement, arrange, as_mesh
from .budget import WorkBudget, WorkBudgetExceeded
from .classify import RESOLVE_INSIDE, touching_itself
from .face_tolerances import face_tolerances
from .geometry import F64, I64, B, face_planes
from .pair_tests import TooManyPairs
from .result import IntersectionResult, unresolved
from .selection import select_result

Op = Literal["union", "intersection", "difference"]


def resolve_intersections(vertices: ArrayLike, faces: ArrayLike, *, tolerance: float | None = None,
                          resolution: float | None = None, made: ArrayLike | None = None) -> IntersectionResult:
    """One mesh, possibly several overlapping or self-intersecting closed shells: the boundary of
    {|winding number| >= 1} (internal faces removed, cavities kept, overlapping shells merged; a pocket
    where a shell folds over itself, wound -1, counts as solid, as a slicer's nonzero rule fills it).
    Shells that only touch face to face stay two bodies, and so do two layers of one shell's input
    surface lying back to back (classify.touching_itself). ``resolution``: how far apart the input's
    coordinates are known to lie (a float32 file: ``tolerances.float32_step``): the derived tolerance
    is raised to it when every face is wide enough (``tolerances.resolution_tolerance``), and where
    that gives no closed result the derived one is tried; where the derived one was kept for faces
    too thin and gives no closed result, the resolution held down only by thin faces that meet
    another face is tried. ``made`` (m,) bool: faces the repair made (fills, stitches), not the input's
    surface: where they lie on their own shell the layers fuse (None: every face is the input's).

    A mesh with no intersecting, touching or coplanar pair and no interior shell comes back unchanged
    (the same arrays, in the same order). A shell lying wholly inside another is removed even without
    intersections: it bounds no part of the union.
    """
    v, f = as_mesh(vertices, faces)  # bad input (non-finite, out of range) is the caller's error
    by_repair = np.zeros(len(f), bool) if made is None else np.asarray(made, bool).reshape(len(f))
    budget = WorkBudget(len(f))
    result = _resolve(v, f, tolerance, budget, resolution, by_repair)
    if result.report.closed and result.fused_contact and resolution and tolerance is None:
        kept = _at_meeting_resolution(v, f, resolution, _vertex_tolerance(v, f, None), result, by_repair)
        if kept is not result and not kept.fused_contact:
            return kept
    if result.report.closed or not resolution or tolerance is not None or budget.gave_up:
        return result
    round_off, raised = _vertex_tolerance(v, f, None), _vertex_tolerance(v, f, resolution)
    if raised <= round_off:
        return _at_meeting_resolution(v, f, resolution, round_off, result, by_repair)
    return _at_round_off(v, f, round_off, raised, result, by_repair)


def _vertex_tolerance(v: F64, f: I64, resolution: float | None, meeting_only: bool = False) -> float:
    """The vertex tolerance face_tolerances derives for the mesh (resolution None: round-off)."""
    tri, area2 = v[f], face_planes(v, f)[2]
    return face_tolerances(v, f, tri, area2, None, resolution, meeting_only=meeting_only)[0].vertex


def _at_round_off(v: F64, f: I64, round_off: float, raised: float, result: IntersectionResult,
                  made: B) -> IntersectionResult:
    """The file's coordinate resolution (raised) gave ``result``, not closed: round-off, if that closes
    (a filleted box's crack stitches a few float32 steps apart, bench/README.md: the data is finer than
    it claims there)."""
    at_round_off = _resolve(v, f, None, WorkBudget(len(f)), made=made)
    if not at_round_off.report.closed:
        return result
    at_round_off.report.note = "; ".join(filter(None, [
        at_round_off.report.note, f"closed at the round-off tolerance {round_off:.3g}; at the file's coordinate "
        f"resolution ({raised:.3g}) it did not: {result.report.note}"]))
    return at_round_off


def _at_meeting_resolution(v: F64, f: I64, resolution: float, round_off: float, result: IntersectionResult,
                           made: B) -> IntersectionResult:
    """Round-off was kept for faces narrower than the resolution asks and gave ``result``, not closed:
    the resolution held down only by thin faces that meet another face (face_tolerances' meeting_only;
    nebulacloud's bed: a leg's cut curve open by one float32 step at round-off), if that closes."""
    meeting = _vertex_tolerance(v, f, resolution, meeting_only=True)
    if meeting <= round_off:
        return result
    raised = _resolve(v, f, meeting, WorkBudget(len(f)), made=made)
    if not raised.report.closed:
        return result
    raised.report.tolerance_derived = True
    raised.report.note = "; ".join(filter(None, [
        raised.report.note, f"closed at the file's coordinate resolution ({meeting:.3g}), which only faces meeting "
        f"nothing but their neighbours were too thin for; at round-off ({round_off:.3g}) it did not: "
        f"{result.report.note}"]))
    return raised


def _resolve(vertices: ArrayLike, faces: ArrayLike, tolerance: float | None, budget: WorkBudget | None,
             resolution: float | None = None, made: B | None = None) -> IntersectionResult:
    """resolve_intersections under a work budget (None: unlimited but for the pair limit)."""
    try:
        if budget is not None:
            budget.faces()
        arr = arrange([(vertices, faces)], tolerance, bipartite=False, budget=budget, resolution=resolution)
        return _select_resolve(arr, made)
    except (TooManyPairs, WorkBudgetExceeded) as e:
        if budget is not None:
            budget.gave_up = str(e)
        return unresolved(vertices, faces, str(e), tolerance, budget)
    except Exception as e:  # noqa: BLE001 - the pipeline keeps the input; the report says why
        return unresolved(vertices, faces, f"{type(e).__name__}: {e}", tolerance, budget)


def _select_resolve(arr: Arrangement, made: B | None) -> IntersectionResult:
    """The resolve with a shell's input surface touching itself face to face kept as contact
    (classify.touching_itself); where that does not close (a stitched fold whose layers touch, kept,
    pinches the shell), fused as before. made: (input faces,) the repair's, not the input's."""
    by_repair = np.zeros(arr.patches.count, bool)
    if made is not None and made.any():
        by_repair = np.bincount(arr.patches.label, weights=made[arr.source], minlength=arr.patches.count) > 0
    itself = touching_itself(arr.patches, ~by_repair)
    if itself.any():
        kept = select_result(arr, "resolve", itself)
        if kept.report.closed:
            return kept
    fused = select_result(arr, "resolve")
    if itself.any() and fused.report.closed:
        fused = dataclasses.replace(fused, fused_contact=True)
        fused.report.note = "; ".join(filter(None, [fused.report.note, "where a shell touches itself face to face "
                                                    "its layers are fused: kept apart, the result did not close"]))
    return fused


def boolean_meshes(
    meshes: Sequence[tuple[ArrayLike, ArrayLike]], op: Op, *, tolerance: float | None = None,
) -> IntersectionResult:
    """union, intersection (common to all) or difference (the first minus the union of the rest).

    Each input is taken to be a closed solid without self-intersections: only pairs of faces from
    different inputs are intersected (run resolve_intersections on an input first otherwise).
    """
    if op not in ("union", "intersection", "difference"):
        raise ValueError(f"unknown operation {op!r}")
    if len(meshes) < 1:
        raise ValueError("need at least one mesh")
    return select_result(arrange(meshes, tolerance, bipartite=True), op)


def split_sheet(sheet: tuple[ArrayLike, ArrayLike], solid: tuple[ArrayLike, ArrayLike], *,
                tolerance: float | None = None) -> tuple[F64, I64, B]:
    """The open sheet cut along the surface of the closed solid: its pieces (k,3,3), the sheet face each
    came from (k,), and whether each lies inside the solid (k,) bool. Decided by the solid's winding
    number alone, averaged over the piece's two sides (a piece on the solid's surface counts 1/2:
    outside): a sheet is no solid, and its own winding number, ±1/2 off a flat one, drifts with
    the sheet's curvature, so a difference and an intersection (each asking the sheet's inside to
    change across the piece) both drop pieces of a curved one."""
    arr = arrange([sheet, solid], tolerance, bipartite=True)
    mine = np.flatnonzero(arr.source < len(as_mesh(*sheet)[1]))
    w_solid = 0.5 * (arr.patches.w_front[:, 1] + arr.patches.w_back[:, 1])
    inside = np.abs(w_solid[arr.patches.label[mine]]) >= RESOLVE_INSIDE
    return arr.coords[arr.triangles[mine]], arr.source[mine], inside


def boolean_all(
    meshes: Sequence[tuple[ArrayLike, ArrayLike]], *, tolerance: float | None = None,
) -> dict[str, IntersectionResult]:
    """union, intersection and difference from one arrangement."""
    if len(meshes) < 1:
        raise ValueError("need at least one mesh")
    arr = arrange(meshes, tolerance, bipartite=True)
    return {op: select_result(arr, op) for op in ("union", "intersection", "difference")}
