"""The job-record seam (after huey's ``BaseStorage``): every backend implements these methods."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Protocol

from worker.repair.params import MeshFormat

from ..jobs import Heartbeat, JobFilter, JobPage, JobRecord, NewJob, Outcome, Reaped


class JobStore(Protocol):
    """The job-record seam. Every method is atomic; none raises for a missing job."""

    def create_schema(self) -> None:
        """Create the tables if they are missing (idempotent, safe from several processes)."""

    def create(self, job: NewJob, counters: Mapping[tuple[str, str], float] | None = None) -> tuple[JobRecord, bool]:
        """Insert a queued job (and add ``counters``, in the same transaction); on an (owner,
        idempotency_key) clash return the existing one and False, counting nothing."""

    def get(self, job_id: str, *, on_loop: bool = False) -> JobRecord | None:
        """The job, or None. ``on_loop``: called on the event loop thread (see ``SqlJobStore.inline_reads``)."""

    def list_jobs(self, *, owner: str, status: str | None = None, limit: int, cursor: str | None,
                  where: JobFilter | None = None) -> JobPage:
        """The owner's jobs (of ``status``, or as ``where`` says), newest first; ``cursor`` is the
        opaque ``next_cursor`` of the previous page."""

    def count_by_status(self, *, owner: str | None = None, where: JobFilter | None = None) -> dict[str, int]:
        """Jobs per status (every status, 0 included): all of them, or the owner's, created
        within ``where``'s times (its statuses are ignored: the totals of every status)."""

    def count_queued(self, *, on_loop: bool = False) -> int:
        """Jobs waiting to run (an indexed count: cheap however many finished jobs there are).
        ``on_loop``: called on the event loop thread (see ``SqlJobStore.inline_reads``)."""

    def claim(self, job_id: str, *, worker: str, lease_s: float) -> JobRecord | None:
        """queued → running with a fresh lease token and attempts + 1; None if not queued."""

    def heartbeat(self, job_id: str, token: str, *, lease_s: float, stage: str | None = None,
                  progress: float | None = None, stages: Sequence[str] | None = None) -> Heartbeat:
        """Renew the lease (and record progress: the current stage, its fraction, the stages
        started so far) while the token still owns the job."""

    def queued_without_digest(self, limit: int) -> list[tuple[str, MeshFormat]]:
        """(id, upload format) of queued jobs whose upload is not hashed yet, oldest first."""

    def set_upload_sha256(self, job_id: str, sha256: str) -> None:
        """Record the upload's digest, computed by the worker (once: a digest already there stays)."""

    def finish(self, job_id: str, token: str, outcome: Outcome,
               counters: Mapping[tuple[str, str], float] | None = None) -> bool:
        """running → outcome.status, if the token still owns the job (and add ``counters``, in the
        same transaction)."""

    def release(self, job_id: str, token: str) -> bool:
        """running → queued without counting the attempt (the worker is shutting down)."""

    def cancel(self, job_id: str) -> JobRecord | None:
        """queued → canceled now; running → cancel requested (the worker stops it)."""

    def delete(self, job_id: str) -> bool:
        """Remove a finished job's record."""

    def reap(self, *, max_attempts: int, now: float | None = None) -> list[Reaped]:
        """Jobs whose lease expired: re-queue them, or fail them (``worker_lost``) after max_attempts."""

    def set_callback(self, job_id: str, *, status: str, attempts: int, error: str | None,
                     next_at: float | None = None) -> None:
        """Record a callback attempt's outcome; ``next_at``: when the next attempt is due."""

    def claim_callback(self, job_id: str, *, now: float, lease_s: float) -> JobRecord | None:
        """A due pending callback claimed for one attempt (a duplicate message finds nothing)."""

    def due_callbacks(self, before: float, limit: int = 100) -> list[str]:
        """Finished jobs whose pending callback was due before ``before`` (lost messages)."""

    def owner_usage(self, owner: str) -> tuple[int, int]:
        """(queued jobs, upload bytes stored) of one owner: the per-key quotas."""

    def stored_bytes(self) -> int: ...

    def expired(self, before: float, limit: int = 100) -> list[str]:
        """Finished jobs older than the retention, oldest first."""

    def queued_before(self, before: float, limit: int = 1000) -> list[str]:
        """Jobs queued (not updated) since before ``before``: the reaper checks they have a message."""

    def oldest_queued_at(self) -> float | None: ...

    def beat_worker(self, worker_id: str, *, now: float | None = None) -> None:
        """A worker's liveness beat (``workers.last_seen``)."""

    def workers_seen(self, since: float) -> int: ...

    def forget_worker(self, worker_id: str) -> None: ...

    def add_counters(self, increments: Mapping[tuple[str, str], float]) -> None:
        """Add to the shared metric counters, keyed by (name, labels)."""

    def counters(self) -> dict[tuple[str, str], float]: ...

    def ping(self) -> None:
        """Raise if the database cannot be reached."""
