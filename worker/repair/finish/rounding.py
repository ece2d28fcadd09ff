"""Round the mesh to float32, as STL stores it, and undo the crossings the rounding made.

The intersection stage cuts in float64; its thin cut pieces can fold over their neighbours when
each corner moves by up to half a float32 step. Only faces with a corner that rounding moved can
change, so only they are checked, against the faces whose boxes they reach (``FaceBoxes``). A
pair that crosses once rounded but did not before is undone locally: by collapsing an edge of
one of its faces shorter than a few float32 steps (link condition: the mesh stays closed and
manifold, no face turns over), or by rounding a moved corner the other way on some axis (one corner,
else both ends of an edge), or at last, for a pair that crosses through (not only touches), by
moving one corner to a float32 point a few steps farther (rounding_fixes.RoundingFixer).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from worker.repair.finish.rounding_fixes import RoundingFixer
from worker.repair.finish.verify import to_float32
from worker.repair.tolerances import ROUNDING_MAX_PAIRS
from worker.repair.topology.weld import weld_vertices

# Suspect faces checked at a time for crossings once rounded (the search stops past the fix budget).
CHECK_BLOCK = 512


@dataclass(frozen=True)
class RoundingResult:
    """vertices (k, 3) float64 holding float32 values and faces (m', 3) int64, as an STL file holds them.

    crossings : face pairs that crossed once rounded and not before; rerounded, collapsed: the
    fixes (corners rounded the other way, edges collapsed); left : pairs still crossing.
    """

    vertices: np.ndarray
    faces: np.ndarray
    kept: np.ndarray  # (m',) int64 input face of each output face (in order)
    checked_faces: int = 0
    crossings: int = 0
    rerounded: int = 0
    collapsed: int = 0
    left: int = 0
    over_budget: bool = False  # more than ROUNDING_MAX_PAIRS found: none mended, the rest not looked for


def _first_crossings(fixer: RoundingFixer, suspects: np.ndarray) -> tuple[np.ndarray, int]:
    """The pairs that cross once rounded, one of them in suspects, found a block of suspects at a
    time until more than ROUNDING_MAX_PAIRS (then none is mended: no need to find them all), and
    how many suspects were checked."""
    pairs = np.zeros((0, 2), np.int64)
    m = len(fixer.f)
    for start in range(0, len(suspects), CHECK_BLOCK):
        pairs = np.concatenate([pairs, fixer.new_crossings(suspects[start:start + CHECK_BLOCK])])
        _, first = np.unique(pairs[:, 0] * m + pairs[:, 1], return_index=True)  # a pair found from both faces
        pairs = pairs[np.sort(first)]
        if len(pairs) > ROUNDING_MAX_PAIRS:
            return pairs, min(start + CHECK_BLOCK, len(suspects))
    return pairs, len(suspects)


def round_to_float32(vertices: np.ndarray, faces: np.ndarray, *, distinct: bool = False,
                     only: np.ndarray | None = None) -> RoundingResult:
    """vertices (n, 3) float64, faces (m, 3) int64 closed shells -> the float32 mesh, welded bit-identical
    unless ``distinct`` (every vertex known to keep a float32 point of its own), without new crossings.

    only : (m,) bool, the faces to check when a corner of theirs moves (default all): a float64 input
    moves every corner, and its own faces are the input's business, not the repair's.
    """
    v32 = to_float32(vertices)
    if distinct:
        v64, f = np.asarray(vertices, np.float64), np.asarray(faces, np.int64)
    else:
        weld = weld_vertices(v32, faces)
        v32, f = weld.vertices, weld.faces
        v64 = np.empty_like(v32)
        used = weld.inverse >= 0
        v64[weld.inverse[used]] = np.asarray(vertices, np.float64)[used]
    # column by column: numpy's any(axis=1) over (n, 3) rows is several times slower
    moved = (v32[:, 0] != v64[:, 0]) | (v32[:, 1] != v64[:, 1]) | (v32[:, 2] != v64[:, 2])
    at_risk = np.zeros(len(f), bool)
    if moved.any():
        at_risk = moved[f[:, 0]] | moved[f[:, 1]] | moved[f[:, 2]]
    suspects = np.flatnonzero(at_risk if only is None else at_risk & only)
    every = np.arange(len(f), dtype=np.int64)
    if len(suspects) == 0:
        return RoundingResult(v32, f, every)
    fixer = RoundingFixer(v32, v64, f)
    pairs, checked = _first_crossings(fixer, suspects)
    if len(pairs) == 0:
        return RoundingResult(v32, f, every, checked_faces=checked)
    if len(pairs) > ROUNDING_MAX_PAIRS:  # none mended; the count is of the faces checked until then
        return RoundingResult(v32, f, every, checked_faces=checked, crossings=len(pairs), left=len(pairs),
                              over_budget=True)
    left = fixer.fix(pairs)
    v_out, f_out = fixer.result()
    return RoundingResult(v_out, f_out, every[fixer.alive], checked_faces=len(suspects), crossings=len(pairs),
                          rerounded=fixer.rerounded, collapsed=fixer.collapsed, left=left)
