"""Receive an upload: stream the request body to a staging file, never holding it in memory.

Two request shapes:

- a raw body whose Content-Type is a mesh media type (``model/stl``, ``application/sla``,
  ``model/3mf``, ``model/obj``) or ``application/octet-stream`` (sniffed);
- ``multipart/form-data`` with a ``file`` part and optional option fields, parsed as it
  streams (python-multipart's push parser), the file part going straight to disk.

Bytes are counted on the way, and hashed (SHA-256) when the caller asks (an Idempotency-Key
needs the digest before the answer; otherwise the worker hashes the file when it takes the
job, off the submit path); passing the size limit stops the transfer, removes the partial
file and answers 413 — multipart bytes outside the ``file`` part count too, beyond a small
allowance. Every bound is a setting (:class:`UploadLimits`): a body that sends nothing for
``body_idle_timeout_s`` is cut off (408), an API process receives at most
``max_concurrent_uploads`` at once (503 with Retry-After beyond), a 3MF's zip directory is
bounded before it is parsed, and part headers are bounded before they are kept. Bytes go to disk in blocks of about 1 MiB (:class:`_Flusher` says
which thread writes them); the last block is written by :func:`finish_upload`, in the same
thread hop that records the job.
"""

from __future__ import annotations

import asyncio
import errno
import re
from collections.abc import AsyncIterator
from dataclasses import dataclass, field
from email.message import Message

from anyio import to_thread
from fastapi import Request
from python_multipart.multipart import MultipartParser, parse_options_header

from app.core.blobs import BlobStore, StagedFile
from app.core.formats import UPLOAD_MEDIA_TYPES
from app.core.settings import Settings
from worker.repair.params import InputFormat

from .errors import (
    BodyTimeout,
    EmptyUpload,
    InsufficientStorage,
    MissingFile,
    TooManyUploads,
    Unprocessable,
    UnsupportedMediaType,
    UploadTooLarge,
)
from .framing import ZipLimits, check_framing, is_framed_binary_stl

_FLUSH_BYTES = 1024 * 1024
_MAX_FIELD_BYTES = 64 * 1024
_MAX_FIELDS = 64
_MULTIPART_ALLOWANCE = 64 * 1024  # multipart bytes beyond the file's limit: boundaries, headers, fields
_MAX_PART_HEADER_BYTES = 8 * 1024
MAX_CONTENT_TYPE_CHARS = 255  # the job record's upload_content_type column


@dataclass(frozen=True)
class UploadLimits:
    """The bounds of receiving one upload (``Settings``: body_idle_timeout_s, max_concurrent_uploads,
    zip_max_entries, zip_max_directory_bytes)."""

    idle_timeout_s: float = 30.0
    max_concurrent: int = 64
    retry_after_s: int = 2
    zip: ZipLimits = ZipLimits()

    @classmethod
    def from_settings(cls, s: Settings) -> UploadLimits:
        return cls(s.body_idle_timeout_s, s.max_concurrent_uploads, s.retry_after_s,
                   ZipLimits(s.zip_max_entries, s.zip_max_directory_bytes))


class UploadGate:
    """Counts the uploads one API process is receiving (one event loop: no lock needed)."""

    def __init__(self) -> None:
        self.active = 0
_UNSAFE_FILENAME = re.compile(r"[\x00-\x1f\x7f]")
_HEADER_UNSAFE = re.compile(r'["\';:*?<>|]')


@dataclass
class ReceivedUpload:
    """A body received to its end: all but its last block (``tail``) written to ``staged``.
    :func:`finish_upload` writes the tail and frames the file (``format``)."""

    staged: StagedFile
    content_type: str
    filename: str | None
    fields: dict[str, list[str]] = field(default_factory=dict)
    tail: list[bytes] = field(default_factory=list)
    zip_limits: ZipLimits = ZipLimits()
    format: InputFormat | None = None


def _media_type(header: str) -> str:
    return header.split(";", 1)[0].strip().lower()


