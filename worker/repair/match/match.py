"""Matching border portions (Barequet & Sharir §5.1–5.2).

Every border loop is discretized into equally spaced footprints (§5.1). Footprint pairs
closer than ε vote for a (border pair, kind, shift) alignment (§5.2); vote peaks — runs of
adjacent shifts — are extended into matches that tolerate up to ``max_mismatches``
successive unmatched footprints, scored Σ 1/(d + offset) (§8), thresholded (more than
``min_votes`` matched footprints, score above ``min_score``), and portions claimed by
several significant candidates are resolved (§5.2, last paragraph; see below).
Each surviving candidate is mapped back to the ORIGINAL border vertices it covers, which
is what the stitcher joins (no vertex is moved or added).

Beyond the paper:

* range search is a ``scipy.spatial.cKDTree`` (not the projection heuristic);
* each pair votes for ONE kind, chosen by the footprint tangents: anti-parallel tangents
  vote inverted, parallel ones direct, near-perpendicular ones (crack junctions) do not
  vote. The paper lets every pair vote for both kinds and relies on the peaks;
* side test (when ``faces`` is given, see ``side_ok``): a pair does not vote when each
  footprint lies in front of the other's face — two sides of a crack face away from each
  other, whereas the two edges of an acute face corner or of a face strip thinner than ε
  face each other and must not be sewn. Same-loop footprints then vote from 1.5 s of arc
  apart (slits and near-duplicate spikes are zipped to their tip); without faces, only
  from 2ε apart (hairpins of one border are ambiguous);
* a match that runs across the point where loop a's numbering wraps is found as two
  vote peaks (§5.2 breaks every cycle at an arbitrary vertex) and joined again;
* a footprint claimed by several significant candidates stays with the highest-scoring
  one instead of being removed from all of them (§5.2, last paragraph). On the corpus
  this leaves fewer and smaller holes, most of all where near-duplicate vertices make
  many short candidates around the long true ones;
* a match side that maps to a single vertex (a match lying within one edge of a coarse
  chord) takes the whole enclosing edge, and every border edge goes to one candidate
  only (better first; ends shortened, else dropped): each stitch strip shares an edge
  with both sides and none hangs by a vertex (a pinch, which hole filling can turn into
  a handle);
* a second voting round at the paper's ε/s ratio among the footprints the first round
  left uncovered, between different components only (see ``match_border_portions``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from worker.repair.geometry import directed_edge_keys, ranges_from_zero
from worker.repair.report import MatchReport
from worker.repair.tolerances import (
    PEAK_BIN_GAP,
    SAME_LOOP_ARC_EPS,
    SAME_LOOP_ARC_STEPS,
    SIDE_COS,
    SIDE_TOL_STEPS,
    TANGENT_COS,
    WIDE_EPSILON_STEPS,
)


@dataclass(frozen=True, eq=False)  # holds arrays: identity equality
class Footprints:
    """Discretized borders (§5.1): n points over all loops, loop by loop.

    points : (n, 3) float64; loop : (n,) int64 loop id; index : (n,) int64 position k
    along its loop; segment : (n,) int64 position of the loop edge holding the point;
    tangent : (n, 3) float64 unit chord direction (next − previous footprint).
    Per loop (b,): offset (first footprint id), count, step, perimeter, arc0 (global arc
    of the loop start). vertex_arc : (Σ l_i,) float64 arc of each loop vertex from its
    loop start, loops concatenated; vertex_start : (b,) int64 where each loop begins there.
    """

    points: np.ndarray
    loop: np.ndarray
    index: np.ndarray
    segment: np.ndarray
    tangent: np.ndarray
    offset: np.ndarray
    count: np.ndarray
    step: np.ndarray
    perimeter: np.ndarray
    arc0: np.ndarray
    vertex_arc: np.ndarray
    vertex_start: np.ndarray


@dataclass(frozen=True, eq=False)  # holds arrays: identity equality
class Match:
    """One candidate match, mapped back to original border vertices.

    chain_a : (ka,) int64 vertex ids along loop a, in loop-a order.
    chain_b : (kb,) int64 vertex ids of loop b running alongside chain_a (reversed loop-b
    order when ``inverted``). ``cyclic``: both whole loops matched end to end; the chains
    close on themselves (chain[-1] is followed by chain[0]). points : matched footprint
    pairs (votes); length : arc length on loop a; gaps : footprint pair distances.
    """

    id: int
    loop_a: int
    loop_b: int
    component_a: int
    component_b: int
    inverted: bool
    chain_a: np.ndarray
    chain_b: np.ndarray
    cyclic: bool
    score: float
    points: int
    length: float
    mean_gap: float
    max_gap: float


@dataclass(frozen=True, eq=False)  # holds arrays: identity equality
class MatchResult:
    """candidates : matches that passed the thresholds and the overlap removal (ids 0..k-1).

    reports : one MatchReport per candidate (same order and id, accepted=True), then one
    per significant run rejected here (reason filled, ids k, k+1, ...).
    n_points : footprints over all loops; n_pairs : voting footprint pairs within ε;
    n_peaks : vote peaks; n_small : runs dropped for too few votes (both rounds).
    epsilon_wide : ε of the second round (= epsilon when it did not run).
    """

    candidates: tuple[Match, ...]
    reports: tuple[MatchReport, ...]
    n_points: int
    n_pairs: int
    n_peaks: int
    n_small: int
    epsilon: float
    discretization: float
    epsilon_wide: float


def discretize_loops(vertices: np.ndarray, loops: tuple[np.ndarray, ...] | list[np.ndarray],
                     discretization: float) -> Footprints:
    """Equally spaced footprints along every loop (§5.1).

    A loop of perimeter P gets n = max(1, round(P / s)) points at arc k·P/n, so the spacing
    is s up to rounding and the sequence closes evenly. Loops of < 2 vertices get none.
    """
    b = len(loops)
    lengths = np.array([len(lp) for lp in loops], dtype=np.int64)
    lv = np.concatenate([np.asarray(lp, dtype=np.int64) for lp in loops]) if b else np.zeros(0, np.int64)
    vstart = np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64) if b else np.zeros(0, np.int64)
    lid = np.repeat(np.arange(b), lengths)
    pos = np.arange(len(lv)) - vstart[lid]
    nxt = vstart[lid] + (pos + 1) % np.maximum(lengths[lid], 1)
    seg = np.linalg.norm(vertices[lv[nxt]] - vertices[lv], axis=1) if len(lv) else np.zeros(0)
    gcum = np.concatenate([[0.0], np.cumsum(seg)])  # global arc at each segment start
    arc0 = gcum[vstart]
    perimeter = gcum[vstart + lengths] - arc0
    vertex_arc = gcum[:-1] - arc0[lid]

    count = np.maximum(1, np.rint(perimeter / discretization)).astype(np.int64)
    count[(lengths < 2) | (perimeter <= 0)] = 0
    step = np.where(count > 0, perimeter / np.maximum(count, 1), 0.0)
    offset = np.concatenate([[0], np.cumsum(count)[:-1]]).astype(np.int64)
    n = int(count.sum())
    ploop = np.repeat(np.arange(b), count)
    pidx = np.arange(n) - offset[ploop]
    garc = pidx * step[ploop] + arc0[ploop]
    # edge holding each footprint, never past the loop's last edge
    sidx = np.searchsorted(gcum, garc, side="right") - 1
    sidx = np.clip(sidx, vstart[ploop], vstart[ploop] + lengths[ploop] - 1)
    sl = seg[sidx]
    frac = np.clip(np.where(sl > 0, (garc - gcum[sidx]) / np.where(sl > 0, sl, 1.0), 0.0), 0.0, 1.0)
    p0 = vertices[lv[sidx]]
    pts = p0 + frac[:, None] * (vertices[lv[nxt[sidx]]] - p0)

    cnt = count[ploop]
    tan = pts[offset[ploop] + (pidx + 1) % cnt] - pts[offset[ploop] + (pidx - 1) % cnt]
    tn = np.linalg.norm(tan, axis=1)
    tan /= np.where(tn > 0, tn, 1.0)[:, None]
    return Footprints(pts, ploop, pidx, sidx - vstart[ploop], tan, offset, count, step, perimeter,
                      arc0, vertex_arc, vstart)


def inface_directions(vertices: np.ndarray, faces: np.ndarray, loops: list[np.ndarray],
                       fp: Footprints, loop_edges: tuple[np.ndarray, ...] | None = None) -> np.ndarray:
    """(n, 3) unit direction from each footprint into the face owning its border edge,
    in that face's plane and perpendicular to the edge; zero where no face owns it.

    loop_edges : the face owning each loop edge (``BorderLoops.loop_edges``), if known;
        otherwise the faces are searched for the edges.
    """
    faces = np.asarray(faces, dtype=np.int64)
    lv = np.concatenate(loops)
    at = fp.vertex_start[fp.loop] + fp.segment
    src = lv[at]
    nl = np.array([len(lp) for lp in loops], dtype=np.int64)
    dst = lv[fp.vertex_start[fp.loop] + (fp.segment + 1) % nl[fp.loop]]
    if loop_edges is not None:
        c, found = _third_corner(faces[np.concatenate(loop_edges)[at]], src, dst)
    else:
        c, found = _find_third_corner(faces, len(vertices), src, dst)
    e = vertices[dst] - vertices[src]
    w = vertices[c] - vertices[src]
    el = np.einsum("ij,ij->i", e, e)
    w = w - (np.einsum("ij,ij->i", w, e) / np.where(el > 0, el, 1.0))[:, None] * e
    wn = np.linalg.norm(w, axis=1)
    ok = found & (wn > 0)
    return np.where(ok[:, None], w / np.where(wn > 0, wn, 1.0)[:, None], 0.0)


def _third_corner(owner: np.ndarray, src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The corner of each owner face (k, 3) that is neither src nor dst: (third (k,), owns the edge (k,))."""
    has = (owner == src[:, None]).any(axis=1) & (owner == dst[:, None]).any(axis=1)
    return owner.sum(axis=1) - src - dst, has


