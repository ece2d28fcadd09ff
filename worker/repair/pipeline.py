"""The repair pipeline: a flat list of stage calls (Barequet & Sharir, then verification).

    read → clean soup → split non-manifold → orient components → border loops (§4)
    → ε and lengths → match border portions (§5.1–5.2) → select consistent matches (§5.3)
    → flip components → stitch (§6.1) → [remove intersections: later issue]
    → fill holes (§6.2) → orient shells outward → refuse what bounds no volume
    → separate touching copies of split vertices
    → verify after the float32 round trip → write

Each stage is a function over arrays returning its result and its report fragment;
this module only composes them, times them and assembles the report.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from worker.repair.finish.separate import separate_coincident_vertices
from worker.repair.finish.shells import (
    ShellOrientation,
    face_shells,
    orient_shells_outward,
    shell_areas,
    shell_volume_sums,
)
from worker.repair.finish.verify import to_float32, to_float32_welded, verify_solid, verify_welded
from worker.repair.geometry import loop_perimeters, triangle_areas
from worker.repair.holes.fill import SURFACE_METHODS, HoleFillResult, fill_holes
from worker.repair.io.formats import read_mesh, write_mesh
from worker.repair.match.epsilon import estimate_epsilon
from worker.repair.match.match import match_border_portions
from worker.repair.match.scale import ResolvedLengths, resolve_lengths
from worker.repair.match.select import select_consistent_matches
from worker.repair.match.stitch import stitch_matches
from worker.repair.params import OutputFormat, RepairParams
from worker.repair.report import (
    EpsilonEstimate,
    HoleReport,
    InputReport,
    MatchReport,
    ParameterValue,
    RemovedItem,
    RepairReport,
    Table1,
    TopologyReport,
    VerifyReport,
)
from worker.repair.tolerances import (
    FLOAT32_NOISE_STEPS,
    MAX_ADDED_AREA_RATIO,
    MIN_SHELL_COMPACTNESS,
    MIN_SOLID_INPUT_FRACTION,
)
from worker.repair.topology.adjacency import EdgeAdjacency, edge_face_adjacency
from worker.repair.topology.borders import BorderLoops, find_border_loops
from worker.repair.topology.cleanup import clean_soup, drop_unreferenced
from worker.repair.topology.nearby import default_radius, merge_nearby_border_vertices
from worker.repair.topology.nonmanifold import SplitResult, split_nonmanifold
from worker.repair.topology.orient import OrientResult, orient_faces

Progress = Callable[[str, float], None]


STAGE_WEIGHTS = {
    "read": 0.10, "cleanup": 0.10, "topology": 0.15, "matching": 0.20, "selection": 0.02,
    "stitching": 0.08, "holes": 0.15, "shells": 0.05, "verify": 0.10, "write": 0.05,
}


@dataclass(frozen=True)
class RepairOutcome:
    """vertices : (n, 3) float64 and faces : (m, 3) int64 of the repaired mesh, and its report."""

    vertices: np.ndarray
    faces: np.ndarray
    report: RepairReport


class _Stages:
    """Times stages and reports progress as a fraction of the expected total."""

    def __init__(self, progress: Progress | None) -> None:
        self.progress = progress
        self.timings: dict[str, float] = {}
        self.done = 0.0

    @contextmanager
    def stage(self, name: str) -> Iterator[None]:
        if self.progress:
            self.progress(name, round(self.done, 4))
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.timings[name] = self.timings.get(name, 0.0) + time.perf_counter() - t0
            self.done = min(1.0, self.done + STAGE_WEIGHTS.get(name, 0.0))


def repair_file(
    input_path: str | Path,
    outputs: Mapping[OutputFormat, str | Path],
    *,
    params: RepairParams | None = None,
    progress: Progress | None = None,
) -> RepairReport:
    """Repair the mesh at ``input_path``; write it in every format of ``outputs``; return the report.

    ``progress(stage, fraction)`` is called as each stage starts (fraction 0–1 overall).
    Raises ``errors.InvalidMeshError`` (and subclasses) for input that cannot be read at all.
    Output is written even when verification fails (the report says so); never for a refusal.
    """
    stages = _Stages(progress)
    t0 = time.perf_counter()
    with stages.stage("read"):
        read = read_mesh(Path(input_path))
    outcome = repair_arrays(read.vertices, read.faces, read.report, params=params or RepairParams(),
                            stages=stages)
    report = outcome.report
    if report.status != "refused":
        with stages.stage("write"):
            for fmt, path in outputs.items():
                write_mesh(Path(path), outcome.vertices, outcome.faces, fmt)
    report.timings.update(stages.timings)
    report.timings["total"] = time.perf_counter() - t0
    report.table1.total_time = report.timings["total"]
    if progress:
        progress("done", 1.0)
    return report


def analyze_file(
    input_path: str | Path, *, params: RepairParams | None = None, progress: Progress | None = None
) -> RepairReport:
    """Detection only: borders, candidate matches, holes, flips, manifold3d status. Changes nothing."""
    stages = _Stages(progress)
    t0 = time.perf_counter()
    with stages.stage("read"):
        read = read_mesh(Path(input_path))
    report = analyze_arrays(read.vertices, read.faces, read.report, params=params or RepairParams(),
                            stages=stages)
    report.timings.update(stages.timings)
    report.timings["total"] = time.perf_counter() - t0
    if progress:
        progress("done", 1.0)
    return report


@dataclass(frozen=True)
class _Detection:
    """What the detection stages found: the oriented, split mesh and its candidate matches."""

    vertices: np.ndarray
    faces: np.ndarray
    component: np.ndarray
    n_components: int
    loops: tuple[np.ndarray, ...]
    loop_component: np.ndarray
    candidates: tuple
    accepted: np.ndarray
    flip_component: np.ndarray
    report: RepairReport
    adjacency: EdgeAdjacency  # edge_face_adjacency(faces)


def _detect(
    vertices: np.ndarray, faces: np.ndarray, input_report: InputReport, params: RepairParams, stages: _Stages
) -> _Detection:
    report = RepairReport(status="analyzed", input=input_report)
    with stages.stage("cleanup"):
        clean = clean_soup(vertices, faces)
        report.cleanup = clean.report
        report.removed.extend(clean.removed)
    with stages.stage("topology"):
        topo = _topology(clean.vertices, clean.faces)
        lengths = _lengths(topo.split.vertices, topo.borders.loops, params)
        merged = _merge_nearby(topo, lengths.discretization, params, report)
        if merged is not None:
            topo = _topology(*drop_unreferenced(topo.split.vertices, merged))
            lengths = _lengths(topo.split.vertices, topo.borders.loops, params)
    split, oriented, borders, adjacency = topo.split, topo.oriented, topo.borders, topo.adjacency
    v, f = split.vertices, oriented.faces
    loops = tuple(borders.loops)
    report.topology = TopologyReport(
        components=int(oriented.n_components),
        nonmanifold_edges=int(split.nonmanifold_edges),
        nonmanifold_vertices=int(split.nonmanifold_vertices),
        faces_flipped_for_consistency=int(np.count_nonzero(oriented.flipped)),
        non_orientable_components=int(np.count_nonzero(oriented.non_orientable)),
        borders=len(loops),
        border_points=int(sum(len(loop) for loop in loops)),
        border_loops_split=int(borders.n_split),
    )
    report.table1 = Table1(
        vertices=len(v), edges=topo.n_edges, facets=len(f), borders=len(loops),
        border_points=report.topology.border_points,
    )
    candidates: tuple = ()
    accepted = np.zeros(0, dtype=bool)
    flip = np.zeros(oriented.n_components, dtype=bool)
    report.parameters.update(lengths.parameters)
    if loops:
        with stages.stage("matching"):
            eps = _epsilon(v, f, borders, params, lengths.discretization)
            report.epsilon = eps
            report.parameters["epsilon"] = ParameterValue(
                value=eps.value, source="user" if params.epsilon is not None else "estimated", note=eps.method
            )
            matched = match_border_portions(
                v, loops, borders.loop_component, epsilon=eps.value, discretization=lengths.discretization,
                max_mismatches=params.max_mismatches, min_votes=params.min_votes, min_score=params.min_score,
                score_offset=lengths.score_offset, faces=f, loop_edges=borders.loop_edges,
            )
            candidates = tuple(matched.candidates)
        with stages.stage("selection"):
            selection = select_consistent_matches(candidates, borders.loop_component, oriented.n_components)
            accepted = np.asarray(selection.accepted, dtype=bool)
            flip = np.asarray(selection.flip_component, dtype=bool)
            report.selection = selection.report
        report.matches = _match_reports(matched, candidates, accepted, selection, borders.loop_component)
    return _Detection(v, f, oriented.component, int(oriented.n_components), loops, borders.loop_component,
                      candidates, accepted, flip, report, adjacency)


@dataclass(frozen=True)
class _Topology:
    split: SplitResult
    oriented: OrientResult
    borders: BorderLoops
    adjacency: EdgeAdjacency  # edge_face_adjacency(oriented.faces)
    n_edges: int


def _topology(vertices: np.ndarray, faces: np.ndarray) -> _Topology:
    """§4 on a cleaned mesh; one edge sort serves every stage that leaves the faces as they are."""
    adjacency = edge_face_adjacency(faces)
    split = split_nonmanifold(vertices, faces, adjacency)
    if split.nonmanifold_vertices:
        adjacency = edge_face_adjacency(split.faces)
    oriented = orient_faces(split.faces, adjacency)
    n_edges = len(adjacency.edges)  # reversing faces changes no undirected edge
    if oriented.flipped.any():
        adjacency = edge_face_adjacency(oriented.faces)
    borders = find_border_loops(oriented.faces, oriented.component, adjacency)
    return _Topology(split, oriented, borders, adjacency, n_edges)


def _lengths(v: np.ndarray, loops: tuple[np.ndarray, ...] | list[np.ndarray], params: RepairParams) -> ResolvedLengths:
    border_length = float(sum(_loop_length(v, loop) for loop in loops))
    extent = (v.max(axis=0) - v.min(axis=0)) if len(v) else np.zeros(3)
    return resolve_lengths(params, extent, border_length)


def _merge_nearby(
    topo: _Topology, discretization: float, params: RepairParams, report: RepairReport
) -> np.ndarray | None:
    """Merge near-duplicate border vertices (nearby.py): the new faces, or None if none merged.

    A merge makes no face degenerate or duplicate (it only joins border edges), so the faces
    need no second cleanup."""
    loops = tuple(topo.borders.loops)
    if not loops or params.nearby_radius == 0:
        return None
    v = topo.split.vertices
    if params.nearby_radius is not None:
        radius, source, note = params.nearby_radius, "user", None
    else:
        diagonal = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
        radius = default_radius(diagonal, discretization)
        source, note = "default", "1e-4 × bounding-box diagonal, at most s/4"
    report.parameters["nearby_radius"] = ParameterValue(value=radius, source=source, note=note)
    nearby = merge_nearby_border_vertices(v, topo.oriented.faces, loops, radius)
    if not nearby.merged:
        return None
    report.removed.append(RemovedItem(
        kind="nearby_vertices_merged", count=nearby.merged,
        reason=f"border vertices within {radius:.3g} of another (at most {nearby.max_distance:.3g} away) merged "
               "into it where that joins the two sides of a slit into one edge: copies of one vertex",
    ))
    return nearby.faces


def _epsilon(v: np.ndarray, f: np.ndarray, borders: BorderLoops, params: RepairParams, s: float) -> EpsilonEstimate:
    if params.epsilon is not None:
        return EpsilonEstimate(value=params.epsilon, method="given by the caller")
    return estimate_epsilon(v, borders.loops, discretization=s, loop_component=borders.loop_component, faces=f,
                            loop_edges=borders.loop_edges)


def analyze_arrays(
    vertices: np.ndarray, faces: np.ndarray, input_report: InputReport, *, params: RepairParams,
    stages: _Stages | None = None,
) -> RepairReport:
    stages = stages or _Stages(None)
    det = _detect(vertices, faces, input_report, params, stages)
    report = det.report
    with stages.stage("verify"):
        report.input_verification = verify_solid(vertices, faces)
    matched_loops = {c.loop_a for c, ok in zip(det.candidates, det.accepted, strict=True) if ok}
    matched_loops |= {c.loop_b for c, ok in zip(det.candidates, det.accepted, strict=True) if ok}
    report.holes = [
        _loop_hole_report(i, det.vertices, loop)
        for i, loop in enumerate(det.loops) if i not in matched_loops
    ]
    report.selection.components_flipped = [int(c) for c in np.flatnonzero(det.flip_component)]
    report.status = "analyzed"
    return report


def repair_arrays(
    vertices: np.ndarray, faces: np.ndarray, input_report: InputReport, *, params: RepairParams,
    stages: _Stages | None = None,
) -> RepairOutcome:
    """The whole repair on arrays: vertices (n, 3) float64, faces (m, 3) int64."""
    stages = stages or _Stages(None)
    det = _detect(vertices, faces, input_report, params, stages)
    report = det.report
    v, f = det.vertices, det.faces
    accepted = [c for c, ok in zip(det.candidates, det.accepted, strict=True) if ok]

    flip_faces = det.flip_component[det.component] if len(det.flip_component) else np.zeros(len(f), bool)
    if np.any(flip_faces):
        f = f.copy()
        f[flip_faces] = f[flip_faces][:, ::-1]
    report.selection.components_flipped = [int(c) for c in np.flatnonzero(det.flip_component)]
    report.selection.faces_flipped = int(np.count_nonzero(flip_faces))

    n_input_faces = len(f)
    on_surface = np.zeros(0, dtype=bool)  # added faces on a surface fitted through their loop
    with stages.stage("stitching"):
        if accepted:
            stitched = stitch_matches(v, f, accepted)
            f = stitched.faces
            per_match = stitched.triangles_per_match
            for m in report.matches:
                m.triangles_added = int(per_match.get(m.id, 0))
    report.table1.matches = len(accepted)
    report.table1.stitching_time = stages.timings.get("stitching", 0.0)

    if params.remove_intersections:
        report.intersections.note = "requested, but intersection removal is not implemented yet; skipped"

    with stages.stage("holes"):
        f, dropped = _drop_conflicting_faces(f, n_input_faces) if len(f) > n_input_faces else (f, 0)
        if dropped:
            report.removed.append(RemovedItem(
                kind="stitch_triangles", count=dropped,
                reason="stitch triangles that would have made an edge non-manifold; their gap is filled as a hole",
            ))
        if params.fill_holes and det.loops:  # no border before stitching: none after it
            loops = find_border_loops(f, np.zeros(len(f), dtype=np.int64)).loops
            n_before_fill = len(f)
            filled = fill_holes(
                v, f, tuple(loops), weights=params.hole_weights, max_dp_vertices=params.max_dp_hole_vertices,
                fair_min_vertices=params.fair_hole_min_vertices,
            )
            v, f, reports, on_surface = _fan_conflicting_fills(v, filled, n_before_fill, tuple(loops))
            report.holes = reports
    report.table1.holes = len(report.holes)
    report.table1.hole_points = int(sum(h.vertices for h in report.holes))
    report.table1.triangulation_time = stages.timings.get("holes", 0.0)

    with stages.stage("shells"):
        shells = orient_shells_outward(v, f)
        f = shells.faces
        refusal = _refuse_shells_without_volume(v, f, shells, n_input_faces, report, on_surface)
        separated = separate_coincident_vertices(v, f)
        v = separated.vertices
        if separated.moved:
            report.removed.append(RemovedItem(
                kind="touching_vertices_separated", count=separated.moved,
                reason=f"copies of split non-manifold vertices pushed {separated.distance:.3g} into their own fan "
                       "of faces so they stay distinct after the float32 round trip (no geometry removed)",
            ))

    with stages.stage("verify"):
        # nothing for the weld to merge when every vertex keeps its own float32 point
        v, f = (to_float32(v), f) if separated.float32_distinct else to_float32_welded(v, f)
        if shells.n_shells > 1:  # rounding can only join shells, never split one
            f = _flat_shells_facing_out(v, f)
        unchanged = f.shape == det.faces.shape and np.array_equal(f, det.faces)
        report.verification = verify_welded(v, f, det.adjacency if unchanged else None)
    report.status, report.reason = _status(report, refusal, det)
    return RepairOutcome(v, f, report)


def _status(report: RepairReport, refusal: str | None, det: _Detection) -> tuple:
    if refusal:
        return "refused", refusal
    v = report.verification
    if not v.reasons and v.manifold3d_ok:
        untouched = (not det.loops and report.topology.faces_flipped_for_consistency == 0
                     and not report.selection.components_flipped and not report.removed)
        return ("already_solid" if untouched else "repaired"), None
    return "unverified", "; ".join(v.reasons) or f"manifold3d: {v.manifold3d_status}"


def _refuse_shells_without_volume(
    v: np.ndarray, f: np.ndarray, shells: ShellOrientation, n_input_faces: int, report: RepairReport,
    on_surface: np.ndarray,
) -> str | None:
    """Refuse an input whose surface mostly bounds nothing: flat shells (a sheet closed by its
    own outline, a loose triangle and its back face) and shells that are mostly added
    triangles (unrelated pieces glued into a blob). Faces from ``n_input_faces`` on were
    added by stitching or filling; those in ``on_surface`` (m,) lie on a surface fitted
    through their loop (a CAD face the exporter dropped) and count as given, not added.

    An open surface that bounds a region once filled (a bowl, a scan with an open bottom)
    keeps its volume and is repaired. Flat shells beside a real solid are kept — no input
    surface is deleted — and named in the report's warnings.
    """
    if shells.n_shells == 0:
        return "the input has no faces left after cleanup"
    added = np.arange(len(f)) >= n_input_faces
    if len(on_surface):
        added &= ~on_surface
    area = shells.face_area
    added_area = np.bincount(shells.shell[added], weights=area[added], minlength=shells.n_shells)
    input_area = shells.shell_area - added_area
    invented = added_area > MAX_ADDED_AREA_RATIO * input_area
    flat = np.abs(shells.shell_volume) < MIN_SHELL_COMPACTNESS * shells.shell_area ** 1.5
    hollow = flat | invented
    if input_area[~hollow].sum() < MIN_SOLID_INPUT_FRACTION * input_area.sum():
        what = "bounds no volume" if np.all(flat) else "is mostly a loose soup or an open sheet"
        return (f"the input {what}: {int(np.count_nonzero(hollow))} of {shells.n_shells} shell(s), holding "
                f"{input_area[hollow].sum() / max(input_area.sum(), 1e-300):.0%} of its surface, enclose no "
                "solid once closed (flat sheets or unrelated triangles); refusing to invent one")
    if np.any(flat):
        report.warnings.append(
            f"{int(np.count_nonzero(flat))} of {shells.n_shells} shells enclose no volume (stray flat pieces, "
            f"{int(np.count_nonzero(flat[shells.shell]))} faces): kept, closed by their own back faces, so no "
            "input surface is lost; a slicer prints nothing for them"
        )
    return None


def _flat_shells_facing_out(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Give flat shells a volume that is not negative when summed as written in float32.

    A flat shell (a stray facet and its back face, or a sliver a few float32 steps thick)
    has volume 0 up to rounding, and a negative sign would read as an inside-out solid. Reversing the shell fixes a thin
    sliver, not a facet and its twin (they swap roles): there the rounding depends on each
    face's first vertex, so faces are rotated to start at their smallest vertex id (a facet
    and its twin then cancel exactly), or else by one or two places, reversed or not,
    whichever first gives a volume ≥ 0 — summed both ways a reader may sum it: Σ(a·(b×c))/6
    and Σ(a·(b×c)/6), which round differently.
    """
    n, shell = face_shells(f, len(v))
    if n <= 1:
        return f
    area = shell_areas(v, f, shell, n)
    start = np.argmin(f, axis=1)
    rows = np.arange(len(f))[:, None]
    canonical = f[rows, (start[:, None] + np.arange(3)) % 3]
    out = f.copy()
    whole, per_face = shell_volume_sums(v, f, shell, n)
    volume = np.abs(whole)
    # rounding each corner to float32 moves it up to |x|·eps/2: a shell thinner than a few
    # such steps has a volume whose sign is rounding noise, whatever its shape
    noise = FLOAT32_NOISE_STEPS * area * float(np.abs(v).max()) * float(np.finfo(np.float32).eps)
    flat = (volume < MIN_SHELL_COMPACTNESS * area**1.5) | (volume < noise)
    pending = flat & ~((whole >= 0) & (per_face >= 0))
    rotations = [np.roll(canonical, -shift, axis=1) for shift in range(3)]
    trials = [f[:, ::-1], *rotations, *(r[:, ::-1] for r in rotations)]
    for trial in trials:
        if not np.any(pending):
            break
        whole, per_face = shell_volume_sums(v, trial, shell, n)
        ok = pending & (whole >= 0) & (per_face >= 0)
        out[ok[shell]] = trial[ok[shell]]
        pending &= ~ok
    return out


