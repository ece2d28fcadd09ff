"""What the finishing stages did, said in the report: the pushed copies of split vertices, the float32
rounding's counts and warnings, where the flipped components are, the buried flat pieces cut away, and why a union was or was not used."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from worker.repair.report import FlippedComponent, RemovedItem, RepairReport

if TYPE_CHECKING:
    from worker.repair.finish.rounding import RoundingResult
    from worker.repair.finish.separate import SeparateResult
    from worker.repair.finish.union import UnionResult


def separate_report(report: RepairReport, separated: SeparateResult) -> None:
    if separated.moved:
        report.removed.append(RemovedItem(
            kind="touching_vertices_separated", count=separated.moved,
            reason=f"copies of split non-manifold vertices pushed {separated.distance:.3g} into their own fan "
                   "of faces so they stay distinct after the float32 round trip (no geometry removed)",
        ))
    report.intersections.push_crossings_left = separated.crossings_left
    if separated.crossings_left:
        report.warnings.append(f"{separated.crossings_left} face pairs cross where copies of split vertices "
                               "were pushed apart into their fans (layers too close for any push tried)")


def rounding_report(report: RepairReport, rounded: RoundingResult) -> None:
    r = report.intersections
    r.float32_faces_checked, r.float32_crossings_left = rounded.checked_faces, rounded.left
    r.float32_crossings_fixed = rounded.crossings - rounded.left
    r.float32_edges_collapsed, r.float32_corners_rerounded = rounded.collapsed, rounded.rerounded
    if rounded.collapsed:
        report.removed.append(RemovedItem(
            kind="float32_slivers_collapsed", count=2 * rounded.collapsed,
            reason=f"faces of {rounded.collapsed} edges a few float32 steps long, collapsed where rounding to "
                   "float32 made thin cut pieces cross their neighbours (the surface moves by less than that)",
        ))
    if rounded.over_budget:
        report.warnings.append(f"at least {rounded.left} face pairs cross once rounded to float32 (as STL stores "
                               f"them) that did not before (found on the first {rounded.checked_faces} faces checked): "
                               "more than the local fixes are for, none mended")
    elif rounded.left:
        report.warnings.append(f"{rounded.left} face pairs cross once rounded to float32 (as STL stores them) "
                               "that did not before; no local fix undid them")


def flipped_components(flipped: list[int], v: np.ndarray, f: np.ndarray,
                        component: np.ndarray) -> list[FlippedComponent]:
    """Where each flipped component is: faces grouped by component once (in their order), not one
    scan of every face per component (hundreds of support pieces turned over)."""
    if not flipped:
        return []
    order = np.argsort(component, kind="stable")
    start = np.searchsorted(component[order], np.arange(int(component.max()) + 2))
    return [flipped_component(c, v, f[order[start[c]:start[c + 1]]]) for c in flipped]


def flipped_component(component: int, v: np.ndarray, faces: np.ndarray) -> FlippedComponent:
    corners = v[faces.reshape(-1)]
    return FlippedComponent(component=component, faces=len(faces), centroid=tuple(corners.mean(axis=0)),
                            bbox_min=tuple(corners.min(axis=0)), bbox_max=tuple(corners.max(axis=0)))


def cut_buried_flat_shells_reported(report: RepairReport, v: np.ndarray, f: np.ndarray,
                            face_kind: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stray flat pieces' parts inside the solid cut away (finish/buried.py), said in the report."""
    from worker.repair.finish.buried import BURIED_REACH, cut_buried_flat_shells

    cut = cut_buried_flat_shells(v, f, face_kind)
    if cut.kept_because:
        report.warnings.append(f"flat pieces cross the solid: {cut.kept_because}")
    if cut.shells_cut:
        report.removed.append(RemovedItem(
            kind="buried_flat_pieces", count=cut.shells_cut,
            reason=f"the parts of stray flat pieces inside the solid ({cut.area_removed:.4g} of area, none deeper "
                   f"than {BURIED_REACH:g} of the diagonal) cut away, so they no longer cross its surface; their parts outside "
                   "are kept as flat shells"))
    if cut.shells_split:
        report.warnings.append(
            f"{cut.shells_split} stray flat pieces cross the solid and reach more than {BURIED_REACH:g} of the diagonal "
            "inside it: split along its surface so nothing crosses, every part kept as a flat shell (those inside "
            "float in the solid, drawn back from its surface), so no input surface is lost; a slicer prints nothing for them")
    return cut.vertices, cut.faces, cut.face_kind


def union_warnings(union: UnionResult) -> list[str]:
    r = union.report
    if union.kept_because:
        return [f"intersections not removed, the mesh is kept as it was: {union.kept_because}"]
    if not r.closed:
        return [f"intersections not removed, the mesh is kept as it was: {r.note or 'the result was not closed'}"]
    out = []
    if union.sheets_kept:
        out.append(f"{union.sheets_kept} pieces of the input that the union drops though the input does not enclose "
                   "them (a wall of no thickness, the end of an open sheet inside a body): kept in place as flat "
                   "shells, so no input surface is lost; a slicer prints nothing for them")
    if r.status == "flagged" and union.changed:  # flags where nothing was cut are the report's, not a warning
        kinds = sorted({flag.kind for flag in r.flags})
        out.append(f"intersections removed near a tolerance ambiguity ({r.flags_total} flags: {', '.join(kinds)}); "
                   "see intersections.flags for where")
    return out
