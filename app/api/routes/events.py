"""GET /v1/jobs/{id}/events: the job's status, stages and progress as server-sent events.

The stream reads the job's record every ``events_poll_s`` and sends what changed
(``app.core.events``), a comment line when idle (proxies keep it open), and closes after the
finished job. ``Last-Event-ID`` resumes where a dropped connection left off. A browser's
``EventSource``, ``curl -N`` or ``fetch`` (which can send the API key) can follow it.
"""

from __future__ import annotations

import asyncio
import json
import time
from collections.abc import AsyncIterator
from typing import Annotated

from anyio import to_thread
from fastapi import APIRouter, Header, Request
from fastapi.responses import StreamingResponse

from app.core.events import JobEvent, events_after, parse_event_id
from app.core.jobs import JobRecord

from ..auth import OwnerDep
from ..deps import Services, ServicesDep, read_job
from ..errors import ErrorBody

router = APIRouter(prefix="/v1/jobs", tags=["jobs"])

RETRY_MS = 2000  # how long an EventSource waits before it reconnects

_DESCRIPTION = """`text/event-stream`, one event per change, each with an `id:`:

- `status` `{"status", "attempts"}`: queued, running, then succeeded / failed / canceled
- `stage` `{"stage", "index"}`: every pipeline stage of the run, in order, once each
- `progress` `{"stage", "progress"}`: the fraction done (the latest; intermediate values may be skipped)
- `job`: the finished job, as `GET /v1/jobs/{id}` returns it; then the stream closes

Reconnecting with `Last-Event-ID` (an EventSource does it by itself) sends every status and
stage after that event, and the current progress: nothing is missed."""


def _frame(event: JobEvent) -> str:
    return f"id: {event.id}\nevent: {event.type}\ndata: {json.dumps(event.data, separators=(',', ':'))}\n\n"


@router.get(
    "/{job_id}/events", summary="Follow a job: status, stage and progress as server-sent events",
    description=_DESCRIPTION, response_class=StreamingResponse,
    responses={200: {"content": {"text/event-stream": {"schema": {"type": "string"}}},
                     "description": "The event stream"},
               401: {"model": ErrorBody}, 404: {"model": ErrorBody}},
)
async def job_events(
    job_id: str, request: Request, services: ServicesDep, owner: OwnerDep,
    last_event_id: Annotated[str | None, Header(alias="Last-Event-ID",
                                                description="The id of the last event received")] = None,
) -> StreamingResponse:
    rec = await read_job(services, owner, job_id)  # 404 before the stream starts
    return StreamingResponse(
        _stream(services, rec, parse_event_id(last_event_id)), media_type="text/event-stream",
        headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"})


async def _stream(services: Services, rec: JobRecord | None, last: tuple[int, int, int] | None) -> AsyncIterator[str]:
    settings = services.settings
    yield f"retry: {RETRY_MS}\n\n"
    quiet_since = time.monotonic()
    while True:
        if rec is None:  # deleted while followed
            data = {"code": "job_not_found", "message": "the job was deleted"}
            yield f"event: error\ndata: {json.dumps(data)}\n\n"
            return
        for event in events_after(rec, last):
            yield _frame(event)
            last = event.key
            quiet_since = time.monotonic()
        if rec.finished:
            return
        if time.monotonic() - quiet_since >= settings.events_keepalive_s:
            yield ": keep-alive\n\n"
            quiet_since = time.monotonic()
        await asyncio.sleep(settings.events_poll_s)
        rec = await _read(services, rec.id)


async def _read(services: Services, job_id: str) -> JobRecord | None:
    if services.store.inline_reads:
        return services.store.get(job_id, on_loop=True)
    return await to_thread.run_sync(services.store.get, job_id)