def _bad_edge_faces(faces: np.ndarray) -> np.ndarray:
    """(m,) bool: faces on an edge with 3+ faces or sharing a directed edge with another face.

    On the project's one edge sort: a directed edge repeats only on an undirected edge with 2+
    faces, and on one with exactly 2 that is its pair running the same way (inconsistent).
    """
    m = len(faces)
    adjacency = edge_face_adjacency(faces)
    bad = adjacency.halfedge_count > 2
    bad[adjacency.pairs[~adjacency.consistent].ravel()] = True
    return np.asarray(bad.reshape(m, 3).any(axis=1))


def _bad_added_faces(faces: np.ndarray, n_fixed: int) -> np.ndarray:
    """(m - n_fixed,) bool: ``_bad_edge_faces`` of the added faces (index >= n_fixed).

    Every face on an edge of an added face touches that face's vertices, so the edges are
    counted among those faces only, not over the whole mesh.
    """
    added = faces[n_fixed:]
    if len(added) == 0:
        return np.zeros(0, dtype=bool)
    touched = np.zeros(int(faces.max()) + 1, dtype=bool)
    touched[added.ravel()] = True
    near = np.flatnonzero(touched[faces[:n_fixed]].any(axis=1))
    return _bad_edge_faces(np.concatenate([faces[near], added]))[len(near):]


