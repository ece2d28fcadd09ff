"""Overlapping shells and self-intersections resolved after gap filling (Segal & Sequin): the
repaired mesh becomes the boundary of the union of what it encloses.

Flat shells (no volume; kept beside a solid so no input surface is lost) take no part: a
union would drop them, as they enclose nothing. When the engine cannot give a closed result
the mesh is kept as it was and the report says why.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from worker.repair.finish.separate import push_contacts_apart
from worker.repair.intersections import resolve_intersections
from worker.repair.report import FACE_KINDS, IntersectionReport
from worker.repair.topology.cleanup import drop_unreferenced

_INTERSECTION = FACE_KINDS.index("intersection")


@dataclass(frozen=True)
class UnionResult:
    """vertices (n, 3) float64, faces (m, 3) int64, face_kind (m,) int8 (cut pieces are
    ``intersection``), the engine's report, and whether the mesh changed."""

    vertices: np.ndarray
    faces: np.ndarray
    face_kind: np.ndarray
    report: IntersectionReport
    changed: bool


def union_shells(
    vertices: np.ndarray, faces: np.ndarray, face_kind: np.ndarray, *, takes_part: np.ndarray
) -> UnionResult:
    """Resolve the intersections among the faces in ``takes_part`` (m,) bool; the others are kept as they are.

    vertices : (n, 3) float64; faces : (m, 3) int64 closed, outward shells; face_kind : (m,) int8.
    """
    part = np.flatnonzero(takes_part)
    resolved = resolve_intersections(vertices, faces[part])
    report = resolved.report
    unchanged = resolved.faces.shape == (len(part), 3) and np.array_equal(resolved.faces, faces[part]) \
        and resolved.vertices.shape == vertices.shape
    if unchanged or not report.closed:
        return UnionResult(vertices, faces, face_kind, report, False)
    source = part[resolved.source_face]
    kind = face_kind[source].copy()
    kind[_cut_pieces(resolved.vertices, resolved.faces, vertices, faces[source])] = _INTERSECTION
    rest = np.flatnonzero(~takes_part)
    v_resolved = resolved.vertices
    if resolved.contact is not None and resolved.contact.any():
        v_resolved = push_contacts_apart(v_resolved, resolved.faces, resolved.contact)
    v = np.concatenate([v_resolved, vertices])
    f = np.concatenate([resolved.faces, faces[rest] + len(resolved.vertices)])
    v, f = drop_unreferenced(v, f)
    return UnionResult(v, f, np.concatenate([kind, face_kind[rest]]), report, True)


def _cut_pieces(v_out: np.ndarray, f_out: np.ndarray, v_in: np.ndarray, f_source: np.ndarray) -> np.ndarray:
    """(k,) bool: output faces that are not their source face whole (the cut split it)."""
    a = np.sort(v_out[f_out].reshape(len(f_out), -1), axis=1)
    b = np.sort(v_in[f_source].reshape(len(f_source), -1), axis=1)
    return ~np.all(a == b, axis=1)
