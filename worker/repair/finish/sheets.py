"""Zero-thickness walls in empty space, kept through the union as flat shells.

A shell folded onto itself outside any body (a wall of no thickness across an opening: two input
faces back to back) bounds nothing, so the union drops its layers together (Table 1: coincident
faces of opposite orientation). The input's surface is still there, though, and the union may
remove only what the input encloses; such pieces come back as flat shells, each piece once with
its back face, as the repair keeps stray flat pieces beside a solid.
"""

from __future__ import annotations

import numpy as np

from worker.repair.intersections.geometry import winding_numbers
from worker.repair.topology.weld import group_identical_rows

# |winding number| below this on both sides, of the input and of the result: empty space there
# (0 away from every body; 1/2 and more beside a surface or inside a body).
EMPTY = 0.25
# Piece-side points x triangles evaluated at most (exact solid angles): beyond it no piece is
# taken for a sheet (the union check then counts them as it would).
SHEET_WORK = 16_000_000


def sheets_in_empty_space(removed: np.ndarray, input_tri: np.ndarray, result_tri: np.ndarray,
                          offset: float) -> np.ndarray:
    """(k,) bool: removed pieces (k, 3, 3) with empty space on both sides (their centroid moved
    ``offset`` along the normal either way), by the input's own triangles (t, 3, 3) and by the
    result's (r, 3, 3)."""
    empty = np.zeros(len(removed), bool)
    if len(removed) == 0 or 2 * len(removed) * (len(input_tri) + len(result_tri)) > SHEET_WORK:
        return empty
    normal = np.cross(removed[:, 1] - removed[:, 0], removed[:, 2] - removed[:, 0])
    length = np.linalg.norm(normal, axis=1)
    flat = length > 0
    unit = normal[flat] / length[flat, None]
    centre = removed[flat].mean(axis=1)
    sides = np.concatenate([centre + offset * unit, centre - offset * unit])
    ok = np.ones(len(sides), bool)
    for tri in (input_tri, result_tri):
        ok &= np.abs(winding_numbers(sides, tri)) < EMPTY
    empty[flat] = ok.reshape(2, -1).all(axis=0)
    return empty


def flat_shells_of(pieces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Flat shells over the pieces (k, 3, 3), coincident layers once: each piece a triangle and its
    back face on three vertices of its own (a sheet of several triangles sharing vertices would
    have four faces at each inner edge). Returns vertices (3j, 3), faces (2j, 3)."""
    corners, first = group_identical_rows(pieces.reshape(-1, 3))
    ids = corners.reshape(-1, 3)
    proper = (ids[:, 0] != ids[:, 1]) & (ids[:, 1] != ids[:, 2]) & (ids[:, 2] != ids[:, 0])
    _, once = np.unique(np.sort(ids[proper], axis=1), axis=0, return_index=True)
    keep = pieces[np.flatnonzero(proper)[np.sort(once)]]
    front = np.arange(3 * len(keep), dtype=np.int64).reshape(-1, 3)
    return keep.reshape(-1, 3), np.concatenate([front, front[:, ::-1]])
