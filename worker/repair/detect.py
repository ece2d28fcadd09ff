"""Detection: the stages before any repair (Barequet & Sharir §4–5), shared by repair and analysis.

    clean soup → split non-manifold → orient components → border loops (§4)
    → merge nearby border vertices → lay folded planar caps flat → ε and lengths
    → match border portions (§5.1–5.2) → select consistent matches (§5.3)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from worker.repair.background import Background
from worker.repair.finish.manifold_ahead import ManifoldAhead, SolidAhead, start_ahead, start_solid_ahead
from worker.repair.match.scale import ResolvedLengths, resolve_lengths
from worker.repair.params import RepairParams
from worker.repair.report import EpsilonEstimate, InputReport, ParameterValue, RemovedItem, RepairReport
from worker.repair.stages import StageTimer
from worker.repair.tolerances import WIDE_EPSILON_STEPS
from worker.repair.topology.adjacency import EdgeAdjacency
from worker.repair.topology.analysis import TopologyAnalysis, analyze_topology, topology_report
from worker.repair.topology.borders import BorderLoops
from worker.repair.topology.cleanup import clean_soup, drop_unreferenced

if TYPE_CHECKING:
    from worker.repair.match.match import Match


@dataclass(frozen=True)
class Detection:
    """What the detection stages found: the oriented, split mesh and its candidate matches."""

    vertices: np.ndarray
    faces: np.ndarray
    component: np.ndarray  # (m,) int64 component of each face
    loops: tuple[np.ndarray, ...]
    candidates: tuple[Match, ...]
    accepted: np.ndarray  # (k,) bool per candidate
    flip_component: np.ndarray  # (c,) bool
    flipped: np.ndarray  # (m,) bool faces reversed for consistency
    report: RepairReport
    adjacency: EdgeAdjacency  # edge_face_adjacency(faces)
    n_components: int
    float32_distinct: bool  # every vertex a float32 point of its own: float32 input, nothing split
    float32_input: bool  # the input's coordinates are float32 (binary STL)
    regions: int  # components once joined across cracks (borders within ε₂): closed shells expected at most
    reach: float  # that ε₂
    ahead: ManifoldAhead | None  # manifold3d's verdict on the cleaned mesh, under way while nothing needed repair
    solid_ahead: SolidAhead | None  # the cleaned mesh's volume terms, likewise
    untouched: bool  # cleanup removed nothing, topology found nothing to repair (no border, pinch or flip)
    double_sided: np.ndarray  # (j, 3, 3) corners of faces whose opposite copy cleanup dropped


def detect(
    vertices: np.ndarray, faces: np.ndarray, input_report: InputReport, params: RepairParams, stages: StageTimer
) -> Detection:
    report = RepairReport(status="analyzed", input=input_report)
    with stages.stage("cleanup"):
        clean = clean_soup(vertices, faces, sort_edges=True)
        report.cleanup = clean.report
        report.removed.extend(clean.removed)
        # manifold3d's verdict on the cleaned mesh, beside topology: the mesh verified at the end unless
        # the repair changes it (stopped after its manifold check, its peak RSS stays low: bench/README.md)
        ahead = start_ahead(clean.vertices, clean.faces)
        # and the shells' volume terms of that mesh, on the second core beside topology
        solid_ahead = start_solid_ahead(clean.vertices, clean.faces)
    with stages.stage("topology"):
        topo = analyze_topology(clean.vertices, clean.faces, clean.adjacency)
        flipped = topo.oriented.flipped
        # closed, manifold and oriented: the mesh verified at the end is this one unless a shell is inside out
        untouched = not (tuple(topo.borders.loops) or topo.split.nonmanifold_vertices or flipped.any())
        if ahead is not None and not untouched:
            ahead.cancel(wait=False)  # its first phase ends in its own time, beside the repair
            ahead = None
        if solid_ahead is not None and (not untouched or topo.oriented.n_components != 1):
            solid_ahead.cancel()
            solid_ahead = None
        lengths = _lengths(topo.split.vertices, topo.borders.loops, params)
        if tuple(topo.borders.loops) and params.nearby_radius != 0:
            # the border stages are imported by a mesh with borders (~0.1 s, not on a closed one)
            from worker.repair.topology.nearby import merge_nearby_border_vertices, resolve_radius

            radius, report.parameters["nearby_radius"] = resolve_radius(
                params.nearby_radius, topo.split.vertices, lengths.discretization)
            nearby = merge_nearby_border_vertices(topo.split.vertices, topo.oriented.faces, tuple(topo.borders.loops),
                                                  radius)
            if nearby.merged:
                report.removed.append(RemovedItem(
                    kind="nearby_vertices_merged", count=nearby.merged,
                    reason=f"border vertices within {radius:.3g} of another (at most {nearby.max_distance:.3g} "
                           "away) merged into it where that joins the two sides of a slit into one edge: copies of "
                           "one vertex",
                ))
                # a merge makes no face degenerate or duplicate: no second cleanup
                topo = analyze_topology(*drop_unreferenced(topo.split.vertices, nearby.faces))
                flipped = flipped ^ topo.oriented.flipped  # the merge keeps the faces and their order
                lengths = _lengths(topo.split.vertices, topo.borders.loops, params)
        if tuple(topo.borders.loops):
            topo, flipped = _flatten_caps(report, topo, flipped)
    oriented, borders = topo.oriented, topo.borders
    v, f = topo.split.vertices, oriented.faces
    loops = tuple(borders.loops)
    report.topology, report.table1 = topology_report(topo)
    report.parameters.update(lengths.parameters)
    matching = _match(v, f, loops, borders, oriented.n_components, lengths, params, stages, report) if loops \
        else _Matching((), np.zeros(0, dtype=bool), np.zeros(oriented.n_components, dtype=bool),
                       oriented.n_components, 0.0)
    candidates, accepted, flip, regions, reach = matching
    distinct = vertices.dtype == np.float32 and topo.split.nonmanifold_vertices == 0
    return Detection(v, f, oriented.component, loops, candidates, accepted, flip, flipped, report, topo.adjacency,
                     oriented.n_components, distinct, vertices.dtype == np.float32, regions, reach, ahead, solid_ahead,
                     untouched and not clean.removed and not topo.split.nonmanifold_edges
                     and not topo.oriented.non_orientable.any(), clean.double_sided)


class _Matching(NamedTuple):
    candidates: tuple[Match, ...]
    accepted: np.ndarray  # (k,) bool per candidate
    flip_component: np.ndarray  # (c,) bool
    regions: int  # components once joined across cracks: closed shells expected at most
    reach: float  # the ε₂ of that count


def _match(v: np.ndarray, f: np.ndarray, loops: tuple[np.ndarray, ...], borders: BorderLoops, n_components: int,
           lengths: ResolvedLengths, params: RepairParams, stages: StageTimer, report: RepairReport) -> _Matching:
    """ε, the matches of border portions (§5.1–5.2), a consistent selection (§5.3), the crack-region count."""
    from worker.repair.match.epsilon import estimate_epsilon
    from worker.repair.match.footprints import sample_borders
    from worker.repair.match.match import match_border_portions
    from worker.repair.match.reports import match_reports
    from worker.repair.match.select import select_consistent_matches
    from worker.repair.topology.regions import count_crack_regions

    with stages.stage("matching"):
        # the footprints (§5.1) the ε estimate, matching and the region count each take alike
        samples = sample_borders(v, [np.asarray(lp, dtype=np.int64) for lp in loops], lengths.discretization, f,
                                 borders.loop_edges)
        eps = EpsilonEstimate(value=params.epsilon, method="given by the caller") if params.epsilon is not None \
            else estimate_epsilon(v, borders.loops, discretization=lengths.discretization,
                                  loop_component=borders.loop_component, faces=f, loop_edges=borders.loop_edges,
                                  samples=samples)
        report.epsilon = eps
        report.parameters["epsilon"] = ParameterValue(
            value=eps.value, source="user" if params.epsilon is not None else "estimated", note=eps.method
        )

        def regions_within(reach: float) -> int:
            return count_crack_regions(v, loops, borders.loop_component, n_components, reach=reach,
                                       discretization=lengths.discretization, samples=samples)

        # its kd-tree queries release the GIL: counted beside matching, at the reach of matching's
        # second round (ε₂), which matching returns unless no footprint was left for that round
        likely_reach = max(eps.value, WIDE_EPSILON_STEPS * lengths.discretization)
        regions_ahead = Background(lambda: regions_within(likely_reach))
        matched = match_border_portions(
            v, loops, borders.loop_component, epsilon=eps.value, discretization=lengths.discretization,
            max_mismatches=params.max_mismatches, min_votes=params.min_votes, min_score=params.min_score,
            score_offset=lengths.score_offset, faces=f, loop_edges=borders.loop_edges, samples=samples,
        )
        candidates = tuple(matched.candidates)
        reach = matched.epsilon_wide
        regions = regions_ahead.result()
        if reach != likely_reach:
            regions = regions_within(reach)
    with stages.stage("selection"):
        selection = select_consistent_matches(candidates, borders.loop_component, n_components)
        accepted = np.asarray(selection.accepted, dtype=bool)
        flip = np.asarray(selection.flip_component, dtype=bool)
        report.selection = selection.report
    report.matches = match_reports(matched, candidates, accepted, selection, borders.loop_component)
    return _Matching(candidates, accepted, flip, regions, reach)


def _flatten_caps(report: RepairReport, topo: TopologyAnalysis,
                  flipped: np.ndarray) -> tuple[TopologyAnalysis, np.ndarray]:
    """``planar_caps`` on the oriented faces; the topology found again when a cap was laid flat."""
    from worker.repair.topology.planar_caps import flatten_caps

    oriented, borders = topo.oriented, topo.borders
    caps = flatten_caps(topo.split.vertices, oriented.faces, oriented.component, tuple(borders.loops),
                        borders.loop_component)
    if not caps.caps:
        return topo, flipped
    report.removed.append(RemovedItem(
        kind="planar_caps_flattened", count=caps.caps,
        reason=f"planar faces without inner vertices whose jittered outline folded their needles over, moved "
               f"onto their planes (by at most {caps.max_move:.3g}) and triangulated again from the outline",
    ))
    # the caps' faces keep their slots and orientation: same loops, other faces holding them
    topo = analyze_topology(caps.vertices, caps.faces)
    return topo, flipped ^ topo.oriented.flipped


def _lengths(v: np.ndarray, loops: tuple[np.ndarray, ...] | list[np.ndarray], params: RepairParams) -> ResolvedLengths:
    edges = _border_edges(v, loops)
    # the length-weighted median: half the border's length (so of its footprints) lies on edges this long or longer
    ordered = np.sort(edges)
    upto = np.cumsum(ordered)
    border_edge = float(ordered[np.searchsorted(upto, upto[-1] / 2)]) if len(edges) and upto[-1] > 0 else 0.0
    # column by column: numpy's axis-0 max of (n, 3) rows is 5x slower (55 ms at 650k vertices)
    extent = np.array([v[:, j].max() - v[:, j].min() for j in range(3)]) if len(v) else np.zeros(3)
    return resolve_lengths(params, extent, float(edges.sum()), border_edge)


def _border_edges(v: np.ndarray, loops: tuple[np.ndarray, ...] | list[np.ndarray]) -> np.ndarray:
    """Lengths of the border loops' edges (each loop closed), all loops at once."""
    if not len(loops):
        return np.zeros(0)
    ids = np.concatenate([np.asarray(loop, dtype=np.int64) for loop in loops])
    size = np.array([len(loop) for loop in loops], dtype=np.int64)
    first = np.cumsum(size) - size
    nxt = np.arange(1, len(ids) + 1)
    nxt[first + size - 1] = first  # each loop's last vertex joins its first
    return np.linalg.norm(v[ids[nxt]] - v[ids], axis=1)


__all__ = ["Detection", "detect"]
