"""The job as clients see it: the body of ``GET /v1/jobs/{id}`` and of the completion callback
(which the worker POSTs), and the summary of the report that the worker writes on the job."""

from __future__ import annotations

import math
from datetime import UTC, datetime, timedelta
from fractions import Fraction
from typing import Any, Literal
from urllib.parse import urlsplit, urlunsplit

from pydantic import BaseModel, Field

from worker.repair.params import OutputFormat
from worker.repair.report import ManifoldStatus, RepairReport, RepairStatus

from .jobs import InputFile, JobMode, JobRecord, JobStatus

CSG_OPERATIONS = ("union", "intersection", "difference")  # what a CSG job's ``all`` computes


class UploadView(BaseModel):
    filename: str | None = Field(description="As the client named it (informational only).")
    size: int = Field(description="Bytes.")
    sha256: str | None = Field(description="SHA-256 of the upload, hex. Computed by a worker, off the submit "
                               "path: null for about a second after the submit while a worker runs, longer when "
                               "none does, and on a job canceled before one saw it. A submit with an "
                               "Idempotency-Key is hashed on the way in.")
    content_type: str
    format: str = Field(description="Detected input format: stl, 3mf or obj.")

    @classmethod
    def from_input(cls, item: InputFile) -> UploadView:
        return cls(filename=item.filename, size=item.size, sha256=item.sha256, content_type=item.content_type,
                   format=item.format)


class JobSummary(BaseModel):
    """The headline of the report (for repair jobs, of the result; for analyze jobs, of the input)."""

    repair_status: RepairStatus
    reason: str | None = None
    watertight: bool
    manifold3d_ok: bool
    manifold3d_status: ManifoldStatus
    volume: float
    borders: int
    matches: int = Field(description="Accepted matches (analyze: candidate matches found).")
    matches_considered: int = Field(description="Candidate matches scored.")
    holes: int
    flips: int = Field(description="Faces flipped (for consistency and by match selection).")
    components_flipped: int
    nonmanifold_edges: int

    @classmethod
    def from_report(cls, report: RepairReport, mode: JobMode) -> JobSummary:
        verify = (report.input_verification or report.verification) if mode == "analyze" else report.verification
        accepted = sum(m.accepted for m in report.matches)
        return cls(
            repair_status=report.status,
            reason=report.reason,
            watertight=verify.watertight,
            manifold3d_ok=verify.manifold3d_ok,
            manifold3d_status=verify.manifold3d_status,
            volume=verify.volume,
            borders=report.topology.borders,
            matches=len(report.matches) if mode == "analyze" else accepted,
            matches_considered=len(report.matches),
            holes=len(report.holes),
            flips=report.topology.faces_flipped_for_consistency + report.selection.faces_flipped,
            components_flipped=len(report.selection.components_flipped),
            nonmanifold_edges=report.topology.nonmanifold_edges,
        )


class JobError(BaseModel):
    code: str = Field(description="timeout, memory_limit, worker_crash, worker_lost, invalid_mesh (and its "
                      "refinements empty_mesh, truncated_mesh, non_finite, unsupported_format), refused, "
                      "unverified, canceled, internal_error")
    message: str


class CallbackView(BaseModel):
    url: str
    status: Literal["pending", "delivered", "failed"]
    attempts: int
    next_attempt_at: datetime | None = Field(None, description="When the next delivery attempt is due (pending).")
    error: str | None = Field(None, description="The last attempt's failure, without network detail: refused by "
                              "address policy, connection failed, timed out, HTTP <status>.")


class JobLinks(BaseModel):
    self: str
    result: str | None = Field(None, description="Present once the job succeeded (repair and CSG jobs: a CSG "
                               "job's first operation).")
    results: dict[str, str] | None = Field(None, description="A succeeded CSG job's result per operation "
                                           "(union, intersection, difference: the ones it computed).")
    report: str | None = Field(None, description="Present once a report exists.")
    preview: str | None = Field(None, description="PNG, input (left) and result (right), the faces the repair "
                                "added coloured by kind; present once a repair job succeeded.")
    overlay: str | None = Field(None, description="GLB (glTF 2.0) of the result, one primitive per face kind "
                                "(original, stitch, hole, flipped, intersection); present once a repair job succeeded.")
    input: str = Field(description="The upload, as it was received.")
    events: str = Field(description="Server-sent events: status, stage and progress as they change, then the "
                        "finished job.")


