"""app/core/events.py: a job's events read off its record — in order, with ids that order the
whole history, and a resume (Last-Event-ID) that misses nothing and repeats nothing."""

from __future__ import annotations

import dataclasses
import time

import pytest

from app.core.events import events_after, job_events, parse_event_id
from app.core.jobs import JobRecord


def record(**changes: object) -> JobRecord:
    now = time.time()
    base = JobRecord(
        id="0b6a9f3e-4a0b-4f5e-9a57-1f0c5f0e2c11", owner="", status="queued", mode="repair", options={},
        formats=("stl",), stage=None, progress=0.0, upload_size=684, upload_sha256=None, upload_format="stl",
        upload_content_type="model/stl", upload_filename="part.stl", idempotency_key=None, fingerprint=None,
        created_at=now, updated_at=now, started_at=None, finished_at=None, attempts=0, lease_token=None,
        lease_owner=None, lease_expires_at=None, cancel_requested=False, error_code=None, error_message=None,
        summary=None, timings={}, has_report=False, callback_url=None, callback_status=None, callback_attempts=0,
        callback_error=None)
    return dataclasses.replace(base, **changes)  # type: ignore[arg-type]


def lifecycle() -> list[JobRecord]:
    """A job as a poller sees it: queued, a run that is lost, queued again, a second run that succeeds."""
    t = time.time()
    run1 = dict(status="running", attempts=1, started_at=t)
    run2 = dict(status="running", attempts=2, started_at=t + 5)
    return [
        record(),
        record(**run1, stage="starting", stages=()),
        record(**run1, stage="matching", progress=0.35, stages=("read", "cleanup", "topology", "matching")),
        record(status="queued", attempts=1, started_at=t),  # its worker died: re-queued
        record(**run2, stage="read", stages=("read",)),
        record(**run2, stage="holes", progress=0.6, stages=("read", "cleanup", "topology", "holes")),
        record(**run2, stage="holes", progress=0.7, stages=("read", "cleanup", "topology", "holes")),
        record(status="succeeded", attempts=2, started_at=t + 5, finished_at=t + 9, stage="done", progress=1.0,
               stages=("read", "cleanup", "topology", "holes", "write", "done")),
    ]


def follow(states: list[JobRecord], last: tuple[int, int, int] | None = None) -> list:
    """What a client connected throughout receives (one read of the record per state)."""
    sent = []
    for rec in states:
        for event in events_after(rec, last):
            sent.append(event)
            last = event.key
    return sent


def test_job_events_follow_the_lifecycle_in_order():
    sent = follow(lifecycle())
    keys = [e.key for e in sent]
    assert keys == sorted(keys) and len(set(keys)) == len(keys)
    statuses = [e.data["status"] for e in sent if e.type == "status"]
    assert statuses == ["queued", "running", "queued", "running", "succeeded"]
    second_run = sent[[i for i, e in enumerate(sent) if e.type == "status"][3]:]
    assert [e.data["stage"] for e in second_run if e.type == "stage"] == ["read", "cleanup", "topology", "holes",
                                                                          "write", "done"]
    assert sent[-1].type == "job" and sent[-1].data["status"] == "succeeded"
    progress = [e.data["progress"] for e in second_run if e.type == "progress"]
    assert progress == sorted(progress) and progress[-1] == 1.0


@pytest.mark.parametrize("drop", range(8))
@pytest.mark.parametrize("back", range(8))
def test_resume_with_last_event_id_misses_no_status_or_stage(drop: int, back: int):
    """Connected until state ``drop``, reconnected at state ``back`` with the last id received."""
    states = lifecycle()
    if back < drop:
        pytest.skip("reconnects after the drop")
    before = follow(states[:drop + 1])
    after = follow(states[back:], before[-1].key)
    keys = [e.key for e in before + after]
    assert keys == sorted(keys) and len(set(keys)) == len(keys)  # in order, nothing twice
    final_run = [e.data["stage"] for e in before + after if e.type == "stage" and e.key[0] == 3]
    assert final_run == list(states[-1].stages)  # every stage of the run that succeeded, once, in order
    assert (before + after)[-1].type == "job"
    assert [e.data["status"] for e in before + after if e.type == "status"][-1] == "succeeded"


def test_a_client_that_saw_the_end_gets_nothing_more():
    final = lifecycle()[-1]
    last = job_events(final)[-1]
    assert events_after(final, parse_event_id(last.id)) == []


def test_a_stale_id_from_ahead_of_the_record_gets_the_whole_state():
    # a run given back to the queue on shutdown runs again as the same attempt, from its first stage
    rec = record(status="running", attempts=1, started_at=time.time(), stage="read", stages=("read",))
    events = events_after(rec, (1, 7, 400))
    assert [e.type for e in events] == ["status", "stage", "progress"]


@pytest.mark.parametrize("value", [None, "", "x", "1.2", "1.2.3.4", "a.b.c"])
def test_parse_event_id_ignores_foreign_ids(value):
    assert parse_event_id(value) is None


def test_canceled_before_running_is_queued_then_canceled():
    events = job_events(record(status="canceled", error_code="canceled", finished_at=time.time()))
    assert [(e.type, e.data.get("status")) for e in events] == [("status", "canceled"), ("job", "canceled")]
    assert events[0].key > job_events(record())[0].key
