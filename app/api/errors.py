"""API errors: each class carries its stable ``code`` and HTTP ``status``; one handler maps them.

Every error body is ``{"code": …, "message": …}``. Routes raise; they never build error
responses themselves. :data:`ERROR_CODES` (the enum of ``ErrorBody.code`` in openapi.yaml) is
read off this tree, so the documented codes cannot drift from the raised ones.

    ApiError                     500 internal_error
    ├── Unauthorized             401 unauthorized
    ├── NotFound                 404 not_found            (no such route)
    ├── JobNotFound              404 job_not_found
    ├── MethodNotAllowed         405 method_not_allowed
    ├── Conflict                 409 conflict
    │   ├── ResultNotReady       409 result_not_ready     job queued or running
    │   ├── JobFailed            409 job_failed           failed jobs have no result
    │   ├── JobCanceled          409 job_canceled
    │   ├── AnalyzeHasNoResult   409 analyze_has_no_result
    │   ├── FormatNotRequested   409 format_not_requested
    │   ├── ReportUnavailable    409 report_unavailable
    │   ├── PreviewUnavailable   409 preview_unavailable  a succeeded repair without its preview or overlay
    │   └── IdempotencyKeyReused 409 idempotency_key_reused
    ├── BodyTimeout              408 body_timeout         the upload sent nothing for body_idle_timeout_s
    ├── UploadTooLarge           413 upload_too_large
    ├── UnsupportedMediaType     415 unsupported_media_type
    ├── Unprocessable            422 invalid_request
    │   ├── InvalidOption        422 invalid_option
    │   ├── MissingFile          422 missing_file
    │   ├── EmptyUpload          422 empty_upload
    │   └── NotAMesh             422 not_a_mesh  (and its refinements: invalid_stl, invalid_3mf, invalid_obj,
    │                                            invalid_ply, invalid_off, empty_mesh)
    ├── QueueFull                429 queue_full
    │   └── QuotaExceeded        429 quota_exceeded       the key's queued jobs or stored bytes
    ├── Unavailable              503 unavailable
    │   └── TooManyUploads       503 too_many_uploads     max_concurrent_uploads being received
    └── InsufficientStorage      507 insufficient_storage  (the data dir is full)
"""

from __future__ import annotations

import logging
from typing import Any, ClassVar

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import BaseModel, ConfigDict, Field
from starlette.exceptions import HTTPException as StarletteHTTPException

log = logging.getLogger(__name__)


class ApiError(Exception):
    status: ClassVar[int] = 500
    code: ClassVar[str] = "internal_error"
    refinements: ClassVar[tuple[str, ...]] = ()  # per-instance codes a raise may give instead of ``code``

    def __init__(self, message: str, *, code: str | None = None, headers: dict[str, str] | None = None):
        super().__init__(message)
        self.message = message
        if code is not None:
            self.code = code  # type: ignore[misc]  # a per-instance refinement (e.g. invalid_stl)
        self.headers = headers or {}


class Unauthorized(ApiError):
    status, code = 401, "unauthorized"


class NotFound(ApiError):
    status, code = 404, "not_found"


class JobNotFound(NotFound):
    code = "job_not_found"


class MethodNotAllowed(ApiError):
    status, code = 405, "method_not_allowed"


class Conflict(ApiError):
    status, code = 409, "conflict"


class ResultNotReady(Conflict):
    code = "result_not_ready"


class JobFailed(Conflict):
    code = "job_failed"


class JobCanceled(Conflict):
    code = "job_canceled"


class AnalyzeHasNoResult(Conflict):
    code = "analyze_has_no_result"


class FormatNotRequested(Conflict):
    code = "format_not_requested"


class ReportUnavailable(Conflict):
    code = "report_unavailable"


class PreviewUnavailable(Conflict):
    code = "preview_unavailable"


class IdempotencyKeyReused(Conflict):
    code = "idempotency_key_reused"


class BodyTimeout(ApiError):
    status, code = 408, "body_timeout"


class UploadTooLarge(ApiError):
    status, code = 413, "upload_too_large"


class UnsupportedMediaType(ApiError):
    status, code = 415, "unsupported_media_type"


class Unprocessable(ApiError):
    status, code = 422, "invalid_request"


class InvalidOption(Unprocessable):
    code = "invalid_option"


class MissingFile(Unprocessable):
    code = "missing_file"


class EmptyUpload(Unprocessable):
    code = "empty_upload"


class NotAMesh(Unprocessable):
    code = "not_a_mesh"
    refinements = ("invalid_stl", "invalid_3mf", "invalid_obj", "invalid_ply", "invalid_off", "empty_mesh")


class QueueFull(ApiError):
    status, code = 429, "queue_full"


class QuotaExceeded(QueueFull):
    code = "quota_exceeded"


class Unavailable(ApiError):
    status, code = 503, "unavailable"


class TooManyUploads(Unavailable):
    code = "too_many_uploads"


class InsufficientStorage(ApiError):
    status, code = 507, "insufficient_storage"


def _error_codes(root: type[ApiError] = ApiError) -> list[str]:
    codes = [root.code, *root.refinements]
    for sub in root.__subclasses__():
        codes.extend(_error_codes(sub))
    return list(dict.fromkeys(codes))


ERROR_CODES: tuple[str, ...] = tuple(_error_codes())
"""Every ``code`` an error body can carry (the tree above, refinements included)."""


def _enum_codes(schema: dict[str, Any]) -> None:
    schema["properties"]["code"]["enum"] = list(ERROR_CODES)


class ErrorBody(BaseModel):
    model_config = ConfigDict(json_schema_extra=_enum_codes)  # type: ignore[typeddict-item]

    code: str = Field(description="Stable, machine-readable error code (one of the enum; see the API section of "
                                  "the README for which status answers which).",
                      examples=["job_not_found"])
    message: str = Field(description="What is wrong, for a human.", examples=["no job '0b9e…'"])


def error_response(status: int, code: str, message: str, headers: dict[str, str] | None = None) -> JSONResponse:
    return JSONResponse(ErrorBody(code=code, message=message).model_dump(), status_code=status, headers=headers)


def install_error_handlers(app: FastAPI) -> None:
    """Map every failure to ``{"code", "message"}``: our ApiErrors, request validation, routing, crashes."""

    @app.exception_handler(ApiError)
    async def _api_error(request: Request, exc: ApiError) -> JSONResponse:
        return error_response(exc.status, exc.code, exc.message, exc.headers)

    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError) -> JSONResponse:
        parts = []
        for err in exc.errors():
            where = ".".join(str(p) for p in err.get("loc", ()) if p not in ("query", "header", "path", "body"))
            parts.append(f"{where}: {err.get('msg')}" if where else str(err.get("msg")))
        return error_response(422, InvalidOption.code, "; ".join(parts) or "invalid request")

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        codes = {404: NotFound.code, 405: MethodNotAllowed.code}
        fallback = Unprocessable.code if 400 <= exc.status_code < 500 else ApiError.code
        return error_response(exc.status_code, codes.get(exc.status_code, fallback),
                              str(exc.detail), getattr(exc, "headers", None))

    @app.exception_handler(Exception)
    async def _crash(request: Request, exc: Exception) -> JSONResponse:
        log.exception("unhandled error on %s %s", request.method, request.url.path)
        return error_response(500, ApiError.code, "internal error; see the server log")
