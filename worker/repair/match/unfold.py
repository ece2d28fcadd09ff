"""Gap-filling triangles folded flat over an input face, lifted off it (curved CAD edges).

A CAD exporter meshes each B-rep face on its own: along an edge where a curved face meets a
plane, both sides put their border points on the same arc, the plane's densely, the curved
face's on longer chords. A stitch (or a hole fill) between the two polylines then lies in the
plane, and each triangle on a curved-face chord, whose apex is a plane vertex on the arc beyond
that chord, lies on the plane's own faces, facing the other way: a fold. The union cancels the
plane's faces under it (on a concave edge the curved face's chords enclose them, so the plane's
rim is cut back to the chord, up to the chord's sagitta from the input; on a convex edge the fold
and the faces under it are kept as a flat shell).

Lifting the fold's chord vertices (the curved side's, none of whose input faces lies in the plane)
off the plane by LIFT of the diagonal, to the side their own faces lie on, opens the fold into a
thin wedge between the plane's rim and the curved face: empty under a concave edge, solid under a
convex one. No vertex on the plane moves, none moves farther than LIFT.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from worker.repair.geometry import corner_normals, norm3, ranges
from worker.repair.holes.edges import vertex_faces
from worker.repair.report import RemovedItem

# How far a fold's off-plane corners move (fraction of the bounding-box diagonal): far above the
# float32 step (~1e-7 of a coordinate) so the wedge survives rounding and the union's tolerance,
# and small against any gap a crack leaves (the faithful gate is 1e-3).
LIFT = 1e-5
# A triangle lies in an input face's plane when its corners are this close to it (of the diagonal):
# a CAD export's points on one plane agree to a float32 step.
PLANE_TOLERANCE = 1e-6
# Folded: the triangle's unit normal against the face's, dot product below this.
OPPOSITE = -0.999


@dataclass(frozen=True)
class Unfolded:
    """vertices (n, 3) float64, the lifted ones moved; lifted (k,) int64 their ids; folds: how many
    added triangles lay folded over an input face."""

    vertices: np.ndarray
    lifted: np.ndarray
    folds: int

    @property
    def removed(self) -> RemovedItem | None:
        """The report's entry for the lifted vertices (None: none moved)."""
        if not len(self.lifted):
            return None
        return RemovedItem(
            kind="fold_vertices_lifted", count=len(self.lifted),
            reason=f"{self.folds} added triangles lay folded flat over an input face (a curved face's chords and a "
                   f"plane's on one arc): their corners off that plane moved {LIFT:g} of the diagonal away from it, "
                   "to the side of their own faces, opening each fold into a wedge",
        )


def lift_folds(vertices: np.ndarray, faces: np.ndarray, n_input: int) -> Unfolded:
    """Lift the off-plane corners of added triangles (faces[n_input:]) folded over input faces.

    vertices : (n, 3) float64; faces : (m, 3) int64, the input faces (zip pieces included) first.
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    none = Unfolded(v, np.zeros(0, np.int64), 0)
    if n_input >= len(f) or n_input == 0:
        return none
    diag = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
    tol = PLANE_TOLERANCE * diag
    inp = f[:n_input]
    added = np.arange(n_input, len(f))
    vface, ptr = vertex_faces(inp, len(v))
    t, g, corner = vertex_pairs(f, added, vface, ptr)
    if len(t) == 0:
        return none
    normal, offset = np.zeros((n_input, 3)), np.zeros(n_input)
    near = np.unique(g)  # the planes of input faces beside an added one
    normal[near], offset[near] = _planes(v, inp[near])
    fold = _folded(v, f, t, g, corner, normal, offset, tol)
    t, g = t[fold], g[fold]
    if len(t) == 0:
        return none
    return _lift(v, f, inp, (vface, ptr), t, g, normal, offset, _movable(v, f, n_input), LIFT * diag, tol)


def _planes(v: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(m, 3) unit normals (zero for degenerate faces) and (m,) offsets n·p of the faces' planes."""
    n = corner_normals(v[faces])
    length = norm3(n)
    unit = np.where(length[:, None] > 0, n / np.maximum(length, 1e-300)[:, None], 0.0)
    return unit, np.einsum("ij,ij->i", unit, v[faces[:, 0]])


