"""Zipping matched border portions into one shared polyline (Barequet & Sharir §6.1, ε).

The merge rule (``stitch``) bridges the two chains of a match with a strip of triangles.
Where the chains are two different chord polylines of one curved edge, or two jittered
copies of one straight edge whose faces poke through each other, such a strip folds: its
slivers cross each other and the faces beside them at crack scale. Zipping closes the
crack without a strip: the vertices of one chain M are moved onto the other chain R (by at
most twice the match's largest gap), a vertex of M within a fraction of an edge of a vertex
of R becomes that vertex, and every other vertex of either chain is inserted into the other
chain's edge where it falls (the face owning that edge is split). Both sides then share one
polyline, edge for edge, in opposite directions: no new triangle spans the crack. M is the
side whose faces the moves and the rerouted edges take least off their own planes (a planar
cap slides within its plane; a coarse chord of a curve rerouted along a fine one bends by
its sagitta).

A match is left to the merge rule (returned in ``unzipped``) when its chains are not
monotone along each other, lie farther apart than that, when M's faces would leave their
planes by more than ``ZIP_DIAGONAL_FRACTION`` of the bounding-box diagonal (the strip keeps
the input surface where it was), when a moved or split face would turn over, or when
zipping would make an edge non-manifold or a face degenerate.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from worker.repair.geometry import corner_normals, directed_edge_keys
from worker.repair.match.stitch import Stitchable, edge_codes
from worker.repair.match.zip_batch import batchable, propose_rings
from worker.repair.match.zip_faces import ZipPlan, apply_plan, find_root
from worker.repair.match.zip_measures import edges_inward, off_surface_max, uncovered
from worker.repair.tolerances import (
    ZIP_DIAGONAL_FRACTION,
    ZIP_GAP_FACTOR,
    ZIP_MERGE_EDGE_FRACTION,
    ZIP_RETREAT_FRACTION,
    ZIP_ROUNDS,
)
from worker.repair.topology.adjacency import sorted_contains


@dataclass(frozen=True, eq=False)  # holds arrays: identity equality
class ZipResult:
    """vertices : (n', 3) float64, moved and compacted (identified vertices removed, face
    centres of faces split on two or three edges appended). faces : (m + t, 3) int64, the m
    input faces in their order (a split face keeps its first piece there), then t pieces.
    vertex_map : (n,) int64 new id of each input vertex (−1 for none), so that
    ``vertices[vertex_map[i]]`` is where input vertex i went. match_face : (t,) int64 match
    id of each appended piece, piece_source : (t,) int64 the input face it is a piece of. zipped : ids of the zipped matches; unzipped : the other
    matches, their chains renumbered by vertex_map. merged / moved : vertices identified
    with another / moved onto the other chain.
    """

    vertices: np.ndarray
    faces: np.ndarray
    vertex_map: np.ndarray
    match_face: np.ndarray
    piece_source: np.ndarray
    zipped: tuple[int, ...]
    unzipped: tuple[Stitchable, ...]
    merged: int
    moved: int


@dataclass(frozen=True, eq=False)
class _Renumbered:
    """A match whose chains were renumbered (satisfies ``Stitchable``)."""

    id: int
    chain_a: np.ndarray
    chain_b: np.ndarray
    cyclic: bool


def zip_matches(vertices: np.ndarray, faces: np.ndarray, matches: Sequence[Stitchable], *,
                epsilon: float) -> ZipResult:
    """Zip each match whose chains allow it (module docstring); the others are returned.

    vertices : (n, 3) float64. faces : (m, 3) int64, flipped per the selection. matches :
    the accepted matches, chains as for ``stitch_matches``. A vertex moves by at most
    ``ZIP_GAP_FACTOR`` × the match's largest footprint gap (``max_gap``; epsilon, the
    voting threshold, for a match without one).
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    n = len(vertices)
    on_chain = np.zeros(n, dtype=bool)
    for m in matches:
        on_chain[np.asarray(m.chain_a, np.int64)] = True
        on_chain[np.asarray(m.chain_b, np.int64)] = True
    near = on_chain[faces].any(axis=1) if len(faces) else np.zeros(0, dtype=bool)
    existing = np.sort(edge_codes(faces[near], n))
    todo = [m for m, ok in zip(matches, _zippable(matches, existing, n), strict=True) if ok]
    for _ in range(ZIP_ROUNDS):  # a refused match only frees its neighbours: few rounds
        plan = _plan(vertices, faces, todo, epsilon)
        out, bad = apply_plan(plan, faces)
        todo = [m for m in todo if int(m.id) not in bad | plan.refused]
        if not bad:
            break
    else:
        todo = []
        plan = _plan(vertices, faces, todo, epsilon)
        out, _ = apply_plan(plan, faces)
    new_v, new_f, vmap, match_face, piece_source = out
    zipped = {int(m.id) for m in todo}
    rest = tuple(_Renumbered(int(m.id), vmap[np.asarray(m.chain_a, np.int64)],
                             vmap[np.asarray(m.chain_b, np.int64)], bool(m.cyclic))
                 for m in matches if int(m.id) not in zipped)
    identity = np.arange(n)
    merged = int(np.count_nonzero(plan.rep != identity))
    moved = int(np.count_nonzero(np.any(plan.pos != vertices, axis=1) & (plan.rep == identity)))
    return ZipResult(new_v, new_f, vmap, match_face, piece_source, tuple(sorted(zipped)), rest, merged, moved)


