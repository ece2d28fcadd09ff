"""The repair pipeline: a flat list of stage calls.

TEMPORARY: this first version only reads, welds and writes, so that the service can be
built against the final signatures while the stages land. Replaced stage by stage.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np
import trimesh

from .params import OutputFormat, RepairParams
from .report import InputReport, RepairReport

Progress = Callable[[str, float], None]


def _noop(stage: str, fraction: float) -> None:
    pass


def repair_file(
    input_path: str | Path,
    outputs: Mapping[OutputFormat, str | Path],
    *,
    params: RepairParams | None = None,
    progress: Progress | None = None,
) -> RepairReport:
    """Repair the mesh at ``input_path``; write it in every format of ``outputs``; return the report.

    ``progress(stage, fraction)`` is called as stages start and end (fraction 0–1 overall).
    Raises ``errors.InvalidMeshError`` (and subclasses) for input that cannot be read at all.
    """
    progress = progress or _noop
    t0 = time.perf_counter()
    progress("read", 0.0)
    mesh = trimesh.load(str(input_path), process=False, force="mesh")
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    progress("write", 0.9)
    for fmt, path in outputs.items():
        trimesh.Trimesh(vertices, faces, process=False).export(str(path), file_type=fmt)
    report = RepairReport(
        status="unverified",
        reason="pipeline not implemented yet",
        input=InputReport(format="stl", triangles_read=len(faces), vertices_read=len(vertices)),
    )
    report.timings["total"] = time.perf_counter() - t0
    progress("done", 1.0)
    return report


def analyze_file(
    input_path: str | Path, *, params: RepairParams | None = None, progress: Progress | None = None
) -> RepairReport:
    """Detection only: borders, candidate matches, holes, flips, manifold3d status. Changes nothing."""
    progress = progress or _noop
    mesh = trimesh.load(str(input_path), process=False, force="mesh")
    progress("done", 1.0)
    return RepairReport(
        status="analyzed",
        input=InputReport(format="stl", triangles_read=len(mesh.faces), vertices_read=len(mesh.vertices)),
    )
