"""A small client of the printprep API (httpx only), sync (:class:`Client`) and async (:class:`AsyncClient`).

    with Client("http://127.0.0.1:8000", key="…") as pp:
        job = pp.submit("part.stl", formats=["stl", "3mf"])        # an Idempotency-Key is sent
        job = pp.wait(job["id"], on_update=print)                  # polls per Retry-After
        pp.download_result(job["id"], "part.repaired.3mf", format="3mf")
        report = pp.get_report(job["id"])

A submit carries an ``Idempotency-Key`` (a fresh one unless given), so it is retried safely: on
429 and 503 after the answer's ``Retry-After``, and on a connection error. Jobs are the JSON of
``GET /v1/jobs/{id}`` (dicts). Errors:

    ClientError              any failure of a call
    ├── ApiError             the API answered an error: .status, .code (openapi.yaml's enum), .message
    └── TransportError       no answer (connection refused, reset, timed out)
"""

from __future__ import annotations

import asyncio
import mimetypes
import os
import time
import uuid
from collections.abc import Awaitable, Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import httpx

FINISHED = ("succeeded", "failed", "canceled")
RETRY_STATUSES = (429, 503)
_MEDIA = {".stl": "model/stl", ".3mf": "model/3mf", ".obj": "model/obj", ".ply": "application/x-ply",
          ".off": "model/x-off"}

Job = dict[str, Any]
OnUpdate = Callable[[Job], None]


class ClientError(Exception):
    """A call failed."""


class ApiError(ClientError):
    def __init__(self, status: int, code: str, message: str, retry_after: float | None = None):
        super().__init__(f"{status} {code}: {message}")
        self.status, self.code, self.message, self.retry_after = status, code, message, retry_after


class TransportError(ClientError):
    """No answer from the service."""


@dataclass(frozen=True)
class RetryPolicy:
    attempts: int = 6  # tries in all, for 429/503 and connection errors
    max_wait_s: float = 30.0  # a Retry-After longer than this is cut to it
    default_wait_s: float = 1.0  # without Retry-After (connection errors)


def media_type(name: str) -> str:
    ext = os.path.splitext(name)[1].lower()
    return _MEDIA.get(ext) or mimetypes.guess_type(name)[0] or "application/octet-stream"


def _retry_after(response: httpx.Response, default: float) -> float:
    value = response.headers.get("retry-after", "")
    try:
        return max(0.0, float(value))
    except ValueError:
        return default


def _raise_for(response: httpx.Response) -> None:
    if response.status_code < 400:
        return
    try:
        body = response.json()
        code, message = str(body["code"]), str(body["message"])
    except (ValueError, KeyError, TypeError):
        code, message = f"http_{response.status_code}", response.text[:200]
    retry = _retry_after(response, 0.0) if "retry-after" in response.headers else None
    raise ApiError(response.status_code, code, message, retry)


def _submit_request(source: str | os.PathLike[str] | bytes, filename: str | None, formats: Sequence[str] | None,
                    mode: str, options: Mapping[str, Any], idempotency_key: str) -> tuple[dict[str, Any], str]:
    """(query parameters and headers, the name sent) of a raw-body submit."""
    name = filename or (Path(os.fspath(source)).name if not isinstance(source, bytes) else "mesh.stl")
    params: list[tuple[str, str]] = [("mode", mode), ("filename", name)]
    params += [("format", f) for f in formats or ()]
    params += [(k, str(v).lower() if isinstance(v, bool) else str(v)) for k, v in options.items() if v is not None]
    headers = {"Content-Type": media_type(name), "Idempotency-Key": idempotency_key}
    return {"params": params, "headers": headers}, name


def _open(source: str | os.PathLike[str] | bytes) -> IO[bytes] | bytes:
    return source if isinstance(source, bytes) else open(source, "rb")  # noqa: SIM115  (closed by the caller)


