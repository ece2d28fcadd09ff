"""Fans of needle triangles re-stripped: the same surface, triangulated so that no face box spans it.

A long edge met by the many short edges of a finer neighbour (a T-junction that an exporter
closed) is often triangulated as a fan: one apex A, and faces (A, P_i, P_i+1) to a chain of
vertices P_1 … P_k running along the fan's longest ray A–P_k. Every face of the fan is a needle
(width ~1e-7 of its length) and as long as the fan, so every face box holds every other: any
bounding-box broad phase sees k² candidate pairs (the intersection stage gives up on its pair
budget, and meshlib's self-intersection test takes tens of seconds on a 20k-face mesh).

The fan is replaced by a strip: Steiner points S_j on the chord A–P_k, at the feet of every r-th
chain vertex (r = ⌈√(k−1)⌉, float32 points within a float32 step of the chord), and the faces
between the chain and the chord zipped in order along it; the face on the other side of the
chord, (A, P_k, Q), becomes the fan from Q over the split chord. The chain must run forward along
the chord and stay on one side of it (the fan's polygon is then simple, even where the input's
own faces fold over one another, as float32 noise makes them do far from the apex), and every new
face must keep a positive area: the strip tiles the polygon, so the surface moves by no more than
the fan's flatness (FAN_FLATNESS) and a float32 step; the mesh stays closed, its orientation kept.
Candidate pairs fall from ~k² to ~k^1.5. Only the input's fans are re-stripped: the sub-fans a
strip makes around its Steiner points (r faces) are left as they are.

    vertices_out[:len(vertices)] == vertices; faces_out[i] came from faces[source[i]]
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from worker.repair.topology.adjacency import EdgeAdjacency, edge_face_adjacency
from worker.repair.topology.fan_strip import strip_fan
from worker.repair.topology.needle_fans import Fan, find_fans

# The chain may lie this far (a fraction of the bounding-box diagonal) off the fan's plane; the
# surface moves by at most about that much.
FAN_FLATNESS = 1e-6
# Fans found again after a round (an across face that was itself in a fan is done the next round).
MAX_ROUNDS = 4


@dataclass(frozen=True)
class FanSplit:
    """vertices (n', 3) float64 (the input's first, then the Steiner points), faces (m', 3) int64,
    source (m',) int64 (the input face each came from), fans re-stripped, the faces they replaced
    (fans and their across faces) and the Steiner points added."""

    vertices: np.ndarray
    faces: np.ndarray
    source: np.ndarray
    fans: int
    faces_replaced: int
    points_added: int


def split_needle_fans(vertices: np.ndarray, faces: np.ndarray) -> FanSplit:
    """Re-strip the needle fans of a closed mesh (vertices (n, 3) float64, faces (m, 3) int64)."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    source = np.arange(len(f), dtype=np.int64)
    fans = replaced = 0
    if len(f) == 0:
        return FanSplit(v, f, source, 0, 0, 0)
    n_in = len(v)
    made = np.zeros(len(f), bool)  # faces a round made: their fans are strips already, left alone
    flat = 0.0
    for _ in range(MAX_ROUNDS):
        found = [fan for fan in find_fans(v, f) if not made[fan.faces].any()]
        if not found:
            break
        if not flat:  # the input's diagonal (the Steiner points lie inside its box)
            flat = FAN_FLATNESS * float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
        v, f, source, done, kept = _restrip_round(v, f, source, found, flat)
        if not done:
            break
        fans, replaced = fans + done, replaced + int((~kept).sum())
        made = np.r_[made[kept], np.ones(len(f) - int(kept.sum()), bool)]
    return FanSplit(v, f, source, fans, replaced, len(v) - n_in)


def _restrip_round(v: np.ndarray, f: np.ndarray, source: np.ndarray, fans: list[Fan], flat: float,
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, np.ndarray]:
    """Every fan of ``fans`` that passes its checks and touches no face another one took, re-stripped;
    the faces kept (m,) bool come first in the result, in order."""
    adj = edge_face_adjacency(f)
    taken = np.zeros(len(f), bool)
    new_points: list[np.ndarray] = []
    new_faces: list[np.ndarray] = []
    new_source: list[np.ndarray] = []
    n_next = len(v)
    done = 0
    for fan in fans:
        across = _across_face(f, adj, fan)
        if across < 0 or taken[fan.faces].any() or taken[across]:
            continue
        q = _third_vertex(f[across], fan.apex, int(fan.chain[-1]))
        if q in set(fan.chain.tolist()) or q == fan.apex:
            continue
        strip = strip_fan(v, fan, q, flat, n_next)
        if strip is None:
            continue
        points, tris, from_across = strip
        taken[fan.faces] = True
        taken[across] = True
        new_points.append(points)
        new_faces.append(tris)
        new_source.append(np.where(from_across, source[across], source[fan.faces[0]]))
        n_next += len(points)
        done += 1
    if not done:
        return v, f, source, 0, ~taken
    keep = ~taken
    return (np.concatenate([v, *new_points]), np.concatenate([f[keep], *new_faces]),
            np.concatenate([source[keep], *new_source]), done, keep)


def _across_face(f: np.ndarray, adj: EdgeAdjacency, fan: Fan) -> int:
    """The face on the other side of the chord apex–chain[-1], or -1 when the chord's edges (and the
    fan's inner rays) are not plain manifold edges."""
    if (adj.halfedge_count[(3 * fan.faces[:, None] + np.arange(3)).ravel()] != 2).any():
        return -1
    last = int(fan.faces[-1])
    end = int(fan.chain[-1])
    for j in range(3):
        a, b = int(f[last, j]), int(f[last, (j + 1) % 3])
        if {a, b} == {fan.apex, end}:
            twin = adj.twin[3 * last + j]
            return int(twin // 3) if twin >= 0 and not np.isin(twin // 3, fan.faces) else -1
    return -1


def _third_vertex(face: np.ndarray, a: int, b: int) -> int:
    return int(next(int(x) for x in face if int(x) not in (a, b)))
