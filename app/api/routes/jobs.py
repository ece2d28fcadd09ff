"""/v1/jobs: submit, poll, list, download, cancel/delete. Thin: validate, store, record, enqueue, answer."""

from __future__ import annotations

import hashlib
import json
import logging
from datetime import UTC, datetime
from typing import Annotated, Any, Literal

from anyio import to_thread
from fastapi import APIRouter, Header, Query, Request, Response
from fastapi.responses import FileResponse
from pydantic import ValidationError

from app.core import metrics
from app.core.formats import FORMATS, UPLOAD_MEDIA_TYPES
from app.core.jobs import InvalidCursor, JobFilter, JobRecord, JobStatus, NewJob, RepairMode
from app.core.settings import Settings
from worker.repair.params import MAX_SOLIDIFY_MM, OutputFormat, Solidify
from worker.repair.report import CsgReport, RepairReport

from .. import examples
from ..auth import OwnerDep
from ..conditional import json_response
from ..csg_results import csg_result
from ..deps import Services, ServicesDep, load_job, read_job
from ..errors import (
    AnalyzeHasNoResult,
    ErrorBody,
    FormatNotRequested,
    IdempotencyKeyReused,
    InvalidOption,
    JobCanceled,
    JobFailed,
    QueueFull,
    QuotaExceeded,
    ReportUnavailable,
    ResultNotReady,
    Unavailable,
)
from ..schemas import JobList, JobOptions, JobView
from ..uploads import ReceivedUpload, UploadLimits, finish_upload, receive_upload

log = logging.getLogger(__name__)
router = APIRouter(prefix="/v1/jobs", tags=["jobs"])
CsgResultOperation = Literal["union", "intersection", "difference"]



def _errors(*statuses: int) -> dict[int | str, dict[str, Any]]:
    return {s: {"model": ErrorBody, "content": {"application/json": {"example": examples.ERRORS[s]}}}
            for s in statuses}


def _job_example(*names: str) -> dict[str, Any]:
    return {"application/json": {"examples": {
        n: {"value": getattr(examples, f"{n.upper()}_JOB")} for n in names}}}


def _accepted(example: str) -> dict[str, Any]:
    """The documented 202 of a submit: the queued job, its Location and when to poll."""
    return {"headers": {"Location": {"schema": {"type": "string"}}, "Retry-After": {"schema": {"type": "integer"}}},
            "content": _job_example(example)}


# The completion callback (worker/callbacks.py), documented under the submit's `callbacks`.
callbacks = APIRouter()


@callbacks.post("{$request.query.callback_url}", status_code=204, operation_id="job_finished", summary="The finished job, POSTed to callback_url",
                description="Sent once the job is succeeded, failed or canceled; the body is the job as "
                            "`GET /v1/jobs/{id}` returns it. Any 2xx acknowledges it; otherwise it is retried with "
                            "exponential backoff, and the outcome is recorded under the job's `callback`.",
                openapi_extra={"requestBody": {"content": {"application/json": {
                    "examples": {"succeeded": {"value": examples.SUCCEEDED_JOB}}}}}})
def job_finished(body: JobView) -> None:  # pragma: no cover - documentation only
    """Never served: the shape of the request the worker sends."""


def _view(rec: JobRecord, response: Response, retry_after: int) -> JobView:
    """The job, with Retry-After while it is queued or running (when to poll again)."""
    if not rec.finished:
        response.headers["Retry-After"] = str(retry_after)
    return JobView.from_record(rec)


_UPLOAD_BODY = {
    "requestBody": {
        "required": True,
        "description": "The mesh: a multipart form with a `file` part (options may be form fields too), "
                       "or the raw file as the body.",
        "content": {
            "multipart/form-data": {"schema": {
                "type": "object", "required": ["file"],
                "properties": {"file": {"type": "string", "format": "binary"}},
                "additionalProperties": {"type": "string"},
            }},
            **{media: {"schema": {"type": "string", "format": "binary"}} for media in sorted(UPLOAD_MEDIA_TYPES)},
        },
    }
}


