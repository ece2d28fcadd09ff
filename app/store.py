"""Job records: the one source of truth the API serves and the workers update.

A short Protocol (:class:`JobStore`, after huey's ``BaseStorage``) with one implementation
over SQLAlchemy Core that serves both backends: SQLite (the embedded default, a file in the
data dir) and PostgreSQL (by URL, optionally in its own schema). Contract tests run the
same cases against both.

Concurrency rules, which hold on both engines:

- every state change is one conditional ``UPDATE … WHERE status = … [AND lease_token = …]``,
  so two workers can never both claim, finish or reap the same job;
- a claim hands out a fresh ``lease_token``; heartbeats and the final write carry it, so a
  worker presumed dead (its lease expired, the job re-queued) cannot overwrite a newer attempt.

Times are float seconds since the epoch.
"""

from __future__ import annotations

import base64
import binascii
import json
import os
import threading
import time
import uuid
from collections.abc import Iterator, Mapping
from contextlib import AbstractContextManager, contextmanager, nullcontext
from dataclasses import dataclass, field
from typing import Any, Literal, Protocol

import sqlalchemy as sa
from sqlalchemy import event
from sqlalchemy.dialects import postgresql, sqlite
from sqlalchemy.engine import Connection, Engine, RowMapping
from sqlalchemy.exc import IntegrityError

from .settings import Settings

try:
    import fcntl
except ImportError:  # Windows: SQLite's busy handler alone
    fcntl = None  # type: ignore[assignment]

JobStatus = Literal["queued", "running", "succeeded", "failed", "canceled"]
JobMode = Literal["repair", "analyze"]
STATUSES: tuple[JobStatus, ...] = ("queued", "running", "succeeded", "failed", "canceled")
TERMINAL: frozenset[str] = frozenset({"succeeded", "failed", "canceled"})


@dataclass(frozen=True)
class NewJob:
    """What the API knows when it accepts an upload."""

    owner: str
    mode: JobMode
    options: dict[str, Any]
    formats: tuple[str, ...]
    upload_size: int
    upload_sha256: str | None  # None: the worker hashes the upload when it takes the job
    upload_format: str
    upload_content_type: str
    upload_filename: str | None = None
    idempotency_key: str | None = None
    fingerprint: str | None = None
    callback_url: str | None = None
    id: str = field(default_factory=lambda: str(uuid.uuid4()))


@dataclass(frozen=True)
class JobRecord:
    id: str
    owner: str
    status: JobStatus
    mode: JobMode
    options: dict[str, Any]
    formats: tuple[str, ...]
    stage: str | None
    progress: float
    upload_size: int
    upload_sha256: str | None
    upload_format: str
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

    @property
    def finished(self) -> bool:
        return self.status in TERMINAL


@dataclass(frozen=True)
class Outcome:
    """How a run ended, as the worker writes it."""

    status: Literal["succeeded", "failed", "canceled"]
    error_code: str | None = None
    error_message: str | None = None
    summary: dict[str, Any] | None = None
    timings: dict[str, float] = field(default_factory=dict)
    has_report: bool = False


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


class InvalidCursor(ValueError):
    pass


