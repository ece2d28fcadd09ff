"""Does a resolve's result agree with the nonzero rule (inside the result = |input winding| >= 1)?

The result of resolve keeps most input faces as they were, so the difference of the two winding
numbers, w_in - w_out, is the winding number of the faces that changed alone: the input faces cut
or dropped, and the result's pieces, reversed (every face both meshes share cancels). That makes
the check cheap enough to run at many points, spread over the box and just off the changed faces,
where a wrong keep-or-drop decision shows (a fold's pocket kept as a solid bridge across a crack).

With w_out in {0, 1} (the result is a closed outward solid) and d = w_in - w_out, d = 0 is
agreement, so only the points where d is not 0 are measured against all the result's faces.
"""

from __future__ import annotations

import numpy as np

from worker.repair.solidify.distance import points_within

from .geometry import F64, I64, winding_numbers
from .slivers import SLIVER_THICKNESS

# Points spread over the input's box, and points just off the changed faces (each side, two offsets
# of these fractions of the box diagonal), at most this many; and at most CHECK_WORK point x face
# pairs for each set (exact solid angles).
CHECK_POINTS = 256
NEAR_POINTS = 1024
NEAR_OFFSETS = (1e-4, 1e-5)
CHECK_WORK = 20_000_000
# A winding number this far from an integer is of a point within reach of a surface: left out.
NOT_INTEGER = 0.1


def _face_keys(vertices: F64, faces: I64) -> np.ndarray:
    """One key per face: its corners' coordinates, rotated so the smallest corner comes first (the
    cyclic order, i.e. the orientation, is kept)."""
    tri = vertices[faces]
    order = np.lexsort(tri.transpose(2, 0, 1)[::-1].reshape(3, -1)).reshape(-1)
    rank = np.empty(len(order), np.int64)
    rank[order] = np.arange(len(order))
    first = rank.reshape(-1, 3).argmin(axis=1)
    roll = (first[:, None] + np.arange(3)[None, :]) % 3
    rolled = np.ascontiguousarray(np.take_along_axis(tri, roll[:, :, None], axis=1).reshape(len(faces), 9))
    return rolled.view(np.dtype((np.void, rolled.dtype.itemsize * 9))).ravel()


def changed_faces(v_in: F64, f_in: I64, v_out: F64, f_out: I64) -> tuple[I64, I64]:
    """Input faces with no identical face in the result, and result faces with none in the input
    (as multisets: a face twice in the input and once in the result leaves one copy changed)."""
    keys = np.concatenate([_face_keys(v_in, f_in), _face_keys(v_out, f_out)])
    side = np.r_[np.zeros(len(f_in), np.int64), np.ones(len(f_out), np.int64)]
    _, group = np.unique(keys, return_inverse=True)
    group = group.ravel()
    surplus = np.bincount(group, weights=1 - 2 * side).astype(np.int64)  # input copies minus result copies
    # each face's rank among the copies of its key on its side: the first `surplus` copies are changed
    cell = 2 * group + side
    order = np.lexsort((np.arange(len(keys)), cell))
    first = np.searchsorted(cell[order], cell[order])
    rank = np.empty(len(keys), np.int64)
    rank[order] = np.arange(len(keys)) - first
    keep_in = (side == 0) & (rank < np.maximum(surplus[group], 0))
    keep_out = (side == 1) & (rank < np.maximum(-surplus[group], 0))
    return np.flatnonzero(keep_in[:len(f_in)]), np.flatnonzero(keep_out[len(f_in):])


