"""The tolerances one resolve decides with, and which faces are wide enough to take part.

Segal & Sequin, "Numerical accuracy": tolerances 100-1000x below the smallest feature. For a float32
file the tolerance is raised to the file's resolution (tolerances.resolution_tolerance) where the
narrowest face is that much wider. ``meeting_only``: where the narrowest face that meets another face
is: a face that meets nothing but its neighbours (a thin strip on a cap inside another body) is never
decided on. The engine tries that only where the first choice gives no closed result (bench/README.md,
issue 10's nebulacloud bed; tried first, it changed a drum pair that closed at round-off).
"""

from __future__ import annotations

import numpy as np

from worker.repair.geometry import norm3

from .box_sweep import pairs_of_faces
from .geometry import F64, I64, B, face_planes
from .tolerances import (
    FEATURE_FACTOR,
    MAX_MERGE_SPAN_FACTOR,
    Tolerances,
    derive_tolerance,
    resolution_tolerance,
)


def face_tolerances(vertices: F64, faces: I64, tri: F64, area2: F64, tolerance: float | None,
                    resolution: float | None, meeting_only: bool = False) -> tuple[Tolerances, B]:
    """The tolerances for the faces (m,3) on ``vertices`` (``tolerance``, or derived from the vertices'
    extent and raised to the ``resolution`` where every face, or with meeting_only every face that
    meets another, is wide enough), and which faces (m,) are wider than them. tri (m,3,3) and area2
    (m,): the faces' corners and doubled areas."""
    if tolerance is not None:
        tol_len = float(tolerance)
    elif len(vertices):
        diag = float(np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0)))
        tol_len = derive_tolerance(diag, float(np.abs(vertices).max()))
    else:
        tol_len = 1e-12
    tol = Tolerances.from_length(tol_len)
    valid = wider_than_tolerance(tri, area2, tol)
    if tolerance is None and resolution and valid.any():
        if meeting_only:
            narrowest = _narrowest_meeting(faces, tri, area2, valid, resolution_tolerance(tol.vertex, resolution, np.inf))
        else:
            narrowest = float(face_widths(tri, area2)[valid].min())
        tol = Tolerances.from_length(resolution_tolerance(tol.vertex, resolution, narrowest))
        valid = wider_than_tolerance(tri, area2, tol)
    return tol, valid


def wider_than_tolerance(tri: F64, area2: F64, tol: Tolerances) -> B:
    """(m,) bool: faces whose apex lies farther than the merge span from their longest edge. The others
    are spikes within tolerance (the paper allows none): their plane is noise, so they meet no face
    themselves; a point their neighbours' cuts put on their edges still splits them."""
    return (area2 > tol.vertex ** 2) & (face_widths(tri, area2) > MAX_MERGE_SPAN_FACTOR * tol.merge)


def face_widths(tri: F64, area2: F64) -> F64:
    """(m,) each face's height over its longest edge (0 for a face of no extent)."""
    longest = np.maximum(np.maximum(norm3(tri[:, 1] - tri[:, 0]), norm3(tri[:, 2] - tri[:, 1])), norm3(tri[:, 0] - tri[:, 2]))
    return area2 / np.where(longest > 0, longest, 1.0)


def _narrowest_meeting(faces: I64, tri: F64, area2: F64, valid: B, raised: float) -> float:
    """The narrowest width of the valid faces (m,) that, at the tolerance ``raised``, reach the plane
    and box of a valid face sharing no corner with them (the broad phase's tests, pairs_of_faces);
    only the faces narrower than FEATURE_FACTOR x raised are looked at. Where too many boxes crowd
    them to look, the narrowest of them all."""
    widths = face_widths(tri, area2)
    ids = np.flatnonzero(valid)
    thin = np.flatnonzero(widths[ids] < FEATURE_FACTOR * raised)
    if len(thin) == 0:
        return float(widths[ids].min())
    tol = Tolerances.from_length(raised)
    sub_tri, sub_faces = tri[ids], faces[ids]
    normals, offsets, _ = face_planes(sub_tri.reshape(-1, 3), np.arange(3 * len(ids)).reshape(-1, 3))
    pairs = pairs_of_faces(sub_tri.min(axis=1) - tol.box_grow, sub_tri.max(axis=1) + tol.box_grow, thin,
                           planes=(normals, offsets, tol.face), shapes=(sub_tri, sub_faces))
    if pairs is None:
        return float(widths[ids[thin]].min())
    apart = ~(sub_faces[pairs[:, 0]][:, :, None] == sub_faces[pairs[:, 1]][:, None, :]).any(axis=(1, 2))
    meeting = np.intersect1d(np.unique(pairs[apart].ravel()), thin)
    if len(meeting):
        return float(widths[ids[meeting]].min())
    return float(np.delete(widths[ids], thin).min(initial=np.inf))
