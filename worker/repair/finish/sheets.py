"""Input surface the union drops though the input does not enclose it, kept as flat shells.

A shell folded onto itself outside any body (a wall of no thickness across an opening: two input
faces back to back) bounds nothing, so the union drops its layers together (Table 1: coincident
faces of opposite orientation); the end of an open sheet inside a body is inside the union. The
union may remove only what the input encloses, though: such pieces come back in place as flat
shells, each piece once with its back face, as the repair keeps stray flat pieces beside a solid.
"""

from __future__ import annotations

import numpy as np

from worker.repair.topology.weld import group_identical_rows

# Work at most to find the pieces to keep: distinct test points x (faces the repair made, summed
# exactly, + what the fast winding number of the whole mesh costs a point, at most its face count).
# Twice the 40M exact point x face pairs it was, so that nothing tested whole before is not now;
# beyond it the union is refused as before. Measured: bench/README.md, branch lnl2.
SHEET_WORK = 80_000_000


def one_layer(pieces: np.ndarray, source: np.ndarray, reach: float) -> np.ndarray:
    """(k,) bool: the pieces (k, 3, 3) to keep of a double layer: a piece whose corners and centroid
    all lie within reach of pieces of lower source faces (source (k,)) is the other sheet of a wall
    of no thickness, which they keep in place (Table 1's "keep one" for coincident faces, to reach)."""
    from worker.repair.finish.face_boxes import FaceBoxes
    from worker.repair.solidify.distance import point_triangle_distance

    keep = np.ones(len(pieces), bool)
    if len(pieces) < 2:
        return keep
    points = np.concatenate([pieces, pieces.mean(axis=1, keepdims=True)], axis=1).reshape(-1, 3)
    owner = np.repeat(np.arange(len(pieces)), 4)
    point, piece = FaceBoxes(pieces.reshape(-1, 3), np.arange(3 * len(pieces)).reshape(-1, 3)).near(
        points - reach, points + reach, 0.0)
    lower = source[piece] < source[owner[point]]
    point, piece = point[lower], piece[lower]
    near = point_triangle_distance(points[point], pieces[piece, 0], pieces[piece, 1], pieces[piece, 2]) <= reach
    covered = np.zeros(len(points), bool)
    covered[point[near]] = True
    return np.asarray(~covered.reshape(-1, 4).all(axis=1))


def flat_shells_of(pieces: np.ndarray, inset: float) -> tuple[np.ndarray, np.ndarray]:
    """Flat shells over the pieces (k, 3, 3), coincident layers once: each piece a triangle and its
    back face on three vertices of its own (a sheet of several triangles sharing vertices would
    have four faces at each inner edge), its corners moved ``inset`` towards its centroid (at most a
    quarter of the way) so that no corner lands on another shell's vertex and the result's own
    vertices are never pushed. Returns vertices (3j, 3), faces (2j, 3)."""
    corners, _ = group_identical_rows(pieces.reshape(-1, 3))
    ids = corners.reshape(-1, 3)
    proper = (ids[:, 0] != ids[:, 1]) & (ids[:, 1] != ids[:, 2]) & (ids[:, 2] != ids[:, 0])
    _, once = np.unique(np.sort(ids[proper], axis=1), axis=0, return_index=True)
    keep = pieces[np.flatnonzero(proper)[np.sort(once)]]
    toward = keep.mean(axis=1, keepdims=True) - keep
    length = np.linalg.norm(toward, axis=2, keepdims=True)
    keep = keep + toward * np.minimum(inset / np.maximum(length, 1e-300), 0.25)
    front = np.arange(3 * len(keep), dtype=np.int64).reshape(-1, 3)
    return keep.reshape(-1, 3), np.concatenate([front, front[:, ::-1]])
