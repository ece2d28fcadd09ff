"""The repair pipeline: a flat list of stage calls (Barequet & Sharir, then verification).

    read → clean soup → split non-manifold → orient components → border loops (§4)
    → merge nearby border vertices → ε and lengths → match border portions (§5.1–5.2)
    → select consistent matches (§5.3) → flip components → stitch (§6.1)
    → drop conflicting stitches → fill holes (§6.2) → refill conflicting holes
    → orient shells outward → refuse what bounds no volume → resolve intersections and
    overlapping shells (Segal & Sequin) → separate touching copies of
    split vertices → float32 round trip (crossings it makes undone) → orient flat shells → verify
    → [solidify=thicken|wrap, when refused or unverified: a level set replaces the result] → write

Each stage is a function over arrays returning its result and its report fragment;
this module only composes them, times them and assembles the report.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from worker.repair.detect import Detection, detect
from worker.repair.finish.flat_shells import orient_flat_shells
from worker.repair.finish.refusal import flat_shells, refuse_shells_without_volume
from worker.repair.finish.report_items import (
    cut_buried_flat_shells_reported,
    flipped_components,
    rounding_report,
    separate_report,
    union_warnings,
)
from worker.repair.finish.rounding import round_to_float32
from worker.repair.finish.separate import separate_coincident_vertices
from worker.repair.finish.shells import orient_shells_outward
from worker.repair.finish.verify import to_float32_welded, verify_solid, verify_welded
from worker.repair.io.formats import write_mesh
from worker.repair.io.stl import ReadResult
from worker.repair.params import MeshFormat, RepairParams
from worker.repair.report import (
    FACE_KINDS,
    InputReport,
    RemovedItem,
    RepairReport,
)
from worker.repair.stages import Progress, StageTimer, run_on_file
from worker.repair.topology.borders import find_border_loops

if TYPE_CHECKING:
    from worker.repair.match.match import Match

_ORIGINAL, _STITCH, _HOLE, _FLIPPED, _SOLIDIFY = (FACE_KINDS.index(k) for k in (
    "original", "stitch", "hole", "flipped", "solidify"))


@dataclass(frozen=True)
class RepairOutcome:
    """vertices : (n, 3) float64 and faces : (m, 3) int64 of the repaired mesh, its report, and
    face_kind : (m,) int8, what made each face (an index into ``report.FACE_KINDS``)."""

    vertices: np.ndarray
    faces: np.ndarray
    report: RepairReport
    face_kind: np.ndarray


@dataclass(frozen=True)
class FileRepair:
    """A repaired file: the input as read (the raw soup) and the outcome."""

    input: ReadResult
    outcome: RepairOutcome


def repair_file(
    input_path: str | Path,
    outputs: Mapping[MeshFormat, str | Path],
    *,
    params: RepairParams | None = None,
    progress: Progress | None = None,
) -> RepairReport:
    """Repair the mesh at ``input_path``; write it in every format of ``outputs``; return the report.

    ``progress(stage, fraction)`` is called as each stage starts (fraction 0–1 overall).
    Raises ``errors.InvalidMeshError`` (and subclasses) for input that cannot be read at all.
    Output is written even when verification fails (the report says so); never for a refusal.
    """
    return repair_path(input_path, outputs, params=params, progress=progress).outcome.report


def repair_path(
    input_path: str | Path,
    outputs: Mapping[MeshFormat, str | Path],
    *,
    params: RepairParams | None = None,
    progress: Progress | None = None,
) -> FileRepair:
    """``repair_file``, returning the input as read and the whole outcome (arrays, face kinds) too."""
    done: list[FileRepair] = []

    def run(read: ReadResult, stages: StageTimer) -> RepairReport:
        outcome = _repair(read.vertices, read.faces, read.report, params or RepairParams(), stages)
        if outcome.report.status != "refused":
            with stages.stage("write"):
                for fmt, path in outputs.items():
                    write_mesh(Path(path), outcome.vertices, outcome.faces, fmt)
        done.append(FileRepair(read, outcome))
        return outcome.report

    report = run_on_file(input_path, progress, run)
    report.table1.total_time = report.timings["total"]
    return done[0]


def analyze_file(
    input_path: str | Path, *, params: RepairParams | None = None, progress: Progress | None = None
) -> RepairReport:
    """Detection only: borders, candidate matches, holes, flips, manifold3d status. Changes nothing."""
    return run_on_file(input_path, progress, lambda read, stages: _analyze(
        read.vertices, read.faces, read.report, params or RepairParams(), stages))


def repair_arrays(
    vertices: np.ndarray, faces: np.ndarray, input_report: InputReport, *, params: RepairParams,
    progress: Progress | None = None,
) -> RepairOutcome:
    """The whole repair on arrays: vertices (n, 3) float64, faces (m, 3) int64."""
    return _repair(vertices, faces, input_report, params, StageTimer(progress))


def analyze_arrays(
    vertices: np.ndarray, faces: np.ndarray, input_report: InputReport, *, params: RepairParams,
    progress: Progress | None = None,
) -> RepairReport:
    """Detection only, on arrays."""
    return _analyze(vertices, faces, input_report, params, StageTimer(progress))


def _analyze(
    vertices: np.ndarray, faces: np.ndarray, input_report: InputReport, params: RepairParams, stages: StageTimer
) -> RepairReport:
    from worker.repair.holes.hole_reports import detected_hole_report

    det = detect(vertices, faces, input_report, params, stages)
    if det.ahead is not None:
        det.ahead.cancel()
    if det.solid_ahead is not None:
        det.solid_ahead.cancel()
    report = det.report
    with stages.stage("verify"):
        report.input_verification = verify_solid(vertices, faces)
    matched_loops = {c.loop_a for c, ok in zip(det.candidates, det.accepted, strict=True) if ok}
    matched_loops |= {c.loop_b for c, ok in zip(det.candidates, det.accepted, strict=True) if ok}
    report.holes = [
        detected_hole_report(i, det.vertices, loop) for i, loop in enumerate(det.loops) if i not in matched_loops
    ]
    report.selection.components_flipped = [int(c) for c in np.flatnonzero(det.flip_component)]
    report.status = "analyzed"
    return report


def _repair(
    vertices: np.ndarray, faces: np.ndarray, input_report: InputReport, params: RepairParams, stages: StageTimer
) -> RepairOutcome:
    det = detect(vertices, faces, input_report, params, stages)
    report = det.report
    v, f, flip_faces = _flip_selected(det)
    accepted = [c for c, ok in zip(det.candidates, det.accepted, strict=True) if ok]
    reversed_ = det.flipped ^ flip_faces  # faces that now run against the input's winding
    with stages.stage("stitching"):
        v, f, reversed_, n_input_faces = _stitch(report, v, f, accepted, reversed_)
    report.table1.matches = len(accepted)
    report.table1.stitching_time = stages.timings.get("stitching", 0.0)
    with stages.stage("holes"):
        v, f, n_stitched, on_surface = _fill(report, v, f, n_input_faces, det, params)
        v, f, on_surface = _lift_folds(report, v, f, n_input_faces, on_surface)
    report.table1.holes = len(report.holes)
    report.table1.hole_points = int(sum(h.vertices for h in report.holes))
    report.table1.triangulation_time = stages.timings.get("holes", 0.0)

    with stages.stage("shells"):
        # no face added: every vertex has one fan since the split, so the components are the shells
        same_faces = len(f) == len(det.faces) and v is det.vertices  # a zip may join components, adding none
        terms = det.solid_ahead.terms(v, f) if det.solid_ahead is not None and det.n_components == 1 else None
        shells = orient_shells_outward(v, f, (det.n_components, det.component) if same_faces else None, terms)
        f = shells.faces
        report.topology.clean_solid = det.untouched and shells.n_shells == 1 and not shells.reversed_shells
        # faces keep their order through every stage after stitching: input, stitches, hole fills
        face_kind = np.full(len(f), _HOLE, dtype=np.int8)
        face_kind[:n_stitched] = _STITCH
        reversed_ = np.concatenate([reversed_, np.zeros(len(f) - n_input_faces, bool)])
        reversed_ ^= np.isin(shells.shell, shells.reversed_shells)
        face_kind[:n_input_faces] = np.where(reversed_[:n_input_faces], _FLIPPED, _ORIGINAL)
        refusal = refuse_shells_without_volume(f, shells, n_input_faces=n_input_faces, on_surface=on_surface)
        if refusal.warning:
            report.warnings.append(refusal.warning)
    resolved = _Resolved(v, f, face_kind, 0, False, False)
    if params.remove_intersections and not refusal.reason:
        resolved = _resolve(report, v, f, face_kind, ~flat_shells(shells)[shells.shell], det, stages)
    v, f, face_kind = resolved.vertices, resolved.faces, resolved.face_kind
    with stages.stage("separate"):
        separated = separate_coincident_vertices(v, f, float32_distinct=det.float32_distinct and v is det.vertices,
                                                 uncross=resolved.uncrossed)
        v = separated.vertices
        separate_report(report, separated)

    with stages.stage("rounding"):
        # nothing for the weld to merge when every vertex keeps its own float32 point
        # float32 input: only what the repair added or moved rounds; else only the repair's own faces are checked
        made = None if det.float32_input else ~np.isin(face_kind, (_ORIGINAL, _FLIPPED))
        if refusal.reason or resolved.crossings_kept:  # nothing written, or crossings kept anyway: none to mend
            made = np.zeros(len(f), bool)
        rounded = round_to_float32(v, f, distinct=separated.float32_distinct, only=made)
        v, f, face_kind = rounded.vertices, rounded.faces, face_kind[rounded.kept]
        rounding_report(report, rounded)
    with stages.stage("verify"):
        if shells.n_shells > 1 or resolved.sheets_kept:  # rounding can only join shells, never split one
            f = orient_flat_shells(v, f)
        unchanged = f.shape == det.faces.shape and np.array_equal(f, det.faces)
        report.verification = verify_welded(v, f, det.adjacency if unchanged else None,
                                            shells.n_shells if unchanged else None, ahead=det.ahead,
                                            measures=shells.measures)
    if report.verification.shells > det.regions:
        report.warnings.append(
            f"{report.verification.shells} closed shells, but the input's pieces make {det.regions} across its cracks "
            f"(borders within {det.reach:.3g} of one another): a crack was probably closed as a hole on each side "
            "instead of being matched; check the result")
    report.status, report.reason = _status(report, refusal.reason, det)
    if params.solidify != "none":
        with stages.stage("solidify"):
            v, f, face_kind = _solidify(report, det, params, v, f, face_kind)
    elif report.status == "refused":
        report.reason = f"{report.reason} (solidify=thicken for a sheet, or wrap for a soup, makes one on request)"
    return RepairOutcome(v, f, report, face_kind)


def _flip_selected(det: Detection) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The components selection turned over (§5.3), reversed; the report told which."""
    v, f, report = det.vertices, det.faces, det.report
    flip_faces = det.flip_component[det.component] if len(det.flip_component) else np.zeros(len(f), bool)
    if np.any(flip_faces):
        f = f.copy()
        f[flip_faces] = f[flip_faces][:, ::-1]
    report.selection.components_flipped = [int(c) for c in np.flatnonzero(det.flip_component)]
    report.selection.faces_flipped = int(np.count_nonzero(flip_faces))
    report.selection.flipped = flipped_components(report.selection.components_flipped, v, f, det.component)
    return v, f, flip_faces