@router.post(
    "", status_code=202, response_model=JobView, openapi_extra=_UPLOAD_BODY,
    summary="Submit a mesh for repair (or analysis)", callbacks=callbacks.routes,
    responses={202: _accepted("queued"),
               **_errors(401, 409, 413, 415, 422, 429, 503, 507)},
)
async def submit_job(
    request: Request,
    response: Response,
    services: ServicesDep,
    owner: OwnerDep,
    mode: Annotated[RepairMode, Query(description="repair, or analyze: detection only, changes nothing")] = "repair",
    format: Annotated[list[OutputFormat] | None, Query(
        description="Output format(s), repeatable; the first is the default download")] = None,
    epsilon: Annotated[float | None, Query(gt=0, description="Voting threshold ε, mm (default: estimated)",
                                           examples=[0.3])] = None,
    discretization: Annotated[float | None, Query(gt=0, description="Border step, mm (default 0.1)")] = None,
    fill_holes: Annotated[bool | None, Query(description="Triangulate remaining holes (default true)")] = None,
    remove_intersections: Annotated[bool | None, Query(
        description="Cut away crossing faces and merge overlapping shells into their union (default true; false turns it off)")] = None,
    max_mismatches: Annotated[int | None, Query(ge=0)] = None,
    min_votes: Annotated[int | None, Query(ge=1)] = None,
    min_score: Annotated[float | None, Query(ge=0)] = None,
    solidify: Annotated[Solidify | None, Query(
        description="Make an input the repair refuses (open sheet, soup) or cannot verify into a solid, on request: "
                    "thicken (by thickness, half each side, border rounded) or wrap (the surface at wrap_distance "
                    "around everything, cavities filled). Default none: refuse. Applied only then; the report's "
                    "solidify says whether and how far the surface moved")] = None,
    thickness: Annotated[float | None, Query(gt=0, le=MAX_SOLIDIFY_MM, description="solidify=thicken: total "
                                             "thickness, mm (default 1 % of the bounding-box diagonal)",
                                             examples=[1.0])] = None,
    wrap_distance: Annotated[float | None, Query(gt=0, le=MAX_SOLIDIFY_MM, description="solidify=wrap: distance "
                                                 "from the input, mm (default 0.5 % of the bounding-box diagonal)")] = None,
    solidify_resolution: Annotated[float | None, Query(gt=0, le=MAX_SOLIDIFY_MM, description="Level-set lattice "
                                                       "spacing, mm (default: the offset / 2, within a budget)")] = None,
    filename: Annotated[str | None, Query(
        max_length=1024, examples=["bracket.stl"],
        description="A raw-body upload's name (or send Content-Disposition: attachment; filename=…); the "
                    "result's download name follows it. Informational: it never reaches the filesystem")] = None,
    callback_url: Annotated[str | None, Query(description="POSTed the job when it finishes (see `callbacks`)",
                                              examples=["https://farm.example/printprep/done"])] = None,
    idempotency_key: Annotated[str | None, Header(
        alias="Idempotency-Key", max_length=255, examples=["batch-7/bracket.stl"],
        description="A retry with the same key and upload returns the same job")] = None,
) -> JobView:
    settings = services.settings
    await admit(services, owner)
    given: dict[str, Any] = {k: v for k, v in {
        "mode": mode, "formats": format, "epsilon": epsilon, "discretization": discretization,
        "fill_holes": fill_holes, "remove_intersections": remove_intersections, "max_mismatches": max_mismatches, "min_votes": min_votes,
        "min_score": min_score, "solidify": solidify, "thickness": thickness, "wrap_distance": wrap_distance,
        "solidify_resolution": solidify_resolution, "callback_url": callback_url}.items() if v is not None}

    # The digest is needed now only to compare a retried submission; otherwise the worker
    # hashes the file when it takes the job, and the submit spends no CPU on it.
    upload = await receive_upload(request, services.blobs, settings.max_upload_bytes,
                                  hashing=idempotency_key is not None, limits=UploadLimits.from_settings(settings))
    try:
        options = _options(given, upload.fields)
        rec, replayed = await to_thread.run_sync(_accept, services, owner, options, upload, idempotency_key)
    finally:
        upload.staged.discard()  # adopted (moved) when accepted; otherwise not wanted
    if replayed:
        response.headers["Idempotent-Replayed"] = "true"
    response.headers["Location"] = f"/v1/jobs/{rec.id}"
    return _view(rec, response, settings.retry_after_s)


