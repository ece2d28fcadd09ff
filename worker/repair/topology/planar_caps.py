"""Planar caps without inner vertices, laid flat and triangulated again from their outline.

A CAD exporter writes a planar face as its outline ear-clipped: every vertex lies on the face's
border, and along a straight edge with many points the clipper leaves a fan of needles from one
corner over the edge's points. A crack's jitter moves the outline's points off the line and off
the plane: the needles stand up and turn over, so the input crosses itself before any stitch, and
flips of the needles' edges cannot undo it without moving the surface by the jitter (each needle
spans from the corner to its point; the fan is a cone from the corner over the jittered chain).

Such a cap (a component that is a disk whose vertices all lie on its one border loop, within
CAP_FLATNESS of the bounding-box diagonal of its plane, with a face turned against that plane) is
projected onto its least-squares plane and its outline triangulated again in that plane: no face
turns over and no two of its faces cross. Each vertex moves by its distance to the plane, at most
CAP_FLATNESS of the diagonal; the border loop keeps its vertices and direction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# How far (a share of the bounding-box diagonal) a cap's vertices may lie off its plane, and so
# how far they move: the crack jitter of the generator's caps is up to 8e-4 of the diagonal.
CAP_FLATNESS = 1e-3
# A face is turned over when its unit normal points against the cap's plane by more than this.
TURNED_COS = -0.5


@dataclass(frozen=True)
class FlatCaps:
    """vertices (n, 3) float64 (caps' vertices moved onto their planes), faces (m, 3) int64 (a cap's
    new faces in the slots of its old ones), caps re-triangulated, the largest move."""

    vertices: np.ndarray
    faces: np.ndarray
    caps: int
    max_move: float


def flatten_caps(vertices: np.ndarray, faces: np.ndarray, component: np.ndarray,
                 loops: tuple[np.ndarray, ...], loop_component: np.ndarray) -> FlatCaps:
    """Lay every folded planar cap flat (module docstring).

    vertices (n, 3) float64; faces (m, 3) int64, consistently oriented; component (m,) int64;
    loops, loop_component: the border loops (``find_border_loops``) of those faces."""
    vertices = np.asarray(vertices, dtype=np.float64).copy()
    faces = np.asarray(faces, dtype=np.int64).copy()
    if len(faces) == 0 or not loops:
        return FlatCaps(vertices, faces, 0, 0.0)
    tol = CAP_FLATNESS * float(np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0)))
    loops_of = np.bincount(loop_component, minlength=int(component.max()) + 1)
    faces_of = np.bincount(component, minlength=len(loops_of))
    caps, max_move = 0, 0.0
    for k, loop in enumerate(loops):
        c = int(loop_component[k])
        # the counts first: a component's faces are looked for only when it can be a cap
        if loops_of[c] != 1 or faces_of[c] != len(loop) - 2:
            continue
        slots = np.flatnonzero(component == c)
        if len(np.unique(faces[slots])) != len(loop):
            continue
        new = _cap(vertices, faces[slots], np.asarray(loop, dtype=np.int64), tol)
        if new is None:
            continue
        moved, tris = new
        max_move = max(max_move, float(np.linalg.norm(moved - vertices[loop], axis=1).max()))
        vertices[loop] = moved
        faces[slots] = tris
        caps += 1
    return FlatCaps(vertices, faces, caps, max_move)


def _cap(vertices: np.ndarray, cap_faces: np.ndarray, loop: np.ndarray,
         tol: float) -> tuple[np.ndarray, np.ndarray] | None:
    """(the loop's points on the plane, the new faces) of one cap, or None when it is not flat
    within tol, has no face turned over, or its outline does not triangulate in the plane."""
    import manifold3d

    p = vertices[loop]
    centre = p.mean(axis=0)
    normal = _loop_normal(p - centre)
    if normal is None:
        return None
    height = (p - centre) @ normal
    if np.abs(height).max() > tol:
        return None
    t = vertices[cap_faces]
    n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    turned = n @ normal < TURNED_COS * np.linalg.norm(n, axis=1)
    if not turned.any():
        return None
    flat = p - height[:, None] * normal
    e1 = flat[np.argmax(np.linalg.norm(flat - centre, axis=1))] - centre
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(normal, e1)
    xy = np.stack([(flat - centre) @ e1, (flat - centre) @ e2], axis=1)
    tri = np.asarray(manifold3d.triangulate([xy], epsilon=-1.0), np.int64).reshape(-1, 3)
    if len(tri) != len(loop) - 2:
        return None
    q = xy[tri]
    area2 = (q[:, 1, 0] - q[:, 0, 0]) * (q[:, 2, 1] - q[:, 0, 1]) - (q[:, 1, 1] - q[:, 0, 1]) * (q[:, 2, 0] - q[:, 0, 0])
    outline2 = float(np.sum(xy[:, 0] * np.roll(xy[:, 1], -1) - np.roll(xy[:, 0], -1) * xy[:, 1]))
    # every new face counterclockwise, together exactly the outline: the loop was simple in the plane
    if np.any(area2 <= 0) or not np.isclose(area2.sum(), outline2, rtol=1e-9, atol=0.0):
        return None
    return flat, loop[tri]


def _loop_normal(p: np.ndarray) -> np.ndarray | None:
    """Unit normal of the loop's least-squares plane, turned so that the loop runs counterclockwise
    about it (its vector area's way: the way the cap's faces face, the folds being thin)."""
    area = np.cross(p, np.roll(p, -1, axis=0)).sum(axis=0)
    if not np.linalg.norm(area) > 0:
        return None
    normal = np.linalg.svd(p, full_matrices=False)[2][2]
    return normal if normal @ area > 0 else -normal
