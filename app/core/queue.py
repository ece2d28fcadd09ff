"""The job queue: one Huey instance, two tasks (run a job, deliver its callback), only the job
id on the wire, serialized as JSON (:class:`JsonSerializer`: a message is data, never pickle).

``SqliteHuey`` in the data dir by default, ``RedisHuey`` when the queue URL is ``redis://…``
(the huey name is the Redis key prefix, so runs and deployments are kept apart by name).
The job store, not the queue, holds job state: a message is only "job X may be run now".
Huey has no acknowledgements, so a message whose worker dies is gone; the workers' reaper
re-queues such jobs from their records (see ``worker.executor``).

The API builds the queue with no handler (it only enqueues); a worker passes the function
that runs a job. Both register the task under the same name.
"""

from __future__ import annotations

import datetime
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol

from huey import Huey, RedisHuey, SqliteHuey
from huey.registry import Message
from huey.serializer import Serializer
from huey.storage import SqliteStorage

from .settings import Settings

TASK_NAME = "printprep.run_job"
CALLBACK_TASK_NAME = "printprep.deliver_callback"

JobHandler = Callable[[str], object]


class JobQueue(Protocol):
    """The queue seam: enqueue a job id; report depth; prove it is reachable."""

    def enqueue(self, job_id: str) -> None: ...

    def enqueue_callback(self, job_id: str, delay_s: float = 0.0) -> None:
        """Deliver the job's callback now, or in ``delay_s`` seconds (huey's schedule)."""

    def pending(self) -> int:
        """Messages waiting (may exceed queued jobs: canceled jobs leave their message behind)."""

    def pending_job_ids(self) -> set[str]:
        """Job ids that have a run message waiting (huey holds no acknowledgement: a message a
        worker took and died with is in neither the queue nor the job's record)."""

    def ping(self) -> None:
        """Raise if the queue backend cannot be reached."""


class HueyJobQueue:
    def __init__(self, huey: Huey, handler: JobHandler | None = None, callback_handler: JobHandler | None = None):
        self.huey = huey

        def run_job(job_id: str) -> None:
            if handler is None:
                raise RuntimeError("this process only enqueues jobs; run `printprep worker` to execute them")
            handler(job_id)

        def deliver_callback(job_id: str) -> None:
            if callback_handler is None:
                raise RuntimeError("this process only enqueues callbacks; run `printprep worker` to deliver them")
            callback_handler(job_id)

        self._task = huey.task(name=TASK_NAME)(run_job)
        self._callback_task = huey.task(name=CALLBACK_TASK_NAME)(deliver_callback)

    def enqueue(self, job_id: str) -> None:
        self.huey.enqueue(self._task.s(job_id))

    def enqueue_callback(self, job_id: str, delay_s: float = 0.0) -> None:
        if delay_s > 0:
            self._callback_task.schedule((job_id,), delay=delay_s)
        else:
            self.huey.enqueue(self._callback_task.s(job_id))

    def pending(self) -> int:
        return int(self.huey.pending_count())

    def pending_job_ids(self) -> set[str]:
        tasks = [*self.huey.pending(), *self.huey.scheduled()]
        return {str(t.args[0]) for t in tasks if t.name == self._task.name and t.args}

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


_TIME = "__datetime__"


class JsonSerializer(Serializer):
    """Huey messages as JSON instead of pickle: whoever can write to the queue (Redis) cannot make a
    worker run code by unpickling. Our messages hold only ids, numbers and times; a message
    with anything else (huey's pipelines, task instances) is refused when it is made."""

    def _serialize(self, data: Any) -> bytes:
        if not isinstance(data, Message):
            raise TypeError(f"only task messages go through the queue, not {type(data).__name__}")
        fields = {k: ({_TIME: v.isoformat()} if isinstance(v, datetime.datetime) else v)
                  for k, v in data._asdict().items()}
        if fields.get("on_complete") is not None or fields.get("on_error") is not None:
            raise TypeError("pipelines are not serializable as JSON")
        return json.dumps(fields, separators=(",", ":")).encode()

    def _deserialize(self, data: bytes) -> Any:
        fields = json.loads(data)
        for key, value in fields.items():
            if isinstance(value, dict) and set(value) == {_TIME}:
                fields[key] = datetime.datetime.fromisoformat(value[_TIME])
        fields["args"] = tuple(fields.get("args") or ())
        return Message(**{k: v for k, v in fields.items() if k in Message._fields})


def build_huey(queue_url: str | None, name: str, data_dir: Path) -> Huey:
    serializer = JsonSerializer()
    if queue_url is None or queue_url.startswith("sqlite"):
        path = (queue_url or "").removeprefix("sqlite:///") or str(Path(data_dir) / "queue.sqlite3")
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        return SqliteHuey(name=name, filename=path, results=False, timeout=30, storage_class=_SqliteStorage,
                          serializer=serializer)
    if queue_url.startswith(("redis://", "rediss://", "unix://")):
        return RedisHuey(name=name, url=queue_url, results=False, blocking=True, read_timeout=1,
                         serializer=serializer)
    raise ValueError(f"unsupported queue URL {queue_url!r} (expected redis://… or sqlite:///…)")


def open_queue(settings: Settings, handler: JobHandler | None = None,
               callback_handler: JobHandler | None = None) -> HueyJobQueue:
    return HueyJobQueue(build_huey(settings.queue_url, settings.queue_name, settings.data_dir), handler,
                        callback_handler)