async def admit(services: Services, owner: str) -> None:
    """429 when the queue is full or the key is over its quotas, before a byte of the body is read."""
    settings, store = services.settings, services.store
    # On SQLite inline, cheaper than a thread hop (bench/README.md).
    queued = store.count_queued(on_loop=True) if store.inline_reads else await to_thread.run_sync(store.count_queued)
    if queued >= settings.max_queue_depth:
        raise QueueFull(f"{queued} jobs are waiting (limit {settings.max_queue_depth}); retry later",
                        headers={"Retry-After": str(settings.queue_full_retry_after_s)})
    if settings.api_keys:  # per-key quotas: one key cannot fill the queue or the disk for the others
        _check_quota(settings, *(await to_thread.run_sync(store.owner_usage, owner)))


def _check_quota(settings: Settings, queued: int, stored_bytes: int) -> None:
    headers = {"Retry-After": str(settings.quota_retry_after_s)}
    if queued >= settings.max_queued_per_key:
        raise QuotaExceeded(f"this key has {queued} jobs queued (limit {settings.max_queued_per_key}); retry later",
                            headers=headers)
    if stored_bytes >= settings.max_stored_bytes_per_key:
        raise QuotaExceeded(f"this key stores {stored_bytes} bytes of uploads (limit "
                            f"{settings.max_stored_bytes_per_key}); delete finished jobs or retry later", headers=headers)


def _options(query: dict[str, Any], fields: dict[str, list[str]]) -> JobOptions:
    merged = dict(query)
    for name, values in fields.items():  # multipart fields override query parameters
        key = "formats" if name == "format" else name
        merged[key] = [v for value in values for v in value.split(",")] if key == "formats" else values[-1]
    try:
        return JobOptions.model_validate(merged)
    except ValidationError as exc:
        raise InvalidOption("; ".join(f"{'.'.join(map(str, e['loc']))}: {e['msg']}" for e in exc.errors())) from None


def _accept(services: Services, owner: str, options: JobOptions, upload: ReceivedUpload,
            key: str | None) -> tuple[JobRecord, bool]:
    """The end of a submit, in one worker-thread hop: the upload's last block and framing, then
    the record, the file moved into place and the id enqueued."""
    finish_upload(upload)
    return _register(services, _new_job(services, owner, options, upload, key), upload)


def _new_job(services: Services, owner: str, options: JobOptions, upload: ReceivedUpload, key: str | None) -> NewJob:
    settings = services.settings
    assert upload.format is not None, "finish_upload() first"
    fingerprint = None
    if key is not None:
        client = options.model_dump(mode="json", exclude_defaults=True)
        fingerprint = hashlib.sha256(
            f"{upload.staged.sha256}|{json.dumps(client, sort_keys=True)}".encode()).hexdigest()
    formats = () if options.mode == "analyze" else tuple(dict.fromkeys(options.formats or (settings.default_format,)))
    return NewJob(
        owner=owner, mode=options.mode, formats=formats,
        options={"params": options.params(settings.repair).model_dump(mode="json")},
        upload_size=upload.staged.size, upload_sha256=upload.staged.sha256, upload_format=upload.format,
        upload_content_type=upload.content_type, upload_filename=upload.filename,
        idempotency_key=key, fingerprint=fingerprint,
        callback_url=str(options.callback_url) if options.callback_url else None,
    )


