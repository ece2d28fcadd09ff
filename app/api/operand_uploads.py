"""Receive the operands of a CSG job: a ``multipart/form-data`` body with two or more file parts.

The file parts are named ``file`` (repeated) or ``files``; every other part is an option field.
Each file part is received as a repair upload's ``file`` part is (:mod:`app.api.uploads`: its
own staging file, fed in blocks by a ``_Flusher``, its part headers bounded, its framing checked
by :func:`finish_upload`), and the parts' bytes together count against ``max_upload_bytes``:
a part may have whatever the parts before it left. The operands are hashed on the way in, so
the job's digests are known at submit (the worker's digest thread knows one input per job).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field

from fastapi import Request
from python_multipart.multipart import MultipartParser, parse_options_header

from app.core.blobs import BlobStore

from .errors import ApiError, MissingFile, TooManyUploads, Unprocessable, UnsupportedMediaType
from .uploads import (
    _MAX_FIELDS,
    _MULTIPART_ALLOWANCE,
    MAX_CONTENT_TYPE_CHARS,
    ReceivedUpload,
    UploadLimits,
    _chunks,
    _Flusher,
    _gate,
    _media_type,
    _MultipartSink,
    clean_filename,
    finish_upload,
    too_large,
)

FILE_PART_NAMES = ("file", "files")
MAX_OPERANDS = 16


@dataclass
class ReceivedOperands:
    """The file parts of a body received to its end, in part order, and its option fields."""

    uploads: list[ReceivedUpload]
    fields: dict[str, list[str]] = field(default_factory=dict)

    @property
    def size(self) -> int:
        return sum(u.staged.size for u in self.uploads)

    def digest(self) -> str:
        """One SHA-256 for the job: of the operands' digests, in order (after :func:`finish_operands`)."""
        return hashlib.sha256("\n".join(u.staged.sha256 or "" for u in self.uploads).encode()).hexdigest()

    def discard(self) -> None:
        for upload in self.uploads:
            upload.staged.discard()


class _OperandSink(_MultipartSink):
    """python-multipart callbacks: each file part to a staging file of its own, fields to ``fields``."""

    def __init__(self, blobs: BlobStore, limit: int):
        super().__init__(None)  # type: ignore[arg-type]  # no shared flusher: one per file part
        self.blobs = blobs
        self.limit = limit
        self.parts: list[tuple[_Flusher, ReceivedUpload]] = []

    def _used(self) -> int:
        return sum(f.staged.size + f.pending_size for f, _ in self.parts)

    def on_headers_finished(self) -> None:
        _, params = parse_options_header(self._headers.get(b"content-disposition", b""))
        name = params.get(b"name", b"").decode("utf-8", "replace")
        self._name = name
        if name not in FILE_PART_NAMES:
            if sum(map(len, self.fields.values())) >= _MAX_FIELDS:
                raise Unprocessable("too many form fields", code="invalid_request")
            return
        if len(self.parts) >= MAX_OPERANDS:
            raise Unprocessable(f"more than {MAX_OPERANDS} file parts", code="invalid_request")
        ctype = self._headers.get(b"content-type")
        content_type = _media_type(ctype.decode("latin-1")) if ctype else None
        if content_type is not None and len(content_type) > MAX_CONTENT_TYPE_CHARS:
            raise Unprocessable(f"file part {len(self.parts) + 1}'s Content-Type is longer than "
                                f"{MAX_CONTENT_TYPE_CHARS} characters", code="invalid_request")
        raw_name = params.get(b"filename")
        staged = self.blobs.stage(max(0, self.limit - self._used()), hashing=True)
        upload = ReceivedUpload(staged, content_type or "application/octet-stream",
                                clean_filename(raw_name.decode("utf-8", "replace")) if raw_name else None)
        self.parts.append((_Flusher(staged), upload))
        self._is_file = self.seen_file = True

    def on_part_data(self, data: bytes, start: int, end: int) -> None:
        if self._is_file:
            self.parts[-1][0].add(data[start:end])
        else:
            super().on_part_data(data, start, end)

    async def flush(self, force: bool = False) -> None:
        for flusher, _ in self.parts:
            await flusher.flush(force)

    async def abandon(self) -> None:
        for flusher, upload in self.parts:
            await flusher.abandon()
            upload.staged.discard()


async def receive_operands(request: Request, blobs: BlobStore, limit: int, *,
                           limits: UploadLimits = UploadLimits()) -> ReceivedOperands:
    """Stream every file part to staging, all but each one's last block; the caller owns the
    uploads afterwards, finishes them with :func:`finish_operands` and discards them."""
    media = _media_type(request.headers.get("content-type", ""))
    if media != "multipart/form-data":
        raise UnsupportedMediaType(f"unsupported content type {media or '(none)'!r}; a CSG job is "
                                   "multipart/form-data with two or more 'file' parts")
    length = request.headers.get("content-length")
    if length is not None and length.isdigit() and int(length) > limit + _MULTIPART_ALLOWANCE:
        raise too_large(limit)
    _, params = parse_options_header(request.headers.get("content-type", ""))
    boundary = params.get(b"boundary")
    if not boundary:
        raise Unprocessable("multipart/form-data without a boundary", code="invalid_request")
    gate = _gate(request)
    if gate.active >= limits.max_concurrent:
        raise TooManyUploads(f"{gate.active} uploads are being received (limit {limits.max_concurrent}); retry later",
                             headers={"Retry-After": str(limits.retry_after_s)})
    gate.active += 1
    sink = _OperandSink(blobs, limit)
    try:
        parser = MultipartParser(boundary, sink.callbacks())  # type: ignore[arg-type]
        body_bytes, cap = 0, limit + _MULTIPART_ALLOWANCE
        async for chunk in _chunks(request, limits.idle_timeout_s):
            body_bytes += len(chunk)
            if body_bytes > cap:  # the whole body counts, not only the file parts
                raise too_large(limit)
            try:
                parser.write(chunk)
            except ValueError as exc:  # python-multipart's MultipartParseError is a ValueError
                raise Unprocessable(f"malformed multipart body: {exc}", code="invalid_request") from exc
            if sink._used() > limit:
                raise too_large(limit)
            await sink.flush()
        parser.finalize()
        for flusher, upload in sink.parts:
            upload.tail = await flusher.settle_and_take()
            upload.zip_limits = limits.zip
        if sink._used() > limit:
            raise too_large(limit)
    except BaseException:
        await sink.abandon()
        raise
    finally:
        gate.active -= 1
    received = ReceivedOperands([upload for _, upload in sink.parts], sink.fields)
    if len(received.uploads) < 2:
        received.discard()
        raise MissingFile(f"a CSG job needs two or more file parts ('file' repeated, or 'files'); "
                          f"got {len(received.uploads)}")
    return received


def finish_operands(received: ReceivedOperands) -> None:
    """:func:`finish_upload` of every operand (blocking: in a worker thread); an error names the
    operand (its place in part order, and its filename)."""
    for index, upload in enumerate(received.uploads):
        try:
            finish_upload(upload)
        except ApiError as exc:
            exc.message = f"{operand_name(index, upload.filename)}: {exc.message}"
            exc.args = (exc.message,)
            raise


def operand_name(index: int, filename: str | None) -> str:
    """How messages name an operand: ``operand 2 (b.stl)``, counting from 1 in part order."""
    return f"operand {index + 1}" + (f" ({filename})" if filename else "")
