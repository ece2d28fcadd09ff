"""The job queue: one Huey instance, one task, only the job id on the wire.

``SqliteHuey`` in the data dir by default, ``RedisHuey`` when the queue URL is ``redis://…``
(the huey name is the Redis key prefix, so runs and deployments are kept apart by name).
The job store, not the queue, holds job state: a message is only "job X may be run now".
Huey has no acknowledgements, so a message whose worker dies is gone; the workers' reaper
re-queues such jobs from their records (see ``worker.executor``).

The API builds the queue with no handler (it only enqueues); a worker passes the function
that runs a job. Both register the task under the same name.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Protocol

from huey import Huey, RedisHuey, SqliteHuey
from huey.storage import SqliteStorage

from .settings import Settings

TASK_NAME = "printprep.run_job"

JobHandler = Callable[[str], None]


class JobQueue(Protocol):
    """The queue seam: enqueue a job id; report depth; prove it is reachable."""

    def enqueue(self, job_id: str) -> None: ...

    def pending(self) -> int:
        """Messages waiting (may exceed queued jobs: canceled jobs leave their message behind)."""

    def ping(self) -> None:
        """Raise if the queue backend cannot be reached."""


class HueyJobQueue:
    def __init__(self, huey: Huey, handler: JobHandler | None = None):
        self.huey = huey

        def run_job(job_id: str) -> None:
            if handler is None:
                raise RuntimeError("this process only enqueues jobs; run `printprep worker` to execute them")
            handler(job_id)

        self._task = huey.task(name=TASK_NAME)(run_job)

    def enqueue(self, job_id: str) -> None:
        self.huey.enqueue(self._task.s(job_id))

    def pending(self) -> int:
        return int(self.huey.pending_count())

    def ping(self) -> None:
        self.huey.pending_count()

    def close(self) -> None:
        self.huey.storage.close()


class _SqliteStorage(SqliteStorage):
    """SqliteHuey's storage with ``synchronous=NORMAL``: in WAL mode a commit survives any
    process crash without an fsync per message (huey offers only FULL or OFF)."""

    def _create_connection(self):  # type: ignore[no-untyped-def]
        conn = super()._create_connection()
        conn.execute("pragma synchronous=1")
        return conn


def build_huey(queue_url: str | None, name: str, data_dir: Path) -> Huey:
    if queue_url is None or queue_url.startswith("sqlite"):
        path = (queue_url or "").removeprefix("sqlite:///") or str(Path(data_dir) / "queue.sqlite3")
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        return SqliteHuey(name=name, filename=path, results=False, timeout=30, storage_class=_SqliteStorage)
    if queue_url.startswith(("redis://", "rediss://", "unix://")):
        return RedisHuey(name=name, url=queue_url, results=False, blocking=True, read_timeout=1)
    raise ValueError(f"unsupported queue URL {queue_url!r} (expected redis://… or sqlite:///…)")


def open_queue(settings: Settings, handler: JobHandler | None = None) -> HueyJobQueue:
    return HueyJobQueue(build_huey(settings.queue_url, settings.queue_name, settings.data_dir), handler)