def _zippable(matches: Sequence[Stitchable], existing: np.ndarray, n: int) -> np.ndarray:
    """(k,) bool per match: both chains of two vertices or more, no vertex in both, and
    ``chain_direction`` not 0 (the faces say which way the chains run), for all matches at once.
    existing : the sorted directed edge codes of the faces near the chains."""
    k = len(matches)
    if k == 0:
        return np.zeros(0, dtype=bool)
    sides = []
    for name in ("chain_a", "chain_b"):
        chains = [np.asarray(getattr(m, name), np.int64) for m in matches]
        # a cyclic match's chains close on their first vertex
        closed = [np.concatenate([c, c[:1]]) if m.cyclic else c for m, c in zip(matches, chains, strict=True)]
        sides.append((np.array([len(c) for c in chains]), np.concatenate(chains),
                      np.repeat(np.arange(k), [len(c) for c in chains]), closed))
    (len_a, flat_a, own_a, closed_a), (len_b, flat_b, own_b, closed_b) = sides
    # a vertex in both chains is allowed only as a common end (the tip of a slit: one border
    # running along itself and back, both chains from one vertex to another)
    in_both = np.isin(own_a * n + flat_a, own_b * n + flat_b)
    ends = _common_ends(matches)
    shared = np.zeros(k, dtype=bool)
    shared[own_a[in_both & ~np.isin(own_a * n + flat_a, ends[:, 0] * n + ends[:, 1])]] = True
    votes = []
    for closed in (closed_a, closed_b):
        owner = np.repeat(np.arange(k), [max(len(c) - 1, 0) for c in closed])
        tail = np.concatenate([c[:-1] for c in closed])
        head = np.concatenate([c[1:] for c in closed])
        fwd = sorted_contains(existing, directed_edge_keys(tail, head, n))
        bwd = sorted_contains(existing, directed_edge_keys(head, tail, n))
        votes.append((np.bincount(owner[fwd & ~bwd], minlength=k), np.bincount(owner[bwd & ~fwd], minlength=k)))
    (fa, ba), (fb, bb) = votes
    plus, minus = fa + bb, ba + fb
    direction = ((plus > 0) & (minus == 0)) | (plus > 3 * minus) | ((minus > 0) & (plus == 0)) | (minus > 3 * plus)
    return (len_a >= 2) & (len_b >= 2) & ~shared & direction


def _common_ends(matches: Sequence[Stitchable]) -> np.ndarray:
    """(e, 2) int64: (match index, vertex) of each end vertex that both chains of an open match
    of three vertices or more start or finish on."""
    codes = []
    for i, m in enumerate(matches):
        a, b = np.asarray(m.chain_a, np.int64), np.asarray(m.chain_b, np.int64)
        if m.cyclic or min(len(a), len(b)) < 3:  # a slit's sides have a vertex between its ends
            continue
        codes += [(i, int(x)) for x, y in ((a[0], b[0]), (a[-1], b[-1])) if x == y]
    return np.array(codes, dtype=np.int64).reshape(-1, 2)


