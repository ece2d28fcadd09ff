"""The worker process: the queue instance, the task and the executor wired together.

``printprep worker`` runs :func:`run_worker`; tests start a :class:`Worker` in-process
(``start()`` / ``stop()``), which runs the same threads without touching signals.
"""

from __future__ import annotations

import logging
import signal
import threading
from typing import Any

from huey import Huey
from huey.consumer import Consumer

from app.core.blobs import BlobStore
from app.core.queue import HueyJobQueue, open_queue
from app.core.settings import Settings
from app.core.store import SqlJobStore, open_store

from .executor import JobExecutor

log = logging.getLogger(__name__)


class _Consumer(Consumer):
    """Huey's consumer, stopping our executor first (so running jobs are handed back) and
    installing signal handlers only when it runs in the main thread. SIGTERM (``docker stop``)
    is a graceful stop, as SIGINT is; huey's default would make it an immediate one."""

    def __init__(self, huey: Huey, executor: JobExecutor, **options: Any):
        super().__init__(huey, **options)
        self.executor = executor
        self._signal_actions[signal.SIGTERM] = (False, True)  # (restart, graceful)

    def stop(self, graceful: bool = False) -> None:
        """Kill the running repairs (the executor hands their jobs back); ``graceful``: wait
        until the worker threads have done so."""
        self.executor.shutdown()
        super().stop(graceful=graceful)

    def _set_signal_handlers(self) -> None:
        if threading.current_thread() is threading.main_thread():
            super()._set_signal_handlers()


class Worker:
    def __init__(self, settings: Settings):
        self.settings = settings
        self.blobs = BlobStore(settings.data_dir)
        self.blobs.ensure()
        self.store: SqlJobStore = open_store(settings)
        self.store.create_schema()
        self.queue: HueyJobQueue = open_queue(settings, handler=lambda job_id: self.executor.run(job_id),
                                              callback_handler=lambda job_id: self.executor.callbacks.deliver(job_id))
        self.executor = JobExecutor(settings, self.store, self.blobs, self.queue)
        self.consumer = _Consumer(
            self.queue.huey, self.executor, workers=settings.workers, worker_type="thread", periodic=False,
            initial_delay=0.05, backoff=1.5, max_delay=0.5, check_worker_health=True, health_check_interval=5,
        )

    def _prepare(self) -> None:
        self.executor.start()
        self.executor.reap()  # jobs a previous, dead worker left running
        self.executor.housekeep()  # seen alive from the start (the API's /readyz waits for a worker)
        log.info("worker %s: %d slot(s), queue %s, store %s", self.executor.worker_id, self.settings.workers,
                 self.settings.queue_url or "sqlite", self.store.engine.url.render_as_string(hide_password=True))

    def start(self) -> None:
        """Run in background threads (tests); :meth:`stop` ends them."""
        self._prepare()
        self.consumer.start()

    def stop(self) -> None:
        self.consumer.stop(graceful=True)
        self.store.forget_worker(self.executor.worker_id)
        self.queue.close()
        self.store.dispose()

    def run(self) -> None:
        """Run until SIGINT/SIGTERM (huey's consumer loop), then hand running jobs back."""
        self._prepare()
        try:
            self.consumer.run()
        finally:
            self.store.forget_worker(self.executor.worker_id)
            self.queue.close()
            self.store.dispose()


def run_worker(settings: Settings) -> None:
    Worker(settings).run()
