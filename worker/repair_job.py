"""The repair job's end of a run: how the supervisor adopts the results of a repair process that
wrote its report (the CSG job's counterpart is ``worker.csg_job``)."""

from __future__ import annotations

import os
from pathlib import Path

from app.core.blobs import OVERLAY, PREVIEW, BlobStore, result_name
from app.core.jobs import JobRecord, Outcome
from app.core.views import JobSummary
from worker.repair.report import RepairReport

_STATUS_BY_REPORT = {"repaired": "succeeded", "already_solid": "succeeded", "analyzed": "succeeded",
                     "refused": "failed", "unverified": "failed"}


def adopt_repair_results(blobs: BlobStore, rec: JobRecord, run_dir: Path, timings: dict[str, float],
                         stages: tuple[str, ...]) -> Outcome:
    """Succeeded when the report's status is a success (the results, preview and overlay moved into
    place), else failed with the report's status (refused, unverified) as the code; the report is kept."""
    report = RepairReport.model_validate_json((run_dir / "report.json").read_text())
    summary = JobSummary.from_report(report, rec.mode).model_dump(mode="json")
    timings = {**timings, **{k: float(v) for k, v in report.timings.items()}}
    status = _STATUS_BY_REPORT.get(report.status, "failed")
    os.replace(run_dir / "report.json", blobs.report_path(rec.id))
    if status == "succeeded":
        for fmt in rec.formats:
            os.replace(run_dir / result_name(fmt), blobs.result_path(rec.id, fmt))
        artifacts = []
        for name, file in (("preview", PREVIEW), ("overlay", OVERLAY)):  # drawn after the result: may be missing
            if (run_dir / file).is_file():
                os.replace(run_dir / file, blobs.job_dir(rec.id) / file)
                artifacts.append(name)
        return Outcome("succeeded", summary=summary, timings=timings, has_report=True, stages=stages,
                       artifacts=tuple(artifacts))
    why = report.reason or "; ".join(report.verification.reasons)
    message = {"refused": "the input bounds no volume; nothing to repair into a solid",
               "unverified": "the repaired mesh failed verification"}.get(report.status, report.status)
    return Outcome("failed", report.status, f"{message}: {why}" if why else message,
                   summary=summary, timings=timings, has_report=True, stages=stages)