def _find_third_corner(faces: np.ndarray, nv: int, src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The third corner of the face holding the directed edge src → dst: (third, found)."""
    codes = np.concatenate([directed_edge_keys(faces[:, 0], faces[:, 1], nv),
                            directed_edge_keys(faces[:, 1], faces[:, 2], nv),
                            directed_edge_keys(faces[:, 2], faces[:, 0], nv)])
    third = np.concatenate([faces[:, 2], faces[:, 0], faces[:, 1]])
    order = np.argsort(codes)
    sc = codes[order]
    q = directed_edge_keys(src, dst, nv)
    k = np.minimum(np.searchsorted(sc, q), len(sc) - 1)
    return third[order[k]], sc[k] == q


def side_ok(fp: Footprints, inward: np.ndarray, p: np.ndarray, q: np.ndarray, s: float) -> np.ndarray:
    """(k,) bool for footprint pairs (p, q): False when each lies in front of the other's
    face. Across the border (tangent component removed), the offset to the partner points
    into the face — within 60° of the in-face direction and by more than s/4 — from BOTH
    sides: the two edges of an acute face corner, or of a face strip thinner than ε, face
    each other and must not be sewn. Two sides of a crack face away from each other (or
    are collinear, T-junctions); one side may see the other in front of it where two
    tessellations of a curved edge differ (a coarse chord against a fine arc) or jitter
    makes them overlap, and that pair still votes."""
    d = fp.points[q] - fp.points[p]
    tol = SIDE_TOL_STEPS * s

    def facing(x: np.ndarray, t: np.ndarray, w: np.ndarray) -> np.ndarray:
        x = x - np.einsum("ij,ij->i", x, t)[:, None] * t
        return np.einsum("ij,ij->i", x, w) > np.maximum(tol, SIDE_COS * np.linalg.norm(x, axis=1))

    return ~(facing(d, fp.tangent[p], inward[p]) & facing(-d, fp.tangent[q], inward[q]))


def match_border_portions(
    vertices: np.ndarray,
    loops: tuple[np.ndarray, ...] | list[np.ndarray],
    loop_component: np.ndarray,
    *,
    epsilon: float,
    discretization: float,
    max_mismatches: int = 2,
    min_votes: int = 10,
    min_score: float = 25.0,
    score_offset: float = 0.1,
    faces: np.ndarray | None = None,
    loop_edges: tuple[np.ndarray, ...] | None = None,
    wide_factor: float = WIDE_EPSILON_STEPS,
) -> MatchResult:
    """Find candidate matches between border portions (§5.1–5.2).

    vertices : (n, 3) float64. loops : b int64 arrays of vertex ids, each a directed simple
    cycle following the border edge direction in its face. loop_component : (b,) int64.
    faces : optional (m, 3) int64 faces the loops were found in; enables the side test.
    loop_edges : optional, the face owning each loop edge (``BorderLoops.loop_edges``).
    Lengths (epsilon, discretization, score_offset) are in the units of ``vertices``.

    Inverted matches are allowed anywhere; direct matches only between different
    components (accepting one means flipping one component, decided by ``select``).

    A second round (beyond the paper) votes again with ε₂ = max(ε, wide_factor · s) — the
    paper's ε/s ratio — among the footprints no first-round candidate covers, between
    different components only: where two patches' tessellations of one curved edge differ
    by more than ε (a coarse chord against a fine arc), never competing with the clean
    first-round matches. wide_factor = 0: off.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    loop_component = np.asarray(loop_component, dtype=np.int64)
    loops = [np.asarray(lp, dtype=np.int64) for lp in loops]
    fp = discretize_loops(vertices, loops, discretization)
    n = len(fp.points)
    K1 = max_mismatches + 1
    if n < 2:
        return MatchResult((), (), n, 0, 0, 0, epsilon, discretization, epsilon)
    inward = inface_directions(vertices, faces, loops, fp, loop_edges) if faces is not None and len(faces) else None
    th = (min_votes, min_score, score_offset, K1, discretization)

    rounds = [_vote_and_extend(fp, np.ones(n, dtype=bool), epsilon, loop_component, inward, th)]
    eps2 = max(epsilon, wide_factor * discretization)
    if wide_factor > 0 and eps2 > epsilon:
        free = ~rounds[0].covered(fp, K1)
        if free.sum() >= 2:
            rounds.append(_vote_and_extend(fp, free, eps2, loop_component, inward, th, cross_only=True))

    # ---- map back to original border vertices; border edges go to the better candidate
    todo: list[tuple[int, _Span]] = []
    for k, rd in enumerate(rounds):
        sel = np.flatnonzero(rd.final)
        sel = sel[np.argsort(-rd.trimmed_stats.score[sel], kind="stable")]
        todo += [(k, sp) for sp in rd.trimmed.spans(sel, fp, loops, vertices, K1)]
    _claim_loop_edges([sp for _, sp in todo], [int(rounds[k].trimmed.loop_a[sp.run]) for k, sp in todo],
                      [int(rounds[k].trimmed.loop_b[sp.run]) for k, sp in todo], loops)
    todo.sort(key=lambda x: (x[0], x[1].run))
    candidates: list[Match] = []
    reports: list[MatchReport] = []
    rejected: list[tuple[_Runs, _Stats, int, str]] = []
    for k, sp in todo:
        rd = rounds[k]
        tr, st2, r = rd.trimmed, rd.trimmed_stats, sp.run
        if sp.dropped:
            rejected.append((tr, st2, r, sp.dropped))
            continue
        a, b = int(tr.loop_a[r]), int(tr.loop_b[r])
        chain_a, chain_b = sp.chains(loops[a], loops[b], bool(tr.inverted[r]))
        m = Match(
            id=len(candidates), loop_a=a, loop_b=b, component_a=int(loop_component[a]),
            component_b=int(loop_component[b]), inverted=bool(tr.inverted[r]), chain_a=chain_a,
            chain_b=chain_b, cyclic=sp.cyclic, score=float(st2.score[r]), points=int(st2.points[r]),
            length=float(st2.length[r]), mean_gap=float(st2.mean_gap[r]), max_gap=float(st2.max_gap[r]),
        )
        candidates.append(m)
        reports.append(_report(m.id, tr, st2, r, loop_component, True, None, m))
    for rd in rounds:
        for r in np.flatnonzero(rd.sig & ~rd.survived).tolist():
            rejected.append((rd.runs, rd.stats, r, "overlaps other candidates"))
    for runs, st, r, why in rejected:
        reports.append(_report(len(reports), runs, st, r, loop_component, False, why))
    return MatchResult(tuple(candidates), tuple(reports), n, sum(rd.n_pairs for rd in rounds),
                       sum(rd.n_peaks for rd in rounds), sum(rd.n_small for rd in rounds), epsilon,
                       discretization, eps2 if len(rounds) > 1 else epsilon)


@dataclass(frozen=True, eq=False)  # holds arrays: identity equality
class _Round:
    """One voting round: runs before and after the overlap resolution, and which survive."""

    runs: _Runs
    stats: _Stats
    sig: np.ndarray
    trimmed: _Runs
    trimmed_stats: _Stats
    final: np.ndarray
    survived: np.ndarray
    n_pairs: int
    n_peaks: int
    n_small: int

    @staticmethod
    def empty(n_pairs: int = 0, n_peaks: int = 0) -> _Round:
        z6 = [np.zeros(0, np.int64) for _ in range(6)]
        e = _Entries(z6[0], z6[1], z6[2], z6[3], z6[4], z6[5], np.zeros(0))
        z = np.zeros(0, np.int64)
        runs = _Runs(e, z, z, z, np.zeros(0, bool), z)
        st = _Stats(z, np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0))
        nb = np.zeros(0, bool)
        return _Round(runs, st, nb, runs, st, nb, nb, n_pairs, n_peaks, 0)

    def covered(self, fp: Footprints, K1: int) -> np.ndarray:
        """(n,) bool: footprints inside the final candidates' spans, on either side."""
        out = np.zeros(len(fp.points), dtype=bool)
        tr = self.trimmed
        sel = np.flatnonzero(self.final)
        if len(sel) == 0:
            return out
        a0, aspan = tr.a_span(fp)
        b0, bspan, _ = tr.b_span(fp, K1)
        for loop, first, span in ((tr.loop_a, a0, aspan), (tr.loop_b, b0, bspan)):
            lp, f0, sp = loop[sel], first[sel], span[sel]
            idx = (np.repeat(f0, sp) + ranges_from_zero(sp)) % np.repeat(fp.count[lp], sp)
            out[np.repeat(fp.offset[lp], sp) + idx] = True
        return out