def clean_filename(raw: str | None) -> str | None:
    """A client filename reduced to a display name: last path component, no control characters,
    no quotes or semicolons (it is echoed in a Content-Disposition); never a path we open."""
    if not raw:
        return None
    name = _UNSAFE_FILENAME.sub("", re.split(r"[\\/]", raw)[-1]).strip()
    name = _HEADER_UNSAFE.sub("_", name).lstrip(".")
    return name[:255] or None


def raw_body_filename(request: Request) -> str | None:
    """The name a raw-body upload gives itself: ``?filename=``, else its Content-Disposition
    (``filename*`` of RFC 6266 first)."""
    query = request.query_params.get("filename")
    if query:
        return clean_filename(query)
    header = request.headers.get("content-disposition")
    if not header:
        return None
    msg = Message()
    msg["content-disposition"] = header
    try:
        return clean_filename(msg.get_filename())  # RFC 2231/6266: filename*, then filename
    except (LookupError, UnicodeError, ValueError):
        return None


def too_large(limit: int) -> UploadTooLarge:
    return UploadTooLarge(f"the upload is larger than the limit of {limit} bytes")


def check_request_shape(request: Request, limit: int) -> str:
    """415 / 413 before a byte of the body is read; returns the media type."""
    media = _media_type(request.headers.get("content-type", ""))
    if media != "multipart/form-data" and media not in UPLOAD_MEDIA_TYPES:
        raise UnsupportedMediaType(
            f"unsupported content type {media or '(none)'!r}; send multipart/form-data with a 'file' part, "
            "or a raw body as " + ", ".join(sorted(UPLOAD_MEDIA_TYPES)))
    length = request.headers.get("content-length")
    if length is not None and length.isdigit() and int(length) > limit + (64 * 1024 if media.startswith(
            "multipart/") else 0):
        raise too_large(limit)
    return media


class _Flusher:
    """Batches body bytes into blocks of about 1 MiB and appends them to the staging file.

    A block that must be hashed (an Idempotency-Key's fingerprint) is hashed and written in a
    worker thread, one block in flight, so that hashing block n overlaps receiving block n + 1.
    Otherwise the block is written on the event loop: a page-cache write whose writeback is
    started, not waited for (``StagedFile.write_through``; the wait for the disk is in
    :func:`finish_upload`, in a worker thread), no dearer than the hop to a thread and back
    (bench/README.md, "Service benchmark").
    """

    def __init__(self, staged: StagedFile):
        self.staged = staged
        self.pending: list[bytes] = []
        self.pending_size = 0
        self._in_flight: asyncio.Task[bool | OSError] | None = None

    def add(self, data: bytes) -> None:
        if data:
            self.pending.append(data)
            self.pending_size += len(data)

    async def _settle(self) -> None:
        if self._in_flight is not None:
            try:
                _written(await self._in_flight, self.staged.limit)
            finally:
                self._in_flight = None

    async def flush(self, force: bool = False) -> None:
        if self.pending and (force or self.pending_size >= _FLUSH_BYTES):
            await self._settle()
            if self.staged.size + self.pending_size > self.staged.limit:
                raise too_large(self.staged.limit)
            block, self.pending, self.pending_size = self.pending, [], 0
            if self.staged.hashing:
                self._in_flight = asyncio.ensure_future(to_thread.run_sync(_write, self.staged, block))
            else:
                _written(_write(self.staged, block), self.staged.limit)
        if force:
            await self._settle()

    async def settle_and_take(self) -> list[bytes]:
        """Wait for the block in flight; hand over what is still pending (not written)."""
        await self._settle()
        block, self.pending, self.pending_size = self.pending, [], 0
        return block

    async def abandon(self) -> None:
        """Wait for the write in flight (so the file can be removed safely)."""
        if self._in_flight is not None:
            await asyncio.gather(self._in_flight, return_exceptions=True)
            self._in_flight = None


def _write(staged: StagedFile, block: list[bytes]) -> bool | OSError:
    """Append a block; its OSError returned rather than raised (turned into a 507 or re-raised
    by :func:`_written` on the event loop)."""
    try:
        return staged.write(*block)
    except OSError as exc:
        return exc