def _wait_s(job_response: httpx.Response, poll_s: float) -> float:
    return min(max(_retry_after(job_response, poll_s), 0.05), poll_s)


class Client:
    """Synchronous client. ``url``: the service's base URL; ``key``: an API key (sent as Bearer)."""

    def __init__(self, url: str = "http://127.0.0.1:8000", key: str | None = None, *, timeout: float = 60.0,
                 retry: RetryPolicy = RetryPolicy(), transport: httpx.BaseTransport | None = None):
        headers = {"Authorization": f"Bearer {key}"} if key else {}
        self.http = httpx.Client(base_url=url, headers=headers, timeout=timeout, transport=transport)
        self.retry = retry

    def __enter__(self) -> Client:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self.http.close()

    def _send(self, method: str, url: str, *, body: Callable[[], Any] | None = None, **kw: Any) -> httpx.Response:
        for attempt in range(1, self.retry.attempts + 1):
            content = body() if body else None
            try:
                response = self.http.request(method, url, content=content, **kw)
            except httpx.TransportError as exc:
                if attempt == self.retry.attempts:
                    raise TransportError(f"{method} {url}: {type(exc).__name__}: {exc}") from exc
                time.sleep(self.retry.default_wait_s)
                continue
            finally:
                if content is not None and hasattr(content, "close"):
                    content.close()
            if response.status_code in RETRY_STATUSES and attempt < self.retry.attempts:
                time.sleep(min(_retry_after(response, self.retry.default_wait_s), self.retry.max_wait_s))
                continue
            _raise_for(response)
            return response
        raise AssertionError("unreachable")

    def submit(self, source: str | os.PathLike[str] | bytes, *, filename: str | None = None,
               formats: Sequence[str] | None = None, mode: str = "repair", idempotency_key: str | None = None,
               **options: Any) -> Job:
        """Upload a file (path or bytes) as a job; options are the API's (epsilon=0.3, fill_holes=False, …)."""
        kw, _ = _submit_request(source, filename, formats, mode, options, idempotency_key or str(uuid.uuid4()))
        return self._send("POST", "/v1/jobs", body=lambda: _open(source), **kw).json()

    def get_job(self, job_id: str) -> Job:
        return self._send("GET", f"/v1/jobs/{job_id}").json()

    def list_jobs(self, *, status: str | None = None, limit: int = 50, cursor: str | None = None) -> dict[str, Any]:
        params = {k: v for k, v in {"status": status, "limit": limit, "cursor": cursor}.items() if v is not None}
        return self._send("GET", "/v1/jobs", params=params).json()

    def cancel(self, job_id: str) -> None:
        self._send("DELETE", f"/v1/jobs/{job_id}")

    def wait(self, job_id: str, *, timeout: float | None = None, poll_s: float = 2.0,
             on_update: OnUpdate | None = None) -> Job:
        """Poll until the job is finished (at most every ``poll_s``, sooner when Retry-After says so)."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            response = self._send("GET", f"/v1/jobs/{job_id}")
            job = response.json()
            if on_update:
                on_update(job)
            if job["status"] in FINISHED:
                return job
            if deadline is not None and time.monotonic() > deadline:
                raise TimeoutError(f"job {job_id} still {job['status']} after {timeout} s")
            time.sleep(_wait_s(response, poll_s))

    def download_result(self, job_id: str, dest: str | os.PathLike[str], *, format: str | None = None) -> Path:
        params = {"format": format} if format else {}
        with self.http.stream("GET", f"/v1/jobs/{job_id}/result", params=params) as response:
            if response.status_code >= 400:
                response.read()
                _raise_for(response)
            with open(dest, "wb") as fh:
                for chunk in response.iter_bytes(1 << 20):
                    fh.write(chunk)
        return Path(dest)

    def get_report(self, job_id: str) -> dict[str, Any]:
        return self._send("GET", f"/v1/jobs/{job_id}/report").json()


class AsyncClient:
    """The same calls, awaitable."""

    def __init__(self, url: str = "http://127.0.0.1:8000", key: str | None = None, *, timeout: float = 60.0,
                 retry: RetryPolicy = RetryPolicy(), transport: httpx.AsyncBaseTransport | None = None):
        headers = {"Authorization": f"Bearer {key}"} if key else {}
        self.http = httpx.AsyncClient(base_url=url, headers=headers, timeout=timeout, transport=transport)
        self.retry = retry

    async def __aenter__(self) -> AsyncClient:
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.aclose()

    async def aclose(self) -> None:
        await self.http.aclose()

    async def _send(self, method: str, url: str, *, body: Callable[[], bytes] | None = None,
                    **kw: Any) -> httpx.Response:
        for attempt in range(1, self.retry.attempts + 1):
            try:
                response = await self.http.request(method, url, content=body() if body else None, **kw)
            except httpx.TransportError as exc:
                if attempt == self.retry.attempts:
                    raise TransportError(f"{method} {url}: {type(exc).__name__}: {exc}") from exc
                await asyncio.sleep(self.retry.default_wait_s)
                continue
            if response.status_code in RETRY_STATUSES and attempt < self.retry.attempts:
                await asyncio.sleep(min(_retry_after(response, self.retry.default_wait_s), self.retry.max_wait_s))
                continue
            _raise_for(response)
            return response
        raise AssertionError("unreachable")

    async def submit(self, source: str | os.PathLike[str] | bytes, *, filename: str | None = None,
                     formats: Sequence[str] | None = None, mode: str = "repair", idempotency_key: str | None = None,
                     **options: Any) -> Job:
        kw, _ = _submit_request(source, filename, formats, mode, options, idempotency_key or str(uuid.uuid4()))
        data = source if isinstance(source, bytes) else await asyncio.to_thread(Path(os.fspath(source)).read_bytes)
        return (await self._send("POST", "/v1/jobs", body=lambda: data, **kw)).json()

    async def get_job(self, job_id: str) -> Job:
        return (await self._send("GET", f"/v1/jobs/{job_id}")).json()

    async def cancel(self, job_id: str) -> None:
        await self._send("DELETE", f"/v1/jobs/{job_id}")

    async def wait(self, job_id: str, *, timeout: float | None = None, poll_s: float = 2.0,
                   on_update: Callable[[Job], None | Awaitable[None]] | None = None) -> Job:
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            response = await self._send("GET", f"/v1/jobs/{job_id}")
            job = response.json()
            if on_update:
                maybe = on_update(job)
                if maybe is not None:
                    await maybe
            if job["status"] in FINISHED:
                return job
            if deadline is not None and time.monotonic() > deadline:
                raise TimeoutError(f"job {job_id} still {job['status']} after {timeout} s")
            await asyncio.sleep(_wait_s(response, poll_s))

    async def download_result(self, job_id: str, dest: str | os.PathLike[str], *, format: str | None = None) -> Path:
        params = {"format": format} if format else {}
        async with self.http.stream("GET", f"/v1/jobs/{job_id}/result", params=params) as response:
            if response.status_code >= 400:
                await response.aread()
                _raise_for(response)
            with open(dest, "wb") as fh:
                async for chunk in response.aiter_bytes(1 << 20):
                    fh.write(chunk)
        return Path(dest)

    async def get_report(self, job_id: str) -> dict[str, Any]:
        return (await self._send("GET", f"/v1/jobs/{job_id}/report")).json()


def filename_from_disposition(header: str | None) -> str | None:
    """The filename of a Content-Disposition header (RFC 6266: filename* first)."""
    if not header:
        return None
    from email.message import Message

    msg = Message()
    msg["content-disposition"] = header
    name = msg.get_filename()
    return os.path.basename(name) if name else None


__all__ = ["FINISHED", "ApiError", "AsyncClient", "Client", "ClientError", "RetryPolicy", "TransportError",
           "filename_from_disposition", "media_type"]
