"""The broad phase of the arrangement: the faces' tolerances and planes, and the candidate pairs of
faces whose grown bounding boxes overlap (the paper's "Overview of the algorithm": boxes around
groups of faces), after the needle tips are moved onto the faces they poked."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from worker.repair.geometry import corner_boxes

from .broad import find_box_pairs
from .budget import WorkBudget
from .cut_probe import probe_cut_work
from .face_tolerances import face_tolerances
from .geometry import F64, I64, B, edge_table, face_components, face_planes
from .tips import needle_tips
from .tolerances import Tolerances

# Candidate pairs the broad phase may hand on, per face (plus a floor): beyond it the data is a
# pathological arrangement of huge overlapping slender faces and resolve gives up (input returned).
PAIRS_PER_FACE_LIMIT = 200
PAIRS_LIMIT_FLOOR = 200_000


@dataclass(frozen=True)
class FaceSet:
    """The concatenated input faces and what every phase reads of them (vertices: with the needle tips
    moved onto the faces they poked)."""

    vertices: F64
    faces: I64
    face_solid: I64
    face_shell: I64
    shells_in: int
    normals: F64
    offsets: F64
    edges: I64
    face_edges: I64
    tol: Tolerances
    valid: B


def candidate_pairs(vertices: F64, faces: I64, face_solid: I64, tolerance: float | None, resolution: float | None,
                 bipartite: bool, budget: WorkBudget | None) -> tuple[FaceSet, I64]:
    """The faces' tolerances and planes and (p, 2) the candidate pairs of faces whose grown boxes
    overlap (paper: bounding boxes around groups of faces), of the mesh with its needle tips moved onto
    the faces they poked."""
    shells_in, face_shell = face_components(faces, len(vertices))
    normals, offsets, area2 = face_planes(vertices, faces)
    edges, face_edges = edge_table(faces)
    tri = vertices[faces]
    tol, valid = face_tolerances(vertices, faces, tri, area2, tolerance, resolution)
    lo, hi = _grown_boxes(tri, tol)
    ids = np.flatnonzero(valid)
    if budget is not None and not bipartite:  # a few crowded faces over the cut's budget: give up early
        probe_cut_work(vertices, faces, face_edges, normals, offsets, face_shell, tol, (lo[ids], hi[ids]), ids,
                       budget)
    pairs = _box_pairs(lo, hi, ids, face_solid, normals, offsets, tri, faces, tol, bipartite, budget)
    tip, to = needle_tips(vertices, faces, face_edges, normals, offsets, pairs, tol)
    if len(tip):
        vertices = vertices.copy()
        vertices[tip] = to
        normals, offsets, _ = face_planes(vertices, faces)
        tri = vertices[faces]
        lo, hi = _grown_boxes(tri, tol)
        pairs = _box_pairs(lo, hi, ids, face_solid, normals, offsets, tri, faces, tol, bipartite, budget)
    if budget is not None:
        budget.used["pairs"] = len(pairs)
    return FaceSet(vertices=vertices, faces=faces, face_solid=face_solid, face_shell=face_shell, shells_in=shells_in,
                  normals=normals, offsets=offsets, edges=edges, face_edges=face_edges, tol=tol, valid=valid), pairs


def pairs_considered(face_solid: I64, n_solids: int, bipartite: bool) -> int:
    """The face pairs a test of all against all would take (of different meshes only, if bipartite)."""
    m = len(face_solid)
    if bipartite:
        sizes = np.bincount(face_solid, minlength=n_solids).astype(float)
        return int((sizes.sum() ** 2 - (sizes ** 2).sum()) // 2)
    return m * (m - 1) // 2


def _grown_boxes(tri: F64, tol: Tolerances) -> tuple[F64, F64]:
    """(lo, hi) (m, 3): each face's bounding box grown by the tolerance's box margin."""
    lo, hi = corner_boxes(tri)
    return lo - tol.box_grow, hi + tol.box_grow


def _box_pairs(lo: F64, hi: F64, ids: I64, face_solid: I64, normals: F64, offsets: F64, tri: F64, faces: I64,
               tol: Tolerances, bipartite: bool, budget: WorkBudget | None) -> I64:
    """(p, 2) candidate pairs of the faces ids whose grown boxes [lo, hi] overlap (``find_box_pairs``),
    within the budget's pair limit (None: PAIRS_PER_FACE_LIMIT per face)."""
    local = find_box_pairs(lo[ids], hi[ids], face_solid[ids], bipartite=bipartite,
                           planes=(normals[ids], offsets[ids], tol.face), shapes=(tri[ids], faces[ids]),
                           limit=budget.pairs_limit() if budget is not None
                           else PAIRS_PER_FACE_LIMIT * len(ids) + PAIRS_LIMIT_FLOOR)
    return ids[local]
