"""What the engine returns: one result type, the input handed back unresolved, and the report's flags."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from worker.repair.report import IntersectionReport

from .budget import WorkBudget, unresolved_report
from .flags import Flag
from .geometry import F64, I64, B
from .tolerances import MAX_FLAGS


@dataclass(frozen=True)
class IntersectionResult:
    """vertices (n,3) float64; faces (m,3) int64 outward; source_face (m,) into the concatenated inputs;
    contact (m,) bool: faces where two bodies touch face to face, kept by resolve, each body's copy
    on its own vertices (the two copies coincide)."""

    vertices: F64
    faces: I64
    source_face: I64
    report: IntersectionReport
    contact: B | None = None
    removed: F64 | None = None  # (k,3,3) the pieces removed as interior (of resolve)
    removed_source: I64 | None = None  # (k,) their input faces
    fused_contact: bool = False  # a shell's self-contact was fused because keeping it did not close


def unresolved(vertices: ArrayLike, faces: ArrayLike, why: str, tolerance: float | None,
               budget: WorkBudget | None = None) -> IntersectionResult:
    """The input unchanged, with a report saying why it was not resolved (closed=False: keep the input)."""
    v = np.asarray(vertices, np.float64).reshape(-1, 3)
    f = np.asarray(faces, np.int64).reshape(-1, 3)
    report = unresolved_report(v, why, tolerance, budget.used if budget is not None else None)
    return IntersectionResult(v, f, np.arange(len(f), dtype=np.int64), report)


def finish_flags(report: IntersectionReport, flags: list[Flag]) -> None:
    """The flags into the report (the first MAX_FLAGS, and how many in all); any flag makes it "flagged"."""
    report.flags_total = len(flags)
    report.flags = [IntersectionReport.Flag(kind=f.kind, faces=f.faces, point=f.point, note=f.note)
                    for f in flags[:MAX_FLAGS]]
    if flags:
        report.status = "flagged"
