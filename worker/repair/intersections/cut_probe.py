"""Give up on the cut before the broad phase when a few faces already prove its work too large.

The cut's budget (``WorkBudget.cut``) sums, over the faces, the square of the segments inside each.
When many small faces cross a few large ones (a part's support pieces standing on its big faces),
those few faces alone exceed it, and finding every pair of the mesh (the broad phase) and every
pair's segment (the narrow phase) only to give up afterwards is the whole cost of the stage. So
the faces likely to hold the most segments are taken first, with all their pairs (the broad
phase's own tests, ``pairs_of_faces``) and the narrow phase on those pairs only. Their segment
counts are lower bounds of the cut's: only segments inside a face count (not along its edges, as
``constraints_by_face``), longer than the maximum vertex tolerance (two ends that far apart stay
two points: ``build_points`` merges within the vertex tolerance, and a chain of merges that long
is a tolerance error it flags, ``merge_chain``), and coplanar pairs' segments are left out. The
budget gives up on the lower bound only, so on meshes it would give up on anyway, at the cut or
before it (the pair, coplanar and segment limits), never on another.

Which faces: ranked by how many face centroids lie in their box (counted on a coarse grid of
prefix sums, rounded out to its cells: O(m)), taken in doubling blocks up to PROBE_FACES. A
mesh whose ranked counts, squared, stay under the limit is not probed (a face's pairs are about
its count, its segments fewer), and the probe stops once the faces left could not reach the limit
at twice the segments per count seen so far. The ranking and those stops decide only how soon a
mesh over the limit is given up on, never whether.
"""

from __future__ import annotations

import numpy as np

from .box_sweep import BoxSweep, pairs_of_faces
from .budget import WorkBudget
from .geometry import F64, I64
from .narrow import intersect_pairs
from .tolerances import Tolerances

PROBE_FACES = 256
# Faces probed in blocks of 2, 4, 8, ...: a single face can be over a limit (a needle crossed by
# thousands), and a block's narrow phase costs its faces' pairs.
FIRST_BLOCK = 2
# Cells of the centroid count along the longest side of the bounding box.
GRID_CELLS = 64


def probe_cut_work(vertices: F64, faces: I64, face_edges: I64, normals: F64, offsets: F64, face_shell: I64,
                   tol: Tolerances, boxes: tuple[F64, F64], ids: I64, budget: WorkBudget) -> None:
    """Raise WorkBudgetExceeded when the most crowded of the faces ids (k,) (boxes: their (k,3) lo, hi,
    as the broad phase gets them) already hold more cut work than the budget allows."""
    lo, hi = boxes
    if len(ids) < 2:
        return
    count = centroids_in_boxes(lo, hi)
    ranked = np.argsort(-count, kind="stable")[:PROBE_FACES]
    if float(np.square(count[ranked]).sum()) <= budget.cut_limit():
        return
    floor: list[I64] = []
    start, block = 0, FIRST_BLOCK
    sweep = BoxSweep(lo, hi)
    tests = _box_tests(vertices, faces, normals, offsets, tol, ids)
    while start < len(ranked):
        chosen = ranked[start:start + block]
        start, block = start + block, 2 * block
        block_floor = segments_floor(vertices, faces, face_edges, normals, offsets, face_shell, tol, boxes, ids,
                                     chosen, sweep, tests)
        if block_floor is None:
            return
        floor.append(block_floor)
        found = np.concatenate(floor)
        budget.cut_floor(found)
        # the faces left, at twice the segments per counted centre seen so far, cannot reach the limit: stop
        ratio = 2.0 * float((found / np.maximum(count[ranked[:len(found)]], 1.0)).max())
        rest = count[ranked[len(found):]]
        if float(np.square(found).sum()) + ratio**2 * float(np.square(rest).sum()) <= budget.cut_limit():
            return


def segments_floor(vertices: F64, faces: I64, face_edges: I64, normals: F64, offsets: F64, face_shell: I64,
                   tol: Tolerances, boxes: tuple[F64, F64], ids: I64, chosen: I64,
                   sweep: BoxSweep | None = None, tests: _BoxTests | None = None) -> I64 | None:
    """(c,) for the faces ids[chosen], a lower bound of the segments the cut will find inside each:
    their transversal segments longer than the maximum vertex tolerance, not along an edge of theirs.
    None when their boxes reach more than ``pair_tests.CANDIDATE_BLOCK`` others (no probe then).
    sweep, tests: the boxes' ``BoxSweep`` and the faces' planes and corners (``_box_tests``), shared
    by the blocks of one probe."""
    lo, hi = boxes
    planes, shapes = tests or _box_tests(vertices, faces, normals, offsets, tol, ids)
    local = pairs_of_faces(lo, hi, chosen, planes=planes, shapes=shapes, sweep=sweep)
    if local is None:  # the chosen faces' boxes reach too many others to test them apart
        return None
    pairs = ids[local]
    nr = intersect_pairs(vertices, faces, face_edges, normals, offsets, pairs, face_shell, tol)
    long_enough = np.linalg.norm(nr.p1 - nr.p0, axis=1) > tol.max_vertex
    inside = np.concatenate([nr.seg_f[long_enough & (nr.onedge_f < 0)], nr.seg_g[long_enough & (nr.onedge_g < 0)]])
    mine = ids[chosen]
    slot = np.full(len(faces), -1, np.int64)
    slot[mine] = np.arange(len(mine))
    hit = slot[inside]
    return np.bincount(hit[hit >= 0], minlength=len(mine)).astype(np.int64)


_BoxTests = tuple[tuple[F64, F64, float], tuple[F64, I64]]


def _box_tests(vertices: F64, faces: I64, normals: F64, offsets: F64, tol: Tolerances, ids: I64) -> _BoxTests:
    """The faces ids' planes and corners, as ``pairs_of_faces`` tests them (planes=, shapes=)."""
    return (normals[ids], offsets[ids], tol.face), (vertices[faces[ids]], faces[ids])


def centroids_in_boxes(lo: F64, hi: F64) -> F64:
    """(m,) how many of the boxes' centres lie in each box [lo, hi] (m,3), the box rounded out to the
    cells of a grid of GRID_CELLS along the longest side (so an overcount, by the cells' crowding)."""
    origin = lo.min(axis=0)
    extent = hi.max(axis=0) - origin
    cell = max(float(extent.max()) / GRID_CELLS, 1e-300)
    dims = np.floor(extent / cell).astype(np.int64) + 1
    centre = np.floor((0.5 * (lo + hi) - origin) / cell).astype(np.int64)
    centre = np.minimum(centre, dims - 1)
    flat = np.ravel_multi_index((centre[:, 0], centre[:, 1], centre[:, 2]), dims)
    grid = np.zeros(dims + 1)
    grid[1:, 1:, 1:] = np.bincount(flat, minlength=int(dims.prod())).reshape(dims)
    total = grid.cumsum(axis=0).cumsum(axis=1).cumsum(axis=2)  # total[i,j,k]: centres in cells < (i,j,k)
    a = np.clip(np.floor((lo - origin) / cell).astype(np.int64), 0, dims - 1)
    b = np.clip(np.floor((hi - origin) / cell).astype(np.int64), 0, dims - 1) + 1
    got = np.zeros(len(lo))
    for corner in range(8):
        pick = [(b if corner >> axis & 1 else a)[:, axis] for axis in range(3)]
        sign = (-1) ** (3 - bin(corner).count("1"))
        got += sign * total[pick[0], pick[1], pick[2]]
    return got
