"""Runs mapped back to the original border vertices they cover (what the stitcher joins), and
every border edge given to one candidate only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from worker.repair.match.footprints import Footprints
from worker.repair.match.runs import Runs


def run_spans(runs: Runs, selected: np.ndarray, fp: Footprints, loops: list[np.ndarray], vertices: np.ndarray,
              max_step: int) -> list[Span]:
    """Original border vertices covered by each run, as loop positions: the vertex nearest
    to each end of the covered arc (widened by half a footprint step). A side reduced to
    one vertex takes its enclosing edge(s): the stitch strip then shares an edge with
    both sides instead of touching one at a point (a pinch, which later stages cannot
    tell from a handle)."""
    a0, aspan = runs.a_span(fp)
    b0, bspan, whole_b = runs.b_span(fp, max_step)
    loop_a, loop_b = runs.loop_a, runs.loop_b
    sa, sb = fp.step[loop_a], fp.step[loop_b]
    ta0 = a0 * sa - sa / 2
    tb0 = b0 * sb - sb / 2
    ta1, tb1 = ta0 + aspan * sa, tb0 + bspan * sb
    va0, va1 = nearest_vertex(fp, loop_a, ta0), nearest_vertex(fp, loop_a, ta1)
    vb0, vb1 = nearest_vertex(fp, loop_b, tb0), nearest_vertex(fp, loop_b, tb1)
    out = []
    for r in selected.tolist():
        A, B = loops[loop_a[r]], loops[loop_b[r]]
        nA, nB = len(A), len(B)
        if runs.whole[r] and whole_b[r] and loop_a[r] != loop_b[r]:
            order_b = B[::-1] if runs.inverted[r] else B
            k0 = int(np.argmin(np.linalg.norm(vertices[order_b] - vertices[A[0]], axis=1)))
            kb = (nB - 1 - k0) if runs.inverted[r] else k0  # loop-b position of chain_b[0]
            out.append(Span(r, 0, nA, kb, nB, True))
            continue
        sides = []
        for loop, lid, v0, v1, t0, t1, whole in ((A, loop_a[r], va0[r], va1[r], ta0[r], ta1[r], runs.whole[r]),
                                                 (B, loop_b[r], vb0[r], vb1[r], tb0[r], tb1[r], whole_b[r])):
            n_l = len(loop)
            m = (int(v1) - int(v0)) % n_l
            if whole or _wraps(fp, int(lid), n_l, float(t0), float(t1), m):
                m = n_l  # the whole loop: its end vertex is (next to) its start
            start, count = int(v0), m + 1
            if count == 1:
                start, count = _enclosing_edges(fp, int(lid), n_l, float(t0), float(t1))
            sides.append((start, count))
        out.append(Span(r, sides[0][0], sides[0][1], sides[1][0], sides[1][1], False))
    return out


@dataclass(eq=False)
class Span:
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


def claim_loop_edges(spans: list[Span], loop_a: list[int], loop_b: list[int], loops: list[np.ndarray]) -> None:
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
    k0 = int(nearest_vertex(fp, ll, np.array([t0]), "floor")[0])
    k1 = int(nearest_vertex(fp, ll, np.array([t1]), "ceil")[0])
    return k0, max(1, (k1 - k0) % n_l) + 1


def nearest_vertex(fp: Footprints, loop: np.ndarray, t: np.ndarray, mode: str = "nearest") -> np.ndarray:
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
