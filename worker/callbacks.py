"""Completion callbacks: POST the job (as GET /v1/jobs/{id} shows it) to the client's URL.

Delivered by the queue as a task of their own (``printprep.deliver_callback``, only the job
id on the wire): a job that finishes has its callback due (``callback_next_at``, written in
the same update as the job's end); each message claims one attempt by a conditional update
(so a duplicate message finds nothing to do), and a failed attempt schedules the next one.
A message lost with its worker (kill -9) is found by the reaper (:func:`rescue_callbacks`)
once its attempt's claim has run out. The job records ``callback.status`` (pending →
delivered | failed), ``attempts``, ``next_attempt_at`` and the last ``error`` in words that
carry no network detail ("refused by address policy", "connection failed", "timed out",
"HTTP 503"). A failing callback never changes the job's own status.

Each attempt resolves the host and checks every address (``worker.address_policy``), then
connects to the checked address itself (no second lookup: DNS rebinding cannot swap it). It
has one total deadline (``callback_timeout_s``: connect, send, response headers and body,
however slowly the receiver trickles them: the socket is shut down when it passes), reads at
most ``callback_max_body_bytes`` of the response, follows no redirect, honours the receiver's
``Retry-After`` (capped) and otherwise backs off exponentially with ±50 % jitter.

Signed per Standard Webhooks: ``webhook-id`` (the job id, the same on every attempt, so a
receiver can drop duplicates), ``webhook-timestamp``, ``webhook-signature`` (``v1,`` HMAC-SHA256
of ``id.timestamp.body`` with ``PRINTPREP_WEBHOOK_SECRET``, generated on first start into
``<data>/webhook_secret`` when not set).
"""

from __future__ import annotations

import base64
import email.utils
import http.client
import logging
import os
import random
import secrets
import socket
import ssl
import threading
import time
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from urllib.parse import urlsplit

from standardwebhooks import Webhook

from app.core.queue import JobQueue
from app.core.settings import Settings
from app.core.store import JobStore
from app.core.views import JobView

from .address_policy import AddressPolicy, AddressRefused, Resolver, Target, system_resolver

log = logging.getLogger(__name__)

_NO_RETRY = frozenset(range(400, 500)) - {408, 425, 429}
_CLAIM_MARGIN_S = 5.0  # an attempt's claim outlasts its deadline by this much
_MAX_BACKOFF_S = 3600.0
SECRET_FILE = "webhook_secret"


@dataclass(frozen=True)
class Attempt:
    delivered: bool
    error: str | None = None
    status: int | None = None
    retry_after_s: float | None = None

    @property
    def retryable(self) -> bool:
        return not self.delivered and self.status not in _NO_RETRY


def webhook_secret(settings: Settings) -> str:
    """The signing secret: the setting, else ``<data>/webhook_secret``, made (0600) on first use."""
    if settings.webhook_secret:
        return settings.webhook_secret
    path = Path(settings.data_dir) / SECRET_FILE
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:
        return path.read_text().strip()
    with os.fdopen(fd, "w") as fh:
        fh.write("whsec_" + base64.b64encode(secrets.token_bytes(32)).decode() + "\n")
    return path.read_text().strip()


def parse_retry_after(value: str | None, now: float | None = None) -> float | None:
    """Seconds from a Retry-After header (delta-seconds or an HTTP date); None if absent or bad."""
    if not value:
        return None
    value = value.strip()
    if value.isdigit():
        return float(value)
    try:
        when = email.utils.parsedate_to_datetime(value)
    except (TypeError, ValueError):
        return None
    if when.tzinfo is None:
        when = when.replace(tzinfo=UTC)
    return max(0.0, when.timestamp() - (time.time() if now is None else now))


def backoff_s(settings: Settings, attempt: int, rng: random.Random | None = None) -> float:
    """The delay after failed attempt ``attempt`` (1-based): doubling from callback_backoff_s, ±50 %."""
    base = min(settings.callback_backoff_s * 2 ** (attempt - 1), _MAX_BACKOFF_S)
    return base * (rng or random).uniform(0.5, 1.5)


class _PinnedHTTP(http.client.HTTPConnection):
    """An HTTP connection to the address the policy checked (Host: the URL's host)."""

    def __init__(self, target: Target, timeout: float):
        super().__init__(target.host, target.port, timeout=timeout)
        self._address = target.address

    def connect(self) -> None:
        self.sock = socket.create_connection((self._address, self.port), self.timeout)


class _PinnedHTTPS(http.client.HTTPSConnection):
    """HTTPS to the checked address; the certificate is verified against the URL's host (SNI)."""

    def __init__(self, target: Target, timeout: float):
        super().__init__(target.host, target.port, timeout=timeout, context=ssl.create_default_context())
        self._address = target.address

    def connect(self) -> None:
        sock = socket.create_connection((self._address, self.port), self.timeout)
        self.sock = self._context.wrap_socket(sock, server_hostname=self.host)  # type: ignore[attr-defined]


