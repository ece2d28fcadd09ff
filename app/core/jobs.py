"""The job model: statuses, what the API records, what a worker writes, what the store returns.

Lifecycle: ``queued → running → succeeded | failed | canceled`` (a running job whose worker
died is queued again, or failed ``worker_lost``). Times are float seconds since the epoch.
"""

from __future__ import annotations

import uuid
from dataclasses import dataclass, field
from typing import Any, Literal, get_args

from worker.repair.params import InputFormat, MeshFormat

FinalStatus = Literal["succeeded", "failed", "canceled"]
JobStatus = Literal["queued", "running", FinalStatus]
RepairMode = Literal["repair", "analyze"]  # what POST /v1/jobs takes
JobMode = Literal[RepairMode, "csg"]  # csg: submitted to POST /v1/csg
STATUSES: tuple[JobStatus, ...] = get_args(JobStatus)
TERMINAL: frozenset[str] = frozenset(get_args(FinalStatus))


@dataclass(frozen=True)
class InputFile:
    """One uploaded operand of a CSG job, in part order (stored at ``BlobStore.operand_path``)."""

    filename: str | None
    size: int
    sha256: str | None
    format: InputFormat
    content_type: str


@dataclass(frozen=True)
class NewJob:
    """What the API knows when it accepts an upload."""

    owner: str
    mode: JobMode
    options: dict[str, Any]
    formats: tuple[MeshFormat, ...]
    upload_size: int
    upload_sha256: str | None  # None: the worker hashes the upload when it takes the job
    upload_format: InputFormat
    upload_content_type: str
    upload_filename: str | None = None
    idempotency_key: str | None = None
    fingerprint: str | None = None
    callback_url: str | None = None
    inputs: tuple[InputFile, ...] = ()  # a CSG job's operands (the upload_* fields: the first, sizes summed)
    id: str = field(default_factory=lambda: str(uuid.uuid4()))


@dataclass(frozen=True)
class JobRecord:
    id: str
    owner: str
    status: JobStatus
    mode: JobMode
    options: dict[str, Any]
    formats: tuple[MeshFormat, ...]
    stage: str | None
    progress: float
    upload_size: int
    upload_sha256: str | None
    upload_format: InputFormat
    upload_content_type: str
    upload_filename: str | None
    idempotency_key: str | None
    fingerprint: str | None
    created_at: float
    updated_at: float
    started_at: float | None
    finished_at: float | None
    attempts: int
    lease_token: str | None
    lease_owner: str | None
    lease_expires_at: float | None
    cancel_requested: bool
    error_code: str | None
    error_message: str | None
    summary: dict[str, Any] | None
    timings: dict[str, float]
    has_report: bool
    callback_url: str | None
    callback_status: str | None
    callback_attempts: int
    callback_error: str | None
    callback_next_at: float | None = None  # when the callback's next attempt is due
    expires_at: float | None = None  # finished_at + the store's retention: when the sweep deletes it
    stages: tuple[str, ...] = ()  # pipeline stages this run has started, in order
    artifacts: tuple[str, ...] = ()  # files beside the result and report: "preview", "overlay"
    inputs: tuple[InputFile, ...] = ()  # a CSG job's operands, in part order

    @property
    def finished(self) -> bool:
        return self.status in TERMINAL


@dataclass(frozen=True)
class Outcome:
    """How a run ended, as the worker writes it."""

    status: FinalStatus
    error_code: str | None = None
    error_message: str | None = None
    summary: dict[str, Any] | None = None
    timings: dict[str, float] = field(default_factory=dict)
    has_report: bool = False
    stages: tuple[str, ...] | None = None  # the run's whole stage list (None: leave what heartbeats wrote)
    artifacts: tuple[str, ...] = ()


@dataclass(frozen=True)
class Heartbeat:
    owned: bool  # False: the lease was lost (job reaped, deleted or finished elsewhere)
    cancel_requested: bool


@dataclass(frozen=True)
class Reaped:
    job_id: str
    status: JobStatus  # "queued" (to be enqueued again), "failed" (worker_lost) or "canceled"


@dataclass(frozen=True)
class JobPage:
    items: list[JobRecord]
    next_cursor: str | None


@dataclass(frozen=True)
class JobFilter:
    """Which of an owner's jobs a list or a count takes: any of ``statuses`` (empty: all),
    created at or after ``created_after`` and before ``created_before`` (epoch seconds)."""

    statuses: tuple[str, ...] = ()
    created_after: float | None = None
    created_before: float | None = None


class InvalidCursor(ValueError):
    pass
