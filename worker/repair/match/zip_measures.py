"""What a zip does to the input surface (``zipper``, ``zip_batch``): how far it takes a face
off its plane, and how much of the surface a border's retreat into its own faces leaves
uncovered."""

from __future__ import annotations

import numpy as np

from worker.repair.geometry import ranges
from worker.repair.match.zip_faces import ZipPlan


def off_surface_max(plan: ZipPlan, ids: np.ndarray, delta: np.ndarray) -> float:
    """The largest |delta[k] · normal| over the input faces around the vertices ids[k] (0 for none)."""
    start, face = plan.incident
    lo, hi = start[ids], start[ids + 1]
    around = face[ranges(lo, hi)]
    if len(around) == 0:
        return 0.0
    owner = np.repeat(np.arange(len(ids)), hi - lo)
    return float(np.abs(np.einsum("ij,ij->i", plan.face_normal[around], delta[owner])).max())


def edges_inward(plan: ZipPlan, p: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each border edge p[j] → q[j]: (e, 3) the unit direction into the face owning it, in
    that face's plane and square to the edge, and (e, 3) that face's unit normal (zero where no
    face holds the edge)."""
    start, face = plan.incident
    lo, hi = start[p], start[p + 1]
    around = face[ranges(lo, hi)]
    owner = np.repeat(np.arange(len(p)), hi - lo)
    fv = plan.faces[around]
    holds = (fv == q[owner, None]).any(axis=1)
    third = np.where((fv != p[owner, None]) & (fv != q[owner, None]), fv, -1).max(axis=1)
    first = np.full(len(p), -1, dtype=np.int64)
    first_face = np.zeros(len(p), dtype=np.int64)
    hit = np.flatnonzero(holds)[::-1]
    first[owner[hit]] = third[hit]  # reversed: the first face holding the edge wins
    first_face[owner[hit]] = around[hit]
    out = np.zeros((len(p), 3))
    normal = np.zeros((len(p), 3))
    ok = first >= 0
    t = plan.orig[q[ok]] - plan.orig[p[ok]]
    t /= np.maximum(np.linalg.norm(t, axis=1), 1e-300)[:, None]
    w = plan.orig[first[ok]] - plan.orig[p[ok]]
    w -= np.einsum("ij,ij->i", w, t)[:, None] * t
    out[ok] = w / np.maximum(np.linalg.norm(w, axis=1), 1e-300)[:, None]
    normal[ok] = plan.face_normal[first_face[ok]]
    return out, normal


def uncovered(retreat: np.ndarray, back: np.ndarray, r_inward: np.ndarray, r_normal: np.ndarray) -> np.ndarray:
    """(k,) the part of a retreat no face of R lies over: where the way back to the old border
    (back (k, 3), from the new position on R) runs into R's face, the old border is as far
    from R's surface as it is off R's plane."""
    over = np.einsum("ij,ij->i", back, r_inward) > 0
    off_plane = np.abs(np.einsum("ij,ij->i", back, r_normal))
    return np.where(over, np.minimum(retreat, off_plane), retreat)