def _vote_and_extend(fp: Footprints, free: np.ndarray, epsilon: float, loop_component: np.ndarray,
                     inward: np.ndarray | None, th: tuple[int, float, float, int, float],
                     cross_only: bool = False) -> _Round:
    """Votes among the ``free`` footprints (§5.2), peaks, runs, thresholds, overlaps.
    cross_only: only pairs between different components vote."""
    min_votes, min_score, score_offset, K1, s = th
    ids = np.flatnonzero(free)
    from scipy.spatial import cKDTree  # 75 ms of import: only inputs with borders need it

    pairs = cKDTree(fp.points[ids]).query_pairs(epsilon, output_type="ndarray").astype(np.int64)
    if len(pairs) == 0:
        return _Round.empty()
    p, q = ids[pairs[:, 0]], ids[pairs[:, 1]]
    la, lb = fp.loop[p], fp.loop[q]
    # cheap tests first (most pairs are neighbours along one loop: parallel, one component)
    cos = np.einsum("ij,ij->i", fp.tangent[p], fp.tangent[q])
    inverted = cos < -TANGENT_COS
    cross = loop_component[la] != loop_component[lb]
    keep = (inverted | ((cos > TANGENT_COS) & cross)) & (cross | (not cross_only))
    min_arc = SAME_LOOP_ARC_STEPS * s if inward is not None else SAME_LOOP_ARC_EPS * epsilon
    nq = fp.count[la]
    dk = (fp.index[q] - fp.index[p]) % nq
    keep &= (la != lb) | (np.minimum(dk, nq - dk) * fp.step[la] > min_arc)
    p, q, inverted = p[keep], q[keep], inverted[keep]
    if inward is not None:
        keep = side_ok(fp, inward, p, q, s)
        p, q, inverted = p[keep], q[keep], inverted[keep]
    n_pairs = len(p)
    if n_pairs == 0:
        return _Round.empty()
    # loop a < loop b (pairs within one loop are only inverted: their shift i + j is
    # symmetric, and they are oriented per peak below)
    swap = fp.loop[p] > fp.loop[q]
    p, q = np.where(swap, q, p), np.where(swap, p, q)
    la, lb = fp.loop[p], fp.loop[q]
    i, j = fp.index[p], fp.index[q]
    nb = fp.count[lb]
    shift = np.where(inverted, (i + j) % nb, (j - i) % nb)
    dist = np.linalg.norm(fp.points[p] - fp.points[q], axis=1)

    nloops = len(fp.count)
    _, group = np.unique((la * nloops + lb) * 2 + inverted, return_inverse=True)
    maxn = int(fp.count.max()) + 1
    ukey, kinv, kcnt = np.unique(group.reshape(-1) * maxn + shift, return_inverse=True, return_counts=True)
    kinv = kinv.reshape(-1)
    ugroup, ushift = ukey // maxn, ukey % maxn
    # vote peaks: runs of (nearly) adjacent shift bins of one group, cyclic in the shift
    newg = np.r_[True, ugroup[1:] != ugroup[:-1]]
    peak = np.cumsum(newg | np.r_[True, ushift[1:] - ushift[:-1] > 1 + PEAK_BIN_GAP]) - 1
    gs = np.flatnonzero(newg)
    ge = np.r_[gs[1:], len(ukey)] - 1
    first_pair = np.zeros(len(ukey), dtype=np.int64)
    first_pair[kinv] = np.arange(len(kinv))
    g_nb = nb[first_pair[gs]]
    wrap = (peak[gs] != peak[ge]) & (ushift[gs] + g_nb - ushift[ge] <= 1 + PEAK_BIN_GAP)
    relabel = np.arange(peak[-1] + 1)
    relabel[peak[ge[wrap]]] = peak[gs[wrap]]
    peak = relabel[peak]
    peak_votes = np.bincount(peak, weights=kcnt)
    n_peaks = int((peak_votes > 0).sum())
    pair_peak = peak[kinv]
    good = peak_votes[pair_peak] > min_votes
    if not good.any():
        return _Round.empty(n_pairs, n_peaks)
    # a self-match i + j ≡ c folds the loop onto itself about the points i = c/2 and
    # c/2 + n/2: see each pair once, from the half (c/2, c/2 + n/2), with c the peak's
    # strongest shift (one fold reference per peak, whatever the drift of its bins)
    sl = good & (la == lb)
    if sl.any():
        top = np.lexsort((kcnt, peak))
        last = np.r_[peak[top][1:] != peak[top][:-1], True]
        c_peak = np.zeros(peak.max() + 1, dtype=np.int64)
        c_peak[peak[top][last]] = ushift[top][last]
        n_l = fp.count[la]
        flip = sl & ((2 * i - c_peak[pair_peak]) % (2 * n_l) >= n_l)
        i, j = np.where(flip, j, i), np.where(flip, i, j)

    # ---- best partner per (peak, i); runs along i with ≤ max_mismatches gaps (§5.2)
    e = _Entries.best_per_i(pair_peak[good], la[good], lb[good], inverted[good], i[good], j[good],
                            dist[good])
    runs = _Runs.in_peaks(e, K1, fp)
    runs = runs.join_across_break(K1, fp)
    st = runs.stats(score_offset, fp)
    n_small = int((st.points <= min_votes).sum())
    sig = (st.points > min_votes) & (st.score > min_score)

    # ---- portions claimed by several significant candidates (§5.2): the higher score keeps them
    ok = runs.claim_greedy(sig, st.score, fp, K1)
    trimmed = runs.resplit(ok, K1, fp)
    st2 = trimmed.stats(score_offset, fp)
    final = (st2.points > min_votes) & (st2.score > min_score)
    survived = np.zeros(len(st.points), dtype=bool)
    survived[trimmed.source[final]] = True
    return _Round(runs, st, sig, trimmed, st2, final, survived, n_pairs, n_peaks, n_small)


