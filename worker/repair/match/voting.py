"""One voting round (§5.2): footprint pairs within ε vote for a (border pair, kind, shift); vote
peaks become runs, thresholded, with overlaps resolved by score.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from worker.repair.geometry import pair_distances, ranges_from_zero
from worker.repair.match.chord import pairs_within
from worker.repair.match.footprints import Footprints, side_ok
from worker.repair.match.runs import Entries, Runs, RunStats
from worker.repair.tolerances import (
    PEAK_BIN_GAP,
    SAME_LOOP_ARC_EPS,
    SAME_LOOP_ARC_STEPS,
    TANGENT_COS,
)


@dataclass(frozen=True)
class MatchThresholds:
    """What makes a run a candidate (§8): more than ``min_votes`` matched footprints and a score
    Σ 1/(d + score_offset) above ``min_score``; ``max_step`` = max_mismatches + 1, the largest
    footprint step inside a run; ``discretization`` s, the footprint spacing."""

    min_votes: int
    min_score: float
    score_offset: float
    max_step: int
    discretization: float


@dataclass(frozen=True, eq=False)  # holds arrays: identity equality
class VoteRound:
    """One voting round: runs before and after the overlap resolution, and which survive."""

    runs: Runs
    stats: RunStats
    sig: np.ndarray
    trimmed: Runs
    trimmed_stats: RunStats
    final: np.ndarray
    survived: np.ndarray
    n_pairs: int
    n_peaks: int
    n_small: int

    @staticmethod
    def empty(n_pairs: int = 0, n_peaks: int = 0) -> VoteRound:
        z6 = [np.zeros(0, np.int64) for _ in range(6)]
        e = Entries(z6[0], z6[1], z6[2], z6[3], z6[4], z6[5], np.zeros(0))
        z = np.zeros(0, np.int64)
        runs = Runs(e, z, z, z, np.zeros(0, bool), z)
        st = RunStats(z, np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0))
        count_b = np.zeros(0, bool)
        return VoteRound(runs, st, count_b, runs, st, count_b, count_b, n_pairs, n_peaks, 0)

    def covered(self, fp: Footprints, max_step: int) -> np.ndarray:
        """(n,) bool: footprints inside the final candidates' spans, on either side."""
        out = np.zeros(len(fp.points), dtype=bool)
        tr = self.trimmed
        sel = np.flatnonzero(self.final)
        if len(sel) == 0:
            return out
        a0, aspan = tr.a_span(fp)
        b0, bspan, _ = tr.b_span(fp, max_step)
        for loop, first, span in ((tr.loop_a, a0, aspan), (tr.loop_b, b0, bspan)):
            lp, f0, sp = loop[sel], first[sel], span[sel]
            idx = (np.repeat(f0, sp) + ranges_from_zero(sp)) % np.repeat(fp.count[lp], sp)
            out[np.repeat(fp.offset[lp], sp) + idx] = True
        return out


