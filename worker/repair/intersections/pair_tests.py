"""The tests a candidate pair of faces passes before the narrow phase: boxes overlapping axis by axis,
of two groups where asked, each face's box reaching the other's plane, and (with the faces' shapes)
each face's corners reaching the other's plane and the two not apart in a projection.

Paper, "Numerical accuracy", Fig. 18: a corner beyond the face slab on one side is not in the plane;
Fig. 19: no point computed from a pair lies farther off than the maximum vertex tolerance.
"""

from __future__ import annotations

import numpy as np

from .geometry import F64, I64
from .tolerances import FACE_FACTOR, MAX_VERTEX_FACTOR

# Candidate pairs of grid cells expanded and filtered this many at a time (bounds memory).
CANDIDATE_BLOCK = 1 << 21
# Candidates (boxes sharing a cell) examined per pair the caller allows, beyond which it gives up
# before expanding them (a 58k-face gantry of long needles: 39M for 1.33M pairs; bench/README.md).
CANDIDATES_PER_PAIR = 32
# Faces farther apart than the maximum vertex tolerance in a projection cannot meet (paper, Fig. 19:
# no point computed from a pair lies farther off): slack is the face slab's half-width.
APART_FACTOR = MAX_VERTEX_FACTOR / FACE_FACTOR


class TooManyPairs(RuntimeError):
    """The candidate pairs exceed the caller's limit (huge overlapping slender faces): give up early."""


def plane_straddles(lo: F64, hi: F64, normal: F64, offset: F64, slack: float) -> np.ndarray:
    """Does the box [lo, hi] (k,3) reach the plane normal·x = offset (k,) within slack? (separating axis)"""
    centre = 0.5 * (lo + hi)
    half = 0.5 * (hi - lo)
    d = np.einsum("ij,ij->i", centre, normal) - offset
    r = np.einsum("ij,ij->i", half, np.abs(normal))
    return np.abs(d) <= r + slack


def corners_reach_plane(triangles: F64, normal: F64, offset: F64, slack: float, either: np.ndarray) -> np.ndarray:
    """Do the corners of each triangle (k,3,3) not all lie beyond slack on one side of the plane
    normal·x = offset (k,)? Corners marked either (k,3) count on both sides (shared with the
    plane's face: two faces meeting only at a shared vertex touch there)."""
    d = np.einsum("kjc,kc->kj", triangles, normal) - offset[:, None]
    return ~(np.all((d > slack) | either, axis=1) | np.all((d < -slack) | either, axis=1))


def apart_in_projection(tri_a: F64, tri_b: F64, normal_a: F64, margin: float) -> np.ndarray:
    """(k,) Are the triangles (k,3,3) farther apart than margin in the plane dropping normal_a's dominant
    axis: a line there with one triangle's corners on one side and the other's beyond margin on the
    other? Dropping an axis shortens no distance, so they are then that far apart in space too: no
    segment, no touch, coplanar or not."""
    dom = np.argmax(np.abs(normal_a), axis=1)
    rows = np.arange(len(dom))[:, None, None]
    axes = np.column_stack([(dom + 1) % 3, (dom + 2) % 3])[:, None, :]  # (k,1,2)
    flat_a = tri_a[rows, np.arange(3)[None, :, None], axes]  # (k,3,2)
    flat_b = tri_b[rows, np.arange(3)[None, :, None], axes]
    return _edge_separates(flat_a, flat_b, margin) | _edge_separates(flat_b, flat_a, margin)


def _edge_separates(host: F64, guest: F64, margin: float) -> np.ndarray:
    """(k,) Does the line of some edge of the 2-D triangle host (k,3,2) have every corner of guest
    beyond margin outside it? (The separating axis test on host's edges.)"""
    edge = host[:, [1, 2, 0]] - host
    turn = np.sign(edge[:, 0, 0] * edge[:, 1, 1] - edge[:, 0, 1] * edge[:, 1, 0])  # 0: degenerate, no axis
    found = np.zeros(len(host), bool)
    for j in range(3):
        length = np.hypot(edge[:, j, 0], edge[:, j, 1])
        rel = guest - host[:, j:j + 1]
        inside = turn[:, None] * (edge[:, j:j + 1, 0] * rel[..., 1] - edge[:, j:j + 1, 1] * rel[..., 0])
        beyond = inside < -margin * length[:, None]
        found |= beyond.all(axis=1) & (turn != 0) & (length > 0)
    return found


