""":class:`SqlJobStore`, the job store on SQLite or PostgreSQL, and :func:`open_store`."""

from __future__ import annotations

import base64
import binascii
import dataclasses
import json
import threading
import time
import uuid
from collections.abc import Iterator, Mapping, Sequence
from contextlib import AbstractContextManager, contextmanager, nullcontext
from typing import Any

import sqlalchemy as sa
from sqlalchemy.dialects import postgresql
from sqlalchemy.dialects import sqlite as sqlite_dialect
from sqlalchemy.engine import Connection, Engine, RowMapping
from sqlalchemy.exc import IntegrityError

from worker.repair.params import MeshFormat

from ..jobs import (
    STATUSES,
    TERMINAL,
    Heartbeat,
    InputFile,
    InvalidCursor,
    JobFilter,
    JobPage,
    JobRecord,
    JobStatus,
    NewJob,
    Outcome,
    Reaped,
)
from ..settings import Settings
from . import sqlite
from .schema import create_schema, tables

_JSON_COLUMNS = ("options", "formats", "summary", "timings", "stages", "artifacts", "inputs")


def _encode_cursor(rec: JobRecord) -> str:
    return base64.urlsafe_b64encode(f"{rec.created_at!r}|{rec.id}".encode()).decode().rstrip("=")


def _decode_cursor(cursor: str) -> tuple[float, str]:
    try:
        raw = base64.urlsafe_b64decode(cursor + "=" * (-len(cursor) % 4)).decode()
        created, job_id = raw.split("|", 1)
        return float(created), job_id
    except (ValueError, binascii.Error, UnicodeDecodeError) as exc:
        raise InvalidCursor(f"invalid cursor {cursor!r}") from exc