def vertex_pairs(f: np.ndarray, added: np.ndarray, vface: np.ndarray,
                  ptr: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every (added face, input face, corner of the added face) sharing that corner's vertex;
    vface, ptr: the input faces around each vertex (``vertex_faces``)."""
    ts, gs, cs = [], [], []
    for k in range(3):
        vid = f[added, k]
        count = ptr[vid + 1] - ptr[vid]
        ts.append(np.repeat(added, count))
        gs.append(vface[ranges(ptr[vid], ptr[vid + 1])])
        cs.append(np.full(int(count.sum()), k))
    return np.concatenate(ts), np.concatenate(gs), np.concatenate(cs)


def _folded(v: np.ndarray, f: np.ndarray, t: np.ndarray, g: np.ndarray, corner: np.ndarray,
            normal: np.ndarray, offset: np.ndarray, tol: float) -> np.ndarray:
    """(p,) bool: added face t lies in input face g's plane, faces the other way and overlaps it
    at their shared corner (the two angles there overlap)."""
    tri = v[f[t]]
    n_t = corner_normals(tri)
    length = norm3(n_t)
    ok = length > 0
    unit = n_t / np.maximum(length, 1e-300)[:, None]
    dist = np.abs(np.einsum("ijk,ik->ij", tri, normal[g]) - offset[g][:, None]).max(axis=1)
    ok &= (dist <= tol) & (np.einsum("ij,ij->i", unit, normal[g]) < OPPOSITE)
    idx = np.flatnonzero(ok)
    if len(idx) == 0:
        return ok
    ok[idx] = angles_overlap(v, f[t[idx]], f[g[idx]], f[t[idx], corner[idx]], normal[g[idx]])
    return ok


def angles_overlap(v: np.ndarray, ft: np.ndarray, fg: np.ndarray, apex: np.ndarray,
                    normal: np.ndarray) -> np.ndarray:
    """(p,) bool: at the shared vertex apex, the angle of triangle ft and that of fg overlap."""
    u1, u2 = _edges_at(v, ft, apex)
    w1, w2 = _edges_at(v, fg, apex)

    def inside(a: np.ndarray, b: np.ndarray, x: np.ndarray) -> np.ndarray:
        # x strictly inside the angle from a to b (each below 180°), seen along normal
        side = np.einsum("ij,ij->i", np.cross(a, b), normal)
        return (np.einsum("ij,ij->i", np.cross(a, x), normal) * side > 0) & (
            np.einsum("ij,ij->i", np.cross(x, b), normal) * side > 0)

    mid_u = u1 + u2
    return (inside(u1, u2, w1) | inside(u1, u2, w2) | inside(w1, w2, u1) | inside(w1, w2, u2)
            | inside(w1, w2, mid_u))


def _edges_at(v: np.ndarray, faces: np.ndarray, apex: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors from apex along the two edges of each face that leave it."""
    k = np.argmax(faces == apex[:, None], axis=1)
    rows = np.arange(len(faces))
    p = v[apex]
    a = v[faces[rows, (k + 1) % 3]] - p
    b = v[faces[rows, (k + 2) % 3]] - p
    return a / np.maximum(norm3(a), 1e-300)[:, None], b / np.maximum(norm3(b), 1e-300)[:, None]


def _movable(v: np.ndarray, f: np.ndarray, n_input: int) -> np.ndarray:
    """(n,) bool: vertices of input faces but none of two added faces that cover the same points
    facing each other (a hole's fill doubling back on itself, as at a corner where a loop touches
    itself through copies of one point): lifting one of their corners would open the pair into a
    fin where the input has no surface."""
    movable = np.zeros(len(v), bool)
    movable[f[:n_input].ravel()] = True
    added = f[n_input:]
    if len(added) < 2:
        return movable
    used, local = np.unique(added, return_inverse=True)
    _, point = np.unique(v[used], axis=0, return_inverse=True)  # the added faces' points only: cheap on big meshes
    key = np.sort(point.reshape(-1)[local.reshape(added.shape)], axis=1)
    _, group, count = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    twins = count[group.reshape(-1)] > 1
    movable[added[twins].ravel()] = False
    return movable


def _lift(v: np.ndarray, f: np.ndarray, inp: np.ndarray, around: tuple[np.ndarray, np.ndarray], t: np.ndarray,
          g: np.ndarray, normal: np.ndarray, offset: np.ndarray, movable: np.ndarray, lift: float,
          tol: float) -> Unfolded:
    """Move each fold's corners none of whose input faces lies in the fold's plane off it by lift,
    toward the side those faces lie on; a vertex two folds would move apart stays. around: the
    input faces around each vertex (``vertex_faces``)."""
    vface, ptr = around
    move: dict[int, np.ndarray] = {}
    refused: set[int] = set()
    for ti, gi in zip(t.tolist(), g.tolist(), strict=True):
        n, d = normal[gi], offset[gi]
        for vid in f[ti].tolist():
            if vid in refused or not movable[vid]:
                continue
            mine = vface[ptr[vid]:ptr[vid + 1]]
            height = v[inp[mine]] @ n - d  # (faces, 3) signed distances of their corners
            if np.any(np.abs(height).max(axis=1) <= tol):
                continue  # a face of this vertex lies in the plane: it stays
            side = float(np.sign(height.sum()))
            if side == 0:
                continue
            step = side * lift * n
            if vid in move and not np.allclose(move[vid], step):
                refused.add(vid)
                del move[vid]
                continue
            move[vid] = step
    if not move:
        return Unfolded(v, np.zeros(0, np.int64), len(np.unique(t)))
    ids = np.fromiter(move, dtype=np.int64, count=len(move))
    out = v.copy()
    out[ids] += np.stack([move[i] for i in ids.tolist()])
    return Unfolded(out, ids, len(np.unique(t)))
