"""Run one job: claim it, supervise its repair process, record how it ended.

The repair runs in a child process (``worker.child``), forked from a forkserver that has
the pipeline imported, so a run starts in milliseconds and a crash in native code, a
runaway allocation or an endless loop ends that run only:

    wall clock past job_timeout_s        → failed, timeout       (child killed)
    MemoryError under RLIMIT_AS          → failed, memory_limit
    death near the address-space limit   → failed, memory_limit  (native code's SIGSEGV/SIGABRT after
                                                                  a failed allocation: peak ≥ 80 % of it)
    death by a signal / silent exit      → failed, worker_crash
    InvalidMeshError and subclasses      → failed, their code    (invalid_mesh, empty_mesh, …)
    an exception inside a stage (a bug)  → failed, internal_error (InternalError names the stage)
    report status refused / unverified   → failed, refused / unverified (the report is kept)
    a CSG job's CsgReport unverified     → failed, unverified    (worker.csg_job; the report is kept)
    cancel requested                     → canceled              (child killed)

The API leaves hashing an upload to the workers (off the submit path): a thread of each
worker, at the lowest CPU priority, hashes queued uploads oldest first
(:meth:`JobExecutor.hash_queued_uploads`), and a repair process hashes its input first if
the job reached it unhashed.

While it runs, the supervisor (``worker.supervision``) renews the job's lease every
``heartbeat_s`` and writes the stage and progress the child reports. Huey does not redeliver
the message of a worker that died, so :meth:`JobExecutor.reap` (run periodically by every
worker) re-queues jobs whose lease expired, or fails them with ``worker_lost`` after
``max_attempts`` runs.
"""

from __future__ import annotations

import dataclasses
import logging
import multiprocessing
import os
import shutil
import socket
import sys
import threading
import time
from pathlib import Path
from typing import Any

from app.core import metrics
from app.core.blobs import OVERLAY, PREVIEW, BlobStore, file_sha256, result_name
from app.core.jobs import JobRecord, Outcome, Reaped
from app.core.queue import JobQueue
from app.core.settings import Settings
from app.core.store import JobStore

from .callbacks import CallbackDelivery
from .child import ChildSpec, lower_priority, run_child, start_forkserver, warm_up
from .csg_job import adopt_csg_results, csg_spec_fields
from .repair_job import adopt_repair_results
from .supervision import ChildSupervisor, death_cause

log = logging.getLogger(__name__)

_DIGEST_POLL_S = 1.0
_DIGESTS_PER_POLL = 16