def _report(rid: int, runs: _Runs, st: _Stats, r: int, loop_component: np.ndarray, accepted: bool,
            reason: str | None, m: Match | None = None) -> MatchReport:
    a, b = int(runs.loop_a[r]), int(runs.loop_b[r])
    return MatchReport(
        id=rid, border_a=a, border_b=b, component_a=int(loop_component[a]), component_b=int(loop_component[b]),
        kind="inverted" if runs.inverted[r] else "direct", points=int(st.points[r]), length=float(st.length[r]),
        mean_gap=float(st.mean_gap[r]), max_gap=float(st.max_gap[r]), score=float(st.score[r]),
        accepted=accepted, reason=reason,
        vertices_a=len(m.chain_a) if m is not None else 0, vertices_b=len(m.chain_b) if m is not None else 0,
    )


@dataclass(frozen=True, eq=False)  # holds arrays: identity equality
class _Entries:
    """Footprint pairs, at most one per (peak, i): all arrays (e,)."""

    peak: np.ndarray
    la: np.ndarray
    lb: np.ndarray
    inv: np.ndarray
    i: np.ndarray
    j: np.ndarray
    d: np.ndarray

    @staticmethod
    def best_per_i(peak: np.ndarray, la: np.ndarray, lb: np.ndarray, inv: np.ndarray, i: np.ndarray,
                   j: np.ndarray, d: np.ndarray) -> _Entries:
        """Keep the closest pair for every (peak, i); sorted by (peak, i)."""
        key = peak * (int(i.max()) + 1) + i
        order = np.lexsort((d, key))
        k = key[order]
        first = np.r_[True, k[1:] != k[:-1]]
        sel = order[first]
        return _Entries(peak[sel], la[sel], lb[sel], inv[sel], i[sel], j[sel], d[sel])

    def take(self, idx: np.ndarray) -> _Entries:
        return _Entries(*(x[idx] for x in (self.peak, self.la, self.lb, self.inv, self.i, self.j, self.d)))