class JobView(BaseModel):
    id: str
    status: JobStatus
    mode: JobMode
    stage: str | None = Field(description="Pipeline stage being run (running jobs) or the last one.")
    progress: float = Field(ge=0, le=1)
    formats: list[OutputFormat]
    options: dict[str, Any] = Field(description="The effective options, server defaults filled in.")
    upload: UploadView = Field(description="The upload (a CSG job: its first operand, size and sha256 of all "
                               "of them; see inputs).")
    inputs: list[UploadView] | None = Field(None, description="A CSG job's operands, in part order.")
    attempts: int = Field(description="Runs started (a job whose worker died is run again).")
    cancel_requested: bool
    created_at: datetime
    started_at: datetime | None
    finished_at: datetime | None
    expires_at: datetime | None = Field(None, description="When the finished job and its files are deleted "
                                        "(PRINTPREP_RETENTION_S after it finished).")
    timings: dict[str, float] = Field(description="queue_wait, run, and seconds per pipeline stage.")
    summary: JobSummary | None
    error: JobError | None
    callback: CallbackView | None
    links: JobLinks

    @classmethod
    def from_record(cls, rec: JobRecord) -> JobView:
        base = f"/v1/jobs/{rec.id}"
        return cls(
            id=rec.id, status=rec.status, mode=rec.mode, stage=rec.stage, progress=rec.progress,
            formats=list(rec.formats),
            options=rec.options, attempts=rec.attempts,
            inputs=[UploadView.from_input(item) for item in rec.inputs] if rec.mode == "csg" else None,
            cancel_requested=rec.cancel_requested,
            upload=UploadView(filename=rec.upload_filename, size=rec.upload_size, sha256=rec.upload_sha256,
                              content_type=rec.upload_content_type, format=rec.upload_format),
            created_at=_utc(rec.created_at), started_at=_ts(rec.started_at), finished_at=_ts(rec.finished_at),
            expires_at=_ts(rec.expires_at),
            timings=rec.timings,
            summary=JobSummary.model_validate(rec.summary) if rec.summary else None,
            error=JobError(code=rec.error_code, message=rec.error_message or rec.error_code)
            if rec.status in ("failed", "canceled") and rec.error_code else None,
            callback=CallbackView(url=redact_userinfo(rec.callback_url),
                                  status=rec.callback_status or "pending",  # type: ignore[arg-type]
                                  attempts=rec.callback_attempts, error=rec.callback_error,
                                  next_attempt_at=_ts(rec.callback_next_at)
                                  if rec.callback_status == "pending" and rec.finished else None)
            if rec.callback_url else None,
            links=JobLinks(self=base,
                           result=f"{base}/result{_first_op(rec)}" if rec.status == "succeeded"
                           and rec.mode != "analyze" else None,
                           results={op: f"{base}/result?op={op}" for op in csg_operations(rec)}
                           if rec.status == "succeeded" and rec.mode == "csg" else None,
                           report=f"{base}/report" if rec.has_report else None,
                           preview=f"{base}/preview" if "preview" in rec.artifacts else None,
                           overlay=f"{base}/overlay" if "overlay" in rec.artifacts else None,
                           input=f"{base}/input", events=f"{base}/events"),
        )


def csg_operations(rec: JobRecord) -> tuple[str, ...]:
    """The operations a CSG job computes, in download order (``all``: the three)."""
    op = rec.options.get("operation", "union")
    return CSG_OPERATIONS if op == "all" else (op,)


def _first_op(rec: JobRecord) -> str:
    """The query that names a CSG job's first result when it computed several (``all``)."""
    ops = csg_operations(rec) if rec.mode == "csg" else ()
    return f"?op={ops[0]}" if len(ops) > 1 else ""


def redact_userinfo(url: str) -> str:
    """The URL without ``user:pass@`` (refused at submit; records of older versions may have it)."""
    parts = urlsplit(url)
    if parts.username is None and parts.password is None:
        return url
    host = parts.netloc.rsplit("@", 1)[1]
    return urlunsplit(parts._replace(netloc=host))


def _ts(value: float | None) -> datetime | None:
    return _utc(value) if value is not None else None


_EPOCH = datetime(1970, 1, 1, tzinfo=UTC)


def _utc(value: float) -> datetime:
    """Epoch seconds as a UTC time, truncated (not rounded) to the microsecond: a job's own
    created_at, sent back as a list's created_after, then takes it in (and created_before leaves it out).
    Exactly: ``value * 1e6`` in floats rounds up past the microsecond for some values (49 of 2,000 just under one)."""
    return _EPOCH + timedelta(microseconds=math.floor(Fraction(value) * 1_000_000))
