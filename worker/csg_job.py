"""The CSG job's part of a run: what the supervisor puts in the child's spec, what the child runs
(:func:`worker.repair.csg.csg_files`), and how the supervisor adopts the results.

Everything else — the limited child process, timeout, memory limit, cancel, lease and reaper —
is the repair job's machinery (``worker.executor``, ``worker.child``), unchanged.
"""

from __future__ import annotations

import os
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

from app.core.blobs import BlobStore, csg_result_name
from app.core.jobs import JobRecord, Outcome
from app.core.views import csg_operations
from worker.repair.report import CsgReport

_STATUS_BY_REPORT = {"done": "succeeded", "unverified": "failed"}


def csg_spec_fields(rec: JobRecord, blobs: BlobStore, run_dir: Path) -> dict[str, Any]:
    """The ChildSpec fields of a CSG run: the operands, their names, the operation, the outputs."""
    return {
        "operands": tuple(str(blobs.operand_path(rec.id, i, item.format)) for i, item in enumerate(rec.inputs)),
        "operand_names": tuple(item.filename or f"input-{i + 1}" for i, item in enumerate(rec.inputs)),
        "operation": rec.options.get("operation", "union"),
        "outputs": {},
        "csg_outputs": {op: {fmt: str(run_dir / csg_result_name(op, fmt)) for fmt in rec.formats}
                        for op in csg_operations(rec)},
    }


def run_csg(spec: Any, conn: Connection) -> tuple[str, ...]:
    """In the repair process: the boolean, its results and its report (a ChildSpec of mode csg)."""
    from worker.repair.csg import csg_files
    from worker.repair.errors import RepairError
    from worker.repair.params import RepairParams

    conn.send(("progress", "csg", 0.0))
    try:
        report = csg_files(spec.operands, spec.operation, spec.csg_outputs,
                           params=RepairParams.model_validate(spec.params), names=spec.operand_names)
    except RepairError as exc:
        return ("error", exc.code, str(exc) or type(exc).__name__)
    with open(spec.report_path, "w") as fh:
        fh.write(report.model_dump_json(indent=1))
    conn.send(("progress", "done", 1.0))
    return ("done", report.status)


def adopt_csg_results(blobs: BlobStore, rec: JobRecord, run_dir: Path, timings: dict[str, float],
                      stages: tuple[str, ...]) -> Outcome:
    """The supervisor's end of a CSG run that produced its report: succeeded when every result
    verified (``CsgReport.status == done``, its files moved into place), else failed ``unverified``."""
    report = CsgReport.model_validate_json((run_dir / "report.json").read_text())
    timings = {**timings, **{f"csg_{k}": float(v) for k, v in report.timings.items()}}
    os.replace(run_dir / "report.json", blobs.report_path(rec.id))
    if _STATUS_BY_REPORT.get(report.status) == "succeeded":
        for op in csg_operations(rec):
            for fmt in rec.formats:
                os.replace(run_dir / csg_result_name(op, fmt), blobs.csg_result_path(rec.id, op, fmt))
        return Outcome("succeeded", timings=timings, has_report=True, stages=stages)
    failing = [f"{op}: {'; '.join(r.verification.reasons)}" for op, r in report.results.items()
               if r.verification.reasons]
    message = "a CSG result failed verification" + (f" ({', '.join(failing)})" if failing else "")
    return Outcome("failed", "unverified", message, timings=timings, has_report=True, stages=stages)