def _register(services: Services, job: NewJob, upload: ReceivedUpload) -> tuple[JobRecord, bool]:
    """Create the record and count the upload (one transaction), move the upload into place and
    enqueue the id (one thread hop).

    Returns (record, replayed): an Idempotency-Key seen before with the same upload and options
    returns the earlier job; with another, 409.
    """
    rec, created = services.store.create(job, counters={(metrics.UPLOAD_BYTES, ""): job.upload_size,
                                                        (metrics.UPLOADS, ""): 1})
    if not created:
        if rec.fingerprint != job.fingerprint:
            raise IdempotencyKeyReused("this Idempotency-Key was used for a different submission")
        return rec, True
    services.blobs.adopt_upload(upload.staged.path, rec.id, rec.upload_format)
    enqueue_accepted(services, rec.id)
    return rec, False


def enqueue_accepted(services: Services, job_id: str) -> None:
    """Enqueue a job whose record and files are in place; if the queue fails, undo both (503)."""
    try:
        services.queue.enqueue(job_id)
    except Exception:
        log.exception("enqueue of job %s failed", job_id)
        services.store.cancel(job_id)
        services.store.delete(job_id)
        services.blobs.delete_job(job_id)
        raise Unavailable("the queue is unreachable; retry later",
                          headers={"Retry-After": str(services.settings.queue_full_retry_after_s)}) from None


_CONDITIONAL = {"ETag": {"schema": {"type": "string"}, "description": "Send as If-None-Match to poll: 304 while "
                                                                      "nothing changed"}}
_NOT_MODIFIED: dict[int | str, dict[str, Any]] = {304: {"description": "Not modified: the ETag sent in If-None-Match is current (no body)"}}


@router.get("", response_model=JobList, summary="List jobs, newest first, with totals per status",
            responses={200: {"headers": _CONDITIONAL}, **_NOT_MODIFIED, **_errors(401, 422)})
def list_jobs(
    request: Request,
    services: ServicesDep,
    owner: OwnerDep,
    status: Annotated[list[JobStatus] | None, Query(description="Only jobs in this status (repeatable: any of them)")] = None,
    created_after: Annotated[datetime | None, Query(description="Only jobs created at or after this time (ISO 8601)")] = None,
    created_before: Annotated[datetime | None, Query(description="Only jobs created before this time (ISO 8601)")] = None,
    limit: Annotated[int, Query(ge=1, le=200)] = 50,
    cursor: Annotated[str | None, Query(description="next_cursor of the previous page")] = None,
) -> Response:
    where = JobFilter(tuple(dict.fromkeys(status or ())), _epoch(created_after), _epoch(created_before))
    try:
        page = services.store.list_jobs(owner=owner, limit=limit, cursor=cursor, where=where)
    except InvalidCursor as exc:
        raise InvalidOption(str(exc)) from None
    totals = services.store.count_by_status(owner=owner, where=where)
    body = JobList(items=[JobView.from_record(r) for r in page.items], next_cursor=page.next_cursor,
                   totals=totals)  # type: ignore[arg-type]
    return json_response(body, request)


def _epoch(value: datetime | None) -> float | None:
    if value is None:
        return None
    return (value if value.tzinfo else value.replace(tzinfo=UTC)).timestamp()  # naive times are UTC


@router.get("/{job_id}", response_model=JobView, summary="A job's status, progress, summary and links",
            responses={200: {"headers": {"Retry-After": {"schema": {"type": "integer"}}, **_CONDITIONAL},
                             "content": _job_example("queued", "succeeded", "failed")},
                       **_NOT_MODIFIED, **_errors(401, 404)})
async def get_job(job_id: str, request: Request, services: ServicesDep, owner: OwnerDep) -> Response:
    rec = await read_job(services, owner, job_id)
    retry = {} if rec.finished else {"Retry-After": str(services.settings.retry_after_s)}
    return json_response(JobView.from_record(rec), request, retry)


