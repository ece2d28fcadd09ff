"""The job store's tables, and the migration of tables made by older versions."""

from __future__ import annotations

import sqlalchemy as sa
from sqlalchemy.engine import Connection


def create_schema(conn: Connection, md: sa.MetaData, jobs: sa.Table) -> None:
    """Create the tables if they are missing and bring older ones up to date (idempotent)."""
    if conn.dialect.name == "postgresql":
        # Serialize concurrent first starts (API and workers at once).
        conn.execute(sa.text("SELECT pg_advisory_xact_lock(4242001)"))
        if md.schema:
            conn.execute(sa.text(f'CREATE SCHEMA IF NOT EXISTS "{md.schema}"'))
    md.create_all(conn, checkfirst=True)
    add_missing_columns(conn, jobs)  # first: the rebuild below copies every current column
    allow_null_upload_sha256(conn, jobs)


def tables(schema: str | None) -> tuple[sa.MetaData, sa.Table, sa.Table, sa.Table]:
    """The metadata, the ``jobs``, ``metric_counters`` and ``workers`` tables, in ``schema``."""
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
        sa.Column("callback_next_at", sa.Float),  # due time of the next delivery attempt (or the claim's end)
        # JSON lists: the pipeline stages this run has started, in order; the files a finished job has
        # besides its result and report ("preview", "overlay")
        sa.Column("stages", sa.Text, nullable=False, server_default="[]"),
        sa.Column("artifacts", sa.Text, nullable=False, server_default="[]"),
        # JSON list: a CSG job's operands in part order (filename, size, sha256, format, content_type)
        sa.Column("inputs", sa.Text, nullable=False, server_default="[]"),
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
    workers = sa.Table(
        "workers", md,
        sa.Column("id", s(255), primary_key=True),  # host:pid (a host name may be 253 characters)
        sa.Column("started_at", sa.Float, nullable=False),
        sa.Column("last_seen", sa.Float, nullable=False),
    )
    return md, jobs, counters, workers


_ADDED_COLUMNS = ("callback_next_at", "stages", "artifacts", "inputs")


def add_missing_columns(conn: Connection, jobs: sa.Table) -> None:
    """Columns added after the first release (nullable, or with a constant server default):
    ``ALTER TABLE … ADD COLUMN`` where missing."""
    have = {c["name"] for c in sa.inspect(conn).get_columns(jobs.name, schema=jobs.schema)}
    table = conn.dialect.identifier_preparer.format_table(jobs)
    for name in _ADDED_COLUMNS:
        if name not in have:
            column = jobs.c[name]
            kind = column.type.compile(dialect=conn.dialect)
            if not column.nullable:  # NOT NULL needs the constant default the table gives it
                kind += f" NOT NULL DEFAULT '{column.server_default.arg}'"  # type: ignore[union-attr]
            conn.execute(sa.text(f"ALTER TABLE {table} ADD COLUMN {name} {kind}"))


def allow_null_upload_sha256(conn: Connection, jobs: sa.Table) -> None:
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
