"""/v1/csg: submit a CSG job (union, intersection, difference of two or more solids, or all three).

Thin, as /v1/jobs is: validate, stream the operands to staging, record, enqueue, answer. The job
is polled, downloaded and deleted under /v1/jobs/{id} like any other; its result takes ``?op=``
(``app.api.csg_results``), its report is the worker's ``CsgReport``.
"""

from __future__ import annotations

import logging
from typing import Annotated, Any, get_args

from anyio import to_thread
from fastapi import APIRouter, Query, Request, Response
from pydantic import BaseModel, ConfigDict, ValidationError

from app.core import metrics
from app.core.jobs import InputFile, JobRecord, NewJob
from app.core.views import JobView
from worker.repair.params import OutputFormat
from worker.repair.report import CsgOperation

from ..auth import OwnerDep
from ..deps import Services, ServicesDep
from ..errors import InvalidOption
from ..operand_uploads import ReceivedOperands, finish_operands, receive_operands
from ..schemas import CallbackUrl
from ..uploads import UploadLimits
from .jobs import _accepted, _errors, admit, enqueue_accepted

log = logging.getLogger(__name__)
router = APIRouter(prefix="/v1/csg", tags=["csg"])

class CsgOptions(BaseModel):
    """What a client asks of a CSG job: query parameters, or multipart fields beside the file parts."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    op: CsgOperation = "union"
    formats: tuple[OutputFormat, ...] = ()
    callback_url: CallbackUrl | None = None


_CSG_BODY = {
    "requestBody": {
        "required": True,
        "description": "Two or more solids as file parts named `file` (repeated) or `files`, in operand order "
                       "(difference: the first minus the rest); options may be form fields too.",
        "content": {"multipart/form-data": {"schema": {
            "type": "object", "required": ["file"],
            "properties": {
                "file": {"type": "array", "items": {"type": "string", "format": "binary"}, "minItems": 2},
                "files": {"type": "array", "items": {"type": "string", "format": "binary"}},
                "op": {"type": "string", "enum": list(get_args(CsgOperation))},
                "format": {"type": "array", "items": {"type": "string", "enum": list(get_args(OutputFormat))}},
                "callback_url": {"type": "string", "format": "uri"},
            },
        }}},
    }
}


@router.post(
    "", status_code=202, response_model=JobView, openapi_extra=_CSG_BODY,
    summary="Submit two or more solids for a boolean (union, intersection, difference, or all three)",
    description="The job is then polled, downloaded (`/result?op=`), reported (a `CsgReport`) and deleted under "
                "`/v1/jobs/{id}`; `callback_url` is POSTed the finished job as for a repair (see `submit_job`'s "
                "callbacks).",
    responses={202: _accepted("queued_csg"),
               **_errors(401, 413, 415, 422, 429, 503, 507)},
)
async def submit_csg(
    request: Request,
    response: Response,
    services: ServicesDep,
    owner: OwnerDep,
    op: Annotated[CsgOperation | None, Query(
        description="union, intersection, difference (the first minus the rest, in part order), or all "
                    "(the three from one pass; download each with /result?op=). Default union")] = None,
    format: Annotated[list[OutputFormat] | None, Query(
        description="Output format(s) of every result, repeatable; the first is the default download")] = None,
    callback_url: Annotated[str | None, Query(description="POSTed the job when it finishes (see `callbacks`)")] = None,
) -> JobView:
    settings = services.settings
    await admit(services, owner)
    given = {k: v for k, v in {"op": op, "formats": format, "callback_url": callback_url}.items() if v is not None}
    received = await receive_operands(request, services.blobs, settings.max_upload_bytes,
                                      limits=UploadLimits.from_settings(settings))
    try:
        options = _options(given, received.fields)
        rec = await to_thread.run_sync(_accept, services, owner, options, received)
    finally:
        received.discard()  # adopted (moved) when accepted; otherwise not wanted
    response.headers["Location"] = f"/v1/jobs/{rec.id}"
    response.headers["Retry-After"] = str(settings.retry_after_s)
    return JobView.from_record(rec)


def _options(query: dict[str, Any], fields: dict[str, list[str]]) -> CsgOptions:
    merged = dict(query)
    for name, values in fields.items():  # multipart fields override query parameters
        key = "formats" if name == "format" else name
        merged[key] = [v for value in values for v in value.split(",")] if key == "formats" else values[-1]
    try:
        return CsgOptions.model_validate(merged)
    except ValidationError as exc:
        raise InvalidOption("; ".join(f"{'.'.join(map(str, e['loc']))}: {e['msg']}" for e in exc.errors())) from None


def _accept(services: Services, owner: str, options: CsgOptions, received: ReceivedOperands) -> JobRecord:
    """The end of a submit, in one worker-thread hop: every operand's last block and framing, the
    record, the operands moved into place, the id enqueued."""
    finish_operands(received)
    settings = services.settings
    inputs = tuple(InputFile(u.filename, u.staged.size, u.staged.sha256, u.format, u.content_type)  # type: ignore[arg-type]
                   for u in received.uploads)
    first = inputs[0]
    job = NewJob(
        owner=owner, mode="csg", formats=tuple(dict.fromkeys(options.formats or (settings.default_format,))),
        options={"operation": options.op, "params": settings.repair.model_dump(mode="json")},
        upload_size=received.size, upload_sha256=received.digest(), upload_format=first.format,
        upload_content_type=first.content_type, upload_filename=first.filename,
        callback_url=str(options.callback_url) if options.callback_url else None, inputs=inputs,
    )
    rec, _ = services.store.create(job, counters={(metrics.UPLOAD_BYTES, ""): job.upload_size,
                                                  (metrics.UPLOADS, ""): len(inputs)})
    for index, (upload, given) in enumerate(zip(received.uploads, inputs, strict=True)):
        target = services.blobs.operand_path(rec.id, index, given.format)
        target.parent.mkdir(parents=True, exist_ok=True)
        upload.staged.path.replace(target)
    enqueue_accepted(services, rec.id)
    return rec
