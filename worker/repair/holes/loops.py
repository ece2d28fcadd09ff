"""Loop shapes: repeated and pinched vertices, spikes, simple cycles, the fit tolerance of a loop;
``LoopPoints``: the facts of many loops at once (a part with hundreds of holes asks them of each).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from worker.repair.tolerances import (
    COORDINATE_PRECISION,
    FIT_TOLERANCE,
)


def drop_repeats(loop: np.ndarray) -> np.ndarray:
    if len(loop) < 2:
        return loop
    keep = loop != np.roll(loop, 1)
    if not keep.any():
        return loop[:1]
    return loop[keep]


def simple_cycles(loop: np.ndarray) -> list[np.ndarray]:
    """Cut a closed walk that repeats vertices into simple cycles (each keeps the walk's direction)."""
    stack: list[int] = []
    where: dict[int, int] = {}
    cycles = []
    for v in loop.tolist():
        if v in where:
            p = where[v]
            cycles.append(np.array(stack[p:], dtype=np.int64))
            for u in stack[p + 1 :]:
                del where[u]
            del stack[p + 1 :]
        else:
            where[v] = len(stack)
            stack.append(v)
    if stack:
        cycles.append(np.array(stack, dtype=np.int64))
    return cycles


def pinch_loops(verts: np.ndarray, loop: np.ndarray) -> list[np.ndarray]:
    """Cut a loop that passes one position twice (``pinched``) at its pinch points into loops
    that pass each position once, each keeping the walk's direction, as ``simple_cycles`` does
    with a repeated vertex. Where the two passes are two vertices at one place (a crack's ends
    left unstitched), each loop keeps its own copy and closes through the zero-length edge
    between them, so the two loops' fills share that edge; consecutive vertices at one place
    are no pinch. A loop of no pinch comes back whole."""
    _, place = np.unique(verts[loop], axis=0, return_inverse=True)
    place = place.ravel()
    starts = np.flatnonzero(place != np.roll(place, 1))
    if len(starts) == 0:
        return [loop]
    shift = int(starts[0])  # start at the first vertex of a run of one place
    ids, where_ = np.roll(loop, -shift).tolist(), np.roll(place, -shift).tolist()
    stack: list[int] = []  # positions in ids
    first_at: dict[int, int] = {}  # place -> index in stack of its first vertex there
    cycles = []
    for k, (v, p) in enumerate(zip(ids, where_, strict=True)):
        if p in first_at and where_[stack[-1]] != p:
            at = first_at[p]
            cycle = stack[at:] + ([k] if ids[stack[at]] != v else [])
            cycles.append(cycle)
            for gone in {where_[q] for q in stack[at + 1 :]} - {p}:  # each first came after at
                del first_at[gone]
            del stack[at + 1 :]
            if ids[stack[at]] != v:
                stack.append(k)
        else:
            first_at.setdefault(p, len(stack))
            stack.append(k)
    cycles.append(stack)
    return [np.array([ids[q] for q in c], dtype=np.int64) for c in cycles]


def cut_spikes(verts: np.ndarray, loop: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The loop without its spikes, and the fill faces (s, 3) that close them.

    A spike runs from a place out and back to the same place (a → b… → c with a, c at one
    position: an unstitched crack ending in the hole); it is closed by the fan from c over
    a, b…, of zero area, and a, c become neighbours (a zero-length edge)."""
    _, place = np.unique(verts[loop], axis=0, return_inverse=True)
    seq, where = loop.tolist(), place.ravel().tolist()
    faces: list[list[int]] = []
    changed = True
    while changed and len(seq) > 3:
        changed = False
        runs = [0] + [k for k in range(1, len(seq)) if where[k] != where[k - 1]]  # starts of equal-place runs
        if len(runs) > 1 and where[0] == where[-1]:
            runs = runs[1:]  # the run wrapping around the end starts later
        for r in range(len(runs)):
            start, stop = runs[r], runs[(r + 1) % len(runs)]
            before, after = (start - 1) % len(seq), stop % len(seq)
            if len(runs) > 2 and where[before] == where[after]:
                tip = [(start + t) % len(seq) for t in range((stop - start) % len(seq))]
                chain = [before, *tip]
                faces += [[seq[after], seq[chain[t + 1]], seq[chain[t]]] for t in range(len(tip))]
                keep = [k for k in range(len(seq)) if k not in set(tip)]
                seq, where = [seq[k] for k in keep], [where[k] for k in keep]
                changed = True
                break
    return np.array(seq, dtype=np.int64), np.array(faces, dtype=np.int64).reshape(-1, 3)


def fit_tolerance(pts: np.ndarray) -> float:
    """Largest distance of a loop's vertices (k, 3) to a surface that fits them; 0 for a point."""
    size = float(np.linalg.norm(np.ptp(pts, axis=0)))
    if size == 0:
        return 0.0
    return max(FIT_TOLERANCE * size, COORDINATE_PRECISION * float(np.abs(pts).max()))


def fit_tolerances(pts: np.ndarray) -> np.ndarray:
    """``fit_tolerance`` of each loop of points (h, n, 3) → (h,)."""
    size = np.linalg.norm(np.ptp(pts, axis=1), axis=1)
    tol = np.maximum(FIT_TOLERANCE * size, COORDINATE_PRECISION * np.abs(pts).max(axis=(1, 2)))
    return np.where(size == 0, 0.0, tol)


def pinched(pts: np.ndarray) -> bool:
    """Whether the loop passes one position twice, other than at consecutive vertices (it is
    no disc's boundary then: no development of it is a simple polygon)."""
    _, first, inverse = np.unique(pts, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.ravel()
    step = np.diff(np.concatenate([inverse, inverse[:1]]))
    return int((step != 0).sum()) > len(first)


def positions(loop: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Position in ``loop`` of each entry of ``values`` (same shape), -1 where absent."""
    order = np.argsort(loop)
    sorted_loop = loop[order]
    j = np.minimum(np.searchsorted(sorted_loop, values), len(loop) - 1)
    return np.where(sorted_loop[j] == values, order[j], -1)


def cyclic_successors(lengths: np.ndarray) -> np.ndarray:
    """(Σ lengths,) int64: for runs of ``lengths`` (r,) laid end to end, the position of each
    entry's successor within its run, the last entry's being the run's first."""
    nxt = np.arange(1, int(lengths.sum()) + 1)
    filled = lengths > 0
    start = np.cumsum(lengths) - lengths
    nxt[(start + lengths - 1)[filled]] = start[filled]
    return nxt


@dataclass(frozen=True)
class LoopPoints:
    """Many loops as one ragged array: loop k is ``flat[start[k] : start[k] + length[k]]``.

    flat : (L,) int64 vertex ids; label : (L,) int64 loop of each entry; start, length : (h,) int64
    """

    flat: np.ndarray
    label: np.ndarray
    start: np.ndarray
    length: np.ndarray

    @classmethod
    def of(cls, loops: Sequence[np.ndarray]) -> LoopPoints:
        length = np.array([len(lp) for lp in loops], dtype=np.int64)
        flat = np.concatenate(loops).astype(np.int64) if len(loops) else np.empty(0, np.int64)
        start = np.cumsum(length) - length
        return cls(flat, np.repeat(np.arange(len(loops)), length), start, length)

    def following(self) -> np.ndarray:
        """(L,) position in ``flat`` of each entry's successor along its loop (the last's is the first)."""
        return cyclic_successors(self.length)

    def distinct(self, values: np.ndarray) -> np.ndarray:
        """(h,) int64 number of distinct ``values`` (L,) int64 in each loop."""
        pairs = np.unique(np.stack([self.label, values], axis=1), axis=0)
        return np.bincount(pairs[:, 0], minlength=len(self.length))

    def repeated(self) -> np.ndarray:
        """(h,) bool: the loop passes some vertex id twice."""
        return self.distinct(self.flat) < self.length

    def pinched(self, verts: np.ndarray) -> np.ndarray:
        """(h,) bool: ``pinched(verts[loop])`` of each loop."""
        if len(self.flat) == 0:
            return np.zeros(len(self.length), dtype=bool)
        _, place = np.unique(verts[self.flat], axis=0, return_inverse=True)
        place = place.ravel()
        moves = np.bincount(self.label, weights=place[self.following()] != place, minlength=len(self.length))
        return moves > self.distinct(place)
