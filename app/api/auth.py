"""Who is calling: API keys (``PRINTPREP_API_KEYS``), or everyone the same anonymous owner."""

from __future__ import annotations

import hashlib
import hmac
from typing import Annotated

from fastapi import Depends, Security
from fastapi.security import APIKeyHeader, HTTPAuthorizationCredentials, HTTPBearer

from app.core.settings import Settings

from .deps import get_app_settings
from .errors import Unauthorized

# FastAPI's security helpers, for openapi.yaml's securitySchemes; auto_error=False so that a missing
# or wrong key is our 401 JSON body (and no key at all is fine when none is configured).
bearer_scheme = HTTPBearer(auto_error=False, scheme_name="BearerKey",
                           description="`Authorization: Bearer KEY`, a key of PRINTPREP_API_KEYS")
api_key_scheme = APIKeyHeader(name="X-API-Key", auto_error=False, scheme_name="ApiKeyHeader",
                              description="`X-API-Key: KEY`, a key of PRINTPREP_API_KEYS")


async def get_owner(
    settings: Annotated[Settings, Depends(get_app_settings)],
    bearer: Annotated[HTTPAuthorizationCredentials | None, Security(bearer_scheme)],
    api_key: Annotated[str | None, Security(api_key_scheme)],
) -> str:
    """The caller's identity: "" without API keys configured, else a digest of a valid key (401 otherwise)."""
    if not settings.api_keys:
        return ""
    key = bearer.credentials.strip() if bearer is not None else (api_key or "")
    if not key or not any(hmac.compare_digest(key.encode(), k.encode()) for k in settings.api_keys):
        raise Unauthorized("a valid API key is required (Authorization: Bearer KEY or X-API-Key: KEY)",
                           headers={"WWW-Authenticate": "Bearer"})
    return hashlib.sha256(key.encode()).hexdigest()[:32]



OwnerDep = Annotated[str, Depends(get_owner)]