def _no_result(rec: JobRecord, retry_after: int, what: str) -> Exception:
    if not rec.finished:
        return ResultNotReady(f"the job is {rec.status}; poll /v1/jobs/{rec.id}",
                              headers={"Retry-After": str(retry_after)})
    if rec.status == "failed":
        return JobFailed(f"the job failed ({rec.error_code}: {rec.error_message}); it has no {what}")
    return JobCanceled(f"the job was canceled; it has no {what}")


@router.get(
    "/{job_id}/result", summary="Download the repaired mesh",
    response_class=FileResponse,
    responses={200: {"content": {m: {"schema": {"type": "string", "format": "binary"}}
                                 for m in dict.fromkeys(f.media_type for f in FORMATS.values())},
                     "description": "The repaired mesh, as an attachment"},
               **_errors(401, 404, 409)},
)
def get_result(
    job_id: str, services: ServicesDep, owner: OwnerDep,
    format: Annotated[OutputFormat | None, Query(description="One of the job's formats (default: its first)")] = None,
    op: Annotated[CsgResultOperation | None, Query(
        description="A CSG job's operation (required after op=all; default: the one it computed)")] = None,
) -> FileResponse:
    rec = load_job(services, owner, job_id)
    if rec.mode == "analyze":
        raise AnalyzeHasNoResult("an analyze job changes nothing and has no result; fetch its report")
    if rec.status != "succeeded":
        raise _no_result(rec, services.settings.retry_after_s, "result")
    if rec.mode == "csg":
        operation, fmt = csg_result(rec, op, format)
        stem = (rec.upload_filename or "mesh").rsplit(".", 1)[0] or "mesh"
        return FileResponse(services.blobs.csg_result_path(rec.id, operation, fmt), media_type=FORMATS[fmt].media_type,
                            filename=f"{stem}.{operation}.{FORMATS[fmt].extension}")
    fmt = format or rec.formats[0]
    if fmt not in rec.formats:
        raise FormatNotRequested(f"the job was asked for {', '.join(rec.formats)}, not {fmt}")
    stem = (rec.upload_filename or "mesh").rsplit(".", 1)[0] or "mesh"
    return FileResponse(services.blobs.result_path(rec.id, fmt), media_type=FORMATS[fmt].media_type,
                        filename=f"{stem}.repaired.{FORMATS[fmt].extension}")


@router.get(
    "/{job_id}/report", summary="The pipeline's JSON report (matches, holes, flips, verification)",
    description="A repair or analyze job's `RepairReport`; a CSG job's `CsgReport` (`kind: csg`).",
    response_class=FileResponse,
    responses={200: {"model": RepairReport | CsgReport, "content": {"application/json": {}}},
               **_errors(401, 404, 409)},
)
def get_report(job_id: str, services: ServicesDep, owner: OwnerDep) -> FileResponse:
    rec = load_job(services, owner, job_id)
    if not rec.has_report:
        if not rec.finished:
            raise _no_result(rec, services.settings.retry_after_s, "report")
        raise ReportUnavailable(f"the job ended {rec.status} ({rec.error_code}) without a report")
    return FileResponse(services.blobs.report_path(rec.id), media_type="application/json")


@router.delete(
    "/{job_id}", summary="Cancel a queued or running job (202), or delete a finished one (204)",
    status_code=202, response_model=JobView, name="cancel_job",
    responses={204: {"description": "Deleted with its files"}, **_errors(401, 404)},
)
def delete_job(job_id: str, response: Response, services: ServicesDep, owner: OwnerDep) -> Response | JobView:
    rec = load_job(services, owner, job_id)
    if rec.finished:
        services.store.delete(rec.id)
        services.blobs.delete_job(rec.id)
        return Response(status_code=204)
    canceled = services.store.cancel(rec.id) or rec
    return _view(canceled, response, services.settings.retry_after_s)
