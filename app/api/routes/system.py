"""Liveness, readiness and metrics."""

from __future__ import annotations

import time

from fastapi import APIRouter
from fastapi.responses import JSONResponse, PlainTextResponse

from app.core import metrics
from app.core.readiness import probe_dependencies

from ..deps import ServicesDep
from ..schemas import Health

router = APIRouter(tags=["system"])


@router.get("/healthz", response_model=Health, summary="The process answers")
def healthz() -> Health:
    return Health(status="ok")


@router.get("/readyz", response_model=Health, summary="Database, queue and storage are reachable, and a worker "
            "was seen within the lease", responses={503: {"model": Health}})
def readyz(services: ServicesDep) -> JSONResponse:
    checks = probe_dependencies({"database": services.store.ping, "queue": services.queue.ping,
                                 "storage": services.blobs.probe})
    if checks["database"] == "ok":
        since = time.time() - services.settings.lease_s
        checks["worker"] = "ok" if services.store.workers_seen(since) else "none seen within lease"
    ok = all(v == "ok" for v in checks.values())
    body = Health(status="ok" if ok else "unavailable", checks=checks)
    return JSONResponse(body.model_dump(), status_code=200 if ok else 503)


@router.get("/metrics", response_class=PlainTextResponse, summary="Prometheus metrics",
            responses={200: {"content": {"text/plain": {}}}})
def prometheus_metrics(services: ServicesDep) -> PlainTextResponse:
    store, now = services.store, time.time()
    oldest = store.oldest_queued_at()
    text = metrics.render(store.count_by_status(), services.queue.pending(), store.counters()) + metrics.render_gauges({
        "printprep_workers_alive": ("Workers seen within the lease.", store.workers_seen(now - services.settings.lease_s)),
        "printprep_oldest_queued_age_seconds": ("Age of the oldest queued job (0: none queued).",
                                                max(0.0, now - oldest) if oldest is not None else 0.0),
        "printprep_storage_bytes": ("Upload bytes of the jobs kept (until retention deletes them).",
                                    store.stored_bytes()),
    })
    return PlainTextResponse(text, media_type="text/plain; version=0.0.4")