def _plan(vertices: np.ndarray, faces: np.ndarray, matches: Sequence[Stitchable], epsilon: float) -> ZipPlan:
    n = len(vertices)
    fn = corner_normals(vertices[faces])
    fn /= np.maximum(np.linalg.norm(fn, axis=1), 1e-300)[:, None]
    corner_vertex = faces.ravel()
    order = np.argsort(corner_vertex, kind="stable")
    start = np.searchsorted(corner_vertex[order], np.arange(n + 1))
    diagonal = float(np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0))) if n else 0.0
    plan = ZipPlan(vertices, vertices.copy(), np.arange(n), np.full(n, -1, dtype=np.int64), fn,
                 (start, order // 3), faces, ZIP_DIAGONAL_FRACTION * diagonal, ZIP_RETREAT_FRACTION * diagonal, [])
    batched = _batched_proposals(plan, matches, epsilon)
    dirty = np.zeros(n, dtype=bool)  # moved or identified by a match zipped before
    plan.refused = {int(m.id) for m in matches if not _plan_match(plan, m, epsilon, batched, dirty)}
    return plan


def _batched_proposals(plan: ZipPlan, matches: Sequence[Stitchable], epsilon: float) -> dict[int, list]:
    """Both directions' proposals of every short cyclic match, from the unzipped positions
    (``zip_batch``): match id → [R = a, R = b]."""
    rings, ids = [], []
    for m in matches:
        a, b = np.asarray(m.chain_a, np.int64), np.asarray(m.chain_b, np.int64)
        if m.cyclic and batchable(len(a), len(b)):
            limit = ZIP_GAP_FACTOR * float(getattr(m, "max_gap", epsilon))
            rings += [(a, b, limit), (b, a, limit)]
            ids.append(int(m.id))
    if not rings:
        return {}
    found = propose_rings(plan, rings)
    props = [None if f is None else _Proposal(*f) for f in found]
    return {i: props[2 * j:2 * j + 2] for j, i in enumerate(ids)}


@dataclass(frozen=True, eq=False)
class _Proposal:
    """One way to zip a match: M's vertices onto R. deviation : the largest distance by which
    a moved vertex or a rerouted edge of M leaves the plane of a face of M beside it; retreat :
    the largest distance by which M's border goes back into its own faces where R's do not
    lie over what it leaves (input surface the zip would drop)."""

    merge_m: np.ndarray
    merge_r: np.ndarray
    move: np.ndarray
    move_to: np.ndarray
    ins_r: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]  # M vertices into R's edges
    ins_m: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]  # R vertices into M's edges
    deviation: float
    retreat: float


def _plan_match(plan: ZipPlan, m: Stitchable, epsilon: float, batched: dict[int, list], dirty: np.ndarray) -> bool:
    a, b = np.asarray(m.chain_a, np.int64), np.asarray(m.chain_b, np.int64)
    cyc = bool(m.cyclic)
    limit = ZIP_GAP_FACTOR * float(getattr(m, "max_gap", epsilon))
    if int(m.id) in batched and not (dirty[a].any() or dirty[b].any()):
        proposals = batched[int(m.id)]
    else:
        proposals = [_propose(plan, a, b, cyc, limit), _propose(plan, b, a, cyc, limit)]
    # zipping must neither bend the input surface nor drop any of it: else the merge rule's
    # strip keeps it where it was
    options = [p for p in proposals if p is not None and p.deviation <= min(limit, plan.tolerance)
               and p.retreat <= min(limit, plan.retreat_tolerance)]
    if not options:
        return False
    # the side that can move within its own surface moves (a plane's border slides in its plane)
    best = min(options, key=lambda p: (p.deviation, p.retreat))
    plan.rep[find_root(plan.rep, best.merge_m)] = find_root(plan.rep, best.merge_r)
    plan.pos[find_root(plan.rep, best.move)] = best.move_to
    for ins in (best.ins_r, best.ins_m):
        plan.ins.append((*ins, int(m.id)))
    plan.owner[np.concatenate([best.merge_m, best.move, best.ins_m[3]])] = m.id
    dirty[best.merge_m] = True
    dirty[best.move] = True
    return True


