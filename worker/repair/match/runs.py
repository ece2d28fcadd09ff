"""Vote runs (§5.2): footprint pairs grouped into runs along loop a that tolerate up to
``max_mismatches`` successive unmatched footprints, joined, scored, and trimmed where a
higher-scoring run claimed the footprints first.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from worker.repair.geometry import ranges, ranges_from_zero
from worker.repair.match.footprints import Footprints
from worker.repair.tolerances import SCORE_TIE_FRACTION


@dataclass(frozen=True, eq=False)  # holds arrays: identity equality
class Entries:
    """Footprint pairs, at most one per (peak, i): all arrays (e,)."""

    peak: np.ndarray
    loop_a: np.ndarray
    loop_b: np.ndarray
    inverted: np.ndarray
    i: np.ndarray
    j: np.ndarray
    d: np.ndarray

    @staticmethod
    def best_per_i(peak: np.ndarray, loop_a: np.ndarray, loop_b: np.ndarray, inverted: np.ndarray, i: np.ndarray,
                   j: np.ndarray, d: np.ndarray) -> Entries:
        """Keep the closest pair for every (peak, i), the first of equally close ones; sorted by (peak, i).

        ``np.lexsort((d, key))``'s first of each key, with one sort: by key, then the smallest d of
        each run of equal keys (d finite)."""
        key = peak * (int(i.max()) + 1) + i
        order = np.argsort(key, kind="stable")
        k, dist = key[order], d[order]
        start = np.flatnonzero(np.r_[True, k[1:] != k[:-1]])
        smallest = np.repeat(np.minimum.reduceat(dist, start), np.diff(np.r_[start, len(k)]))
        at = np.flatnonzero(dist == smallest)
        run = np.searchsorted(start, at, side="right")
        sel = order[at[np.r_[True, run[1:] != run[:-1]]]]
        return Entries(peak[sel], loop_a[sel], loop_b[sel], inverted[sel], i[sel], j[sel], d[sel])

    def take(self, idx: np.ndarray) -> Entries:
        return Entries(*(x[idx] for x in (self.peak, self.loop_a, self.loop_b, self.inverted, self.i, self.j, self.d)))


@dataclass(frozen=True, eq=False)  # holds arrays: identity equality
class RunStats:
    """Per run (r,): matched footprints, score Σ 1/(d + offset), arc length on loop a, gaps."""

    points: np.ndarray
    score: np.ndarray
    length: np.ndarray
    mean_gap: np.ndarray
    max_gap: np.ndarray


@dataclass(frozen=True, eq=False)  # holds arrays: identity equality
class Runs:
    """Runs of entries: entries sorted so every run is contiguous, in cyclic order along
    loop a. run : (e,) int64 label 0..r-1; start, end : (r,) first/last entry; whole : (r,)
    bool, the run covers all of loop a; source : (r,) int64 label of the run it came from."""

    e: Entries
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
        object.__setattr__(self, "loop_a", self.e.loop_a[self.start])
        object.__setattr__(self, "loop_b", self.e.loop_b[self.start])
        object.__setattr__(self, "inverted", self.e.inverted[self.start])

    @staticmethod
    def build(e: Entries, run: np.ndarray, key: np.ndarray, whole_e: np.ndarray,
              source_e: np.ndarray | None = None) -> Runs:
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
        return Runs(e, lab, start, end, whole_e[start], source)

    @staticmethod
    def in_peaks(e: Entries, max_step: int, fp: Footprints) -> Runs:
        """Split each peak where i jumps by more than max_step; the last and first run of a peak
        join when they meet across i = 0; a peak covering all of loop a is one whole run,
        started after its widest gap."""
        pk, i = e.peak, e.i
        count_a = fp.count[e.loop_a]
        newp = np.r_[True, pk[1:] != pk[:-1]]
        run = np.cumsum(newp | np.r_[True, np.diff(i) > max_step]) - 1
        ps = np.flatnonzero(newp)
        pe = np.r_[ps[1:], len(pk)] - 1
        closes = i[ps] + count_a[ps] - i[pe] <= max_step
        multi = run[ps] != run[pe]
        merge = closes & multi
        is_tail = np.zeros(run[-1] + 1, dtype=bool)
        is_tail[run[pe[merge]]] = True
        relabel = np.arange(run[-1] + 1)
        relabel[run[pe[merge]]] = run[ps[merge]]
        key = i - np.where(is_tail[run], count_a, 0)
        whole_p = closes & ~multi & (pe > ps)
        whole_e = np.repeat(whole_p, pe - ps + 1)
        for s0, e0 in zip(ps[whole_p].tolist(), pe[whole_p].tolist(), strict=True):
            seg = i[s0:e0 + 1]
            gaps = np.diff(np.append(seg, seg[0] + count_a[s0]))
            k0 = int(seg[(int(np.argmax(gaps)) + 1) % len(seg)])
            key[s0:e0 + 1] = (seg - k0) % count_a[s0]
        return Runs.build(e, relabel[run], key, whole_e)

    def join_across_break(self, max_step: int, fp: Footprints) -> Runs:
        """Join the two halves of a match between two different loops that runs across
        i = 0 of loop a: the shift jumps there, so the halves came from different peaks."""
        e, run_start, run_end = self.e, self.start, self.end
        loop_a, loop_b, inverted = e.loop_a[run_start], e.loop_b[run_start], e.inverted[run_start]
        count_a, count_b = fp.count[loop_a], fp.count[loop_b]
        first_i, last_i = e.i[run_start], e.i[run_end]
        first_j, last_j = e.j[run_start], e.j[run_end]
        free = (loop_a != loop_b) & ~self.whole
        at_end = np.flatnonzero(free & (count_a - 1 - last_i < max_step) & (first_i <= last_i))
        at_start = np.flatnonzero(free & (first_i < max_step) & (first_i <= last_i))
        if len(at_end) == 0 or len(at_start) == 0:
            return self
        starts: dict[tuple[int, int, bool], list[int]] = {}
        for r in at_start.tolist():
            starts.setdefault((int(loop_a[r]), int(loop_b[r]), bool(inverted[r])), []).append(r)
        relabel = np.arange(len(run_start))
        used: set[int] = set()
        for r1 in at_end.tolist():
            for r2 in starts.get((int(loop_a[r1]), int(loop_b[r1]), bool(inverted[r1])), []):
                if r2 == r1 or r2 in used or r1 in used:
                    continue
                di = (first_i[r2] - last_i[r1]) % count_a[r1]
                dj = (last_j[r1] - first_j[r2]) % count_b[r1] if inverted[r1] else (first_j[r2] - last_j[r1]) % count_b[r1]
                if 0 < di <= max_step and dj <= 2 * max_step + 2:
                    relabel[r2] = r1
                    used.add(r2)
                    break
        if not used:
            return self
        moved = np.isin(self.run, np.array(sorted(used)))
        key = np.arange(len(self.run)) + np.where(moved, len(self.run), 0)
        return Runs.build(e, relabel[self.run], key, self.whole[self.run])

    def stats(self, offset: float, fp: Footprints) -> RunStats:
        e, run_start = self.e, self.start
        if len(run_start) == 0:
            z = np.zeros(0)
            return RunStats(np.zeros(0, np.int64), z, z, z, z)
        points = self.end - run_start + 1
        score = np.add.reduceat(1.0 / (e.d + offset), run_start)
        mean_gap = np.add.reduceat(e.d, run_start) / points
        max_gap = np.maximum.reduceat(e.d, run_start)
        length = self.a_span(fp)[1] * fp.step[self.loop_a]
        return RunStats(points, score, length, mean_gap, max_gap)

    def a_span(self, fp: Footprints) -> tuple[np.ndarray, np.ndarray]:
        """(first i, footprints covered on loop a incl. mismatches) per run."""
        count_a = fp.count[self.loop_a]
        s0 = self.e.i[self.start]
        advance = self._advance(self.e.i, count_a, np.ones(len(self.start), dtype=bool))
        span = np.where(self.whole, count_a, np.clip(advance + 1, 1, count_a))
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

    def b_span(self, fp: Footprints, max_step: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(first j in loop-b order, footprints covered on loop b, whole-b flag) per run."""
        count_b = fp.count[self.loop_b]
        j_first, j_last = self.e.j[self.start], self.e.j[self.end]
        lo = np.where(self.inverted, j_last, j_first)
        span = np.clip(self._advance(self.e.j, count_b, ~self.inverted) + 1, 1, count_b)
        whole_b = np.zeros(len(self.start), dtype=bool)
        rows = np.flatnonzero(self.whole)
        whole_b[rows] = covers_cycles(self.e.j, self.start[rows], self.end[rows] + 1, count_b[rows], 2 * max_step)
        span = np.where(whole_b, count_b, span)
        return lo, span, whole_b

    def claim_greedy(self, sig: np.ndarray, score: np.ndarray, fp: Footprints, max_step: int) -> np.ndarray:
        """(e,) bool: entries kept when significant runs claim footprints in decreasing score
        order (inverted runs first among ties, SCORE_TIE_FRACTION) and an entry is dropped where a
        higher-scoring run claimed either footprint."""
        e = self.e
        ok = np.zeros(len(e.i), dtype=bool)
        claimed = np.zeros(len(fp.points), dtype=bool)
        for r in self._by_score(sig, score).tolist():
            s0, e0 = int(self.start[r]), int(self.end[r]) + 1
            a, b = int(e.loop_a[s0]), int(e.loop_b[s0])
            oa, ob = int(fp.offset[a]), int(fp.offset[b])
            count_a, count_b = int(fp.count[a]), int(fp.count[b])
            ii, jj = e.i[s0:e0], e.j[s0:e0]
            free = ~claimed[oa + ii] & ~claimed[ob + jj]
            ok[s0:e0] = free
            fi, fj = ii[free], jj[free]
            if len(fi) == 0:
                continue
            claimed[oa + fi] = True
            claimed[ob + fj] = True
            si = (fi[1:] - fi[:-1]) % count_a
            sj = (fj[:-1] - fj[1:]) % count_b if e.inverted[s0] else (fj[1:] - fj[:-1]) % count_b
            lo_j = fj[1:] if e.inverted[s0] else fj[:-1]
            inner = (si <= max_step) & (si > 0)
            for lo, steps, o, c in ((fi[:-1][inner], si[inner], oa, count_a), (lo_j[inner], sj[inner], ob, count_b)):
                # a step of 0 or 1 joins two footprints claimed already: only longer ones claim more
                small = (steps <= 2 * max_step) & (steps >= 2)
                lo, steps = lo[small], steps[small]
                if len(lo):
                    idx = (np.repeat(lo, steps + 1) + ranges_from_zero(steps + 1)) % c
                    claimed[o + idx] = True
        return ok

    def _by_score(self, sig: np.ndarray, score: np.ndarray) -> np.ndarray:
        """The significant runs in decreasing score, scores within SCORE_TIE_FRACTION of the largest
        one level, inverted runs first within a level, else in run order."""
        rows = np.flatnonzero(sig)
        if len(rows) == 0:
            return rows
        unit = SCORE_TIE_FRACTION * float(np.abs(score[rows]).max()) or 1.0
        level = np.round(score[rows] / unit)
        return rows[np.lexsort((~self.inverted[rows], -level))]

    def resplit(self, keep: np.ndarray, max_step: int, fp: Footprints) -> Runs:
        """Drop entries not in ``keep`` (e,) and split runs where i now jumps by more than max_step;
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
            count_a = int(fp.count[e.loop_a[lo]])
            gaps = (np.roll(seg, -1) - seg) % count_a
            gaps[gaps == 0] = count_a
            k0 = (int(np.argmax(gaps)) + 1) % len(sel)
            whole_e[sel] = gaps.max() <= max_step
            key[np.roll(sel, -k0)] = lo + np.arange(len(sel))
        order = np.lexsort((key, run))
        e, run, whole_e = e.take(order), run[order], whole_e[order]
        if len(run) == 0:
            return Runs.build(e, run, key, whole_e, run)
        step = np.r_[0, np.diff(e.i)] % fp.count[e.loop_a]
        piece = np.cumsum(np.r_[True, run[1:] != run[:-1]] | (step > max_step)) - 1
        return Runs.build(e, piece, np.arange(len(piece)), whole_e, run)


def covers_cycles(j: np.ndarray, starts: np.ndarray, stops: np.ndarray, modulus: np.ndarray, max_gap: int) -> np.ndarray:
    """(r,) bool: do the ints j[starts[k]:stops[k]] cover the cycle [0, modulus[k]) with no gap
    wider than max_gap (at least two distinct values)? Every run at once."""
    out = np.zeros(len(starts), dtype=bool)
    if len(starts) == 0:
        return out
    owner = np.repeat(np.arange(len(starts)), stops - starts)
    value = j[ranges(starts, stops)]
    order = np.lexsort((value, owner))
    owner, value = owner[order], value[order]
    new = np.r_[True, (owner[1:] != owner[:-1]) | (value[1:] != value[:-1])]
    owner, value = owner[new], value[new]  # each run's distinct values, ascending
    last = np.r_[owner[1:] != owner[:-1], True]
    first = np.r_[True, owner[1:] != owner[:-1]]
    # gap to the next value of the run, and from its last value round to its first
    gap = np.r_[value[1:], 0] - value
    gap[last] = value[first] + modulus[owner[first]] - value[last]
    widest = np.zeros(len(starts), dtype=value.dtype)
    np.maximum.at(widest, owner, gap)
    return (np.bincount(owner, minlength=len(starts)) >= 2) & (widest <= max_gap)
