"""Conditional GETs: a JSON body with a strong ``ETag`` (a digest of its bytes), and 304 with no
body when the request's ``If-None-Match`` names it — a poll of an unchanged job or list then
costs one record read and no transfer. ``Cache-Control: private, no-cache``: a browser keeps the
body and revalidates it every time, and a shared cache keeps nothing (the body is the caller's).
"""

from __future__ import annotations

import hashlib

from fastapi import Request, Response
from pydantic import BaseModel

CACHE_CONTROL = "private, no-cache"
VARY = "Authorization, X-API-Key"


def etag_of(body: bytes) -> str:
    return '"' + hashlib.blake2b(body, digest_size=16).hexdigest() + '"'


def matches(if_none_match: str | None, etag: str) -> bool:
    """Whether an If-None-Match header names ``etag`` (weak comparison, as RFC 9110 asks for GET)."""
    if not if_none_match:
        return False
    if if_none_match.strip() == "*":
        return True
    bare = etag.removeprefix("W/")
    return any(tag.strip().removeprefix("W/") == bare for tag in if_none_match.split(","))


def json_response(model: BaseModel, request: Request, headers: dict[str, str] | None = None) -> Response:
    """``model`` as JSON with its ETag, or 304 (same headers, no body) if the client has it already."""
    body = model.model_dump_json().encode()
    etag = etag_of(body)
    head = {"ETag": etag, "Cache-Control": CACHE_CONTROL, "Vary": VARY, **(headers or {})}
    if matches(request.headers.get("if-none-match"), etag):
        return Response(status_code=304, headers=head)
    return Response(body, media_type="application/json", headers=head)