def _fan_conflicting_fills(
    v: np.ndarray, filled: HoleFillResult, n_before: int, loops: tuple[np.ndarray, ...]
) -> tuple[np.ndarray, np.ndarray, list[HoleReport], np.ndarray]:
    """Re-close, by a fan around a new centre vertex, every hole whose fill reuses an edge.

    A hole loop that winds around an existing edge (two of its vertices already joined
    outside the hole) has no triangulation free of that chord; a fan adds only spokes to a
    new vertex, so each loop edge gets exactly one new face and no edge is reused. A fill
    that closed several loops at once (a band, a planar face with holes) is re-fanned loop
    by loop.

    returns : vertices, faces, one report per loop, and (m,) bool: the faces of fills that lie on
        a surface fitted through their loop (``holes.SURFACE_METHODS``)
    """
    faces, vertices = filled.faces, filled.vertices
    hole_on_surface = np.array([r.method in SURFACE_METHODS for r in filled.reports] + [False])
    on_surface = np.zeros(len(faces), dtype=bool)
    on_surface[n_before:] = hole_on_surface[filled.hole_face]
    bad = _bad_added_faces(faces, n_before)
    reports = {r.id: r for r in filled.reports}
    redo = np.unique(filled.hole_face[bad])
    if len(redo) == 0:
        return vertices, faces, list(filled.reports), on_surface
    keep = np.ones(len(faces), dtype=bool)
    keep[n_before:] = ~np.isin(filled.hole_face, redo)
    new_vertices, new_faces = [vertices], [faces[keep]]
    n = len(vertices)
    for hole in np.flatnonzero(np.isin(filled.filled_with, redo)):
        loop = loops[hole]
        centre = vertices[loop].mean(axis=0)
        fan = np.column_stack([np.roll(loop, -1), loop, np.full(len(loop), n)])
        new_vertices.append(centre[None, :])
        new_faces.append(fan)
        n += 1
        old = reports[int(hole)]
        reports[int(hole)] = old.model_copy(update={
            "method": "centre_fan", "triangles_added": len(fan), "vertices_added": 1,
            "fill_area": float(triangle_areas(np.vstack(new_vertices), fan).sum()),
            "note": "every triangulation of this loop reuses an existing edge; closed by a fan "
                    "around a new centre vertex instead",
        })
    faces_out = np.vstack(new_faces)
    on_surface = np.concatenate([on_surface[keep], np.zeros(len(faces_out) - int(keep.sum()), dtype=bool)])
    return np.vstack(new_vertices), faces_out, [reports[k] for k in sorted(reports)], on_surface


