"""Move apart distinct vertices that would land on the same float32 point.

Splitting non-manifold edges and pinch vertices (two cubes touching along an edge, a
bow-tie) gives each side its own copy of the shared vertices. Written to STL, copies
with bit-identical coordinates become one vertex again for any reader, and the edge is
non-manifold once more. So each copy but the first is pushed a tiny distance into its own fan of
faces (towards the centroid of the faces that use it), which separates copies on two touching
solids and copies at a pinch of one surface alike: far below any print tolerance, far
above float32 resolution. Where that push makes a face cross one it did not cross, the copies
at that face pair are pushed shorter (halved a few times: a small face whose corners are all
copies) or along their inward normal (a reflex corner, whose faces' centroid lies outside the
solid), while the copies stay float32-distinct.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from worker.repair.finish.crossings import faces_cross
from worker.repair.finish.face_boxes import FaceBoxes
from worker.repair.tolerances import PUSH_DIAGONAL_FRACTION, PUSH_HALVINGS, PUSH_MIN_ULPS
from worker.repair.topology.weld import group_identical_rows


@dataclass(frozen=True)
class SeparateResult:
    """vertices : (n, 3) float64 with coincident copies pushed apart; faces unchanged.

    float32_distinct : every vertex is referenced and has a float32 point of its own, so
        the float32 round trip welds nothing
    crossings_left : face pairs the push made cross that no other push cleared (checked only with
        ``uncross``)
    """

    vertices: np.ndarray
    moved: int
    distance: float
    float32_distinct: bool = False
    crossings_left: int = 0


def _coincident(vertices: np.ndarray, used: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Referenced vertices sharing a float32 point, and each one's rank within its group."""
    inverse, first = group_identical_rows(vertices[used].astype(np.float32).astype(np.float64))
    counts = np.bincount(inverse, minlength=len(first))
    twin = counts[inverse] > 1
    order = np.argsort(inverse, kind="stable")
    first = np.searchsorted(inverse[order], inverse[order])
    rank = np.empty(len(used), dtype=np.int64)
    rank[order] = np.arange(len(used)) - first
    return used[twin], rank[twin]


def _into_fan(vertices: np.ndarray, faces: np.ndarray, ids: np.ndarray) -> np.ndarray:
    """(k, 3) unit direction from each vertex ``ids[i]`` towards the centroids of its faces
    (zero where they balance), from the faces that use those vertices only."""
    wanted = np.zeros(len(vertices), dtype=bool)
    wanted[ids] = True
    around = faces[wanted[faces].any(axis=1)]
    centroid = vertices[around].mean(axis=1)
    pull = np.zeros((len(vertices), 3))
    for k in range(3):
        np.add.at(pull, around[:, k], centroid - vertices[around[:, k]])
    pull = pull[ids]
    length = np.linalg.norm(pull, axis=1, keepdims=True)
    return np.divide(pull, length, out=np.zeros_like(pull), where=length > 0)


def separate_coincident_vertices(
    vertices: np.ndarray, faces: np.ndarray, *, float32_distinct: bool = False, uncross: bool = False
) -> SeparateResult:
    """Push apart referenced vertices whose float32 coordinates coincide.

    vertices : (n, 3) float64; faces : (m, 3) int64 (closed, outward-oriented shells).
    float32_distinct : the caller knows that every vertex is referenced and has a float32
        point of its own (float32 input welded exactly, no vertex added since): nothing to do.
    The first copy of a point stays; copies whose fans point the same way (two shells sharing a
    face region) are staggered: the k-th copy moves about k steps.
    uncross : the mesh is known not to cross itself (a closed union): where a push makes faces cross,
        those copies are moved otherwise (``_uncrossed``). Not where it keeps crossings anyway: the
        check's broad phase is the cost of the union's on such meshes (a gantry kept for its budget:
        35 s).
    """
    if float32_distinct:
        return SeparateResult(vertices, 0, 0.0, float32_distinct=True)
    used = np.flatnonzero(np.bincount(faces.ravel(), minlength=len(vertices)))
    if len(used) == 0:
        return SeparateResult(vertices, 0, 0.0)
    all_used = len(used) == len(vertices)
    twins, rank = _coincident(vertices, used)
    if len(twins) == 0:
        return SeparateResult(vertices, 0, 0.0, float32_distinct=all_used)

    distance = push_distance(vertices[used])

    out = vertices.copy()
    # the first copy of each point stays: pushing every copy into its own fan makes interleaved fans
    # (a crack's fold touching the surface along an edge) cross where one copy moving does not
    pushed = twins[rank > 0]
    out[pushed] += distance * _into_fan(vertices, faces, pushed)
    moved = set(pushed.tolist())
    distinct = False
    for _ in range(3):
        still, rank = _coincident(out, used)
        distinct = len(still) == 0
        if distinct:
            break
        moved.update(still.tolist())
        out[still] += (distance * rank)[:, None] * _into_fan(vertices, faces, still)
    left = 0
    if distinct and uncross:
        out, left = _uncrossed(vertices, out, faces, used)
    return SeparateResult(out, len(moved), distance, float32_distinct=distinct and all_used, crossings_left=left)


