"""Supervise one repair process until its verdict: relay its progress to the job record, renew the
job's lease, stop it on timeout, cancel, a lost lease or shutdown, and name the cause when it dies
without a verdict."""

from __future__ import annotations

import signal
import threading
import time
from multiprocessing.connection import Connection
from typing import Any

from app.core.jobs import JobRecord, Outcome
from app.core.settings import Settings
from app.core.store import JobStore

from .child import MEMORY_EXIT

_POLL_S = 0.1
_PROGRESS_WRITE_S = 0.5
_CANCEL_CHECK_S = 1.0
_MEMORY_DEATH_FRACTION = 0.8  # a child that died having mapped this much of its limit ran out of memory


class ChildSupervisor:
    """The supervisor's side of one repair process (:meth:`watch`); every stage the child starts is
    appended to ``stages``, in order (heartbeats coalesce stages, this list does not)."""

    def __init__(self, rec: JobRecord, proc: Any, receiver: Connection, started: float, *, settings: Settings,
                 store: JobStore, stopping: threading.Event, stages: list[str]):
        self.rec = rec
        self.proc = proc
        self.receiver = receiver
        self.settings = settings
        self.store = store
        self.stopping = stopping
        self.stages = stages
        self.deadline = started + settings.job_timeout_s
        self.last_beat = self.last_cancel_check = self.last_write = started
        self.stage, self.progress, self.dirty = "starting", 0.0, False

    def watch(self) -> Any:
        """Wait for the child's verdict; ``("done",)``, ``("error", code, msg)``, ``("died",)``,
        an Outcome (timeout, canceled, lease lost), or None (shutting down). Kills the child
        when the supervisor ends the run."""
        while True:
            try:
                verdict = self._receive()
            except (EOFError, OSError):  # the child closed its end: it is exiting without a verdict
                self.proc.join(timeout=5)
                return ("died",)
            if verdict is not None:
                return verdict
            now = time.monotonic()
            if now >= self.deadline:
                self.proc.kill()
                limit = self.settings.job_timeout_s
                return Outcome("failed", "timeout", f"the repair exceeded its wall-clock limit of {limit:g} s")
            if self.stopping.is_set():
                self.proc.kill()
                return None
            stop = self._renew_lease(now) if self._beat_due(now) else self._check_cancel(now)
            if stop is not None:
                self.proc.kill()
                return stop

    def _receive(self) -> tuple[Any, ...] | None:
        """The child's verdict when it sent one; progress and the input's digest are recorded."""
        if not self.receiver.poll(_POLL_S):
            return None
        msg = self.receiver.recv()
        if msg[0] == "progress":
            self.stage, self.progress, self.dirty = msg[1], msg[2], True
            if not self.stages or self.stages[-1] != self.stage:
                self.stages.append(self.stage)
            return None
        if msg[0] == "upload_sha256":
            self.store.set_upload_sha256(self.rec.id, msg[1])
            return None
        return tuple(msg)

    def _beat_due(self, now: float) -> bool:
        return now - self.last_beat >= self.settings.heartbeat_s or (
            self.dirty and now - self.last_write >= _PROGRESS_WRITE_S)

    def _renew_lease(self, now: float) -> Outcome | None:
        """Heartbeat with the progress not yet written; an Outcome when the run must end."""
        dirty = self.dirty
        beat = self.store.heartbeat(self.rec.id, self.rec.lease_token or "", lease_s=self.settings.lease_s,
                                    stage=self.stage if dirty else None, progress=self.progress if dirty else None,
                                    stages=self.stages if dirty else None)
        self.last_beat = self.last_write = self.last_cancel_check = now
        self.dirty = False
        if not beat.owned:
            return Outcome("failed", "worker_lost", "the lease was lost while running")
        if beat.cancel_requested:
            return _canceled()
        return None

    def _check_cancel(self, now: float) -> Outcome | None:
        """Between heartbeats, once a second: canceled when the client asked or the job is gone."""
        if now - self.last_cancel_check < _CANCEL_CHECK_S:
            return None
        self.last_cancel_check = now
        current = self.store.get(self.rec.id)
        if current is None or current.cancel_requested:
            return _canceled()
        return None


def _canceled() -> Outcome:
    return Outcome("canceled", "canceled", "canceled by the client while running")


def death_cause(exitcode: int | None, peak_bytes: int = 0, limit_bytes: int = 0) -> tuple[str, str]:
    """(error code, message) of a repair process that ended without a verdict."""
    if exitcode == MEMORY_EXIT or (limit_bytes and peak_bytes >= _MEMORY_DEATH_FRACTION * limit_bytes):
        return "memory_limit", f"the repair exceeded its memory limit of {limit_bytes / 2**20:.0f} MiB" \
            if limit_bytes else "the repair ran out of memory under its limit"
    if exitcode is not None and exitcode < 0:
        name = signal.Signals(-exitcode).name
        hint = " (perhaps the kernel's out-of-memory killer)" if -exitcode == signal.SIGKILL else ""
        return "worker_crash", f"the repair process died from {name}{hint}"
    return "worker_crash", f"the repair process exited with status {exitcode} without a result"
