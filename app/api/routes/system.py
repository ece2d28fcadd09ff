"""Liveness, readiness and metrics."""

from __future__ import annotations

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


@router.get("/readyz", response_model=Health, summary="Database, queue and storage are reachable",
            responses={503: {"model": Health}})
def readyz(services: ServicesDep) -> JSONResponse:
    checks = probe_dependencies({"database": services.store.ping, "queue": services.queue.ping,
                                 "storage": services.blobs.probe})
    ok = all(v == "ok" for v in checks.values())
    body = Health(status="ok" if ok else "unavailable", checks=checks)
    return JSONResponse(body.model_dump(), status_code=200 if ok else 503)


@router.get("/metrics", response_class=PlainTextResponse, summary="Prometheus metrics",
            responses={200: {"content": {"text/plain": {}}}})
def prometheus_metrics(services: ServicesDep) -> PlainTextResponse:
    text = metrics.render(services.store.count_by_status(), services.queue.pending(), services.store.counters())
    return PlainTextResponse(text, media_type="text/plain; version=0.0.4")