class JobStore(Protocol):
    """The job-record seam. Every method is atomic; none raises for a missing job."""

    def create_schema(self) -> None:
        """Create the tables if they are missing (idempotent, safe from several processes)."""

    def create(self, job: NewJob, counters: Mapping[tuple[str, str], float] | None = None) -> tuple[JobRecord, bool]:
        """Insert a queued job (and add ``counters``, in the same transaction); on an (owner,
        idempotency_key) clash return the existing one and False, counting nothing."""

    def get(self, job_id: str) -> JobRecord | None: ...

    def list_jobs(self, *, owner: str, status: str | None, limit: int, cursor: str | None) -> JobPage:
        """Newest first; ``cursor`` is the opaque ``next_cursor`` of the previous page."""

    def count_by_status(self) -> dict[str, int]: ...

    def count_queued(self, *, on_loop: bool = False) -> int:
        """Jobs waiting to run (an indexed count: cheap however many finished jobs there are).
        ``on_loop``: called on the event loop thread (see ``SqlJobStore.inline_reads``)."""

    def claim(self, job_id: str, *, worker: str, lease_s: float) -> JobRecord | None:
        """queued → running with a fresh lease token and attempts + 1; None if not queued."""

    def heartbeat(self, job_id: str, token: str, *, lease_s: float, stage: str | None = None,
                  progress: float | None = None) -> Heartbeat:
        """Renew the lease (and record progress) while the token still owns the job."""

    def queued_without_digest(self, limit: int) -> list[tuple[str, str]]:
        """(id, upload format) of queued jobs whose upload is not hashed yet, oldest first."""

    def set_upload_sha256(self, job_id: str, sha256: str) -> None:
        """Record the upload's digest, computed by the worker (once: a digest already there stays)."""

    def finish(self, job_id: str, token: str, outcome: Outcome) -> bool:
        """running → outcome.status, if the token still owns the job."""

    def release(self, job_id: str, token: str) -> bool:
        """running → queued without counting the attempt (the worker is shutting down)."""

    def cancel(self, job_id: str) -> JobRecord | None:
        """queued → canceled now; running → cancel requested (the worker stops it)."""

    def delete(self, job_id: str) -> bool:
        """Remove a finished job's record."""

    def reap(self, *, max_attempts: int, now: float | None = None) -> list[Reaped]:
        """Jobs whose lease expired: re-queue them, or fail them (``worker_lost``) after max_attempts."""

    def set_callback(self, job_id: str, *, status: str, attempts: int, error: str | None) -> None: ...

    def add_counters(self, increments: Mapping[tuple[str, str], float]) -> None:
        """Add to the shared metric counters, keyed by (name, labels)."""

    def counters(self) -> dict[tuple[str, str], float]: ...

    def ping(self) -> None:
        """Raise if the database cannot be reached."""


_JSON_COLUMNS = ("options", "formats", "summary", "timings")


def _allow_null_upload_sha256(conn: Connection, jobs: sa.Table) -> None:
    """Job tables made before the worker hashed uploads have ``upload_sha256 NOT NULL``: relax it.

    PostgreSQL alters the column; SQLite cannot, so its table is rebuilt (copy, drop, rename)
    in the same transaction, with its indexes made anew.
    """
    column = next(c for c in sa.inspect(conn).get_columns(jobs.name, schema=jobs.schema) if c["name"] == "upload_sha256")
    if column["nullable"]:
        return
    if conn.dialect.name != "sqlite":
        table = conn.dialect.identifier_preparer.format_table(jobs)
        conn.execute(sa.text(f"ALTER TABLE {table} ALTER COLUMN upload_sha256 DROP NOT NULL"))
        return
    conn.execute(sa.text(f"ALTER TABLE {jobs.name} RENAME TO {jobs.name}_old"))
    for index in sa.inspect(conn).get_indexes(f"{jobs.name}_old"):
        conn.execute(sa.text(f'DROP INDEX "{index["name"]}"'))
    jobs.create(conn)
    names = ", ".join(c.name for c in jobs.columns)
    conn.execute(sa.text(f"INSERT INTO {jobs.name} ({names}) SELECT {names} FROM {jobs.name}_old"))
    conn.execute(sa.text(f"DROP TABLE {jobs.name}_old"))