def _propose(plan: ZipPlan, r_ids: np.ndarray, m_ids: np.ndarray, cyc: bool, limit: float) -> _Proposal | None:
    pr, pm = plan.pos[find_root(plan.rep, r_ids)], plan.pos[find_root(plan.rep, m_ids)]
    nr = len(r_ids)
    seg_r = np.roll(pr, -1, axis=0) - pr if cyc else pr[1:] - pr[:-1]
    len_r = np.linalg.norm(seg_r, axis=1)
    if np.any(len_r <= 0):
        return None
    s = np.r_[0.0, np.cumsum(len_r)]  # arc parameter of R's vertices, then of its end
    total = float(s[-1])
    seg, u, dist = _project(pm, pr, seg_r, len_r, cyc)
    t = s[seg] + u * len_r[seg]
    if cyc:
        turn = np.roll(np.arange(len(t)), -int(np.argmin(t)))
        m_ids, pm, t, dist, seg = m_ids[turn], pm[turn], t[turn], dist[turn], seg[turn]
    near = np.flatnonzero(dist <= limit)
    if len(near) < 2 or (cyc and len(near) < len(t)):
        return None
    if not cyc:  # a chain's end vertex may turn a corner away from the crack: it stays out
        m_ids, pm, t, dist, seg = (x[near[0]:near[-1] + 1] for x in (m_ids, pm, t, dist, seg))
    t_end = np.r_[t, t[0] + total] if cyc else t
    if np.any(np.diff(t_end) <= 1e-9 * total) or np.any(dist > limit):
        return None  # not monotone along R, or too far from it inside: the merge rule's strip
    len_m = np.linalg.norm(np.diff(np.r_[pm, pm[:1]] if cyc else pm, axis=0), axis=1)
    m_edge = np.minimum(*_adjacent(len_m, cyc))
    r_edge = np.minimum(*_adjacent(len_r, cyc))
    # the R vertex nearest along R to each M vertex
    s_r = s[:nr]
    k1 = np.searchsorted(s_r, t) % nr if cyc else np.clip(np.searchsorted(s_r, t), 0, nr - 1)
    k0 = (k1 - 1) % nr if cyc else np.maximum(k1 - 1, 0)
    d0, d1 = _arc_gap(s_r[k0], t, total, cyc), _arc_gap(s_r[k1], t, total, cyc)
    k = np.where(d0 < d1, k0, k1)
    along = np.minimum(d0, d1)
    raw = np.linalg.norm(pm - pr[k], axis=1)
    close = (along <= ZIP_MERGE_EDGE_FRACTION * np.minimum(r_edge[k], m_edge)) & (raw <= limit)
    cand = np.flatnonzero(close)
    cand = cand[np.argsort(along[cand], kind="stable")]
    _, first = np.unique(k[cand], return_index=True)  # an R vertex takes one M vertex
    merge = np.zeros(len(t), dtype=bool)
    merge[cand[first]] = True
    r_taken = np.zeros(nr, dtype=bool)
    r_taken[k[merge]] = True
    if cyc:  # an identified vertex takes its partner's parameter, on the same turn round R
        t = np.where(merge, s_r[k] + total * np.round((t - s_r[k]) / total), t)
        t_end = np.r_[t, t[0] + total]
    else:
        t = np.where(merge, s_r[k], t)
    # M vertices within R's range move onto R and split R's edges
    mv = (t >= 0) & (t <= total) & ~merge
    at = seg[mv]
    frac = np.clip((t[mv] - s[at]) / len_r[at], 0.0, 1.0)
    move_to = pr[at] + frac[:, None] * seg_r[at]
    # R vertices within M's range split M's edges
    s_lo = np.where(s_r < t_end[0], s_r + total, s_r) if cyc else s_r
    inner = (s_lo > t_end[0]) & (s_lo < t_end[-1]) & ~r_taken
    jm = np.clip(np.searchsorted(t_end, s_lo[inner], side="right") - 1, 0, len(t_end) - 2)
    fm = (s_lo[inner] - t_end[jm]) / (t_end[jm + 1] - t_end[jm])
    j2 = (jm + 1) % len(m_ids)
    # how far each change takes M's faces off their planes
    on_edge = pm[jm] + fm[:, None] * (pm[j2] - pm[jm])
    ids = np.concatenate([m_ids[mv], m_ids[merge], m_ids[jm], m_ids[j2]])
    delta = np.concatenate([move_to - pm[mv], pr[k[merge]] - pm[merge], pr[inner] - on_edge, pr[inner] - on_edge])
    deviation = off_surface_max(plan, ids, delta)
    # how far each change takes M's border back into its own faces: the input surface it
    # leaves uncovered (a coarse chord of a concave rim rerouted through the fine arc), unless
    # R's faces lie over it (the two sides overlapped)
    m_in, _ = _edge_inward(plan, m_ids, cyc)
    r_in, r_normal = _edge_inward(plan, r_ids, cyc)
    r_edge_of = np.minimum(np.flatnonzero(inner), len(r_in) - 1)
    lost = [uncovered(_retreat(m_in, np.flatnonzero(mv), move_to - pm[mv], cyc), pm[mv] - move_to, r_in[at],
                      r_normal[at]),
            uncovered(_retreat(m_in, np.flatnonzero(merge), pr[k[merge]] - pm[merge], cyc),
                      pm[merge] - pr[k[merge]], r_in[seg[merge]], r_normal[seg[merge]]),
            uncovered(np.maximum(np.einsum("ij,ij->i", m_in[jm], pr[inner] - on_edge), 0.0), on_edge - pr[inner],
                      r_in[r_edge_of], r_normal[r_edge_of])]
    retreat = max((float(d.max()) for d in lost if len(d)), default=0.0)
    return _Proposal(m_ids[merge], r_ids[k[merge]], m_ids[mv], move_to,
                     (r_ids[at], r_ids[(at + 1) % nr], frac, m_ids[mv]),
                     (m_ids[jm], m_ids[j2], fm, r_ids[inner]), deviation, retreat)


