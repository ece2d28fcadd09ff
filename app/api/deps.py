"""FastAPI dependencies (the full-stack template's ``api/deps.py``): settings, services, the caller's job.

They are ``async`` because they never block: FastAPI would run plain functions in its
thread pool, a thread hop per dependency per request.
"""

from __future__ import annotations

import uuid
from dataclasses import dataclass
from typing import Annotated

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


def load_job(services: Services, owner: str, job_id: str) -> JobRecord:
    """The caller's job, or 404 (also for another key's job, and for ids that are no UUID)."""
    try:
        uuid.UUID(job_id)
    except ValueError:
        raise JobNotFound(f"no job {job_id!r}") from None
    rec = services.store.get(job_id)
    if rec is None or rec.owner != owner:
        raise JobNotFound(f"no job {job_id!r}")
    return rec
