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

# Work at most to find the pieces to keep (finish/enclosure.py's estimate: distinct test points x
# (faces the repair made, summed exactly, + the fast winding number's cost of a point, at most the
# face count)): beyond it the largest pieces are tested and one lost refuses the union. Twice the
# 40M exact point x face pairs it was, so that every case tested whole before still is.
SHEET_WORK = 80_000_000
# Over this many point x face pairs (28 per piece, main's exact test), the largest pieces are tested
# first and, none of them lost, the union is used as main used it (sovol_sv06_bed's 3,712 pieces, a
# drum rim's corner reading 0.5 on a stitch where every piece is tested: bench/README.md, idler2);
# only where one of them is lost is every piece tested (the fast winding number, within SHEET_WORK).
EXACT_SHEET_WORK = 40_000_000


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
