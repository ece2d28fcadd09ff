"""The fills ``fill_holes`` has made so far, and the filled mesh it returns."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from worker.repair.holes.context import Fill, FillContext
from worker.repair.holes.hole_reports import fill_area, hole_report
from worker.repair.report import HoleReport


@dataclass(frozen=True)
class HoleFillResult:
    """Filled mesh: ``vertices[:n] == vertices_in``, ``faces[:m] == faces_in``.

    vertices : (n', 3) float64 — input vertices, then the patch vertices added by refinement
    faces : (m', 3) int64 — input faces, then the fill triangles
    hole_face : (m' - m,) int64 — hole id (index into ``loops``) of each added face
    reports : one HoleReport per loop, in the order of ``loops``
    filled_with : (h,) int64 — for each loop, the hole id whose faces close it: itself, or the
        first loop of the band or planar face it was filled together with
    """

    vertices: np.ndarray
    faces: np.ndarray
    hole_face: np.ndarray
    reports: tuple[HoleReport, ...]
    filled_with: np.ndarray


class Fills:
    """The fills made so far: their new points (numbered from ``n_points`` on), faces and reports."""

    def __init__(self, vertices: np.ndarray, n_loops: int) -> None:
        self.vertices = vertices
        self.n_points = len(vertices)
        self.points: list[np.ndarray] = []
        self.faces: list[np.ndarray] = []
        self.hole_face: list[np.ndarray] = []
        self.reports: list[HoleReport | None] = [None] * n_loops
        self.together = np.zeros(n_loops, dtype=bool)  # filled with other loops as one patch
        self.filled_with = np.arange(n_loops, dtype=np.int64)

    def add(self, ctx: FillContext, hole_id: int, fill: Fill) -> None:
        """Add a fill's points and faces (numbered from ``n_points``) and report it."""
        first_new = self.n_points
        if len(fill.points):
            self.points.append(fill.points)
            self.n_points += len(fill.points)
        self.faces.append(fill.faces)
        self.hole_face.append(np.full(len(fill.faces), hole_id, dtype=np.int64))
        ctx.mesh.add(fill.faces)
        self.reports[hole_id] = hole_report(hole_id, self.vertices, fill, fill_area(self.vertices, fill, first_new))

    def add_group(self, ctx: FillContext, group: list[int], fill: Fill, partners: list[Fill]) -> None:
        """One patch for several loops: faces on the first, face-less reports for the others."""
        self.together[group] = True
        self.filled_with[group] = group[0]
        self.add(ctx, group[0], fill)
        for k, partner in zip(group[1:], partners, strict=True):
            self.reports[k] = hole_report(k, self.vertices, partner, 0.0)

    def add_batched(self, faces: np.ndarray, hole_face: np.ndarray, reports: dict[int, HoleReport]) -> None:
        self.faces.append(faces)
        self.hole_face.append(hole_face)
        for hole_id, report in reports.items():
            self.reports[hole_id] = report

    def result(self, faces_in: np.ndarray) -> HoleFillResult:
        new_faces = np.concatenate(self.faces) if self.faces else np.empty((0, 3), dtype=np.int64)
        hole_face = np.concatenate(self.hole_face) if self.hole_face else np.empty(0, dtype=np.int64)
        order = np.argsort(hole_face, kind="stable")
        out_v = np.concatenate([self.vertices, *self.points])
        out_f = np.concatenate([faces_in, new_faces[order]]).astype(np.int64)
        reports = tuple(r for r in self.reports if r is not None)
        return HoleFillResult(out_v, out_f, hole_face[order], reports, self.filled_with)