def _tables(schema: str | None) -> tuple[sa.MetaData, sa.Table, sa.Table]:
    md = sa.MetaData(schema=schema)
    s = sa.String
    jobs = sa.Table(
        "jobs", md,
        sa.Column("id", s(36), primary_key=True),
        sa.Column("owner", s(64), nullable=False, server_default=""),
        sa.Column("status", s(16), nullable=False),
        sa.Column("mode", s(16), nullable=False),
        sa.Column("options", sa.Text, nullable=False),
        sa.Column("formats", sa.Text, nullable=False),
        sa.Column("stage", s(64)),
        sa.Column("progress", sa.Float, nullable=False, server_default="0"),
        sa.Column("upload_size", sa.BigInteger, nullable=False),
        sa.Column("upload_sha256", s(64)),
        sa.Column("upload_format", s(8), nullable=False),
        sa.Column("upload_content_type", s(255), nullable=False),
        sa.Column("upload_filename", s(255)),
        sa.Column("idempotency_key", s(255)),
        sa.Column("fingerprint", s(64)),
        sa.Column("created_at", sa.Float, nullable=False),
        sa.Column("updated_at", sa.Float, nullable=False),
        sa.Column("started_at", sa.Float),
        sa.Column("finished_at", sa.Float),
        sa.Column("attempts", sa.Integer, nullable=False, server_default="0"),
        sa.Column("lease_token", s(36)),
        sa.Column("lease_owner", s(255)),
        sa.Column("lease_expires_at", sa.Float),
        sa.Column("cancel_requested", sa.Boolean, nullable=False, server_default=sa.false()),
        sa.Column("error_code", s(64)),
        sa.Column("error_message", sa.Text),
        sa.Column("summary", sa.Text),
        sa.Column("timings", sa.Text, nullable=False, server_default="{}"),
        sa.Column("has_report", sa.Boolean, nullable=False, server_default=sa.false()),
        sa.Column("callback_url", sa.Text),
        sa.Column("callback_status", s(16)),
        sa.Column("callback_attempts", sa.Integer, nullable=False, server_default="0"),
        sa.Column("callback_error", sa.Text),
        sa.UniqueConstraint("owner", "idempotency_key", name="jobs_owner_idempotency_key"),
        sa.Index("jobs_owner_created", "owner", "created_at", "id"),
        sa.Index("jobs_status_lease", "status", "lease_expires_at"),
    )
    counters = sa.Table(
        "metric_counters", md,
        sa.Column("name", s(64), primary_key=True),
        sa.Column("labels", s(255), primary_key=True),
        sa.Column("value", sa.Float, nullable=False),
    )
    return md, jobs, counters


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

    def __init__(self, url: str, *, schema: str | None = None):
        self.url = url
        is_sqlite = url.startswith("sqlite")
        self.schema = None if is_sqlite else schema
        if is_sqlite:
            self.engine: Engine = sa.create_engine(url, connect_args={"check_same_thread": False, "timeout": 30})
            # The event loop's own connection for inline reads: never waits for the pool that
            # the worker threads share.
            self._loop_engine = sa.create_engine(url, poolclass=sa.pool.SingletonThreadPool,
                                                 connect_args={"check_same_thread": False, "timeout": 30})
            for engine in (self.engine, self._loop_engine):
                event.listen(engine, "connect", _sqlite_on_connect)
                event.listen(engine, "begin", _sqlite_on_begin)
        else:
            self.engine = sa.create_engine(url, pool_pre_ping=True, pool_size=5, max_overflow=10)
            self._loop_engine = self.engine
        self._write_lock: AbstractContextManager[Any] = threading.Lock() if is_sqlite else nullcontext()
        self._lock_path = _sqlite_lock_path(url) if is_sqlite else None
        # SQLite in WAL mode: a read is local and never waits for a writer, so a short one can
        # run on the event loop (a thread hop costs more than the query under load).
        self.inline_reads = is_sqlite
        self._md, self.jobs, self._counters = _tables(self.schema)
        self._insert = sqlite.insert if is_sqlite else postgresql.insert

    def dispose(self) -> None:
        self.engine.dispose()
        self._loop_engine.dispose()

    @contextmanager
    def _tx(self) -> Iterator[Connection]:
        """A read-write transaction. On SQLite, writers queue first: this process's threads on a
        mutex, then every process of the data dir (API processes, workers) on an exclusive
        ``flock`` of ``<database>.lock``. BEGIN IMMEDIATE behind another writer would otherwise
        wait in SQLite's busy handler, which sleeps 1, 2, 5, 10, 15, 20, 25 … ms between retries
        (a 137 ms wait was measured under the service benchmark); a waiter on the lock is woken
        as soon as it is free."""
        with self._write_lock, _file_lock(self._lock_path), self.engine.begin() as conn:
            yield conn

    @contextmanager
    def _read(self, engine: Engine | None = None) -> Iterator[Connection]:
        """A read-only transaction: on SQLite a deferred BEGIN, which in WAL mode neither waits
        for writers nor holds them up."""
        with (engine or self.engine).connect() as conn:
            conn.execution_options(printprep_read_only=True)
            with conn.begin():
                yield conn

    # --- schema -------------------------------------------------------------------------------

    def create_schema(self) -> None:
        with self._tx() as conn:
            if self.engine.dialect.name == "postgresql":
                # Serialize concurrent first starts (API and workers at once).
                conn.execute(sa.text("SELECT pg_advisory_xact_lock(4242001)"))
                if self.schema:
                    conn.execute(sa.text(f'CREATE SCHEMA IF NOT EXISTS "{self.schema}"'))
            self._md.create_all(conn, checkfirst=True)
            _allow_null_upload_sha256(conn, self.jobs)

    def drop_schema(self) -> None:
        """Drop the tables (and the PostgreSQL schema, when one is set). For tests."""
        with self._tx() as conn:
            if self.engine.dialect.name == "postgresql" and self.schema:
                conn.execute(sa.text(f'DROP SCHEMA IF EXISTS "{self.schema}" CASCADE'))
            else:
                self._md.drop_all(conn)

    # --- rows ---------------------------------------------------------------------------------

    @staticmethod
    def _record(row: RowMapping) -> JobRecord:
        data = dict(row)
        for name in _JSON_COLUMNS:
            data[name] = json.loads(data[name]) if data[name] is not None else None
        data["formats"] = tuple(data["formats"])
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
            "callback_status": "pending" if job.callback_url else None,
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

    def get(self, job_id: str) -> JobRecord | None:
        with self._read() as conn:
            return self._select_one(conn, job_id)

    def list_jobs(self, *, owner: str, status: str | None, limit: int, cursor: str | None) -> JobPage:
        j = self.jobs
        q = sa.select(j).where(j.c.owner == owner)
        if status is not None:
            q = q.where(j.c.status == status)
        if cursor:
            created, job_id = _decode_cursor(cursor)
            q = q.where(sa.or_(j.c.created_at < created, sa.and_(j.c.created_at == created, j.c.id < job_id)))
        q = q.order_by(j.c.created_at.desc(), j.c.id.desc()).limit(limit + 1)
        with self._read() as conn:
            records = [self._record(r) for r in conn.execute(q).mappings()]
        more = len(records) > limit
        records = records[:limit]
        return JobPage(records, _encode_cursor(records[-1]) if more and records else None)

    def count_by_status(self) -> dict[str, int]:
        j = self.jobs
        with self._read() as conn:
            rows = conn.execute(sa.select(j.c.status, sa.func.count()).group_by(j.c.status)).all()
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
            )).rowcount
            return self._select_one(conn, job_id) if done else None

    def heartbeat(self, job_id: str, token: str, *, lease_s: float, stage: str | None = None,
                  progress: float | None = None) -> Heartbeat:
        j = self.jobs
        now = time.time()
        values: dict[str, Any] = {"lease_expires_at": now + lease_s, "updated_at": now}
        if stage is not None:
            values["stage"] = stage
        if progress is not None:
            values["progress"] = min(max(progress, 0.0), 1.0)
        with self._tx() as conn:
            row = conn.execute(j.update().where(j.c.id == job_id, j.c.status == "running",
                                                j.c.lease_token == token)
                               .values(**values).returning(j.c.cancel_requested)).first()
        return Heartbeat(owned=row is not None, cancel_requested=bool(row and row[0]))

    def queued_without_digest(self, limit: int) -> list[tuple[str, str]]:
        j = self.jobs
        query = (sa.select(j.c.id, j.c.upload_format).where(j.c.status == "queued", j.c.upload_sha256.is_(None))
                 .order_by(j.c.created_at).limit(limit))
        with self._read() as conn:
            return [(row.id, row.upload_format) for row in conn.execute(query)]

    def set_upload_sha256(self, job_id: str, sha256: str) -> None:
        j = self.jobs
        with self._tx() as conn:
            conn.execute(j.update().where(j.c.id == job_id, j.c.upload_sha256.is_(None)).values(upload_sha256=sha256))

    def finish(self, job_id: str, token: str, outcome: Outcome) -> bool:
        j = self.jobs
        now = time.time()
        values: dict[str, Any] = {
            "status": outcome.status, "error_code": outcome.error_code, "error_message": outcome.error_message,
            "summary": json.dumps(outcome.summary) if outcome.summary is not None else None,
            "timings": json.dumps(outcome.timings), "has_report": outcome.has_report,
            "finished_at": now, "updated_at": now, "lease_token": None, "lease_expires_at": None,
        }
        if outcome.status == "succeeded":
            values.update(stage="done", progress=1.0)
        with self._tx() as conn:
            return bool(conn.execute(j.update().where(j.c.id == job_id, j.c.status == "running",
                                                      j.c.lease_token == token).values(**values)).rowcount)

    def release(self, job_id: str, token: str) -> bool:
        j = self.jobs
        with self._tx() as conn:
            return bool(conn.execute(j.update().where(
                j.c.id == job_id, j.c.status == "running", j.c.lease_token == token,
            ).values(status="queued", lease_token=None, lease_owner=None, lease_expires_at=None, stage=None,
                     progress=0.0, attempts=j.c.attempts - 1, updated_at=time.time())).rowcount)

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
                status, values = "queued", {"stage": None, "progress": 0.0, "lease_owner": None}
            if status != "queued":
                values["finished_at"] = now
            with self._tx() as conn:
                done = conn.execute(j.update().where(j.c.id == job_id, j.c.status == "running",
                                                     j.c.lease_token == token).values(
                    status=status, lease_token=None, lease_expires_at=None, updated_at=now, **values)).rowcount
            if done:
                reaped.append(Reaped(job_id, status))
        return reaped

    def set_callback(self, job_id: str, *, status: str, attempts: int, error: str | None) -> None:
        j = self.jobs
        with self._tx() as conn:
            conn.execute(j.update().where(j.c.id == job_id).values(
                callback_status=status, callback_attempts=attempts, callback_error=error))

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


