"""Mending the face pairs that cross once a mesh is rounded to float32 and did not before: by collapsing
a short edge of one of their faces (link condition: the mesh stays closed and manifold, no face turns
over), by rounding a moved corner (or both ends of an edge) the other way, or, for a pair crossing
through, by moving one corner a few float32 steps farther; each fix re-checked around it.
"""

from __future__ import annotations

from functools import reduce
from operator import or_

import numpy as np

from worker.repair.finish.crossings import faces_cross, pair_crosses_placed
from worker.repair.finish.face_boxes import FaceBoxes
from worker.repair.finish.float32_points import float32_brackets, float32_grid
from worker.repair.tolerances import (
    ROUNDING_CHECKS,
    ROUNDING_CHECKS_PER_PAIR,
    ROUNDING_COLLAPSE_ULPS,
    ROUNDING_FIX_ROUNDS,
    ROUNDING_WIDE_PAIRS,
    ROUNDING_WIDE_STEPS,
    ROUNDING_WIDE_TRIES,
)


class RoundingFixer:
    """The rounded mesh being mended: vertices v (float32 values), their float64 origins v64, faces f."""

    def __init__(self, v: np.ndarray, v64: np.ndarray, f: np.ndarray) -> None:
        self.v, self.v64, self.f, self.f0 = v.copy(), v64, f.copy(), f
        self.alive = np.ones(len(f), bool)
        self.boxes = FaceBoxes(v, f)
        self.margin = 0.0  # how far any corner has moved since the boxes were built
        self._corners: tuple[np.ndarray, np.ndarray] | None = None  # made by the first fix (none over the budget)
        self._changed: dict[int, set[int]] = {}
        self.rerounded = 0
        self.collapsed = 0
        self.checks = 0  # checks around a placement or a collapse so far (ROUNDING_CHECKS)

    def faces_of(self, vertex: int) -> set[int]:
        got = self._changed.get(vertex)
        if got is None:
            if self._corners is None:  # the faces at each vertex, from the faces as built
                order = np.argsort(self.f0.ravel(), kind="stable")
                self._corners = order // 3, np.searchsorted(self.f0.ravel()[order], np.arange(len(self.v) + 1))
            corner_faces, start = self._corners
            got = {int(x) for x in corner_faces[start[vertex]:start[vertex + 1]]}
            self._changed[vertex] = got
        return got

    def new_crossings(self, ids: np.ndarray) -> np.ndarray:
        """(k, 2) pairs of live faces, one of them in ids, that cross once rounded but not in float64."""
        ids = ids[self.alive[ids]]
        if len(ids) == 0:
            return np.zeros((0, 2), np.int64)
        query, other = self.boxes.near(self.boxes.lo[ids], self.boxes.hi[ids], self.margin)
        face = ids[query]
        keep = (face != other) & self.alive[other]
        m = len(self.f)
        key = np.unique(np.minimum(face[keep], other[keep]) * m + np.maximum(face[keep], other[keep]))
        pairs = np.column_stack([key // m, key % m])
        crossing = faces_cross(self.v, self.f, pairs, touching=True)
        pairs = pairs[crossing]
        return pairs[~faces_cross(self.v64, self.f, pairs, touching=False)]

    def fix(self, pairs: np.ndarray) -> int:
        """Mend the crossing pairs, re-checking around each fix; how many pairs are left crossing. When a
        few are left (ROUNDING_WIDE_PAIRS at most: stuck cut vertices, not the contact of solids
        touching face to face, where no placement clears), they are tried again with wide placements."""
        left, todo = self._rounds([(int(a), int(b)) for a, b in pairs], wide=False)
        stuck = sorted(left | set(todo))
        if 0 < len(stuck) <= ROUNDING_WIDE_PAIRS:
            left, todo = self._rounds(stuck, wide=True)
        return len(left) + len(todo)

    def _rounds(self, todo: list[tuple[int, int]], *, wide: bool) -> tuple[set[tuple[int, int]], list[tuple[int, int]]]:
        """Rounds of mending the pairs todo and the pairs the fixes made: those left, those still to do."""
        left: set[tuple[int, int]] = set()
        for _ in range(ROUNDING_FIX_ROUNDS):
            found: set[tuple[int, int]] = set()
            for fa, fb in todo:
                if not (self.alive[fa] and self.alive[fb]) or not self._still_crossing(fa, fb):
                    continue
                if self.checks >= ROUNDING_CHECKS:  # the budget is spent: the rest is left, and reported
                    left.add((fa, fb))
                    continue
                changed = self._mend(fa, fb, wide=wide)
                if changed is None:
                    left.add((fa, fb))
                    continue
                found.update((int(a), int(b)) for a, b in self.new_crossings(changed))
            left = {p for p in left if self.alive[p[0]] and self.alive[p[1]] and self._still_crossing(*p)}
            todo = sorted(found - left)
            if not todo:
                break
        return left, todo

    def _mend(self, fa: int, fb: int, *, wide: bool) -> np.ndarray | None:
        """One fix of a crossing pair (the faces it changed), or None: a short edge collapsed, a corner
        or an edge's ends rounded the other way, an edge up to ROUNDING_COLLAPSE_ULPS collapsed; wide
        (the pairs those left), for a pair crossing through (not only touching), a corner a few steps
        farther."""
        if wide:  # the other fixes were tried on these pairs already
            return self._reround(fa, fb, wide=True) if self._crossing_through(fa, fb) else None
        changed = self._collapse_short_edge(fa, fb, 2.0)
        if changed is None:
            changed = self._reround(fa, fb)
        if changed is None:
            changed = self._collapse_short_edge(fa, fb, ROUNDING_COLLAPSE_ULPS)
        return changed

    def _still_crossing(self, fa: int, fb: int) -> bool:
        pair = np.array([[fa, fb]])
        return bool(faces_cross(self.v, self.f, pair, touching=True)[0]
                    and not faces_cross(self.v64, self.f, pair, touching=False)[0])

    def _crossing_through(self, fa: int, fb: int) -> bool:
        """The pair crosses once rounded, not only touches (where the scorer's test sees a crossing)."""
        return bool(faces_cross(self.v, self.f, np.array([[fa, fb]]), touching=False)[0])

    def _clean_around(self, vertex: int) -> bool:
        self.checks += 1
        return len(self.new_crossings(np.fromiter(self.faces_of(vertex), np.int64))) == 0

    def _reround(self, fa: int, fb: int, *, wide: bool = False) -> np.ndarray | None:
        """Round one moved corner of the pair to another float32 point around it, if that clears its
        faces; else both moved ends of an edge of the pair, nearest first: an edge lying within a
        rounding of the other face's plane (touching solids pushed apart along their contact) crosses
        it unless both ends stay on its side. Every placement starts from the same mesh, so whether
        the pair still crosses there is found for all of them at once. wide: one corner at the
        float32 points up to ROUNDING_WIDE_STEPS beyond those around it instead, the
        ROUNDING_WIDE_TRIES nearest that clear the pair."""
        trials = self._corner_trials(fa, fb, wide) if wide else self._corner_trials(fa, fb) + self._edge_trials(fa, fb)
        stop_at = min(self.checks + ROUNDING_CHECKS_PER_PAIR, ROUNDING_CHECKS)  # this pair's checks end here
        for (moved, points), crossing in zip(trials, self._still_crossing_at(fa, fb, trials), strict=True):
            if wide:  # the nearest placements that clear the pair, a few: each costs a check around it
                clear = np.flatnonzero(~crossing)[:ROUNDING_WIDE_TRIES]
                points, crossing = points[clear], crossing[clear]
            start = self.v[moved].copy()
            for point, still in zip(points, crossing, strict=True):
                if self.checks >= stop_at:
                    break
                for x, p in zip(moved, point, strict=True):
                    (self._place if still else self._move)(x, p)
                if not still and all(self._clean_around(x) for x in moved):
                    self.rerounded += len(moved)
                    return np.fromiter(reduce(or_, (self.faces_of(x) for x in moved)), np.int64)
            for x, p in zip(moved, start, strict=True):
                self._move(x, p)
        return None

    def _corner_trials(self, fa: int, fb: int, wide: bool = False) -> list[tuple[list[int], np.ndarray]]:
        """Per moved corner of the pair ([w], points (k, 1, 3)): its other float32 points (wide: those
        of float32_grid not among them), nearest first."""
        trials = []
        for w in sorted({int(x) for x in np.r_[self.f[fa], self.f[fb]] if (self.v[x] != self.v64[x]).any()}):
            points = float32_brackets(self.v64[w])
            if wide:
                grid = float32_grid(self.v64[w], ROUNDING_WIDE_STEPS)
                points = grid[~(grid[:, None, :] == points[None, :, :]).all(axis=2).any(axis=1)]
            points = points[np.argsort(np.abs(points - self.v64[w]).sum(axis=1), kind="stable")]
            trials.append(([w], points[~(points == self.v[w]).all(axis=1), None]))
        return trials

    def _edge_trials(self, fa: int, fb: int) -> list[tuple[list[int], np.ndarray]]:
        """Per edge of the pair with both ends moved ([a, b], points (k, 2, 3)): both ends at other
        float32 points, nearest first (one end alone is a corner trial)."""
        trials = []
        for face in (fa, fb):
            for k in range(3):
                a, b = (int(x) for x in sorted((self.f[face][k], self.f[face][(k + 1) % 3])))
                if not ((self.v[a] != self.v64[a]).any() and (self.v[b] != self.v64[b]).any()):
                    continue
                pa, pb = float32_brackets(self.v64[a]), float32_brackets(self.v64[b])
                cost = np.abs(pa - self.v64[a]).sum(axis=1)[:, None] + np.abs(pb - self.v64[b]).sum(axis=1)[None, :]
                i, j = np.unravel_index(np.argsort(cost, axis=None, kind="stable"), cost.shape)
                both = ~(pa[i] == self.v[a]).all(axis=1) & ~(pb[j] == self.v[b]).all(axis=1)
                trials.append(([a, b], np.stack([pa[i[both]], pb[j[both]]], axis=1)))
        return trials

    def _still_crossing_at(self, fa: int, fb: int, trials: list[tuple[list[int], np.ndarray]]) -> list[np.ndarray]:
        """Per trial (vertices, points (k, j, 3)), (k,) bool: ``_still_crossing`` with its vertices at each row of points."""
        counts = [len(points) for _, points in trials]
        if sum(counts) == 0 or faces_cross(self.v64, self.f, np.array([[fa, fb]]), touching=False)[0]:
            return [np.zeros(n, bool) for n in counts]
        corners, local = np.unique(np.r_[self.f[fa], self.f[fb]], return_inverse=True)
        placed = np.repeat(self.v[corners][None], sum(counts), axis=0)
        row = 0
        for moved, points in trials:
            placed[row:row + len(points), np.searchsorted(corners, moved)] = points
            row += len(points)
        return np.split(pair_crosses_placed(local.reshape(2, 3), placed, touching=True), np.cumsum(counts)[:-1])

    def _place(self, vertex: int, point: np.ndarray) -> None:
        """Move a vertex without updating its faces' boxes: a placement tried and undone before any query."""
        self.margin = max(self.margin, float(np.abs(point - self.v[vertex]).max()))
        self.v[vertex] = point

    def _move(self, vertex: int, point: np.ndarray) -> None:
        self._place(vertex, point)
        self.boxes.update(self.v, self.f, np.fromiter(self.faces_of(vertex), np.int64))

    def _collapse_short_edge(self, fa: int, fb: int, ulps: float) -> np.ndarray | None:
        """Collapse the shortest edge of the pair's faces within ``ulps`` float32 steps that can go."""
        edges = {tuple(sorted((int(f[i]), int(f[(i + 1) % 3])))) for f in (self.f[fa], self.f[fb]) for i in range(3)}
        by_length = sorted(edges, key=lambda e: float(np.linalg.norm(self.v[e[0]] - self.v[e[1]])))
        for a, b in by_length:
            step = float(np.spacing(np.float32(np.abs(np.r_[self.v[a], self.v[b]]).max())))
            if float(np.linalg.norm(self.v[a] - self.v[b])) > ulps * step:
                break
            moved_a, moved_b = (self.v[a] != self.v64[a]).any(), (self.v[b] != self.v64[b]).any()
            for keep, gone in ((a, b), (b, a)) if moved_b or not moved_a else ((b, a), (a, b)):
                if self._try_collapse(keep, gone):
                    self.collapsed += 1
                    return np.fromiter(self.faces_of(keep), np.int64)
        return None

    def _try_collapse(self, keep: int, gone: int) -> bool:
        """Merge vertex gone into keep if the link condition holds, no face turns over, and no crossing follows."""
        both = self.faces_of(keep) & self.faces_of(gone)
        if len(both) != 2:
            return False
        ring_keep = {int(x) for x in self.f[list(self.faces_of(keep))].ravel()} - {keep}
        ring_gone = {int(x) for x in self.f[list(self.faces_of(gone))].ravel()} - {gone}
        apexes = {int(x) for x in self.f[list(both)].ravel()} - {keep, gone}
        if ring_keep & ring_gone != apexes or len(apexes) != 2:
            return False
        moving = sorted(self.faces_of(gone) - both)
        before = self.f[moving].copy()
        after = np.where(before == gone, keep, before)
        existing = {tuple(sorted(int(x) for x in row)) for row in self.f[list(self.faces_of(keep) - both)]}
        if any(tuple(sorted(int(x) for x in row)) in existing for row in after):
            return False
        n0 = np.cross(self.v[before[:, 1]] - self.v[before[:, 0]], self.v[before[:, 2]] - self.v[before[:, 0]])
        n1 = np.cross(self.v[after[:, 1]] - self.v[after[:, 0]], self.v[after[:, 2]] - self.v[after[:, 0]])
        if (np.einsum("ij,ij->i", n0, n1) <= 0).any():
            return False
        self.f[moving] = after
        self.alive[list(both)] = False
        saved = {x: set(self.faces_of(x)) for x in (keep, gone, *apexes)}
        self._changed[keep] = (saved[keep] | set(moving)) - both
        self._changed[gone] = set()
        for x in apexes:
            self._changed[x] = saved[x] - both
        self.margin = max(self.margin, float(np.abs(self.v[keep] - self.v[gone]).max()))
        self.boxes.update(self.v, self.f, np.asarray(moving, np.int64))
        if self._clean_around(keep):
            return True
        self.f[moving] = before
        self.boxes.update(self.v, self.f, np.asarray(moving, np.int64))
        self.alive[list(both)] = True
        self._changed.update(saved)
        return False

    def result(self) -> tuple[np.ndarray, np.ndarray]:
        """The mended mesh, unreferenced vertices dropped."""
        f = self.f[self.alive]
        used, inverse = np.unique(f, return_inverse=True)
        return self.v[used], inverse.reshape(-1, 3).astype(np.int64)
