"""FastAPI dependencies (the full-stack template's ``api/deps.py``): settings, services, the caller's job.

They are ``async`` because they never block: FastAPI would run plain functions in its
thread pool, a thread hop per dependency per request.
"""

from __future__ import annotations

import uuid
from collections.abc import Callable
from dataclasses import dataclass
from typing import Annotated

from anyio import to_thread
from fastapi import Depends, Request

from app.core.blobs import BlobStore
from app.core.jobs import JobRecord
from app.core.queue import HueyJobQueue
from app.core.settings import Settings
from app.core.store import SqlJobStore

from .errors import JobNotFound


@dataclass
class Services:
    settings: Settings
    store: SqlJobStore
    blobs: BlobStore
    queue: HueyJobQueue


async def get_app_settings(request: Request) -> Settings:
    return request.app.state.settings


async def get_services(request: Request) -> Services:
    return request.app.state.services


ServicesDep = Annotated[Services, Depends(get_services)]


async def read_job(services: Services, owner: str, job_id: str) -> JobRecord:
    """``load_job`` from the event loop: on SQLite read there (a WAL read never waits for a
    writer, and costs less than the thread hop), elsewhere in a worker thread."""
    if not services.store.inline_reads:
        return await to_thread.run_sync(load_job, services, owner, job_id)
    return _owned(job_id, owner, lambda: services.store.get(job_id, on_loop=True))


def load_job(services: Services, owner: str, job_id: str) -> JobRecord:
    """The caller's job, or 404 (also for another key's job, and for ids that are no UUID)."""
    return _owned(job_id, owner, lambda: services.store.get(job_id))


def _owned(job_id: str, owner: str, read: Callable[[], JobRecord | None]) -> JobRecord:
    try:
        uuid.UUID(job_id)
    except ValueError:
        raise JobNotFound(f"no job {job_id!r}") from None
    rec = read()
    if rec is None or rec.owner != owner:
        raise JobNotFound(f"no job {job_id!r}")
    return rec