def _sqlite_lock_path(url: str) -> str | None:
    """``<database file>.lock`` for a file database; None for an in-memory one."""
    database = sa.engine.make_url(url).database
    return f"{database}.lock" if database and database != ":memory:" else None


@contextmanager
def _file_lock(path: str | None) -> Iterator[None]:
    """An exclusive ``flock`` held for the block (nothing where there is no file or no flock)."""
    if path is None or fcntl is None:
        yield
        return
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # releases the lock


def _sqlite_on_connect(dbapi_conn: Any, record: Any) -> None:
    # Let SQLAlchemy's "begin" event issue BEGIN IMMEDIATE (the pysqlite recipe), so a
    # transaction takes the write lock up front and waits on busy_timeout instead of failing
    # when it upgrades from read to write.
    dbapi_conn.isolation_level = None
    cur = dbapi_conn.cursor()
    cur.execute("PRAGMA journal_mode=WAL")
    cur.execute("PRAGMA synchronous=NORMAL")
    cur.execute("PRAGMA busy_timeout=30000")
    cur.close()


def _sqlite_on_begin(conn: Connection) -> None:
    conn.exec_driver_sql("BEGIN" if conn.get_execution_options().get("printprep_read_only") else "BEGIN IMMEDIATE")


def open_store(settings: Settings) -> SqlJobStore:
    """The job store the settings name (``settings.sqlalchemy_url``, ``settings.database_schema``)."""
    return SqlJobStore(settings.sqlalchemy_url, schema=settings.database_schema)
