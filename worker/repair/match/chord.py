"""The local chord error of a border, and footprint pairs within a per-footprint ε (issue 11).

A CAD exporter meshes each face on its own: the two sides of a curved edge cut it into
different chords, and the crack between them is as wide as the coarser side's chord
sagitta, varying along the edge with its curvature and the chord lengths. One global ε
(Barequet & Sharir §5.2, §8) fitted to the straight cracks misses such a crack, and one
wide enough for it floods the vote elsewhere. Here each footprint carries the sagitta of
the border edge holding it, estimated from the border's own turning: a chord of length L
of an arc of radius ρ turns the polyline by θ ≈ L/ρ at each end and lies θ·L/8 off the
arc. A corner (turning by more than ``CHORD_MAX_TURN``) bounds a curve, it is not one;
an edge takes the smaller turn of its two ends, so the edges beside a corner count as
straight. A pair votes within ε + ``CHORD_EPSILON_FACTOR`` × the larger sagitta of the two.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from worker.repair.geometry import pair_distances
from worker.repair.match.footprints import Footprints
from worker.repair.tolerances import CHORD_CONCAVE_COS, CHORD_EPSILON_FACTOR, CHORD_MAX_TURN

if TYPE_CHECKING:
    from scipy.spatial import cKDTree


def chord_error(vertices: np.ndarray, loops: tuple[np.ndarray, ...] | list[np.ndarray],
                fp: Footprints, inward: np.ndarray | None = None) -> np.ndarray:
    """(n,) float64 estimated chord sagitta of the border edge holding each footprint.

    inward : optional (n, 3) in-face direction of each footprint (``inface_directions``):
    where the border bends away from its own face in the face's plane (a concave rim, the
    centre of curvature outside the face, more than 60° from the in-face direction), its
    chords cut across the other side's face instead of leaving a gap: no widening there.
    """
    if len(fp.points) == 0:
        return np.zeros(0)
    lv = np.concatenate([np.asarray(lp, dtype=np.int64) for lp in loops])
    nl = np.array([len(lp) for lp in loops], dtype=np.int64)
    lid = np.repeat(np.arange(len(loops)), nl)
    pos = np.arange(len(lv)) - fp.vertex_start[lid]
    nxt = fp.vertex_start[lid] + (pos + 1) % nl[lid]
    prv = fp.vertex_start[lid] + (pos - 1) % nl[lid]
    out_dir = vertices[lv[nxt]] - vertices[lv]
    length = np.linalg.norm(out_dir, axis=1)
    out_dir /= np.maximum(length, 1e-300)[:, None]
    in_dir = out_dir[prv]  # the edge ending at each vertex
    turn = np.arccos(np.clip(np.einsum("ij,ij->i", in_dir, out_dir), -1.0, 1.0))
    turn = np.where((turn <= CHORD_MAX_TURN) & (nl[lid] >= 3), turn, 0.0)
    edge_turn = np.minimum(turn, turn[nxt])  # edge from each vertex to the next
    sagitta = edge_turn * length / 8.0
    at = fp.vertex_start[fp.loop] + fp.segment
    out = sagitta[at]
    if inward is not None:
        bend = (out_dir - in_dir)[at] + (out_dir - in_dir)[nxt[at]]  # towards the centre of curvature
        bend /= np.maximum(np.linalg.norm(bend, axis=1), 1e-300)[:, None]
        out = np.where(np.einsum("ij,ij->i", bend, inward) < -CHORD_CONCAVE_COS, 0.0, out)
    return out


def pairs_within(points: np.ndarray, epsilon: float, extra: np.ndarray | None,
                 tree: cKDTree | None = None) -> np.ndarray:
    """(k, 2) int64 index pairs i < j of points (n, 3) closer than ε + max(extra_i, extra_j).

    extra : (n,) float64 ≥ 0 per-point widening (``CHORD_EPSILON_FACTOR`` × ``chord_error``),
    or None for one ε. The points with a widening are queried in half-octave bands of their
    radius, each band against all points, so one coarse curve does not widen the search of
    every other footprint. Where the first band holds so many points that one search of all
    points at its radius finds fewer pairs than ε's search and that band's (``_merge_first_band``),
    the two are one search: a curved part whose every footprint is widened a little.
    Pairs come in no particular order. tree : a ``cKDTree`` of these points already built, or None.
    """
    return pairs_within_radius(points, epsilon, search_radius(epsilon, extra, len(points)), tree)


def pairs_within_radius(points: np.ndarray, epsilon: float, radius: np.ndarray,
                        tree: cKDTree | None = None) -> np.ndarray:
    """``pairs_within``'s pairs, i < j closer than max(radius_i, radius_j), radius (n,) ≥ ε
    being ``search_radius``'s."""
    from scipy.spatial import cKDTree  # 75 ms of import: only inputs with borders need it

    tree = cKDTree(points) if tree is None else tree
    wide = np.flatnonzero(radius > epsilon)
    if len(wide) == 0:
        return tree.query_pairs(epsilon, output_type="ndarray").astype(np.int64, copy=False)
    band = np.floor(2.0 * np.log2(radius[wide] / epsilon)).astype(np.int64)
    first = wide[band == 0]
    reach = float(epsilon)  # every pair this near is found by the search of all points
    if len(first) and _merge_first_band(len(points), len(first), float(radius[first].max()) / epsilon):
        reach = float(radius[first].max())
        wide, band = wide[band > 0], band[band > 0]
    base = tree.query_pairs(reach, output_type="ndarray").astype(np.int64, copy=False)
    if reach > epsilon:
        i, j = base[:, 0], base[:, 1]
        base = base[pair_distances(points, i, j) <= np.maximum(radius[i], radius[j])]
    found = [base]
    for b in np.unique(band):
        ids = wide[band == b]
        m = cKDTree(points[ids]).sparse_distance_matrix(tree, float(radius[ids].max()), output_type="ndarray")
        i, j, d = ids[m["i"]], m["j"].astype(np.int64), m["v"]
        # each pair once: not within reach (the base has it), found from its wider end (i < j on a tie)
        keep = (d > reach) & (d <= radius[i]) & ((radius[i] > radius[j]) | ((radius[i] == radius[j]) & (i < j)))
        found.append(np.stack([np.minimum(i[keep], j[keep]), np.maximum(i[keep], j[keep])], axis=1))
    return np.concatenate(found)


def search_radius(epsilon: float, extra: np.ndarray | None, n_points: int) -> np.ndarray:
    """(n,) float64 the search radius of each point as ``pairs_within`` sees it: ε + extra, where a
    widening under 5% of ε is none."""
    radius = np.full(n_points, float(epsilon))
    if extra is not None:
        wide = extra > 0.05 * epsilon
        radius[wide] = epsilon + extra[wide]
    return radius


def _merge_first_band(n_points: int, n_first: int, ratio: float) -> bool:
    """Whether one search of all ``n_points`` at ``ratio`` × ε finds fewer pairs than a search at
    ε and one of the first band's ``n_first`` points at ``ratio`` × ε: border footprints lie on
    curves beside surfaces, so a search at radius r finds about r² pairs per point."""
    return n_points * ratio**2 <= n_points + n_first * ratio**2


def widening(vertices: np.ndarray, loops: tuple[np.ndarray, ...] | list[np.ndarray], fp: Footprints,
             inward: np.ndarray | None = None) -> np.ndarray:
    """(n,) float64 the per-footprint widening of ε: ``CHORD_EPSILON_FACTOR`` × chord error."""
    return CHORD_EPSILON_FACTOR * chord_error(vertices, loops, fp, inward)