class SqlJobStore:
    """:class:`JobStore` on SQLite or PostgreSQL (SQLAlchemy Core, one statement per state change)."""

    def __init__(self, url: str, *, schema: str | None = None, retention_s: float | None = None):
        self.url = url
        self.retention_s = retention_s
        is_sqlite = url.startswith("sqlite")
        self.schema = None if is_sqlite else schema
        self.engine: Engine
        if is_sqlite:
            self.engine, self._loop_engine = sqlite.create_engines(url)
        else:
            self.engine = sa.create_engine(url, pool_pre_ping=True, pool_size=5, max_overflow=10)
            self._loop_engine = self.engine
        self._write_lock: AbstractContextManager[Any] = threading.Lock() if is_sqlite else nullcontext()
        self._lock_path = sqlite.lock_path(url) if is_sqlite else None
        # SQLite in WAL mode: a read is local and never waits for a writer, so a short one can
        # run on the event loop (a thread hop costs more than the query under load).
        self.inline_reads = is_sqlite
        self._md, self.jobs, self._counters, self.workers = tables(self.schema)
        self._insert = sqlite_dialect.insert if is_sqlite else postgresql.insert

    def dispose(self) -> None:
        self.engine.dispose()
        self._loop_engine.dispose()

    @contextmanager
    def _tx(self) -> Iterator[Connection]:
        """A read-write transaction. On SQLite, writers queue first: this process's threads on a
        mutex, then every process of the data dir on an exclusive ``flock`` of ``<database>.lock``,
        which wakes a waiter as soon as it is free (SQLite's busy handler sleeps between retries:
        bench/README.md, "Service benchmark")."""
        with self._write_lock, sqlite.file_lock(self._lock_path), self.engine.begin() as conn:
            yield conn

    @contextmanager
    def _read(self, engine: Engine | None = None) -> Iterator[Connection]:
        """A read-only transaction: on SQLite a deferred BEGIN, which in WAL mode neither waits
        for writers nor holds them up."""
        with (engine or self.engine).connect() as conn:
            conn.execution_options(**{sqlite.READ_ONLY: True})
            with conn.begin():
                yield conn

    # --- schema -------------------------------------------------------------------------------

    def create_schema(self) -> None:
        with self._tx() as conn:
            create_schema(conn, self._md, self.jobs)

    # --- rows ---------------------------------------------------------------------------------

    def _record(self, row: RowMapping) -> JobRecord:
        data = dict(row)
        if self.retention_s is not None and data.get("finished_at") is not None:
            data["expires_at"] = data["finished_at"] + self.retention_s
        for name in _JSON_COLUMNS:
            data[name] = json.loads(data[name]) if data[name] is not None else None
        data["formats"] = tuple(data["formats"])
        data["stages"] = tuple(data["stages"] or ())
        data["artifacts"] = tuple(data["artifacts"] or ())
        data["inputs"] = tuple(InputFile(**item) for item in data["inputs"] or ())
        data["timings"] = data["timings"] or {}
        data["cancel_requested"] = bool(data["cancel_requested"])
        data["has_report"] = bool(data["has_report"])
        return JobRecord(**data)

    def _select_one(self, conn: Connection, job_id: str) -> JobRecord | None:
        row = conn.execute(sa.select(self.jobs).where(self.jobs.c.id == job_id)).mappings().first()
        return self._record(row) if row is not None else None

    def create(self, job: NewJob, counters: Mapping[tuple[str, str], float] | None = None) -> tuple[JobRecord, bool]:
        now = time.time()
        values = {
            "id": job.id, "owner": job.owner, "status": "queued", "mode": job.mode,
            "options": json.dumps(job.options, sort_keys=True), "formats": json.dumps(list(job.formats)),
            "progress": 0.0, "upload_size": job.upload_size, "upload_sha256": job.upload_sha256,
            "upload_format": job.upload_format, "upload_content_type": job.upload_content_type,
            "upload_filename": job.upload_filename, "idempotency_key": job.idempotency_key,
            "fingerprint": job.fingerprint, "created_at": now, "updated_at": now, "attempts": 0,
            "cancel_requested": False, "timings": "{}", "has_report": False,
            "callback_url": job.callback_url, "callback_attempts": 0,
            "callback_status": "pending" if job.callback_url else None, "stages": "[]", "artifacts": "[]",
            "inputs": json.dumps([dataclasses.asdict(item) for item in job.inputs]),
        }
        try:
            with self._tx() as conn:
                conn.execute(self.jobs.insert().values(**values))
                rec = self._select_one(conn, job.id)
                if counters:
                    self._add_counters(conn, counters)
        except IntegrityError:
            if job.idempotency_key is None:
                raise
            with self._read() as conn:
                row = conn.execute(sa.select(self.jobs).where(
                    self.jobs.c.owner == job.owner, self.jobs.c.idempotency_key == job.idempotency_key,
                )).mappings().first()
            if row is None:  # the clashing job was deleted in between
                return self.create(job, counters)
            return self._record(row), False
        assert rec is not None
        return rec, True

    def get(self, job_id: str, *, on_loop: bool = False) -> JobRecord | None:
        with self._read(self._loop_engine if on_loop else None) as conn:
            return self._select_one(conn, job_id)

    def _where(self, q: Any, owner: str | None, where: JobFilter) -> Any:
        j = self.jobs
        if owner is not None:
            q = q.where(j.c.owner == owner)
        if where.statuses:
            q = q.where(j.c.status.in_(where.statuses))
        if where.created_after is not None:
            q = q.where(j.c.created_at >= where.created_after)
        if where.created_before is not None:
            q = q.where(j.c.created_at < where.created_before)
        return q

    def list_jobs(self, *, owner: str, status: str | None = None, limit: int, cursor: str | None,
                  where: JobFilter | None = None) -> JobPage:
        j = self.jobs
        where = where or JobFilter()
        if status is not None:
            where = JobFilter((status,), where.created_after, where.created_before)
        q = self._where(sa.select(j), owner, where)
        if cursor:
            created, job_id = _decode_cursor(cursor)
            q = q.where(sa.or_(j.c.created_at < created, sa.and_(j.c.created_at == created, j.c.id < job_id)))
        q = q.order_by(j.c.created_at.desc(), j.c.id.desc()).limit(limit + 1)
        with self._read() as conn:
            records = [self._record(r) for r in conn.execute(q).mappings()]
        more = len(records) > limit
        records = records[:limit]
        return JobPage(records, _encode_cursor(records[-1]) if more and records else None)

    def count_by_status(self, *, owner: str | None = None, where: JobFilter | None = None) -> dict[str, int]:
        j = self.jobs
        q = self._where(sa.select(j.c.status, sa.func.count()), owner, JobFilter(
            (), where.created_after, where.created_before) if where else JobFilter()).group_by(j.c.status)
        with self._read() as conn:
            rows = conn.execute(q).all()
        counts: dict[str, int] = dict.fromkeys(STATUSES, 0)
        counts.update({status: int(n) for status, n in rows})
        return counts

    def count_queued(self, *, on_loop: bool = False) -> int:
        j = self.jobs
        with self._read(self._loop_engine if on_loop else None) as conn:
            return int(conn.execute(sa.select(sa.func.count()).select_from(j).where(j.c.status == "queued")).scalar_one())

    # --- worker side --------------------------------------------------------------------------

    def claim(self, job_id: str, *, worker: str, lease_s: float) -> JobRecord | None:
        j = self.jobs
        now = time.time()
        token = str(uuid.uuid4())
        with self._tx() as conn:
            done = conn.execute(j.update().where(j.c.id == job_id, j.c.status == "queued").values(
                status="running", lease_token=token, lease_owner=worker, lease_expires_at=now + lease_s,
                attempts=j.c.attempts + 1, started_at=now, updated_at=now, stage="starting", progress=0.0,
                stages="[]",
            )).rowcount
            return self._select_one(conn, job_id) if done else None

    def heartbeat(self, job_id: str, token: str, *, lease_s: float, stage: str | None = None,
                  progress: float | None = None, stages: Sequence[str] | None = None) -> Heartbeat:
        j = self.jobs
        now = time.time()
        values: dict[str, Any] = {"lease_expires_at": now + lease_s, "updated_at": now}
        if stage is not None:
            values["stage"] = stage
        if stages is not None:
            values["stages"] = json.dumps(list(stages))
        if progress is not None:
            values["progress"] = min(max(progress, 0.0), 1.0)
        with self._tx() as conn:
            row = conn.execute(j.update().where(j.c.id == job_id, j.c.status == "running",
                                                j.c.lease_token == token)
                               .values(**values).returning(j.c.cancel_requested)).first()
        return Heartbeat(owned=row is not None, cancel_requested=bool(row and row[0]))

    def queued_without_digest(self, limit: int) -> list[tuple[str, MeshFormat]]:
        j = self.jobs
        query = (sa.select(j.c.id, j.c.upload_format).where(j.c.status == "queued", j.c.upload_sha256.is_(None))
                 .order_by(j.c.created_at).limit(limit))
        with self._read() as conn:
            return [(row.id, row.upload_format) for row in conn.execute(query)]

    def set_upload_sha256(self, job_id: str, sha256: str) -> None:
        j = self.jobs
        with self._tx() as conn:
            conn.execute(j.update().where(j.c.id == job_id, j.c.upload_sha256.is_(None)).values(upload_sha256=sha256))

    def finish(self, job_id: str, token: str, outcome: Outcome,
               counters: Mapping[tuple[str, str], float] | None = None) -> bool:
        j = self.jobs
        now = time.time()
        values: dict[str, Any] = {
            "status": outcome.status, "error_code": outcome.error_code, "error_message": outcome.error_message,
            "summary": json.dumps(outcome.summary) if outcome.summary is not None else None,
            "timings": json.dumps(outcome.timings), "has_report": outcome.has_report,
            "finished_at": now, "updated_at": now, "lease_token": None, "lease_expires_at": None,
            "artifacts": json.dumps(list(outcome.artifacts)),
            "callback_next_at": self._callback_due(now),
        }
        if outcome.stages is not None:
            values["stages"] = json.dumps(list(outcome.stages))
        if outcome.status == "succeeded":
            values.update(stage="done", progress=1.0)
        with self._tx() as conn:
            done = bool(conn.execute(j.update().where(j.c.id == job_id, j.c.status == "running",
                                                      j.c.lease_token == token).values(**values)).rowcount)
            if done and counters:  # in the same transaction: a worker killed right after counts it once
                self._add_counters(conn, counters)
            return done

    def release(self, job_id: str, token: str) -> bool:
        j = self.jobs
        with self._tx() as conn:
            return bool(conn.execute(j.update().where(
                j.c.id == job_id, j.c.status == "running", j.c.lease_token == token,
            ).values(status="queued", lease_token=None, lease_owner=None, lease_expires_at=None, stage=None,
                     progress=0.0, stages="[]", attempts=j.c.attempts - 1, updated_at=time.time())).rowcount)

    def cancel(self, job_id: str) -> JobRecord | None:
        j = self.jobs
        now = time.time()
        with self._tx() as conn:
            conn.execute(j.update().where(j.c.id == job_id, j.c.status == "queued").values(
                status="canceled", finished_at=now, updated_at=now, error_code="canceled",
                error_message="canceled by the client before it ran"))
            conn.execute(j.update().where(j.c.id == job_id, j.c.status == "running").values(
                cancel_requested=True, updated_at=now))
            return self._select_one(conn, job_id)

    def delete(self, job_id: str) -> bool:
        j = self.jobs
        with self._tx() as conn:
            return bool(conn.execute(j.delete().where(j.c.id == job_id, j.c.status.in_(TERMINAL))).rowcount)

    def reap(self, *, max_attempts: int, now: float | None = None) -> list[Reaped]:
        j = self.jobs
        now = time.time() if now is None else now
        with self._read() as conn:
            stale = conn.execute(sa.select(j.c.id, j.c.lease_token, j.c.attempts, j.c.cancel_requested).where(
                j.c.status == "running", j.c.lease_expires_at < now)).all()
        reaped: list[Reaped] = []
        for job_id, token, attempts, cancel_requested in stale:
            status: JobStatus
            values: dict[str, Any]
            if cancel_requested:
                status, values = "canceled", {"error_code": "canceled",
                                              "error_message": "canceled; its worker stopped answering"}
            elif attempts >= max_attempts:
                status, values = "failed", {
                    "error_code": "worker_lost",
                    "error_message": f"the worker running it stopped answering, {attempts} time(s)"}
            else:
                status, values = "queued", {"stage": None, "progress": 0.0, "lease_owner": None, "stages": "[]"}
            if status != "queued":
                values["finished_at"] = now
                values["callback_next_at"] = self._callback_due(now)
            with self._tx() as conn:
                done = conn.execute(j.update().where(j.c.id == job_id, j.c.status == "running",
                                                     j.c.lease_token == token).values(
                    status=status, lease_token=None, lease_expires_at=None, updated_at=now, **values)).rowcount
            if done:
                reaped.append(Reaped(job_id, status))
        return reaped

    def _callback_due(self, now: float) -> Any:
        """``callback_next_at`` of a job that just finished: now, if it has a callback."""
        return sa.case((self.jobs.c.callback_url.is_not(None), now), else_=None)

    def set_callback(self, job_id: str, *, status: str, attempts: int, error: str | None,
                     next_at: float | None = None) -> None:
        j = self.jobs
        with self._tx() as conn:
            conn.execute(j.update().where(j.c.id == job_id).values(
                callback_status=status, callback_attempts=attempts, callback_error=error, callback_next_at=next_at))

    def claim_callback(self, job_id: str, *, now: float, lease_s: float) -> JobRecord | None:
        """A pending callback that is due, claimed for one attempt (its due time moved past the
        attempt's end, so a duplicate message finds nothing to do); None otherwise."""
        j = self.jobs
        with self._tx() as conn:
            done = conn.execute(j.update().where(
                j.c.id == job_id, j.c.callback_status == "pending", j.c.callback_next_at <= now,
                j.c.status.in_(TERMINAL)).values(callback_next_at=now + lease_s)).rowcount
            return self._select_one(conn, job_id) if done else None

    def due_callbacks(self, before: float, limit: int = 100) -> list[str]:
        """Ids of finished jobs whose pending callback was due before ``before``."""
        j = self.jobs
        query = (sa.select(j.c.id).where(j.c.callback_status == "pending", j.c.callback_next_at < before,
                                         j.c.status.in_(TERMINAL)).order_by(j.c.callback_next_at).limit(limit))
        with self._read() as conn:
            return [row.id for row in conn.execute(query)]

    # --- quotas, retention, liveness ----------------------------------------------------------

    def owner_usage(self, owner: str) -> tuple[int, int]:
        """(queued jobs, upload bytes stored) of one owner."""
        j = self.jobs
        queued = sa.func.coalesce(sa.func.sum(sa.case((j.c.status == "queued", 1), else_=0)), 0)
        with self._read() as conn:
            row = conn.execute(sa.select(queued, sa.func.coalesce(sa.func.sum(j.c.upload_size), 0))
                               .where(j.c.owner == owner)).one()
        return int(row[0]), int(row[1])

    def stored_bytes(self) -> int:
        """Upload bytes of every job kept (results and reports come on top)."""
        j = self.jobs
        with self._read() as conn:
            return int(conn.execute(sa.select(sa.func.coalesce(sa.func.sum(j.c.upload_size), 0))).scalar_one())

    def expired(self, before: float, limit: int = 100) -> list[str]:
        """Ids of jobs that finished before ``before`` (retention), oldest first."""
        j = self.jobs
        query = (sa.select(j.c.id).where(j.c.status.in_(TERMINAL), j.c.finished_at < before)
                 .order_by(j.c.finished_at).limit(limit))
        with self._read() as conn:
            return [row.id for row in conn.execute(query)]

    def queued_before(self, before: float, limit: int = 1000) -> list[str]:
        """Ids of jobs queued since before ``before`` (candidates for a lost message), oldest first."""
        j = self.jobs
        query = (sa.select(j.c.id).where(j.c.status == "queued", j.c.updated_at < before)
                 .order_by(j.c.created_at).limit(limit))
        with self._read() as conn:
            return [row.id for row in conn.execute(query)]

    def oldest_queued_at(self) -> float | None:
        j = self.jobs
        with self._read() as conn:
            return conn.execute(sa.select(sa.func.min(j.c.created_at)).where(j.c.status == "queued")).scalar_one()

    def beat_worker(self, worker_id: str, *, now: float | None = None) -> None:
        """Record that a worker is alive (its row is made on its first beat)."""
        w = self.workers
        now = time.time() if now is None else now
        stmt = self._insert(w).values(id=worker_id, started_at=now, last_seen=now)
        with self._tx() as conn:
            conn.execute(stmt.on_conflict_do_update(index_elements=[w.c.id], set_={"last_seen": now}))
            conn.execute(w.delete().where(w.c.last_seen < now - 86400.0))  # long-gone workers

    def workers_seen(self, since: float) -> int:
        """Workers that beat at or after ``since``."""
        w = self.workers
        with self._read() as conn:
            return int(conn.execute(sa.select(sa.func.count()).select_from(w).where(w.c.last_seen >= since)).scalar_one())

    def forget_worker(self, worker_id: str) -> None:
        w = self.workers
        with self._tx() as conn:
            conn.execute(w.delete().where(w.c.id == worker_id))

    # --- metrics ------------------------------------------------------------------------------

    def add_counters(self, increments: Mapping[tuple[str, str], float]) -> None:
        if not increments:
            return
        with self._tx() as conn:
            self._add_counters(conn, increments)

    def _add_counters(self, conn: Connection, increments: Mapping[tuple[str, str], float]) -> None:
        c = self._counters
        rows = [{"name": name, "labels": labels, "value": value} for (name, labels), value in sorted(increments.items())]
        stmt = self._insert(c).values(rows)
        conn.execute(stmt.on_conflict_do_update(
            index_elements=[c.c.name, c.c.labels], set_={"value": c.c.value + stmt.excluded.value}))

    def counters(self) -> dict[tuple[str, str], float]:
        c = self._counters
        with self._read() as conn:
            return {(n, lab): float(v) for n, lab, v in conn.execute(sa.select(c.c.name, c.c.labels, c.c.value))}

    def ping(self) -> None:
        with self._read() as conn:
            conn.execute(sa.text("SELECT 1"))


def open_store(settings: Settings) -> SqlJobStore:
    """The job store the settings name (``settings.sqlalchemy_url``, ``settings.database_schema``)."""
    return SqlJobStore(settings.sqlalchemy_url, schema=settings.database_schema, retention_s=settings.retention_s)
