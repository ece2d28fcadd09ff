"""CSG of two or more solids (Segal & Sequin): union, intersection, difference (the first minus
the rest), or all three from one arrangement, as the paper produces several results in one pass.

Operands that are not closed solids go through the repair pipeline first, and each operand's own
crossing faces are resolved before the boolean (the engine cuts faces of different operands only);
the report says which.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from worker.repair.errors import InvalidMeshError
from worker.repair.finish.verify import verify_solid
from worker.repair.intersections import boolean_all, boolean_meshes, resolve_intersections
from worker.repair.io.formats import read_mesh, write_mesh
from worker.repair.params import MeshFormat, RepairParams
from worker.repair.pipeline import repair_arrays
from worker.repair.report import CsgInputReport, CsgOperation, CsgReport, CsgResultReport, InputReport
from worker.repair.topology.cleanup import clean_soup

Mesh = tuple[np.ndarray, np.ndarray]
SINGLE_OPERATIONS = ("union", "intersection", "difference")


@dataclass(frozen=True)
class CsgOutcome:
    """results : per operation, (vertices (n, 3) float64, faces (m, 3) int64); and the report."""

    results: dict[str, Mesh]
    report: CsgReport


def csg_files(
    inputs: Sequence[str | Path],
    operation: CsgOperation,
    outputs: Mapping[str, Mapping[MeshFormat, str | Path]],
    *,
    params: RepairParams | None = None,
    names: Sequence[str] | None = None,
) -> CsgReport:
    """Read every input, compute ``operation``, write each result in the formats ``outputs[op]`` names.

    ``names``: the operands as the report and errors call them (default: the file names). An
    input that cannot be read raises its ``InvalidMeshError`` (same class and code), the message
    naming the operand.
    """
    t0 = time.perf_counter()
    names = list(names) if names is not None else [Path(path).name for path in inputs]
    meshes = []
    for index, (path, name) in enumerate(zip(inputs, names, strict=True)):
        try:
            read = read_mesh(Path(path))
        except InvalidMeshError as exc:
            raise _named(exc, f"operand {index + 1} ({name})") from exc
        meshes.append((read.vertices, read.faces))
    outcome = csg_arrays(meshes, names, operation, params=params or RepairParams())
    for op, (v, f) in outcome.results.items():
        for fmt, out in outputs.get(op, {}).items():
            write_mesh(Path(out), v, f, fmt)
    outcome.report.timings["total"] = time.perf_counter() - t0
    return outcome.report


def _named(exc: InvalidMeshError, operand: str) -> InvalidMeshError:
    """The same error (class, code) with a message that says which operand it is about."""
    named = InvalidMeshError.__new__(type(exc))
    InvalidMeshError.__init__(named, f"{operand}: {exc}")
    return named


def csg_arrays(
    meshes: Sequence[Mesh], names: Sequence[str], operation: CsgOperation, *, params: RepairParams
) -> CsgOutcome:
    """The boolean on arrays; each mesh a raw soup or a welded mesh (vertices (n, 3), faces (m, 3))."""
    if len(meshes) < 2:
        raise ValueError("CSG needs two or more solids")
    report = CsgReport(status="done", operation=operation)
    t0 = time.perf_counter()
    solids = []
    for (vertices, faces), name in zip(meshes, names, strict=True):
        solid, entry = _prepare(np.asarray(vertices, np.float64), np.asarray(faces, np.int64), name, params)
        solids.append(solid)
        report.inputs.append(entry)
        if entry.repaired_first and entry.repair_status not in ("repaired", "already_solid"):
            report.warnings.append(f"{name}: the repair it needed ended {entry.repair_status}; used as repaired")
    report.timings["prepare"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    if operation == "all":
        engine = boolean_all(solids)
    else:
        engine = {operation: boolean_meshes(solids, operation)}
    report.timings["boolean"] = time.perf_counter() - t0
    results: dict[str, Mesh] = {}
    for op, result in engine.items():
        made = CsgResultReport(operation=op, intersections=result.report, empty=len(result.faces) == 0)  # type: ignore[arg-type]
        if not made.empty:
            made.verification = verify_solid(result.vertices, result.faces)
            if made.verification.reasons:
                report.status = "unverified"
        else:
            report.warnings.append(f"{op}: the result is empty (the solids do not overlap)")
        report.results[op] = made
        results[op] = (result.vertices, result.faces)
    return CsgOutcome(results, report)


def _prepare(vertices: np.ndarray, faces: np.ndarray, name: str, params: RepairParams) -> tuple[Mesh, CsgInputReport]:
    """The operand as a closed, outward solid free of its own crossings, and what was done to it."""
    clean = clean_soup(vertices, faces)
    v, f = clean.vertices, clean.faces
    entry = CsgInputReport(name=name, triangles=len(faces), verification=verify_solid(v, f))
    if entry.verification.reasons:
        repaired = repair_arrays(vertices, faces, InputReport(format="csg-operand"),
                                 params=params.model_copy(update={"remove_intersections": True}))
        entry.repaired_first, entry.repair_status = True, repaired.report.status
        return (repaired.vertices, repaired.faces), entry
    resolved = resolve_intersections(v, f)
    if resolved.report.pairs_intersecting and resolved.report.closed:
        entry.self_intersections_resolved = True
        return (resolved.vertices, resolved.faces), entry
    return (v, f), entry
