"""Job records: the one source of truth the API serves and the workers update.

A short Protocol (:class:`JobStore`, after huey's ``BaseStorage``) with one implementation
over SQLAlchemy Core that serves both backends: SQLite (the embedded default, a file in the
data dir) and PostgreSQL (by URL, optionally in its own schema). Contract tests run the
same cases against both.

    protocol.py  the JobStore seam
    schema.py    the tables and their migration
    sqlite.py    SQLite specifics: connection pragmas, BEGIN IMMEDIATE, the writers' file lock
    sql.py       SqlJobStore, and open_store(settings)

Concurrency rules, which hold on both engines:

- every state change is one conditional ``UPDATE … WHERE status = … [AND lease_token = …]``,
  so two workers can never both claim, finish or reap the same job;
- a claim hands out a fresh ``lease_token``; heartbeats and the final write carry it, so a
  worker presumed dead (its lease expired, the job re-queued) cannot overwrite a newer attempt.
"""

from .protocol import JobStore
from .sql import SqlJobStore, open_store

__all__ = ["JobStore", "SqlJobStore", "open_store"]
