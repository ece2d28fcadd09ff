"""FastAPI dependencies (the full-stack template's ``api/deps.py``): settings, services, caller.

They are ``async`` because they never block: FastAPI would run plain functions in its
thread pool, a thread hop per dependency per request.
"""

from __future__ import annotations

import hashlib
import hmac
import uuid
from dataclasses import dataclass
from typing import Annotated

from fastapi import Depends, Request

from .blobs import BlobStore
from .errors import JobNotFound, Unauthorized
from .queue import HueyJobQueue
from .settings import Settings
from .store import JobRecord, SqlJobStore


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


async def get_owner(request: Request, settings: Annotated[Settings, Depends(get_app_settings)]) -> str:
    """The caller's identity: "" without API keys configured, else a digest of a valid key (401 otherwise)."""
    if not settings.api_keys:
        return ""
    auth = request.headers.get("authorization", "")
    key = auth[7:].strip() if auth[:7].lower() == "bearer " else request.headers.get("x-api-key", "")
    if not key or not any(hmac.compare_digest(key.encode(), k.encode()) for k in settings.api_keys):
        raise Unauthorized("a valid API key is required (Authorization: Bearer KEY or X-API-Key: KEY)",
                           headers={"WWW-Authenticate": "Bearer"})
    return hashlib.sha256(key.encode()).hexdigest()[:32]


ServicesDep = Annotated[Services, Depends(get_services)]
OwnerDep = Annotated[str, Depends(get_owner)]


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
