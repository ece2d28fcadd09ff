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

import math
from dataclasses import dataclass

import numpy as np

from worker.repair.topology.adjacency import EdgeAdjacency, edge_face_adjacency

# A face is a needle when its width (twice its area over its longest edge) is below this share
# of that edge: the fans' faces are ~1e-7, a well-shaped mesh's slenderest faces ~1e-2.
NEEDLE_ASPECT = 1e-3
# Fans of fewer faces are left as they are: their k² pairs are few.
MIN_FAN_FACES = 8
# The chain may lie this far (a fraction of the bounding-box diagonal) off the fan's plane; the
# surface moves by at most about that much.
FAN_FLATNESS = 1e-6
# Positions tried along the chord for each Steiner point, for the float32 point nearest it.
SLIDE_SAMPLES = 1024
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


@dataclass(frozen=True)
class _Fan:
    """apex, chain (k,) vertex ids with faces (apex, chain[i], chain[i+1]) (k−1,), mirrored when the
    fan's chord is apex–chain[0] (the chain is then reversed and every face reads backwards)."""

    apex: int
    chain: np.ndarray
    faces: np.ndarray
    mirrored: bool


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
        found = [fan for fan in _find_fans(v, f) if not made[fan.faces].any()]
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


def _needles(v: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Needle faces (k,) and, per needle, the corner opposite its shortest edge (the fan's apex).

    Edge j runs corner j -> j+1. Computed one coordinate column at a time (the arithmetic of
    ``np.linalg.norm`` and ``np.cross`` on (m, 3, 3) corner arrays, in the same order, without
    building them: a clean 1M-face mesh has no needle and paid ~0.9 s of CPU for the arrays)."""
    corner = [np.asarray(f[:, j]) for j in range(3)]
    column = [np.ascontiguousarray(v[:, i]) for i in range(3)]
    edges = []  # edges[j][i]: coordinate i of edge j
    for j in range(3):
        head, tail = corner[(j + 1) % 3], corner[j]
        edges.append([column[i][head] - column[i][tail] for i in range(3)])
    length = [np.sqrt(_squared_norm(e)) for e in edges]
    (ax, ay, az), (bx, by, bz) = edges[0], edges[1]
    area2 = np.sqrt(_squared_norm([ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx]))
    longest = np.maximum(np.maximum(length[0], length[1]), length[2])
    needle = np.flatnonzero((area2 < NEEDLE_ASPECT * longest ** 2) & (longest > 0))
    shortest = np.stack([x[needle] for x in length], axis=1).argmin(axis=1)
    return needle, (shortest + 2) % 3


def _squared_norm(xyz: list[np.ndarray]) -> np.ndarray:
    """x² + y² + z², summed in that order (as ``np.linalg.norm`` reduces a row of three)."""
    x, y, z = xyz
    out = x * x
    out += y * y
    out += z * z
    return out


def _find_fans(v: np.ndarray, f: np.ndarray) -> list[_Fan]:
    """The fans of MIN_FAN_FACES needles or more: runs of needles around one apex, each sharing the
    ray apex–chain[i] with the next (list ranking by pointer doubling, no walk over the faces)."""
    needle, apex_corner = _needles(v, f)
    if len(needle) < MIN_FAN_FACES:
        return []
    rows = np.arange(len(needle))
    apex = f[needle, apex_corner]
    x = f[needle, (apex_corner + 1) % 3]
    y = f[needle, (apex_corner + 2) % 3]
    n = len(v)
    key_x, key_y = apex * n + x, apex * n + y
    order = np.argsort(key_x, kind="stable")
    pos = np.clip(np.searchsorted(key_x[order], key_y), 0, len(order) - 1)
    nxt = np.where(key_x[order][pos] == key_y, order[pos], -1)  # the needle across the ray apex–y
    has_prev = np.zeros(len(needle), bool)
    has_prev[nxt[nxt >= 0]] = True
    # distance to the end of each run and the run's last needle, by doubling
    dist = (nxt >= 0).astype(np.int64)
    last = np.where(nxt >= 0, nxt, rows)
    jump = last.copy()
    for _ in range(int(math.ceil(math.log2(len(needle) + 1)))):
        more = nxt[jump] >= 0
        dist = dist + np.where(more, dist[jump], 0)
        jump = np.where(more, jump[jump], jump)
        last = jump
    # a cycle of needles (a whole fan round a vertex) has no start: it is left alone
    start = ~has_prev
    run = np.full(len(needle), -1, np.int64)
    run_of_start = np.flatnonzero(start)
    run[run_of_start] = run_of_start
    head_of_last = np.full(len(needle), -1, np.int64)
    head_of_last[last[run_of_start]] = run_of_start
    run = head_of_last[last]
    out = []
    sizes = np.bincount(run[run >= 0], minlength=len(needle))
    for head in np.flatnonzero(sizes >= MIN_FAN_FACES):
        mine = np.flatnonzero(run == head)
        mine = mine[np.argsort(-dist[mine], kind="stable")]
        chain = np.concatenate([x[mine], y[mine[-1:]]])
        if len(np.unique(chain)) != len(chain):
            continue
        a = int(apex[head])
        # the chord is the ray to the farthest chain vertex: the faces before it and those after it
        # (read backwards) are two fans along that one chord
        far = int(np.linalg.norm(v[chain] - v[a], axis=1).argmax())
        for part in (_fan(v, a, chain[:far + 1], needle[mine[:far]], False),
                     _fan(v, a, chain[far:][::-1], needle[mine[far:]][::-1], True)):
            if part is not None:
                out.append(part)
    out.sort(key=lambda fan: -len(fan.faces))
    return out


def _fan(v: np.ndarray, apex: int, chain: np.ndarray, faces: np.ndarray, mirrored: bool) -> _Fan | None:
    """The fan's start that runs in order along its chord, if it has MIN_FAN_FACES faces."""
    chain = _simple_prefix(v[chain] - v[apex], chain)
    if len(chain) <= MIN_FAN_FACES:
        return None
    return _Fan(apex, chain, faces[:len(chain) - 1], mirrored)


def _restrip_round(v: np.ndarray, f: np.ndarray, source: np.ndarray, fans: list[_Fan], flat: float,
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
        strip = _strip(v, fan, q, flat, n_next)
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


def _across_face(f: np.ndarray, adj: EdgeAdjacency, fan: _Fan) -> int:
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


def _strip(v: np.ndarray, fan: _Fan, q: int, flat: float, first_id: int,
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Steiner points (s, 3), faces (t, 3) replacing the fan and its across face (apex, chain[-1], q),
    and which of them replace the across face (t,) bool; None when the chain lies off the fan's plane
    by more than ``flat``, or a new face would fold (non-positive area in the fan's plane, or in the
    across face's plane, with the Steiner points at their float32 values)."""
    a, chain = fan.apex, fan.chain
    origin = v[a]
    chord = v[chain[-1]] - origin
    length = float(np.linalg.norm(chord))
    u = chord / length
    rel = v[chain] - origin
    along = rel @ u
    normal = np.cross(rel[:-1], rel[1:]).sum(axis=0)  # the faces' as read (backwards when mirrored)
    if not np.linalg.norm(normal) > 0:
        return None
    normal /= np.linalg.norm(normal)
    if np.abs(rel @ normal).max() > flat:
        return None
    side = rel @ np.cross(normal, u)
    k = len(chain)
    r = int(math.ceil(math.sqrt(k - 1)))
    picks = np.arange(r, k - 1, r)
    picks = picks[(along[picks] > 0) & (along[picks] < length)]
    if len(picks) == 0:
        return None
    steiner = first_id + np.arange(len(picks))
    top = np.concatenate([[a], steiner])
    top_along = np.concatenate([[0.0], along[picks]])
    # zip chain and chord in order along it; at a tie the chain vertex comes first
    events = np.concatenate([along[1:], top_along[1:]])
    is_chain = np.concatenate([np.ones(k - 1, bool), np.zeros(len(picks), bool)])
    order = np.lexsort((~is_chain, events))
    is_chain = is_chain[order]
    i = np.cumsum(is_chain)  # chain index reached after each event
    j = np.cumsum(~is_chain)  # chord index reached after each event
    tris = np.where(is_chain[:, None],
                    np.stack([top[j], chain[i - 1], chain[np.minimum(i, k - 1)]], axis=1),
                    np.stack([top[np.maximum(j - 1, 0)], chain[i], top[np.minimum(j, len(top) - 1)]], axis=1))
    local = np.full(first_id + len(picks), -1, np.int64)
    local[chain] = np.arange(k)
    local[steiner] = k + np.arange(len(picks))
    local[a] = k + len(picks)
    cut = np.concatenate([[a], steiner, [chain[-1]]])
    fan_q = np.stack([cut[:-1], cut[1:], np.full(len(cut) - 1, q)], axis=1)
    q_normal = np.cross(chord, v[q] - origin)
    feet = origin + (along[picks] / length)[:, None] * chord
    # float32 points (as the output stores them: the float32 round trip moves nothing here) next to
    # the chord, the faces on both sides checked with them as they are; where the across face is
    # nearly flat itself, points sliding up to a quarter of the chain's smallest step are tried too
    for samples in (1, SLIDE_SAMPLES):
        points = _float32_near_line(feet, origin, u, float(np.diff(along).min()) / 4, samples)
        xs = np.concatenate([along, (points - origin) @ u, [0.0]])
        ys = np.concatenate([side, (points - origin) @ np.cross(normal, u), [0.0]])
        cut_points = np.concatenate([origin[None], points, v[chain[-1]][None]])
        q_area = np.cross(cut_points[1:] - cut_points[:-1], v[q] - cut_points[:-1]) @ q_normal
        # the chain in order along the chord and strictly on one side of it: the fan's polygon is
        # simple (even where its own faces fold over one another), and a strip of positive faces tiles it
        if side[:-1].max() < 0.0 and _area2d(xs, ys, local[tris]).min() > 0.0 and q_area.min() > 0.0:
            faces = np.concatenate([tris, fan_q])
            if fan.mirrored:
                faces = faces[:, ::-1]
            return points, faces, np.r_[np.zeros(len(tris), bool), np.ones(len(fan_q), bool)]
    return None


_STEPS = np.array(np.meshgrid([-1, 0, 1], [-1, 0, 1], [-1, 0, 1], indexing="ij")).reshape(3, -1).T


def _float32_near_line(points: np.ndarray, origin: np.ndarray, u: np.ndarray, reach: float, samples: int,
                       ) -> np.ndarray:
    """Per point (s, 3) on the line origin + t·u, the float32 point nearest the line among those one
    float32 step either way per axis around ``samples`` points within ``reach`` of it along the
    line (just the point itself when samples is 1), as float64: a line in general position passes
    far nearer some float32 points than others."""
    slide = np.linspace(-reach, reach, samples) if samples > 1 else np.zeros(1)
    near = (points[:, None] + slide[None, :, None] * u).astype(np.float32)  # (s, w, 3)
    up = np.nextafter(near, np.float32(np.inf)).astype(np.float64) - near
    down = near - np.nextafter(near, np.float32(-np.inf)).astype(np.float64)
    steps = _STEPS[None, None]
    cand = (near.astype(np.float64)[:, :, None] + np.where(steps > 0, up[:, :, None], down[:, :, None]) * steps
            ).reshape(len(points), -1, 3)
    rel = cand - origin
    off = rel - (rel @ u)[..., None] * u
    best = np.linalg.norm(off, axis=2).argmin(axis=1)
    return cand[np.arange(len(points)), best]


def _simple_prefix(rel: np.ndarray, chain: np.ndarray) -> np.ndarray:
    """The longest start of the chain (rel (k, 3) its points from the apex) that runs strictly
    forward along the ray to its own last vertex and, but for that vertex, strictly on one side of
    it (in the plane of the faces): the fan's polygon is then simple, whatever its faces do."""
    end = len(chain) - 1
    while end > 0:
        normal = np.cross(rel[:end], rel[1:end + 1]).sum(axis=0)
        size = np.linalg.norm(normal)
        u = rel[end] / np.linalg.norm(rel[end])
        if not size > 0:
            return chain[:1]
        along = rel[:end + 1] @ u
        side = rel[:end] @ np.cross(normal / size, u)
        back = np.flatnonzero(np.diff(along) <= 0)  # vertex back[0] + 1 steps back: end before it
        touch = np.flatnonzero(side >= 0)  # vertex touch[0] reaches the ray: it can end the chain
        cut = min(int(back[0]) if len(back) else end, int(touch[0]) if len(touch) else end)
        if along[0] >= 0 and cut == end:
            return chain[:end + 1]
        end = cut if cut < end else 0
    return chain[:1]


def _area2d(x: np.ndarray, y: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Twice the signed area of triangles tri (t, 3) of the points (x, y)."""
    ax, ay = x[tri[:, 0]], y[tri[:, 0]]
    return (x[tri[:, 1]] - ax) * (y[tri[:, 2]] - ay) - (x[tri[:, 2]] - ax) * (y[tri[:, 1]] - ay)