def _uncrossed(before: np.ndarray, after: np.ndarray, faces: np.ndarray, used: np.ndarray) -> tuple[np.ndarray, int]:
    """(vertices, face pairs left crossing): after (n, 3), the pushed vertices, or where a face pair crosses there but not in before (the
    coincident copies: faces meeting at them touch), the copies at those pairs moved otherwise, the
    first way that leaves no such pair and the copies float32-distinct: their push halved, up to
    PUSH_HALVINGS times; pushed as far along the inward angle-weighted normal (a reflex corner, where
    the centroid direction leaves the solid), then halved. Neither: after, unchanged (copies on layers
    a fraction of a degree apart cross whichever way they go, and float32 rounding folds them anyway)."""
    pushed = (after[:, 0] != before[:, 0]) | (after[:, 1] != before[:, 1]) | (after[:, 2] != before[:, 2])
    boxes = FaceBoxes(after, faces)
    pairs = _new_crossings(before, after, faces, pushed, boxes)
    if len(pairs) == 0:
        return after, 0
    culprits = _culprits(faces, pairs, pushed)
    length = np.linalg.norm(after - before, axis=1)
    for way in ("shorter", "inward"):
        out = after.copy()
        if way == "inward":  # the shorter way's boxes were updated as it went: built again here
            out[culprits] = before[culprits] + length[culprits, None] * _inward_normals(before, faces)[culprits]
            boxes = FaceBoxes(out, faces)
        built = out.copy()
        for halving in range(PUSH_HALVINGS + 1):
            left = _new_crossings(before, out, faces, pushed, boxes, float(np.abs(out - built).max()))
            if len(left) == 0 or halving == PUSH_HALVINGS:
                break
            shrink = _culprits(faces, left, pushed)
            out[shrink] = before[shrink] + 0.5 * (out[shrink] - before[shrink])
            boxes.update(out, faces, np.flatnonzero(pushed[faces].any(axis=1)))
        if len(left) == 0 and len(_coincident(out, used)[0]) == 0:
            return out, 0
    return after, len(pairs)


def _culprits(faces: np.ndarray, pairs: np.ndarray, moving: np.ndarray) -> np.ndarray:
    """The moving corners of the face pairs (k, 2)."""
    corners = np.unique(faces[pairs.ravel()])
    return corners[moving[corners]]


def _inward_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(n, 3) unit inward angle-weighted normal at each vertex (zero where it vanishes): into the solid
    at a reflex corner too, where the centroid of the faces around it may lie outside."""
    tri = vertices[faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-300)
    acc = np.zeros((len(vertices), 3))
    for k in range(3):
        u, w = tri[:, (k + 1) % 3] - tri[:, k], tri[:, (k + 2) % 3] - tri[:, k]
        cos = np.einsum("ij,ij->i", u, w) / np.maximum(np.linalg.norm(u, axis=1) * np.linalg.norm(w, axis=1), 1e-300)
        np.add.at(acc, faces[:, k], -np.arccos(np.clip(cos, -1.0, 1.0))[:, None] * normal)
    size = np.linalg.norm(acc, axis=1, keepdims=True)
    return np.divide(acc, size, out=np.zeros_like(acc), where=size > 0)


def _new_crossings(before: np.ndarray, after: np.ndarray, faces: np.ndarray, moving: np.ndarray,
                   boxes: FaceBoxes, margin: float = 0.0) -> np.ndarray:
    """(k, 2) face pairs, one of them at a moving vertex (moving (n,) bool), crossing in after (touching
    not counted) but not in before; boxes: the faces' boxes, built when each corner was at most margin
    from where it is now."""
    risky = np.flatnonzero(moving[faces].any(axis=1))
    query, other = boxes.near(boxes.lo[risky], boxes.hi[risky], margin)
    face = risky[query]
    ok = face != other
    m = len(faces)
    key = np.unique(np.minimum(face[ok], other[ok]) * m + np.maximum(face[ok], other[ok]))
    pairs = np.column_stack([key // m, key % m])
    pairs = pairs[faces_cross(after, faces, pairs, touching=False)]
    return pairs[~faces_cross(before, faces, pairs, touching=False)]


def push_distance(points: np.ndarray) -> float:
    """The push: far below any print tolerance, far above float32 resolution at these coordinates."""
    diag = float(np.linalg.norm(points.max(axis=0) - points.min(axis=0)))
    ulp = float(np.spacing(np.float32(max(float(np.abs(points).max()), 1e-30))))
    return max(PUSH_DIAGONAL_FRACTION * diag, PUSH_MIN_ULPS * ulp)


def push_contacts_apart(vertices: np.ndarray, faces: np.ndarray, contact: np.ndarray) -> np.ndarray:
    """Two bodies kept touching face to face (contact (m,) bool: their coincident faces, each body's
    copy on its own vertices): every vertex of a contact face moves the push distance into its own
    body, against the summed normal of its contact faces, so the two copies part across the contact
    plane. A push towards the faces' centroids (separate_coincident_vertices) would move them along
    it, and the copies would cross. Returns new vertices (n, 3); faces are unchanged."""
    tri = vertices[faces[contact]]
    area_normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    inward = np.zeros((len(vertices), 3))
    for k in range(3):
        np.add.at(inward, faces[contact][:, k], -area_normal)
    length = np.linalg.norm(inward, axis=1, keepdims=True)
    step = np.divide(inward, length, out=np.zeros_like(inward), where=length > 0)
    used = np.unique(faces)
    return vertices + push_distance(vertices[used]) * step