def vote_and_extend(fp: Footprints, free: np.ndarray, *, epsilon: float, loop_component: np.ndarray,
                    inward: np.ndarray | None, thresholds: MatchThresholds, cross_only: bool = False,
                    widen: np.ndarray | None = None) -> VoteRound:
    """Votes among the ``free`` (n,) bool footprints (§5.2), peaks, runs, thresholds, overlaps.

    inward : (n, 3) in-face directions for the side test, or None; cross_only : only pairs
    between different components vote; widen : (n,) per-footprint widening of ε (a pair votes
    within ε + the larger of its two, ``chord.pairs_within``), or None.
    """
    min_votes, min_score, score_offset = thresholds.min_votes, thresholds.min_score, thresholds.score_offset
    max_step, s = thresholds.max_step, thresholds.discretization
    ids = np.flatnonzero(free)
    pairs = pairs_within(fp.points[ids], epsilon, widen[ids] if widen is not None else None,
                         fp.tree if len(ids) == len(fp.points) else None)
    if len(pairs) == 0:
        return VoteRound.empty()
    p, q = ids[pairs[:, 0]], ids[pairs[:, 1]]
    loop_a, loop_b = fp.loop[p], fp.loop[q]
    # cheap tests first: most pairs are neighbours along one loop (less than min_arc apart on it)
    min_arc = SAME_LOOP_ARC_STEPS * s if inward is not None else SAME_LOOP_ARC_EPS * epsilon
    nq = fp.count[loop_a]
    dk = (fp.index[q] - fp.index[p]) % nq
    apart = (loop_a != loop_b) | (np.minimum(dk, nq - dk) * fp.step[loop_a] > min_arc)
    p, q, loop_a, loop_b = p[apart], q[apart], loop_a[apart], loop_b[apart]
    cos = np.einsum("ij,ij->i", fp.tangent[p], fp.tangent[q])
    inverted = cos < -TANGENT_COS
    cross = loop_component[loop_a] != loop_component[loop_b]
    keep = (inverted | ((cos > TANGENT_COS) & cross)) & (cross | (not cross_only))
    p, q, inverted = p[keep], q[keep], inverted[keep]
    if inward is not None:
        keep = side_ok(fp, inward, p, q, s)
        p, q, inverted = p[keep], q[keep], inverted[keep]
    n_pairs = len(p)
    if n_pairs == 0:
        return VoteRound.empty()
    # loop a < loop b (pairs within one loop are only inverted: their shift i + j is
    # symmetric, and they are oriented per peak below)
    swap = fp.loop[p] > fp.loop[q]
    p, q = np.where(swap, q, p), np.where(swap, p, q)
    loop_a, loop_b = fp.loop[p], fp.loop[q]
    i, j = fp.index[p], fp.index[q]
    count_b = fp.count[loop_b]
    shift = np.where(inverted, (i + j) % count_b, (j - i) % count_b)
    dist = pair_distances(fp.points, p, q)

    nloops = len(fp.count)
    _, group = np.unique((loop_a * nloops + loop_b) * 2 + inverted, return_inverse=True)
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
    g_nb = count_b[first_pair[gs]]
    wrap = (peak[gs] != peak[ge]) & (ushift[gs] + g_nb - ushift[ge] <= 1 + PEAK_BIN_GAP)
    relabel = np.arange(peak[-1] + 1)
    relabel[peak[ge[wrap]]] = peak[gs[wrap]]
    peak = relabel[peak]
    peak_votes = np.bincount(peak, weights=kcnt)
    n_peaks = int((peak_votes > 0).sum())
    pair_peak = peak[kinv]
    good = peak_votes[pair_peak] > min_votes
    if not good.any():
        return VoteRound.empty(n_pairs, n_peaks)
    # a self-match i + j ≡ c folds the loop onto itself about the points i = c/2 and
    # c/2 + n/2: see each pair once, from the half (c/2, c/2 + n/2), with c the peak's
    # strongest shift (one fold reference per peak, whatever the drift of its bins)
    sl = good & (loop_a == loop_b)
    if sl.any():
        top = np.lexsort((kcnt, peak))
        last = np.r_[peak[top][1:] != peak[top][:-1], True]
        c_peak = np.zeros(peak.max() + 1, dtype=np.int64)
        c_peak[peak[top][last]] = ushift[top][last]
        n_l = fp.count[loop_a]
        flip = sl & ((2 * i - c_peak[pair_peak]) % (2 * n_l) >= n_l)
        i, j = np.where(flip, j, i), np.where(flip, i, j)

    # ---- best partner per (peak, i); runs along i with ≤ max_mismatches gaps (§5.2)
    e = Entries.best_per_i(pair_peak[good], loop_a[good], loop_b[good], inverted[good], i[good], j[good],
                            dist[good])
    runs = Runs.in_peaks(e, max_step, fp)
    runs = runs.join_across_break(max_step, fp)
    st = runs.stats(score_offset, fp)
    n_small = int((st.points <= min_votes).sum())
    sig = (st.points > min_votes) & (st.score > min_score)

    # ---- portions claimed by several significant candidates (§5.2): the higher score keeps them
    ok = runs.claim_greedy(sig, st.score, fp, max_step)
    trimmed = runs.resplit(ok, max_step, fp)
    st2 = trimmed.stats(score_offset, fp)
    final = (st2.points > min_votes) & (st2.score > min_score)
    survived = np.zeros(len(st.points), dtype=bool)
    survived[trimmed.source[final]] = True
    return VoteRound(runs, st, sig, trimmed, st2, final, survived, n_pairs, n_peaks, n_small)
