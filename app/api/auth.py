"""Who is calling: API keys (``PRINTPREP_API_KEYS``), or everyone the same anonymous owner."""

from __future__ import annotations

import hashlib
import hmac
from typing import Annotated

from fastapi import Depends, Request

from app.core.settings import Settings

from .deps import get_app_settings
from .errors import Unauthorized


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



OwnerDep = Annotated[str, Depends(get_owner)]