def _stitch(report: RepairReport, v: np.ndarray, f: np.ndarray, accepted: list[Match],
            reversed_: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Accepted matches zipped or bridged (§6.1); vertices, faces, the reversed mask grown with the
    split input faces' pieces, and how many faces are input surface (the stitches follow them)."""
    if not accepted:
        return v, f, reversed_, len(f)
    from worker.repair.match.stitch import stitch_matches
    from worker.repair.match.zipper import zip_matches

    eps_value = report.epsilon.value if report.epsilon is not None else 0.0
    zipped = zip_matches(v, f, accepted, epsilon=eps_value)
    v, f = zipped.vertices, zipped.faces
    # the pieces of split input faces are input surface, not added triangles
    reversed_ = np.r_[reversed_, reversed_[zipped.piece_source]]
    n_input_faces = len(f)
    stitched = stitch_matches(v, f, zipped.unzipped)
    f = stitched.faces
    if zipped.merged or zipped.moved:
        report.removed.append(RemovedItem(
            kind="crack_vertices_zipped", count=zipped.merged + zipped.moved,
            reason=f"{len(zipped.zipped)} matches zipped instead of bridged: {zipped.merged} border vertices "
                   f"identified with the other side's, {zipped.moved} moved onto it (by at most the gap)",
        ))
    zipped_ids = set(zipped.zipped)
    # where the repair acted, for a reader of the report: the faces a zip split, a strip's triangles
    where = np.r_[zipped.faces[len(zipped.faces) - len(zipped.match_face):], f[n_input_faces:]]
    where_match = np.r_[zipped.match_face, stitched.match_face]
    for m in report.matches:
        m.zipped = m.id in zipped_ids
        m.triangles_added = int(stitched.triangles_per_match.get(m.id, 0))
        mine = where_match == m.id
        if mine.any():
            pts = v[where[mine]].reshape(-1, 3)
            m.centroid, m.bbox_min, m.bbox_max = (_vec3(pts.mean(axis=0)), _vec3(pts.min(axis=0)),
                                                  _vec3(pts.max(axis=0)))
    return v, f, reversed_, n_input_faces


def _lift_folds(report: RepairReport, v: np.ndarray, f: np.ndarray, n_input_faces: int,
                on_surface: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stitches and fills folded flat over an input face opened into a wedge (match/unfold.py), over a
    plane flat only to its noise flattened and tented (match/flange.py): vertices, faces (split faces'
    pieces appended) and on_surface grown to them (the pieces off any fitted surface)."""
    if n_input_faces >= len(f):  # nothing added: no fold, and no import of the stage
        return v, f, on_surface
    from worker.repair.match.flange import tent_noisy_folds
    from worker.repair.match.unfold import lift_folds

    unfolded = lift_folds(v, f, n_input_faces)
    if unfolded.removed is not None:
        report.removed.append(unfolded.removed)
    tented = tent_noisy_folds(unfolded.vertices, f, n_input_faces)
    if tented.removed is not None:
        report.removed.append(tented.removed)
    if len(tented.faces) > len(f) and len(on_surface):
        on_surface = np.concatenate([on_surface, np.zeros(len(tented.faces) - len(f), dtype=bool)])
    return tented.vertices, tented.faces, on_surface


def _fill(report: RepairReport, v: np.ndarray, f: np.ndarray, n_input_faces: int, det: Detection,
          params: RepairParams) -> tuple[np.ndarray, np.ndarray, int, np.ndarray]:
    """Stitches that would make an edge non-manifold dropped, then the holes left filled (§6.2);
    vertices, faces, the count of input and stitch faces, and which added faces lie on a fitted surface."""
    on_surface = np.zeros(0, dtype=bool)
    if det.loops:
        from worker.repair.holes.conflicts import drop_conflicting_faces, refill_conflicting_holes
        from worker.repair.holes.fill import fill_holes
    f, dropped = drop_conflicting_faces(f, n_input_faces) if len(f) > n_input_faces else (f, 0)
    if dropped:
        report.removed.append(RemovedItem(
            kind="stitch_triangles", count=dropped,
            reason="stitch triangles that would have made an edge non-manifold; their gap is filled as a hole",
        ))
    n_stitched = len(f)  # what was dropped were stitch triangles
    if params.fill_holes and det.loops:  # no border before stitching: none after it
        loops = tuple(find_border_loops(f, np.zeros(len(f), dtype=np.int64)).loops)
        filled = fill_holes(v, f, loops, weights=params.hole_weights, max_dp_vertices=params.max_dp_hole_vertices,
                            fair_min_vertices=params.fair_hole_min_vertices)
        refilled = refill_conflicting_holes(v, filled, len(f), loops)
        v, f, report.holes, on_surface = refilled.vertices, refilled.faces, refilled.reports, refilled.on_surface
    return v, f, n_stitched, on_surface


class _Resolved(NamedTuple):
    vertices: np.ndarray
    faces: np.ndarray
    face_kind: np.ndarray
    sheets_kept: int  # flat shells the union adds
    crossings_kept: bool  # the union was not used and the mesh keeps its crossing faces
    uncrossed: bool  # the solid is known not to cross itself (a closed union, used or not needed)


def _resolve(report: RepairReport, v: np.ndarray, f: np.ndarray, face_kind: np.ndarray, takes_part: np.ndarray,
             det: Detection, stages: StageTimer) -> _Resolved:
    """Overlapping shells and self-intersections resolved into the union's boundary (Segal & Sequin)."""
    with stages.stage("needles"):
        v, f, face_kind, takes_part = _split_needle_fans(report, v, f, face_kind, takes_part)
    with stages.stage("intersections"):
        from worker.repair.finish.union import union_shells  # the engine, scipy.spatial: imported when on
        from worker.repair.intersections.budget import over_face_limit

        # a float32 file knows its coordinates to a float32 step (the stitches and fills are its points);
        # not needed where the union gives up on the face count before any work
        resolution = None
        if det.float32_input and not over_face_limit(int(takes_part.sum())):
            from worker.repair.intersections.tolerances import float32_step

            resolution = float32_step(det.vertices)
        union = union_shells(v, f, face_kind, takes_part=takes_part, resolution=resolution,
                             double_sided=det.double_sided)
        v, f, face_kind, report.intersections = union.vertices, union.faces, union.face_kind, union.report
        crossings_kept = not union.changed and union.report.pairs_intersecting > 0
        report.warnings.extend(union_warnings(union))
        if union.changed and union.report.faces_removed_interior:
            report.removed.append(RemovedItem(
                kind="interior_faces", count=union.report.faces_removed_interior,
                reason=f"faces inside another part of the solid ({union.report.area_removed_interior:.4g} of "
                       "area): overlapping shells merged and self-intersections cut away (Segal & Sequin)",
            ))
        uncrossed = union.report.closed and not crossings_kept
        if uncrossed:
            v, f, face_kind = cut_buried_flat_shells_reported(report, v, f, face_kind)
    return _Resolved(v, f, face_kind, union.sheets_kept, crossings_kept, uncrossed)


def _solidify(report: RepairReport, det: Detection, params: RepairParams, v: np.ndarray, f: np.ndarray,
              face_kind: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """solidify=thicken|wrap: a level set replaces a refused or unverified result, on request only."""
    from worker.repair.solidify.solidify import solidify_surface  # scipy.spatial, ndimage: when asked

    solid = solidify_surface(det.vertices, det.faces, params=params,
                             needed=report.status in ("refused", "unverified"))
    report.solidify = solid.report
    if solid.report.applied:
        v, f = to_float32_welded(solid.vertices, solid.faces)
        face_kind = np.full(len(f), _SOLIDIFY, dtype=np.int8)
        report.verification = verify_welded(v, f)
        report.status, report.reason = _status(report, None, det)
        report.status = "repaired" if report.status == "already_solid" else report.status
        report.warnings.append(f"solidify={params.solidify}: {solid.report.note}")
    elif report.status == "refused" and solid.report.note:
        report.reason = f"{report.reason}; {solid.report.note}"
    elif solid.report.note:
        report.warnings.append(solid.report.note)
    return v, f, face_kind


def _split_needle_fans(report: RepairReport, v: np.ndarray, f: np.ndarray, face_kind: np.ndarray,
                       takes_part: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Fans of needle faces re-stripped (topology/needles.py), so no broad phase sees their k² pairs;
    not searched when the faces taking part are too many for the union to run at all (a re-strip
    only adds faces): a clean 1M-face mesh paid ~0.4 s of CPU for finding none."""
    from worker.repair.intersections.budget import over_face_limit

    if over_face_limit(int(takes_part.sum())):
        return v, f, face_kind, takes_part
    from worker.repair.topology.needles import FAN_FLATNESS, split_needle_fans

    fans = split_needle_fans(v, f)
    if not fans.fans:
        return v, f, face_kind, takes_part
    report.removed.append(RemovedItem(
        kind="needle_fans_restripped", count=fans.faces_replaced,
        reason=f"{fans.fans} fans of needle faces (and the face across each one's longest ray) triangulated again "
               f"as strips, with {fans.points_added} points added on those rays; the surface moves by at most "
               f"{FAN_FLATNESS:g} of the diagonal (no geometry removed)",
    ))
    return fans.vertices, fans.faces, face_kind[fans.source], takes_part[fans.source]


def _vec3(p: np.ndarray) -> tuple[float, float, float]:
    return float(p[0]), float(p[1]), float(p[2])


def _status(report: RepairReport, refusal: str | None, det: Detection) -> tuple:
    if refusal:
        return "refused", refusal
    v = report.verification
    if not v.reasons and v.manifold3d_ok:
        cut = report.intersections.faces_cut or report.intersections.faces_removed_interior
        untouched = (not det.loops and report.topology.faces_flipped_for_consistency == 0
                     and not report.selection.components_flipped and not report.removed and not cut)
        return ("already_solid" if untouched else "repaired"), None
    return "unverified", "; ".join(v.reasons) or f"manifold3d: {v.manifold3d_status}"


__all__ = ["FileRepair", "RepairOutcome", "analyze_arrays", "analyze_file", "repair_arrays", "repair_file",
           "repair_path"]
