"""SQLite specifics of the job store: WAL, BEGIN IMMEDIATE for writers, a deferred BEGIN for
reads, and an exclusive file lock that every writer of the data dir queues on."""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import sqlalchemy as sa
from sqlalchemy import event
from sqlalchemy.engine import Connection, Engine

try:
    import fcntl
except ImportError:  # Windows: SQLite's busy handler alone
    fcntl = None  # type: ignore[assignment]

READ_ONLY = "printprep_read_only"  # execution option: this transaction only reads


def create_engines(url: str) -> tuple[Engine, Engine]:
    """The pool the worker threads share, and the event loop's own connection for inline reads
    (which never waits for that pool)."""
    engines = (
        sa.create_engine(url, connect_args={"check_same_thread": False, "timeout": 30}),
        sa.create_engine(url, poolclass=sa.pool.SingletonThreadPool,
                         connect_args={"check_same_thread": False, "timeout": 30}),
    )
    for engine in engines:
        event.listen(engine, "connect", _on_connect)
        event.listen(engine, "begin", _on_begin)
    return engines


def lock_path(url: str) -> str | None:
    """``<database file>.lock`` for a file database; None for an in-memory one."""
    database = sa.engine.make_url(url).database
    return f"{database}.lock" if database and database != ":memory:" else None


@contextmanager
def file_lock(path: str | None) -> Iterator[None]:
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


def _on_connect(dbapi_conn: Any, record: Any) -> None:
    # Let SQLAlchemy's "begin" event issue BEGIN IMMEDIATE (the pysqlite recipe), so a
    # transaction takes the write lock up front and waits on busy_timeout instead of failing
    # when it upgrades from read to write.
    dbapi_conn.isolation_level = None
    cur = dbapi_conn.cursor()
    cur.execute("PRAGMA journal_mode=WAL")
    cur.execute("PRAGMA synchronous=NORMAL")
    cur.execute("PRAGMA busy_timeout=30000")
    cur.close()


def _on_begin(conn: Connection) -> None:
    conn.exec_driver_sql("BEGIN" if conn.get_execution_options().get(READ_ONLY) else "BEGIN IMMEDIATE")