def _near_points(tri: F64, diag: float) -> F64:
    """Points off the centroids of the triangles tri (t, 3, 3) (a fixed-seed sample), along their normals."""
    if len(tri) == 0:
        return np.zeros((0, 3))
    per_face = 2 * len(NEAR_OFFSETS)
    pick = np.random.default_rng(0).permutation(len(tri))[:max(1, NEAR_POINTS // per_face)]
    tri = tri[pick]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    length = np.linalg.norm(normal, axis=1)
    tri, normal = tri[length > 0], normal[length > 0] / length[length > 0, None]
    centre = tri.mean(axis=1)
    steps = np.array([s * o * diag for o in NEAR_OFFSETS for s in (1.0, -1.0)])
    return (centre[:, None, :] + steps[None, :, None] * normal[:, None, :]).reshape(-1, 3)


def disagreements(v_in: F64, f_in: I64, v_out: F64, f_out: I64, *, merge_span: float = 0.0,
                  dropped: F64 | None = None, cavities_filled: bool = True) -> F64:
    """(k,3) points where the result and {|input winding number| >= 1} disagree about inside: solid
    added where the input is empty, unless within merge_span of the input's surface (vertices merged
    within tolerance move the surface that far: the gap of faces coplanar within tolerance closes)
    or inside an empty pocket resolve dropped as a sliver (with ``cavities_filled``: a cavity of no
    volume between a fold's layers, its shell wound inward, filled on purpose); solid removed where
    the input's winding number is positive, unless within SLIVER_THICKNESS of the diagonal of the
    result or inside the solid pockets resolve dropped as slivers (``dropped`` (d, 3, 3), their
    triangles: each under SLIVER_VOLUME of a shell, removed on purpose). Removed inside-out solid
    (w < 0: a fold of a stitched crack, turned over) is not counted: the scorer excuses it as well
    (|w| >= 1)."""
    changed_in, changed_out = changed_faces(v_in, f_in, v_out, f_out)
    if len(changed_in) == 0 and len(changed_out) == 0:
        return np.zeros((0, 3))
    lo, hi = v_in.min(axis=0), v_in.max(axis=0)
    diag = float(np.linalg.norm(hi - lo))
    spread = np.random.default_rng(0).uniform(lo, hi, size=(CHECK_POINTS, 3))
    gone, made = v_in[f_in[changed_in]], v_out[f_out[changed_out]]
    near = _near_points(np.concatenate([gone, made]), diag)
    points = np.concatenate([spread, near])[:max(16, CHECK_WORK // (len(gone) + len(made)))]
    changed = np.concatenate([gone, made[:, ::-1]])
    d = winding_numbers(points, changed)
    integral = np.abs(d - np.round(d)) < NOT_INTEGER
    d = np.round(d)
    # d = 0 agrees; d = -1 disagrees either way (which way needs w_out); any other d disagrees
    # only where the result is empty. A sample of the rest is measured with all result faces.
    budget = max(16, CHECK_WORK // max(len(f_out), 1))
    ask = np.flatnonzero(integral & (d == -1))[:budget]
    rest = np.flatnonzero(integral & (d != 0) & (d != -1))
    ask = np.r_[ask, rest[:max(0, budget - len(ask))]]
    if len(ask) == 0:
        return np.zeros((0, 3))
    tri_out = v_out[f_out]
    w_out = winding_numbers(points[ask], tri_out)
    clear = np.abs(w_out - np.round(w_out)) < NOT_INTEGER
    solid_out = np.round(w_out) >= 1
    w_in = d[ask] + np.round(w_out)
    added = clear & solid_out & (w_in == 0)
    if merge_span > 0 and added.any():
        added[added] = ~points_within(points[ask][added], v_in[f_in], merge_span)
    removed = clear & (w_in >= 1) & ~solid_out
    removed[removed] = ~points_within(points[ask][removed], tri_out, SLIVER_THICKNESS * diag)
    wrong = (added if cavities_filled else np.zeros(len(ask), bool)) | removed
    if dropped is not None and len(dropped) and wrong.any():
        # inside a pocket dropped on purpose: a solid one (a fold's flap, wound +1) or an empty one
        # (a fold's cavity, wound -1), solid removed or added there by the drop
        wrong[wrong] = np.abs(winding_numbers(points[ask][wrong], dropped)) < 0.5
    if not cavities_filled:
        wrong |= added
    return points[ask][wrong]
