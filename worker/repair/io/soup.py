"""The triangle soup every reader returns: validated, with its input report.

Shared by the STL readers (``stl``, ``stl_ascii``) and the indexed formats (``formats``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from worker.repair.errors import EmptyMeshError, NonFiniteMeshError
from worker.repair.report import InputReport


@dataclass(frozen=True)
class ReadResult:
    """A mesh as read, before any cleanup.

    vertices : (3m, 3) float64, three per triangle, nothing welded (binary STL: float32,
        as stored; welding widens the distinct ones)
    faces : (m, 3) int64, ``arange(3m).reshape(m, 3)``
    report : what was read (format, counts, bounding box, warnings)
    """

    vertices: np.ndarray
    faces: np.ndarray
    report: InputReport


def soup_result(
    vertices: np.ndarray,
    fmt: str,
    size: int,
    declared: int | None,
    warnings: list[str],
    *,
    vertices_read: int | None = None,
    bounds: tuple[float, ...] | None = None,
) -> ReadResult:
    """Validate a soup and build the result with its report.

    vertices : (3m, 3) float64; vertices_read : vertices in the file, for indexed
    formats (default 3m); bounds : the per-column minima then maxima of ``vertices``, all finite,
    when the reader found them (the same numbers). Raises EmptyMeshError / NonFiniteMeshError.
    """
    m = len(vertices) // 3
    if m == 0:
        raise EmptyMeshError(f"{fmt}: no triangles")
    if bounds is not None:
        bmin, bmax = np.array(bounds[:3], dtype=np.float64), np.array(bounds[3:], dtype=np.float64)
    else:  # min/max propagate NaN and inf, so the bounding box doubles as the finiteness test.
        bmin = np.array([vertices[:, j].min() for j in range(3)], dtype=np.float64)
        bmax = np.array([vertices[:, j].max() for j in range(3)], dtype=np.float64)
    if not (np.isfinite(bmin).all() and np.isfinite(bmax).all()):
        finite = np.isfinite(vertices)
        bad_vertices = int((~finite.all(axis=1)).sum())
        bad_triangles = int((~finite.reshape(m, 9).all(axis=1)).sum())
        raise NonFiniteMeshError(
            f"{fmt}: {bad_vertices} vertices in {bad_triangles} of {m} triangles have NaN or inf coordinates"
        )
    report = InputReport(
        format=fmt,
        bytes=size,
        triangles_declared=declared,
        triangles_read=m,
        vertices_read=len(vertices) if vertices_read is None else vertices_read,
        bbox_min=(float(bmin[0]), float(bmin[1]), float(bmin[2])),
        bbox_max=(float(bmax[0]), float(bmax[1]), float(bmax[2])),
        bbox_diagonal=float(np.linalg.norm(bmax - bmin)),
        warnings=warnings,
    )
    faces = np.arange(3 * m, dtype=np.int64).reshape(m, 3)
    return ReadResult(vertices=vertices, faces=faces, report=report)