def _written(result: bool | OSError, limit: int) -> None:
    if isinstance(result, OSError):
        if result.errno in (errno.ENOSPC, errno.EDQUOT):
            raise InsufficientStorage("no space left for uploads; retry later") from None
        raise result
    if not result:
        raise too_large(limit)


async def _chunks(request: Request, idle_timeout_s: float) -> AsyncIterator[bytes]:
    """The body's chunks; 408 when none arrives for ``idle_timeout_s`` (a timer handle per chunk,
    armed only while waiting for it: no task is made)."""
    stream = request.stream().__aiter__()
    while True:
        try:
            async with asyncio.timeout(idle_timeout_s):
                chunk = await stream.__anext__()
        except StopAsyncIteration:
            return
        except TimeoutError:
            raise BodyTimeout(f"the upload sent nothing for {idle_timeout_s:g} s") from None
        yield chunk


async def _receive_raw(request: Request, flusher: _Flusher, limits: UploadLimits) -> None:
    async for chunk in _chunks(request, limits.idle_timeout_s):
        flusher.add(chunk)
        await flusher.flush()


class _MultipartSink:
    """python-multipart callbacks: the ``file`` part to the flusher, other parts to ``fields``."""

    def __init__(self, flusher: _Flusher):
        self.flusher = flusher
        self.fields: dict[str, list[str]] = {}
        self.filename: str | None = None
        self.file_content_type: str | None = None
        self.seen_file = False
        self._header_field = b""
        self._header_value = b""
        self._headers: dict[bytes, bytes] = {}
        self._name: str | None = None
        self._is_file = False
        self._value = bytearray()

    def callbacks(self) -> dict:
        return {name: getattr(self, name) for name in (
            "on_part_begin", "on_part_data", "on_part_end", "on_header_field", "on_header_value",
            "on_header_end", "on_headers_finished")}

    def on_part_begin(self) -> None:
        self._headers = {}
        self._value = bytearray()
        self._is_file = False
        self._name = None

    def on_header_field(self, data: bytes, start: int, end: int) -> None:
        self._header_field += data[start:end]
        if len(self._header_field) > _MAX_PART_HEADER_BYTES:
            raise Unprocessable("a multipart part header is too long", code="invalid_request")

    def on_header_value(self, data: bytes, start: int, end: int) -> None:
        self._header_value += data[start:end]
        if len(self._header_value) > _MAX_PART_HEADER_BYTES:
            raise Unprocessable("a multipart part header is too long", code="invalid_request")

    def on_header_end(self) -> None:
        self._headers[self._header_field.strip().lower()] = self._header_value.strip()
        self._header_field = self._header_value = b""

    def on_headers_finished(self) -> None:
        _, params = parse_options_header(self._headers.get(b"content-disposition", b""))
        name = params.get(b"name", b"").decode("utf-8", "replace")
        self._name = name
        if name == "file":
            if self.seen_file:
                raise Unprocessable("more than one 'file' part", code="invalid_request")
            self.seen_file = self._is_file = True
            raw_name = params.get(b"filename")
            self.filename = clean_filename(raw_name.decode("utf-8", "replace")) if raw_name else None
            ctype = self._headers.get(b"content-type")
            self.file_content_type = _media_type(ctype.decode("latin-1")) if ctype else None
            if self.file_content_type is not None and len(self.file_content_type) > MAX_CONTENT_TYPE_CHARS:
                raise Unprocessable(f"the file part's Content-Type is longer than {MAX_CONTENT_TYPE_CHARS} "
                                    "characters", code="invalid_request")
        elif sum(map(len, self.fields.values())) >= _MAX_FIELDS:
            raise Unprocessable("too many form fields", code="invalid_request")

    def on_part_data(self, data: bytes, start: int, end: int) -> None:
        if self._is_file:
            self.flusher.add(data[start:end])
        else:
            self._value += data[start:end]
            if len(self._value) > _MAX_FIELD_BYTES:
                raise Unprocessable(f"form field {self._name!r} is too long", code="invalid_request")

    def on_part_end(self) -> None:
        if not self._is_file and self._name:
            self.fields.setdefault(self._name, []).append(self._value.decode("utf-8", "replace"))