def _drop_conflicting_faces(faces: np.ndarray, n_fixed: int) -> tuple[np.ndarray, int]:
    """Remove added faces (index >= n_fixed) that share a directed edge or sit on a 3+-face edge."""
    dropped_total = 0
    while True:
        bad_added = _bad_added_faces(faces, n_fixed)
        if not np.any(bad_added):
            return faces, dropped_total
        dropped_total += int(np.count_nonzero(bad_added))
        faces = np.concatenate([faces[:n_fixed], faces[n_fixed:][~bad_added]])


def _match_reports(matched, candidates, accepted, selection, loop_component) -> list[MatchReport]:
    reports = [r.model_copy() for r in getattr(matched, "reports", ())]
    by_id = {r.id: r for r in reports}
    reasons = list(getattr(selection, "reasons", None) or [None] * len(candidates))
    for c, ok, why in zip(candidates, accepted, reasons, strict=True):
        r = by_id.get(c.id)
        if r is None:
            r = MatchReport(
                id=int(c.id), border_a=int(c.loop_a), border_b=int(c.loop_b),
                component_a=int(loop_component[c.loop_a]), component_b=int(loop_component[c.loop_b]),
                kind="inverted" if c.inverted else "direct", points=int(c.points), length=float(c.length),
                mean_gap=float(c.mean_gap), max_gap=float(c.max_gap), score=float(c.score), accepted=bool(ok),
                vertices_a=len(c.chain_a), vertices_b=len(c.chain_b),
            )
            reports.append(r)
        r.accepted = bool(ok)
        if not ok and r.reason is None:
            r.reason = why or "inconsistent with higher-scoring matches"
    return sorted(reports, key=lambda r: r.id)


def _loop_length(v: np.ndarray, loop: np.ndarray) -> float:
    return float(loop_perimeters(v[loop]))


def _loop_hole_report(i: int, v: np.ndarray, loop: np.ndarray) -> HoleReport:
    p = v[loop]
    return HoleReport(
        id=i, vertices=len(loop), perimeter=_loop_length(v, loop), fill_area=0.0, triangles_added=0,
        centroid=tuple(p.mean(axis=0)), bbox_min=tuple(p.min(axis=0)), bbox_max=tuple(p.max(axis=0)),
        note="detected only (analyze)",
    )


__all__ = ["RepairOutcome", "analyze_arrays", "analyze_file", "repair_arrays", "repair_file", "VerifyReport"]