@dataclass(frozen=True, eq=False)  # holds arrays: identity equality
class _Stats:
    """Per run (r,): matched footprints, score Σ 1/(d + offset), arc length on loop a, gaps."""

    points: np.ndarray
    score: np.ndarray
    length: np.ndarray
    mean_gap: np.ndarray
    max_gap: np.ndarray


@dataclass(frozen=True, eq=False)  # holds arrays: identity equality
class _Runs:
    """Runs of entries: entries sorted so every run is contiguous, in cyclic order along
    loop a. run : (e,) int64 label 0..r-1; start, end : (r,) first/last entry; whole : (r,)
    bool, the run covers all of loop a; source : (r,) int64 label of the run it came from."""

    e: _Entries
    run: np.ndarray
    start: np.ndarray
    end: np.ndarray
    whole: np.ndarray
    source: np.ndarray
    loop_a: np.ndarray = field(init=False)
    loop_b: np.ndarray = field(init=False)
    inverted: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        # per-run loop pair and kind, read once (frozen: set through object.__setattr__)
        object.__setattr__(self, "loop_a", self.e.la[self.start])
        object.__setattr__(self, "loop_b", self.e.lb[self.start])
        object.__setattr__(self, "inverted", self.e.inv[self.start])

    @staticmethod
    def build(e: _Entries, run: np.ndarray, key: np.ndarray, whole_e: np.ndarray,
              source_e: np.ndarray | None = None) -> _Runs:
        """Sort entries by (run, key) and number the runs 0..r-1 in that order. source_e :
        per entry, the label of the parent run (None: each run is its own source)."""
        order = np.lexsort((key, run))
        e = e.take(order)
        run, whole_e = run[order], whole_e[order]
        new = np.r_[True, run[1:] != run[:-1]] if len(run) else np.zeros(0, bool)
        lab = np.cumsum(new) - 1
        start = np.flatnonzero(new)
        end = np.r_[start[1:], len(run)][: len(start)] - 1
        source = np.arange(len(start)) if source_e is None else source_e[order][start]
        return _Runs(e, lab, start, end, whole_e[start], source)

    @staticmethod
    def in_peaks(e: _Entries, K1: int, fp: Footprints) -> _Runs:
        """Split each peak where i jumps by more than K1; the last and first run of a peak
        join when they meet across i = 0; a peak covering all of loop a is one whole run,
        started after its widest gap."""
        pk, i = e.peak, e.i
        na = fp.count[e.la]
        newp = np.r_[True, pk[1:] != pk[:-1]]
        run = np.cumsum(newp | np.r_[True, np.diff(i) > K1]) - 1
        ps = np.flatnonzero(newp)
        pe = np.r_[ps[1:], len(pk)] - 1
        closes = i[ps] + na[ps] - i[pe] <= K1
        multi = run[ps] != run[pe]
        merge = closes & multi
        is_tail = np.zeros(run[-1] + 1, dtype=bool)
        is_tail[run[pe[merge]]] = True
        relabel = np.arange(run[-1] + 1)
        relabel[run[pe[merge]]] = run[ps[merge]]
        key = i - np.where(is_tail[run], na, 0)
        whole_p = closes & ~multi & (pe > ps)
        whole_e = np.repeat(whole_p, pe - ps + 1)
        for s0, e0 in zip(ps[whole_p].tolist(), pe[whole_p].tolist(), strict=True):
            seg = i[s0:e0 + 1]
            gaps = np.diff(np.r_[seg, seg[0] + na[s0]])
            k0 = int(seg[(int(np.argmax(gaps)) + 1) % len(seg)])
            key[s0:e0 + 1] = (seg - k0) % na[s0]
        return _Runs.build(e, relabel[run], key, whole_e)

    def join_across_break(self, K1: int, fp: Footprints) -> _Runs:
        """Join the two halves of a match between two different loops that runs across
        i = 0 of loop a: the shift jumps there, so the halves came from different peaks."""
        e, rs, re_ = self.e, self.start, self.end
        la, lb, inv = e.la[rs], e.lb[rs], e.inv[rs]
        na, nb = fp.count[la], fp.count[lb]
        first_i, last_i = e.i[rs], e.i[re_]
        first_j, last_j = e.j[rs], e.j[re_]
        free = (la != lb) & ~self.whole
        at_end = np.flatnonzero(free & (na - 1 - last_i < K1) & (first_i <= last_i))
        at_start = np.flatnonzero(free & (first_i < K1) & (first_i <= last_i))
        if len(at_end) == 0 or len(at_start) == 0:
            return self
        starts: dict[tuple[int, int, bool], list[int]] = {}
        for r in at_start.tolist():
            starts.setdefault((int(la[r]), int(lb[r]), bool(inv[r])), []).append(r)
        relabel = np.arange(len(rs))
        used: set[int] = set()
        for r1 in at_end.tolist():
            for r2 in starts.get((int(la[r1]), int(lb[r1]), bool(inv[r1])), []):
                if r2 == r1 or r2 in used or r1 in used:
                    continue
                di = (first_i[r2] - last_i[r1]) % na[r1]
                dj = (last_j[r1] - first_j[r2]) % nb[r1] if inv[r1] else (first_j[r2] - last_j[r1]) % nb[r1]
                if 0 < di <= K1 and dj <= 2 * K1 + 2:
                    relabel[r2] = r1
                    used.add(r2)
                    break
        if not used:
            return self
        moved = np.isin(self.run, np.array(sorted(used)))
        key = np.arange(len(self.run)) + np.where(moved, len(self.run), 0)
        return _Runs.build(e, relabel[self.run], key, self.whole[self.run])

    def stats(self, offset: float, fp: Footprints) -> _Stats:
        e, rs = self.e, self.start
        if len(rs) == 0:
            z = np.zeros(0)
            return _Stats(np.zeros(0, np.int64), z, z, z, z)
        points = self.end - rs + 1
        score = np.add.reduceat(1.0 / (e.d + offset), rs)
        mean_gap = np.add.reduceat(e.d, rs) / points
        max_gap = np.maximum.reduceat(e.d, rs)
        length = self.a_span(fp)[1] * fp.step[self.loop_a]
        return _Stats(points, score, length, mean_gap, max_gap)

    def a_span(self, fp: Footprints) -> tuple[np.ndarray, np.ndarray]:
        """(first i, footprints covered on loop a incl. mismatches) per run."""
        na = fp.count[self.loop_a]
        s0 = self.e.i[self.start]
        advance = self._advance(self.e.i, na, np.ones(len(self.start), dtype=bool))
        span = np.where(self.whole, na, np.clip(advance + 1, 1, na))
        return s0, span

    def _advance(self, idx: np.ndarray, modulus: np.ndarray, forward: np.ndarray) -> np.ndarray:
        """(r,) footprints each run moves along a loop, first entry to last: the sum of its
        steps (idx cyclic in ``modulus``, backwards where not ``forward``; a step is the short
        way round, so a jittered pairing that steps back once counts -1). Unlike last − first,
        this tells a run that goes once round and a little past its start from a short one."""
        if len(idx) < 2:
            return np.zeros(len(self.start), dtype=np.int64)
        per_entry = np.repeat(np.where(forward, 1, -1), self.end - self.start + 1)
        mod = np.repeat(modulus, self.end - self.start + 1)[1:]
        step = (np.diff(idx) * per_entry[1:] + mod // 2) % mod - mod // 2
        step[self.start[1:] - 1] = 0  # no step from one run into the next
        total = np.r_[0, np.cumsum(step)]
        return np.asarray(total[self.end] - total[self.start])

    def b_span(self, fp: Footprints, K1: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(first j in loop-b order, footprints covered on loop b, whole-b flag) per run."""
        nb = fp.count[self.loop_b]
        j_first, j_last = self.e.j[self.start], self.e.j[self.end]
        lo = np.where(self.inverted, j_last, j_first)
        span = np.clip(self._advance(self.e.j, nb, ~self.inverted) + 1, 1, nb)
        whole_b = np.zeros(len(self.start), dtype=bool)
        for r in np.flatnonzero(self.whole).tolist():
            whole_b[r] = _covers(self.e.j[self.start[r]:self.end[r] + 1], int(nb[r]), 2 * K1)
        span = np.where(whole_b, nb, span)
        return lo, span, whole_b

    def claim_greedy(self, sig: np.ndarray, score: np.ndarray, fp: Footprints, K1: int) -> np.ndarray:
        """(e,) bool: entries kept when significant runs claim footprints in decreasing score
        order and an entry is dropped where a higher-scoring run claimed either footprint."""
        e = self.e
        ok = np.zeros(len(e.i), dtype=bool)
        claimed = np.zeros(len(fp.points), dtype=bool)
        for r in np.flatnonzero(sig)[np.argsort(-score[sig], kind="stable")].tolist():
            s0, e0 = int(self.start[r]), int(self.end[r]) + 1
            a, b = int(e.la[s0]), int(e.lb[s0])
            oa, ob = int(fp.offset[a]), int(fp.offset[b])
            na, nb = int(fp.count[a]), int(fp.count[b])
            ii, jj = e.i[s0:e0], e.j[s0:e0]
            free = ~claimed[oa + ii] & ~claimed[ob + jj]
            ok[s0:e0] = free
            fi, fj = ii[free], jj[free]
            if len(fi) == 0:
                continue
            claimed[oa + fi] = True
            claimed[ob + fj] = True
            si = (fi[1:] - fi[:-1]) % na
            sj = (fj[:-1] - fj[1:]) % nb if e.inv[s0] else (fj[1:] - fj[:-1]) % nb
            lo_j = fj[1:] if e.inv[s0] else fj[:-1]
            inner = (si <= K1) & (si > 0)
            for lo, st_, o, c in ((fi[:-1][inner], si[inner], oa, na), (lo_j[inner], sj[inner], ob, nb)):
                small = st_ <= 2 * K1
                lo, st_ = lo[small], st_[small]
                if len(lo):
                    idx = (np.repeat(lo, st_ + 1) + ranges_from_zero(st_ + 1)) % c
                    claimed[o + idx] = True
        return ok

    def resplit(self, keep: np.ndarray, K1: int, fp: Footprints) -> _Runs:
        """Drop entries not in ``keep`` (e,) and split runs where i now jumps by more than K1;
        a whole run that lost entries first restarts after its widest gap."""
        idx = np.flatnonzero(keep)
        e = self.e.take(idx)
        run = self.run[idx]
        whole_e = self.whole[run]
        key = np.arange(len(idx))
        lost = np.bincount(self.run[~keep], minlength=len(self.start)) > 0
        for r in np.flatnonzero(self.whole & lost).tolist():
            lo, hi = np.searchsorted(run, [r, r + 1])
            if hi - lo == 0:
                continue
            sel = np.arange(lo, hi)
            seg = e.i[sel]
            na = int(fp.count[e.la[lo]])
            gaps = (np.roll(seg, -1) - seg) % na
            gaps[gaps == 0] = na
            k0 = (int(np.argmax(gaps)) + 1) % len(sel)
            whole_e[sel] = gaps.max() <= K1
            key[np.roll(sel, -k0)] = lo + np.arange(len(sel))
        order = np.lexsort((key, run))
        e, run, whole_e = e.take(order), run[order], whole_e[order]
        if len(run) == 0:
            return _Runs.build(e, run, key, whole_e, run)
        step = np.r_[0, np.diff(e.i)] % fp.count[e.la]
        piece = np.cumsum(np.r_[True, run[1:] != run[:-1]] | (step > K1)) - 1
        return _Runs.build(e, piece, np.arange(len(piece)), whole_e, run)

    def spans(self, runs: np.ndarray, fp: Footprints, loops: list[np.ndarray], vertices: np.ndarray,
              K1: int) -> list[_Span]:
        """Original border vertices covered by each run, as loop positions: the vertex nearest
        to each end of the covered arc (widened by half a footprint step). A side reduced to
        one vertex takes its enclosing edge(s): the stitch strip then shares an edge with
        both sides instead of touching one at a point (a pinch, which later stages cannot
        tell from a handle)."""
        a0, aspan = self.a_span(fp)
        b0, bspan, whole_b = self.b_span(fp, K1)
        la, lb = self.loop_a, self.loop_b
        sa, sb = fp.step[la], fp.step[lb]
        ta0 = a0 * sa - sa / 2
        tb0 = b0 * sb - sb / 2
        ta1, tb1 = ta0 + aspan * sa, tb0 + bspan * sb
        va0, va1 = _nearest_vertex(fp, la, ta0), _nearest_vertex(fp, la, ta1)
        vb0, vb1 = _nearest_vertex(fp, lb, tb0), _nearest_vertex(fp, lb, tb1)
        out = []
        for r in runs.tolist():
            A, B = loops[la[r]], loops[lb[r]]
            nA, nB = len(A), len(B)
            if self.whole[r] and whole_b[r] and la[r] != lb[r]:
                order_b = B[::-1] if self.inverted[r] else B
                k0 = int(np.argmin(np.linalg.norm(vertices[order_b] - vertices[A[0]], axis=1)))
                kb = (nB - 1 - k0) if self.inverted[r] else k0  # loop-b position of chain_b[0]
                out.append(_Span(r, 0, nA, kb, nB, True))
                continue
            sides = []
            for loop, lid, v0, v1, t0, t1, whole in ((A, la[r], va0[r], va1[r], ta0[r], ta1[r], self.whole[r]),
                                                     (B, lb[r], vb0[r], vb1[r], tb0[r], tb1[r], whole_b[r])):
                n_l = len(loop)
                m = (int(v1) - int(v0)) % n_l
                if whole or _wraps(fp, int(lid), n_l, float(t0), float(t1), m):
                    m = n_l  # the whole loop: its end vertex is (next to) its start
                start, count = int(v0), m + 1
                if count == 1:
                    start, count = _enclosing_edges(fp, int(lid), n_l, float(t0), float(t1))
                sides.append((start, count))
            out.append(_Span(r, sides[0][0], sides[0][1], sides[1][0], sides[1][1], False))
        return out


@dataclass(eq=False)
class _Span:
    """Loop positions covered by one run: side a from ``a_start``, ``a_count`` vertices
    forward along loop a; side b likewise in loop-b order (b_start is chain_b[0] of a
    cyclic match). ``dropped`` : why it will not be stitched, if so."""

    run: int
    a_start: int
    a_count: int
    b_start: int
    b_count: int
    cyclic: bool
    dropped: str | None = None

    def chains(self, A: np.ndarray, B: np.ndarray, inverted: bool) -> tuple[np.ndarray, np.ndarray]:
        ca = A[(self.a_start + np.arange(self.a_count)) % len(A)]
        if self.cyclic:
            order_b = B[::-1] if inverted else B
            k0 = (len(B) - 1 - self.b_start) if inverted else self.b_start
            return ca.astype(np.int64), np.roll(order_b, -k0).astype(np.int64)
        cb = B[(self.b_start + np.arange(self.b_count)) % len(B)]
        return ca.astype(np.int64), (cb[::-1] if inverted else cb).astype(np.int64)


def _claim_loop_edges(spans: list[_Span], loop_a: list[int], loop_b: list[int], loops: list[np.ndarray]) -> None:
    """Give every border edge to at most one span, in the given (priority) order: a span
    whose ends run onto edges already taken is shortened, one that would lose an inner
    edge or fall below one edge on a side is dropped. Two stitch strips never share a
    border edge, so none loses triangles there (which would leave it hanging by a vertex)."""
    taken: dict[int, np.ndarray] = {}
    for sp, a, b in zip(spans, loop_a, loop_b, strict=True):
        if sp.dropped:
            continue
        new = []
        for lid, start, count in ((a, sp.a_start, sp.a_count), (b, sp.b_start, sp.b_count)):
            n_l = len(loops[lid])
            t = taken.setdefault(lid, np.zeros(n_l, dtype=bool))
            n_e = n_l if (sp.cyclic or count > n_l) else count - 1
            edges = (start + np.arange(n_e)) % n_l
            used = t[edges]
            if used.any():
                free = np.flatnonzero(~used)
                if sp.cyclic or len(free) == 0 or used[free[0]:free[-1] + 1].any():
                    sp.dropped = "shares border edges with a better candidate"
                    break
                start, n_e = (start + int(free[0])) % n_l, int(free[-1] - free[0] + 1)
                edges = (start + np.arange(n_e)) % n_l
            new.append((lid, start, n_e, edges))
        if sp.dropped:
            continue
        if new[0][0] == new[1][0] and np.intersect1d(new[0][3], new[1][3]).size:
            sp.dropped = "its two sides overlap"
            continue
        for lid, _, _, edges in new:
            taken[lid][edges] = True
        if not sp.cyclic:
            sp.a_start, sp.a_count = new[0][1], new[0][2] + 1
            sp.b_start, sp.b_count = new[1][1], new[1][2] + 1


def _wraps(fp: Footprints, lid: int, n_l: int, t0: float, t1: float, m: int) -> bool:
    """Does the arc [t0, t1] of loop lid (n_l vertices) span nearly all of it while its end
    vertices are only m steps apart (the nearest vertex to t1 came round to, or before, the start)?"""
    per = float(fp.perimeter[lid])
    if per <= 0:
        return False
    if t1 - t0 >= per:
        return True
    vs = int(fp.vertex_start[lid])
    inside = int(np.count_nonzero(np.mod(fp.vertex_arc[vs:vs + n_l] - t0, per) <= t1 - t0))
    return inside > n_l // 2 and m < inside - n_l // 2


def _enclosing_edges(fp: Footprints, lid: int, n_l: int, t0: float, t1: float) -> tuple[int, int]:
    """(start, vertex count) of the loop edges enclosing the arc [t0, t1]: from the last
    vertex at or before t0 to the first at or after t1, at least one edge."""
    ll = np.array([lid])
    k0 = int(_nearest_vertex(fp, ll, np.array([t0]), "floor")[0])
    k1 = int(_nearest_vertex(fp, ll, np.array([t1]), "ceil")[0])
    return k0, max(1, (k1 - k0) % n_l) + 1


def _covers(j: np.ndarray, modulus: int, max_gap: int) -> bool:
    """Do the ints j cover the cycle [0, modulus) with no gap wider than max_gap?"""
    u = np.unique(j)
    if len(u) < 2:
        return False
    return bool(np.diff(np.r_[u, u[0] + modulus]).max() <= max_gap)


def _nearest_vertex(fp: Footprints, loop: np.ndarray, t: np.ndarray, mode: str = "nearest") -> np.ndarray:
    """(r,) position, within its loop, of the vertex nearest in arc to arc t (cyclic), or the
    last one at or before t (``floor``), or the first one at or after t (``ceil``)."""
    if len(loop) == 0:
        return np.zeros(0, np.int64)
    per = fp.perimeter[loop]
    tl = np.mod(t, np.where(per > 0, per, 1.0))
    vs = fp.vertex_start[loop]
    nl = np.r_[fp.vertex_start[1:], len(fp.vertex_arc)][loop] - vs
    g = fp.vertex_arc + np.repeat(fp.arc0, np.diff(np.r_[fp.vertex_start, len(fp.vertex_arc)]))
    k = np.searchsorted(g, fp.arc0[loop] + tl, side="right") - 1
    k = np.clip(k - vs, 0, nl - 1)
    before = tl - fp.vertex_arc[vs + k]
    nxt_arc = np.where(k + 1 < nl, fp.vertex_arc[vs + np.minimum(k + 1, nl - 1)], per)
    after = nxt_arc - tl
    if mode == "floor":
        return k
    if mode == "ceil":
        return np.where(before > 0, (k + 1) % nl, k)
    return np.where(after < before, (k + 1) % nl, k)