async def _receive_multipart(request: Request, flusher: _Flusher, limits: UploadLimits) -> _MultipartSink:
    _, params = parse_options_header(request.headers.get("content-type", ""))
    boundary = params.get(b"boundary")
    if not boundary:
        raise Unprocessable("multipart/form-data without a boundary", code="invalid_request")
    sink = _MultipartSink(flusher)
    parser = MultipartParser(boundary, sink.callbacks())  # type: ignore[arg-type]
    body_bytes, cap = 0, flusher.staged.limit + _MULTIPART_ALLOWANCE
    async for chunk in _chunks(request, limits.idle_timeout_s):
        body_bytes += len(chunk)
        if body_bytes > cap:  # the whole body counts, not only the file part
            raise too_large(flusher.staged.limit)
        try:
            parser.write(chunk)
        except ValueError as exc:  # python-multipart's MultipartParseError is a ValueError
            raise Unprocessable(f"malformed multipart body: {exc}", code="invalid_request") from exc
        await flusher.flush()
    parser.finalize()
    if not sink.seen_file:
        raise MissingFile("multipart upload without a 'file' part")
    return sink


async def receive_upload(request: Request, blobs: BlobStore, limit: int, *, hashing: bool = True,
                         limits: UploadLimits = UploadLimits()) -> ReceivedUpload:
    """Stream the body to staging, all but its last block; the caller owns ``staged`` afterwards
    and finishes it with :func:`finish_upload` (in a worker thread, with whatever else it does
    there: one thread hop at the end of an upload, not two)."""
    media = check_request_shape(request, limit)
    gate: UploadGate = _gate(request)
    if gate.active >= limits.max_concurrent:
        raise TooManyUploads(f"{gate.active} uploads are being received (limit {limits.max_concurrent}); retry later",
                             headers={"Retry-After": str(limits.retry_after_s)})
    gate.active += 1
    try:
        upload = await _receive(request, blobs, limit, media, hashing, limits)
    finally:
        gate.active -= 1
    upload.zip_limits = limits.zip
    return upload


def _gate(request: Request) -> UploadGate:
    state = request.app.state
    if not hasattr(state, "upload_gate"):
        state.upload_gate = UploadGate()
    return state.upload_gate


async def _receive(request: Request, blobs: BlobStore, limit: int, media: str, hashing: bool,
                   limits: UploadLimits) -> ReceivedUpload:
    staged = blobs.stage(limit, hashing=hashing)
    flusher = _Flusher(staged)
    try:
        if media == "multipart/form-data":
            sink = await _receive_multipart(request, flusher, limits)
            content_type = sink.file_content_type or "application/octet-stream"
            filename, fields = sink.filename, sink.fields
        else:
            await _receive_raw(request, flusher, limits)
            content_type, filename, fields = media, raw_body_filename(request), {}
        tail = await flusher.settle_and_take()
        if staged.size + sum(map(len, tail)) > limit:
            raise too_large(limit)
    except BaseException:
        await flusher.abandon()
        staged.discard()
        raise
    return ReceivedUpload(staged, content_type, filename, fields, tail)


def finish_upload(upload: ReceivedUpload) -> InputFormat:
    """Write the last block, close the file and check its framing (blocking: run it in a
    worker thread). Raises the upload's 413 / 422 / 507; the caller discards ``staged``."""
    staged = upload.staged
    if upload.tail:
        _written(_write(staged, upload.tail), staged.limit)
    upload.tail = []
    try:
        staged.close()
    except OSError as exc:
        _written(exc, staged.limit)
    if staged.size == 0:
        raise EmptyUpload("the upload is empty")
    if is_framed_binary_stl(staged.size, staged.head):
        upload.format = "stl"  # the common case, without reading the file
    else:
        upload.format = check_framing(staged.path, staged.size, staged.head, UPLOAD_MEDIA_TYPES.get(upload.content_type),
                                      upload.zip_limits)
    return upload.format