class JobExecutor:
    """Runs jobs by id (the queue task calls :meth:`run`) and reaps jobs of dead workers."""

    def __init__(self, settings: Settings, store: JobStore, blobs: BlobStore, queue: JobQueue):
        self.settings = settings
        self.store = store
        self.blobs = blobs
        self.queue = queue
        self.worker_id = f"{socket.gethostname()}:{os.getpid()}"  # internal: logs and the workers table only
        self.callbacks = CallbackDelivery(settings, store, queue)
        self._last_message_check = 0.0
        self._ctx = multiprocessing.get_context("forkserver")
        self._stopping = threading.Event()
        self._children: dict[str, multiprocessing.process.BaseProcess] = {}
        self._lock = threading.Lock()
        self._reaper: threading.Thread | None = None
        self._digester: threading.Thread | None = None

    # --- lifecycle ----------------------------------------------------------------------------

    def start(self) -> None:
        """Start the forkserver and wait until it has imported the pipeline (a first repair
        process must not spend its job's lease on that), then the reaper thread."""
        start_forkserver()
        warm = self._ctx.Process(target=warm_up, name="printprep-warm-up")
        warm.start()
        warm.join()
        self._reaper = threading.Thread(target=self._reap_loop, name="printprep-reaper", daemon=True)
        self._reaper.start()
        self._digester = threading.Thread(target=self._digest_loop, name="printprep-digests", daemon=True)
        self._digester.start()

    def shutdown(self) -> None:
        """Stop: running jobs are killed and put back on the queue (their attempt not counted)."""
        self._stopping.set()

    def child_pids(self) -> dict[str, int]:
        """Pids of the repair processes running now, by job id (for operators and tests)."""
        with self._lock:
            return {job_id: p.pid for job_id, p in self._children.items() if p.pid is not None}

    # --- reaping ------------------------------------------------------------------------------

    def _reap_loop(self) -> None:
        interval = min(self.settings.heartbeat_s, self.settings.lease_s / 2)
        while not self._stopping.wait(interval):
            try:
                self.reap()
                self.housekeep()
            except Exception:  # a database hiccup must not end the reaper
                log.exception("reaping failed")

    def rescue_lost_messages(self, now: float | None = None) -> list[str]:
        """Enqueue again the queued jobs that have no message: the worker that took it died
        between the dequeue and the claim (kill -9). A duplicate is harmless: claiming is a
        conditional queued → running, so the second message finds the job taken."""
        now = time.time() if now is None else now
        waiting = self.store.queued_before(now - self.settings.lease_s)
        if not waiting:
            return []
        present = self.queue.pending_job_ids()
        lost = [job_id for job_id in waiting if job_id not in present]
        for job_id in lost:
            log.warning("job %s: queued without a queue message (its worker died taking it); enqueued again", job_id)
            self.queue.enqueue(job_id)
        return lost

    def housekeep(self, now: float | None = None) -> None:
        """The reaper's other rounds: this worker's liveness beat, callbacks whose message was
        lost, and finished jobs past their retention (record and files deleted)."""
        now = time.time() if now is None else now
        self.store.beat_worker(self.worker_id, now=now)
        self.callbacks.rescue()
        if now - self._last_message_check >= self.settings.lease_s:
            self._last_message_check = now
            self.rescue_lost_messages(now)
        for job_id in self.store.expired(now - self.settings.retention_s):
            if self.store.delete(job_id):
                self.blobs.delete_job(job_id)
                log.info("job %s: past its retention; deleted", job_id)

    def reap(self) -> list[Reaped]:
        reaped = self.store.reap(max_attempts=self.settings.max_attempts)
        for item in reaped:
            log.warning("job %s: lease expired, now %s", item.job_id, item.status)
            if item.status == "queued":
                self.queue.enqueue(item.job_id)
            else:
                self.store.add_counters(metrics.finished_increment(item.status, _error_code(self.store, item)))
                self._callback(item.job_id)
        return reaped

    # --- upload digests -----------------------------------------------------------------------

    def _digest_loop(self) -> None:
        _lowest_thread_priority()
        while not self._stopping.wait(_DIGEST_POLL_S):
            try:
                self.hash_queued_uploads()
            except Exception:  # a database hiccup must not end the thread
                log.exception("hashing queued uploads failed")

    def hash_queued_uploads(self, limit: int = _DIGESTS_PER_POLL) -> int:
        """Hash the uploads of queued jobs that have no digest yet; returns how many."""
        done = 0
        for job_id, fmt in self.store.queued_without_digest(limit):
            if self._stopping.is_set():
                break
            try:
                digest = file_sha256(self.blobs.input_path(job_id, fmt), drop_cache=True)
            except FileNotFoundError:  # deleted meanwhile
                continue
            self.store.set_upload_sha256(job_id, digest)
            done += 1
        return done

    # --- running ------------------------------------------------------------------------------

    def run(self, job_id: str) -> None:
        rec = self.store.claim(job_id, worker=self.worker_id, lease_s=self.settings.lease_s)
        if rec is None:
            log.info("job %s: not queued any more (canceled, deleted or taken); skipped", job_id)
            return
        assert rec.lease_token is not None
        log.info("job %s: attempt %d on %s", job_id, rec.attempts, self.worker_id)
        run_dir = self.blobs.run_dir(job_id, rec.lease_token)
        run_dir.mkdir(parents=True, exist_ok=True)
        try:
            outcome = self._run_child(rec, run_dir)
        except Exception as exc:  # our own failure (disk, database): fail the job, keep the worker
            log.exception("job %s: supervisor error", job_id)
            outcome = Outcome("failed", "internal_error", f"{type(exc).__name__}: {exc}")
        if outcome is None:  # shutting down: give the job back
            if self.store.release(job_id, rec.lease_token):
                self.queue.enqueue(job_id)
            shutil.rmtree(run_dir, ignore_errors=True)
            return
        counters = {**metrics.stage_increments(outcome.timings),
                    **metrics.finished_increment(outcome.status, outcome.error_code)}
        if not self.store.finish(job_id, rec.lease_token, outcome, counters=counters):
            log.warning("job %s: lease lost before the result was recorded; result dropped", job_id)
            shutil.rmtree(run_dir, ignore_errors=True)
            return
        self._clean_run_dirs(job_id)
        log.info("job %s: %s%s", job_id, outcome.status, f" ({outcome.error_code})" if outcome.error_code else "")
        if rec.callback_url:
            self._callback(job_id)

    def _run_child(self, rec: JobRecord, run_dir: Path) -> Outcome | None:
        """Run the job's repair process to its end; its Outcome, or None when shutting down."""
        spec = self._child_spec(rec, run_dir)
        start_forkserver()  # no-op once running (tests may run jobs without start())
        receiver, sender = self._ctx.Pipe(duplex=False)
        peak = self._ctx.RawValue("q", 0)
        proc = self._ctx.Process(target=run_child, args=(spec, sender, peak), name=f"repair-{rec.id[:8]}")
        started = time.monotonic()
        proc.start()
        sender.close()
        with self._lock:
            self._children[rec.id] = proc
        stages: list[str] = []
        try:
            verdict = ChildSupervisor(rec, proc, receiver, started, settings=self.settings, store=self.store,
                                      stopping=self._stopping, stages=stages).watch()
        finally:
            with self._lock:
                self._children.pop(rec.id, None)
            if proc.is_alive():
                proc.kill()
            proc.join()
            receiver.close()
        wall = time.monotonic() - started
        if verdict is None:
            return None
        timings = {"queue_wait": max(0.0, (rec.started_at or rec.created_at) - rec.created_at), "run": wall}
        return self._outcome(rec, run_dir, verdict, timings, tuple(stages), proc.exitcode, peak.value)

    def _child_spec(self, rec: JobRecord, run_dir: Path) -> ChildSpec:
        """What the repair process reads, writes and is limited to (a CSG job: its operands too)."""
        s = self.settings
        spec = ChildSpec(
            mode=rec.mode,
            input_path=str(self.blobs.input_path(rec.id, rec.upload_format)),
            outputs={fmt: str(run_dir / result_name(fmt)) for fmt in rec.formats},
            report_path=str(run_dir / "report.json"),
            job_id=rec.id, title=(rec.upload_filename or "").rsplit(".", 1)[0] or None,
            params=rec.options.get("params", {}),
            memory_limit_bytes=s.job_memory_limit_bytes,
            delay_s=s.child_delay_s,
            nice=s.job_nice,
            hash_input=rec.upload_sha256 is None,
            preview_path=str(run_dir / PREVIEW) if s.previews and rec.mode == "repair" else None,
            overlay_path=str(run_dir / OVERLAY) if s.previews and rec.mode == "repair" else None,
        )
        if rec.mode == "csg":
            spec = dataclasses.replace(spec, **csg_spec_fields(rec, self.blobs, run_dir))
        return spec

    def _outcome(self, rec: JobRecord, run_dir: Path, verdict: Any, timings: dict[str, float],
                 stages: tuple[str, ...], exitcode: int | None, peak_bytes: int) -> Outcome:
        """The Outcome of a run that ended with ``verdict`` (see :meth:`ChildSupervisor.watch`)."""
        if isinstance(verdict, Outcome):
            return Outcome(verdict.status, verdict.error_code, verdict.error_message, timings=timings, stages=stages)
        kind, *payload = verdict
        if kind == "done":
            adopt = adopt_csg_results if rec.mode == "csg" else adopt_repair_results
            return adopt(self.blobs, rec, run_dir, timings, stages)
        if kind == "error":
            code, message = payload
            return Outcome("failed", code, message, timings=timings, stages=stages)
        cause = death_cause(exitcode, peak_bytes, self.settings.job_memory_limit_bytes)
        return Outcome("failed", *cause, timings=timings, stages=stages)

    def _clean_run_dirs(self, job_id: str) -> None:
        for path in self.blobs.job_dir(job_id).glob("run-*"):
            shutil.rmtree(path, ignore_errors=True)

    def _callback(self, job_id: str) -> None:
        """Queue the finished job's callback (its due time was written with the job's end)."""
        rec = self.store.get(job_id)
        if rec is not None and rec.callback_url:
            self.callbacks.schedule(job_id)


def _lowest_thread_priority() -> None:
    """Niceness 19 for the calling thread (Linux sets it per thread); elsewhere nothing."""
    if sys.platform.startswith("linux"):
        try:
            lower_priority(19, threading.get_native_id())
        except OSError:
            pass


def _error_code(store: JobStore, item: Reaped) -> str | None:
    rec = store.get(item.job_id)
    return rec.error_code if rec else None

