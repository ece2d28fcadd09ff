"""A job's other files: the upload as received, and a succeeded repair's preview PNG and overlay
GLB (drawn by the worker, ``worker/render``). Each is written once and never changes, so a
browser may keep it."""

from __future__ import annotations

from fastapi import APIRouter
from fastapi.responses import FileResponse

from app.core.jobs import JobRecord

from ..auth import OwnerDep
from ..deps import Services, ServicesDep, load_job
from ..errors import AnalyzeHasNoResult, ErrorBody, JobCanceled, JobFailed, PreviewUnavailable, ResultNotReady

router = APIRouter(prefix="/v1/jobs", tags=["jobs"])

IMMUTABLE = {"Cache-Control": "private, max-age=31536000, immutable"}  # job ids are never reused


def _errors(*statuses: int) -> dict[int | str, dict]:
    return {s: {"model": ErrorBody} for s in statuses}


def _picture(services: Services, rec: JobRecord, name: str) -> None:
    """Raise unless the job has the picture ``name`` (preview or overlay)."""
    if rec.mode == "analyze":
        raise AnalyzeHasNoResult(f"an analyze job changes nothing and has no {name}")
    if not rec.finished:
        raise ResultNotReady(f"the job is {rec.status}; poll /v1/jobs/{rec.id}",
                             headers={"Retry-After": str(services.settings.retry_after_s)})
    if rec.status == "failed":
        raise JobFailed(f"the job failed ({rec.error_code}); it has no {name}")
    if rec.status == "canceled":
        raise JobCanceled(f"the job was canceled; it has no {name}")
    if name not in rec.artifacts:
        raise PreviewUnavailable(f"this job has no {name} (pictures turned off, or drawing it failed)")


@router.get(
    "/{job_id}/preview", summary="The preview PNG: input (left) and result (right), additions coloured by kind",
    response_class=FileResponse,
    responses={200: {"content": {"image/png": {"schema": {"type": "string", "format": "binary"}}},
                     "description": "PNG, 2:1, transparent background; stitches magenta, hole fills orange, "
                                    "flipped faces blue, intersection cuts green on grey"},
               **_errors(401, 404, 409)},
)
def get_preview(job_id: str, services: ServicesDep, owner: OwnerDep) -> FileResponse:
    rec = load_job(services, owner, job_id)
    _picture(services, rec, "preview")
    return FileResponse(services.blobs.preview_path(rec.id), media_type="image/png", headers=IMMUTABLE)


@router.get(
    "/{job_id}/overlay", summary="The result as GLB, one primitive per face kind (the overlay)",
    response_class=FileResponse,
    responses={200: {"content": {"model/gltf-binary": {"schema": {"type": "string", "format": "binary"}}},
                     "description": "glTF 2.0 binary: nodes and materials named original, stitch, hole, flipped, "
                                    "intersection (those present), sharing one vertex buffer"},
               **_errors(401, 404, 409)},
)
def get_overlay(job_id: str, services: ServicesDep, owner: OwnerDep) -> FileResponse:
    rec = load_job(services, owner, job_id)
    _picture(services, rec, "overlay")
    stem = (rec.upload_filename or "mesh").rsplit(".", 1)[0] or "mesh"
    return FileResponse(services.blobs.overlay_path(rec.id), media_type="model/gltf-binary",
                        filename=f"{stem}.overlay.glb", headers=IMMUTABLE)


@router.get(
    "/{job_id}/input", summary="The upload, as it was received", response_class=FileResponse,
    responses={200: {"content": {"application/octet-stream": {"schema": {"type": "string", "format": "binary"}}},
                     "description": "The uploaded mesh, with the media type it was sent as"},
               **_errors(401, 404)},
)
def get_input(job_id: str, services: ServicesDep, owner: OwnerDep) -> FileResponse:
    rec = load_job(services, owner, job_id)
    path = services.blobs.input_path(rec.id, rec.upload_format)
    return FileResponse(path, media_type=rec.upload_content_type, headers=IMMUTABLE,
                        filename=rec.upload_filename or path.name)
