"""The FastAPI application: ``create_app(settings)``; ``uvicorn --factory app.main:create_app``.

No geometry here (no numpy, trimesh or manifold3d import): routes stream uploads to the blob
store, write job records and enqueue job ids; the worker does the rest.
"""

from __future__ import annotations

import gc
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import FastAPI
from fastapi.middleware.cors import CORSMiddleware

from .blobs import BlobStore
from .deps import Services
from .errors import install_error_handlers
from .queue import open_queue
from .routes import jobs, system
from .settings import Settings, get_settings
from .store import open_store

API_VERSION = "1.0.0"
DESCRIPTION = (
    "Mesh repair for 3D printing. Upload a mesh (STL, 3MF, OBJ); a worker closes its cracks and holes "
    "(Barequet & Sharir), verifies the result with manifold3d and stores the repaired mesh and a JSON report. "
    "Poll the job, then download the result and the report.\n\n"
    "Every error is `{\"code\": …, \"message\": …}` with a stable code. With API keys configured, send "
    "`Authorization: Bearer KEY` or `X-API-Key: KEY`; a key sees only its own jobs."
)


def create_services(settings: Settings) -> Services:
    blobs = BlobStore(settings.data_dir, write_through=settings.upload_write_through)
    blobs.ensure()
    blobs.clean_staging()
    store = open_store(settings)
    store.create_schema()
    return Services(settings=settings, store=store, blobs=blobs, queue=open_queue(settings))


def freeze_startup_objects() -> None:
    """Move everything alive after startup (modules, FastAPI's routes and models, SQLAlchemy's
    tables, ~110,000 objects) out of the garbage collector's reach.

    Requests create few long-lived objects, but each full collection walked all of them: one
    took 124 ms in the middle of the service benchmark's uploads, every request in flight
    stalled behind it. Frozen objects are never collected (they live as long as the process
    anyway); the collector keeps handling what requests create.
    """
    gc.collect()
    gc.freeze()


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings or get_settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        app.state.services = create_services(settings)
        freeze_startup_objects()
        try:
            yield
        finally:
            app.state.services.queue.close()
            app.state.services.store.dispose()

    app = FastAPI(title="printprep", version=API_VERSION, description=DESCRIPTION, lifespan=lifespan)
    app.state.settings = settings
    install_error_handlers(app)
    if settings.cors_origins:
        app.add_middleware(CORSMiddleware, allow_origins=settings.cors_origins, allow_methods=["*"],
                           allow_headers=["*"], expose_headers=["Location", "Retry-After", "Idempotent-Replayed"])
    app.include_router(jobs.router)
    app.include_router(system.router)
    return app