def post_once(url: str, body: bytes, headers: dict[str, str], *, policy: AddressPolicy, deadline_s: float,
              max_body_bytes: int, resolver: Resolver = system_resolver) -> Attempt:
    """One delivery attempt within ``deadline_s`` in all; never raises."""
    parts = urlsplit(url)
    if parts.username is not None or parts.password is not None:
        return Attempt(False, "refused: the URL has credentials", status=400)
    host = parts.hostname or ""
    try:
        port = parts.port or (443 if parts.scheme == "https" else 80)
    except ValueError:
        return Attempt(False, "refused: invalid port", status=400)
    try:
        target = policy.resolve(host, port, resolver)
    except AddressRefused as exc:
        return Attempt(False, "connection failed" if "resolve" in str(exc) else "refused by address policy")
    cls = _PinnedHTTPS if parts.scheme == "https" else _PinnedHTTP
    conn = cls(target, timeout=deadline_s)
    expired = threading.Event()

    def cut_off() -> None:
        expired.set()
        sock = conn.sock
        if sock is not None:
            try:
                sock.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass

    timer = threading.Timer(deadline_s, cut_off)
    timer.daemon = True
    timer.start()
    path = (parts.path or "/") + (f"?{parts.query}" if parts.query else "")
    try:
        conn.request("POST", path, body=body, headers=headers)
        response = conn.getresponse()
        answered_in_time = not expired.is_set()  # a header cut short by the deadline is no answer
        read = 0
        while read < max_body_bytes and not expired.is_set():
            chunk = response.read(min(65536, max_body_bytes - read))
            if not chunk:
                break
            read += len(chunk)
        status = response.status
        retry_after = parse_retry_after(response.getheader("retry-after"))
    except (OSError, http.client.HTTPException, ValueError) as exc:
        if expired.is_set() or isinstance(exc, TimeoutError | socket.timeout):
            return Attempt(False, "timed out")
        return Attempt(False, "connection failed")
    finally:
        timer.cancel()
        conn.close()
    if not answered_in_time or (expired.is_set() and not (200 <= status < 300)):
        return Attempt(False, "timed out")
    if 200 <= status < 300:
        return Attempt(True, status=status)
    return Attempt(False, f"HTTP {status}", status=status, retry_after_s=retry_after)


class CallbackDelivery:
    """Schedules and delivers callbacks (the worker's ``printprep.deliver_callback`` task)."""

    def __init__(self, settings: Settings, store: JobStore, queue: JobQueue, *,
                 resolver: Resolver = system_resolver):
        self.settings = settings
        self.store = store
        self.queue = queue
        self.policy = AddressPolicy.from_entries(settings.callback_allow)
        self.resolver = resolver
        self._webhook = Webhook(webhook_secret(settings))

    def signed_headers(self, msg_id: str, body: bytes, now: datetime | None = None) -> dict[str, str]:
        now = now or datetime.now(UTC)
        return {"Content-Type": "application/json", "User-Agent": "printprep-callback/2",
                "webhook-id": msg_id, "webhook-timestamp": str(int(now.timestamp())),
                "webhook-signature": self._webhook.sign(msg_id, now, body)}

    def schedule(self, job_id: str, delay_s: float = 0.0) -> None:
        try:
            self.queue.enqueue_callback(job_id, delay_s)
        except Exception:  # the reaper finds the due callback later
            log.exception("job %s: could not enqueue its callback", job_id)

    def deliver(self, job_id: str) -> bool:
        """One attempt, if the job's callback is due (claimed atomically); True when delivered."""
        s = self.settings
        now = time.time()
        rec = self.store.claim_callback(job_id, now=now, lease_s=s.callback_timeout_s + _CLAIM_MARGIN_S)
        if rec is None or not rec.callback_url:
            return False
        body = JobView.from_record(rec).model_dump_json().encode()
        attempt_no = rec.callback_attempts + 1
        result = post_once(rec.callback_url, body, self.signed_headers(rec.id, body), policy=self.policy,
                           deadline_s=s.callback_timeout_s, max_body_bytes=s.callback_max_body_bytes,
                           resolver=self.resolver)
        if result.delivered:
            self.store.set_callback(job_id, status="delivered", attempts=attempt_no, error=None)
            return True
        if attempt_no >= s.callback_attempts or not result.retryable:
            log.warning("job %s: callback failed after %d attempt(s): %s", job_id, attempt_no, result.error)
            self.store.set_callback(job_id, status="failed", attempts=attempt_no, error=result.error)
            return False
        delay = backoff_s(s, attempt_no)
        if result.retry_after_s is not None:
            delay = max(delay, min(result.retry_after_s, s.callback_max_retry_after_s))
        self.store.set_callback(job_id, status="pending", attempts=attempt_no, error=result.error,
                                next_at=time.time() + delay)
        self.schedule(job_id, delay)
        return False

    def rescue(self) -> list[str]:
        """Re-enqueue callbacks whose message was lost (due for longer than a lease)."""
        lost = self.store.due_callbacks(time.time() - self.settings.lease_s)
        for job_id in lost:
            log.warning("job %s: callback message lost; enqueued again", job_id)
            self.schedule(job_id)
        return lost