class PairFilter:
    """Filters candidate pairs (box overlap, groups, planes) and keeps them under the limit."""

    def __init__(self, lo: F64, hi: F64, group: I64 | None, planes: tuple[F64, F64, float] | None,
                 limit: int | None, shapes: tuple[F64, I64] | None,
                 axes: tuple[list[F64], list[F64]] | None = None) -> None:
        self.lo, self.hi, self.group, self.planes, self.limit, self.shapes = lo, hi, group, planes, limit, shapes
        # the boxes' columns (axes: already made by the caller)
        self.lo_axes, self.hi_axes = axes if axes is not None else (
            [np.ascontiguousarray(lo[:, k]) for k in range(3)], [np.ascontiguousarray(hi[:, k]) for k in range(3)])
        self.out: list[I64] = []
        self.total = 0
        self.examined = 0

    def reserve(self, n: int) -> None:
        """n more candidates (boxes sharing a cell) to examine: beyond CANDIDATES_PER_PAIR per pair allowed, give up."""
        self.examined += n
        if self.limit is not None and self.examined > CANDIDATES_PER_PAIR * self.limit:
            raise TooManyPairs(f"more than {self.limit} candidate face pairs ({self.examined} boxes sharing a grid "
                               "cell)")

    def add(self, fa: I64, fb: I64) -> None:
        if self.group is not None:  # first: most candidates of a bipartite search are faces of one solid
            ok = self.group[fa] != self.group[fb]
            fa, fb = fa[ok], fb[ok]
        for k in range(3):  # axis by axis, keeping the survivors (most candidates fail the first axis)
            lo, hi = self.lo_axes[k], self.hi_axes[k]
            ok = (lo[fa] <= hi[fb]) & (lo[fb] <= hi[fa])
            fa, fb = fa[ok], fb[ok]
        if self.planes is not None:
            nrm, off, slack = self.planes
            ok = plane_straddles(self.lo[fb], self.hi[fb], nrm[fa], off[fa], slack)
            ok &= plane_straddles(self.lo[fa], self.hi[fa], nrm[fb], off[fb], slack)
            fa, fb = fa[ok], fb[ok]
        if self.planes is not None and self.shapes is not None:
            tri, corner = self.shapes
            shared = corner[fa][:, :, None] == corner[fb][:, None, :]  # (k,3,3)
            shared_a, shared_b = shared.any(axis=2), shared.any(axis=1)
            ok = corners_reach_plane(tri[fb], nrm[fa], off[fa], slack, shared_b)
            ok &= corners_reach_plane(tri[fa], nrm[fb], off[fb], slack, shared_a)
            # slender faces beside each other in one plane reach each other's plane; faces sharing a
            # corner approach each other there, however far their other corners
            near = np.flatnonzero(ok & ~shared_a.any(axis=1))
            ok[near] = ~apart_in_projection(tri[fa[near]], tri[fb[near]], nrm[fa[near]], APART_FACTOR * slack)
            ok |= shared_a.sum(axis=1) >= 2  # neighbours across an edge, duplicates: the narrow phase's
            fa, fb = fa[ok], fb[ok]
        self.out.append(np.column_stack([np.minimum(fa, fb), np.maximum(fa, fb)]))
        self.total += len(fa)
        if self.limit is not None and self.total > self.limit:
            raise TooManyPairs(f"more than {self.limit} candidate face pairs")

    def result(self) -> I64:
        if not self.out:
            return np.zeros((0, 2), np.int64)
        return np.concatenate(self.out).astype(np.int64)
