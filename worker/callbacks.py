"""Completion callbacks: POST the job (as GET /v1/jobs/{id} shows it) to the client's URL.

Retried with exponential backoff; each attempt's outcome is recorded on the job
(``callback.status`` pending → delivered | failed, ``attempts``, last ``error``). A failing
callback never changes the job's own status.
"""

from __future__ import annotations

import logging
import time

import httpx

from app.core.settings import Settings
from app.core.store import JobStore
from app.core.views import JobView

log = logging.getLogger(__name__)

_NO_RETRY = frozenset(range(400, 500)) - {408, 425, 429}


def deliver_callback(store: JobStore, settings: Settings, job_id: str) -> bool:
    rec = store.get(job_id)
    if rec is None or not rec.callback_url:
        return False
    body = JobView.from_record(rec).model_dump_json()
    headers = {"Content-Type": "application/json", "User-Agent": "printprep-callback/1",
               "X-Printprep-Job": rec.id, "X-Printprep-Status": rec.status}
    error = "not attempted"
    for attempt in range(1, settings.callback_attempts + 1):
        try:
            response = httpx.post(rec.callback_url, content=body, headers=headers,
                                  timeout=settings.callback_timeout_s, follow_redirects=False)
            if 200 <= response.status_code < 300:
                store.set_callback(job_id, status="delivered", attempts=attempt, error=None)
                return True
            error = f"HTTP {response.status_code}"
            if response.status_code in _NO_RETRY:
                break
        except httpx.HTTPError as exc:
            error = f"{type(exc).__name__}: {exc}"
        store.set_callback(job_id, status="pending", attempts=attempt, error=error)
        if attempt < settings.callback_attempts:
            time.sleep(settings.callback_backoff_s * 2 ** (attempt - 1))
    log.warning("job %s: callback to %s failed: %s", job_id, rec.callback_url, error)
    store.set_callback(job_id, status="failed", attempts=attempt, error=error)
    return False