def _edge_inward(plan: ZipPlan, ids: np.ndarray, cyclic: bool) -> tuple[np.ndarray, np.ndarray]:
    """``zip_measures.edges_inward`` of the chain's edges ids[j] → ids[j + 1]."""
    q = np.roll(ids, -1) if cyclic else ids[1:]
    return edges_inward(plan, ids[:len(q)], q)


def _retreat(inward: np.ndarray, j: np.ndarray, delta: np.ndarray, cyclic: bool) -> np.ndarray:
    """(k,) how far moving chain vertex j[k] by delta[k] takes it into the faces of the chain
    edges on either side of it (``_edge_inward``); 0 when it moves out of them."""
    e = len(inward)
    if e == 0 or len(j) == 0:
        return np.zeros(len(j))
    nxt = j % e if cyclic else np.minimum(j, e - 1)
    prv = (j - 1) % e if cyclic else np.maximum(j - 1, 0)
    out = np.maximum(np.einsum("ij,ij->i", inward[nxt], delta), np.einsum("ij,ij->i", inward[prv], delta))
    return np.maximum(out, 0.0)


def _adjacent(lengths: np.ndarray, cyclic: bool) -> tuple[np.ndarray, np.ndarray]:
    """(next, previous) edge length at each vertex of a chain (inf past an open end)."""
    if cyclic:
        return lengths, np.roll(lengths, 1)
    return np.r_[lengths, np.inf], np.r_[np.inf, lengths]


def _arc_gap(x: np.ndarray, y: np.ndarray, total: float, cyclic: bool) -> np.ndarray:
    d = np.abs(x - y)
    return np.minimum(d, total - d) if cyclic else d


def _mean_edge(p: np.ndarray, cyclic: bool) -> float:
    q = np.r_[p, p[:1]] if cyclic else p
    return float(np.linalg.norm(np.diff(q, axis=0), axis=1).mean())


def _project(pm: np.ndarray, pr: np.ndarray, seg_r: np.ndarray, len_r: np.ndarray,
             cyclic: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nearest point on R's polyline of each M point, among the segments next to its nearest
    R vertex: (segment, fraction along it, distance). Open ends extrapolate (fraction < 0 or
    > 1), so that an overhanging vertex falls outside R's range."""
    from scipy.spatial import cKDTree

    n_seg = len(seg_r)
    near = cKDTree(pr).query(pm)[1]
    cand = near[:, None] + np.arange(-2, 2)[None, :]
    cand = cand % n_seg if cyclic else np.clip(cand, 0, n_seg - 1)
    d = pm[:, None, :] - pr[cand]
    u = np.einsum("ijk,ijk->ij", d, seg_r[cand]) / (len_r[cand] ** 2)
    lo = np.zeros(cand.shape) if cyclic else np.where(cand == 0, -np.inf, 0.0)
    hi = np.ones(cand.shape) if cyclic else np.where(cand == n_seg - 1, np.inf, 1.0)
    u = np.clip(u, lo, hi)
    dist = np.linalg.norm(d - u[..., None] * seg_r[cand], axis=2)
    best = np.argmin(dist, axis=1)
    rows = np.arange(len(pm))
    return cand[rows, best], u[rows, best], dist[rows, best]
