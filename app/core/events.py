"""A job's history as events, read off its record: what ``GET /v1/jobs/{id}/events`` streams.

The record holds the state (status, attempts, the stages this run has started in order, the
current progress), so the events are a pure function of it and need no log of their own::

    status   {"status": "queued", "attempts": a}            waiting (again, after a lost worker)
    status   {"status": "running", "attempts": a}           a run started
    stage    {"stage": "matching", "index": i}              each stage of the run, in order, once
    progress {"stage": "matching", "progress": 0.45}        the latest fraction (a level, not a log)
    status   {"status": "succeeded" | "failed" | "canceled", "attempts": a}
    job      the finished job, as GET /v1/jobs/{id} returns it; the stream ends

Every event has an id ``e.i.p`` that orders the whole history: ``e`` the epoch (2a while queued
after a attempts, 2a − 1 while running attempt a, 2a + 1 once finished), ``i`` the stages seen,
``p`` the progress in thousandths. A client that reconnects with ``Last-Event-ID`` gets every
event after it — every status and stage it missed, and the current progress.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from .jobs import JobRecord
from .views import JobView

EventKey = tuple[int, int, int]


@dataclass(frozen=True)
class JobEvent:
    key: EventKey
    type: str  # status, stage, progress, job
    data: dict[str, Any]

    @property
    def id(self) -> str:
        return ".".join(map(str, self.key))


def parse_event_id(value: str | None) -> EventKey | None:
    """The key of a ``Last-Event-ID`` (None when absent or not one of ours)."""
    try:
        epoch, stages, progress = (int(part) for part in (value or "").split("."))
    except ValueError:
        return None
    return epoch, stages, progress


def job_events(rec: JobRecord) -> list[JobEvent]:
    """The events of the job's current state, in order (the history a new client is sent)."""
    a = rec.attempts
    status = {"status": rec.status, "attempts": a}
    if rec.status == "queued":
        return [JobEvent((2 * a, 0, 0), "status", status)]
    events: list[JobEvent] = []
    if a > 0 and (rec.status == "running" or rec.started_at is not None):  # ran, or runs now
        run = 2 * a - 1
        events.append(JobEvent((run, 0, 0), "status", {"status": "running", "attempts": a}))
        events += [JobEvent((run, i, 0), "stage", {"stage": stage, "index": i})
                   for i, stage in enumerate(rec.stages, start=1)]
        events.append(JobEvent((run, len(rec.stages), 1 + round(rec.progress * 1000)), "progress",
                               {"stage": rec.stage, "progress": rec.progress}))
    if rec.finished:
        events.append(JobEvent((2 * a + 1, 0, 0), "status", status))
        events.append(JobEvent((2 * a + 1, 1, 0), "job", JobView.from_record(rec).model_dump(mode="json")))
    return events


def events_after(rec: JobRecord, last: EventKey | None) -> list[JobEvent]:
    """The events of ``rec`` a client that has seen up to ``last`` has not: all of them when
    ``last`` is None or lies ahead of the record (a run given back on shutdown starts anew)."""
    events = job_events(rec)
    if last is None or events[-1].key < last:
        return events
    return [e for e in events if e.key > last]
