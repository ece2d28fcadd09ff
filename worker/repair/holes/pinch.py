"""A loop that passes one position twice (``loops.pinched``), filled as the loops it is cut into there.

Such a loop is no disc's boundary in any one surface: the fits through the whole loop decline
it, and one faired patch across it lies far off the part. It arises where a hole touches
itself: the two dropped faces' common edge ended on the part's rim, or an unstitched crack's
sliver reaches the hole at its end (its two ends two vertices at one place). Cut at its
pinch points (``loops.pinch_loops``), each loop bounds a face of its own and gets the fill
of any loop: on its fitted surface, across the faces it spans, or faired.

The cut is kept only where it lets some loop be filled on a fitted surface, which the whole
loop could not be; otherwise (the chain of small lobes a zipped crack leaves, each only
triangulated) the whole loop keeps the fill it had. The cut is wrong where one loop lies
inside the other (an annular face whose two rims touch: the region between them is the
hole, and a disc for each rim would cover the inner one twice); then a loop's vertices lie
on the other's patch, and the loop is left whole.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from worker.repair.holes.context import SURFACE_METHODS, Fill, FillContext
from worker.repair.holes.loops import fit_tolerance, pinch_loops

FillOne = Callable[[FillContext, np.ndarray, int], Fill]

# Points tested against all of a patch's triangles at once.
_BLOCK = 64


def fill_pinched(ctx: FillContext, loop: np.ndarray, first_new: int, fill_one: FillOne) -> Fill | None:
    """The fills of the loops ``loop`` is cut into at its pinch points (``fill_one`` each, new
    points numbered on from ``first_new``) as one fill; None when it has no pinch, no loop's
    fill lies on a fitted surface, or one loop lies inside another's patch (module doc)."""
    pieces = pinch_loops(ctx.vertices, loop)
    if len(pieces) < 2:
        return None
    fills, start = [], first_new
    for piece in pieces:
        fill = fill_one(ctx, piece, start)
        fills.append(fill)
        start += len(fill.points)
    if not any(f.method in SURFACE_METHODS for f in fills):
        return None
    points = np.concatenate([f.points for f in fills])
    earlier = np.zeros((first_new - len(ctx.vertices), 3))  # other fills' points: no face here uses them
    every = np.concatenate([ctx.vertices, earlier, points])
    tol = fit_tolerance(ctx.vertices[loop])
    for i, fill in enumerate(fills):
        others = np.setdiff1d(np.concatenate([p for j, p in enumerate(pieces) if j != i]), pieces[i])
        if len(fill.faces) and on_patch(every[others], every[fill.faces], tol).any():
            return None
    faces = np.concatenate([f.faces for f in fills])
    about = ", ".join(f"{len(p)} vertices: {f.method}" + (f" ({f.note})" if f.note else "")
                      for p, f in zip(pieces, fills, strict=True))
    note = f"loop passes one position twice: cut there into {len(pieces)} loops, filled each on its own ({about})"
    return Fill(loop, faces, points, combined_method(fills, pieces), note)


def combined_method(fills: list[Fill], pieces: list[np.ndarray]) -> str:
    """The method of the largest loop's fill; a surface method only if every fill that added
    points lies on a fitted surface (the faces of a faired one are made up, not given)."""
    largest = fills[int(np.argmax([len(p) for p in pieces]))].method
    if largest in SURFACE_METHODS and any(len(f.points) and f.method not in SURFACE_METHODS for f in fills):
        return "dp_refined_faired"
    return largest


def on_patch(points: np.ndarray, tri: np.ndarray, tol: float) -> np.ndarray:
    """(k,) bool: whether each point (k, 3) lies on one of the triangles tri (t, 3, 3): within
    ``tol`` of its plane and inside it (barycentric coordinates, with ``tol`` of slack along
    its edges). Degenerate triangles hold no point."""
    found = np.zeros(len(points), dtype=bool)
    a, ab, ac = tri[:, 0], tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    normal = np.cross(ab, ac)
    twice_area = np.linalg.norm(normal, axis=1)
    keep = twice_area > 0
    if len(points) == 0 or not keep.any():
        return found
    a, ab, ac, normal, twice_area = a[keep], ab[keep], ac[keep], normal[keep] / twice_area[keep, None], twice_area[keep]
    slack = tol / np.linalg.norm(np.stack([ab, ac], axis=1), axis=2).max(axis=1)
    lo, hi = tri.min(axis=(0, 1)) - 3 * tol, tri.max(axis=(0, 1)) + 3 * tol  # the slack and the height reach no farther
    near = np.flatnonzero(((points >= lo) & (points <= hi)).all(axis=1))
    for block in range(0, len(near), _BLOCK):  # (block, t) arrays: a large patch stays small in memory
        at = near[block : block + _BLOCK]
        rel = points[at, None, :] - a[None]  # (b, t, 3)
        height = np.abs(np.einsum("btj,tj->bt", rel, normal))
        # barycentric (u, w) of the point's projection: u along ab, w along ac
        u = np.einsum("btj,tj->bt", np.cross(rel, ac[None]), normal) / twice_area
        w = np.einsum("btj,tj->bt", np.cross(ab[None], rel), normal) / twice_area
        inside = (u >= -slack) & (w >= -slack) & (u + w <= 1 + slack)
        found[at] = (inside & (height <= tol)).any(axis=1)
    return found
