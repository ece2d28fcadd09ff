"""The application: :func:`create_app` (tests, one API process) and :func:`api_app` (what
``printprep serve`` / ``printprep api`` run; uvicorn's factory ``app.main:api_app`` when there
are several API processes). ``python -m app.main`` prints the OpenAPI document (``make openapi``).

No geometry here (no numpy, trimesh or manifold3d import): routes stream uploads to the blob
store, write job records and enqueue job ids; the worker does the rest.
"""

from __future__ import annotations

import gc
import sys
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from typing import Any

from fastapi import FastAPI
from fastapi.middleware.cors import CORSMiddleware
from fastapi.routing import APIRoute

from .api.allocator import keep_freed_memory
from .api.deps import Services
from .api.errors import install_error_handlers
from .api.routes import artifacts, csg, events, jobs, system
from .api.routes.ui import install_ui
from .core.blobs import BlobStore
from .core.queue import open_queue
from .core.settings import Settings, get_settings
from .core.store import open_store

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
    """Move everything alive after startup (modules, routes, models, tables) out of the garbage
    collector's reach: a full collection over them stalls every request in flight
    (bench/README.md, "Service benchmark"). They live as long as the process anyway."""
    gc.collect()
    gc.freeze()


def operation_id(route: APIRoute) -> str:
    """A route's OpenAPI operationId: its function's name (submit_job, get_job, …), or the
    ``name=`` it was given. Generated clients name their methods after it, so it stays put."""
    return route.name


def _openapi_with_our_errors(app: FastAPI) -> dict[str, Any]:
    """FastAPI's schema, with its default 422 (``HTTPValidationError``) replaced by ours: request
    validation answers ``ErrorBody`` (``invalid_option``) like every other error."""
    if app.openapi_schema:
        return app.openapi_schema
    from fastapi.openapi.utils import get_openapi

    schema = get_openapi(title=app.title, version=app.version, description=app.description, routes=app.routes)
    def fix(paths: dict[str, Any]) -> None:
        for path in paths.values():
            for op in path.values():
                unprocessable = op.get("responses", {}).get("422", {})
                body = unprocessable.get("content", {}).get("application/json", {})
                if body.get("schema", {}).get("$ref", "").endswith("/HTTPValidationError"):
                    body["schema"] = {"$ref": "#/components/schemas/ErrorBody"}
                    body["example"] = {"code": "invalid_option", "message": "epsilon: Input should be greater than 0"}
                    unprocessable["description"] = "Invalid request (code invalid_option)"
                for callback in op.get("callbacks", {}).values():
                    fix(callback)

    fix(schema.get("paths", {}))
    components = schema.get("components", {}).get("schemas", {})
    if "ErrorBody" in components:
        components.pop("HTTPValidationError", None)
        components.pop("ValidationError", None)
    app.openapi_schema = schema
    return schema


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

    app = FastAPI(title="printprep", version=API_VERSION, description=DESCRIPTION, lifespan=lifespan,
                  generate_unique_id_function=operation_id)
    app.state.settings = settings
    app.openapi = lambda: _openapi_with_our_errors(app)  # type: ignore[method-assign]
    install_error_handlers(app)
    if settings.cors_origins:
        app.add_middleware(CORSMiddleware, allow_origins=settings.cors_origins, allow_methods=["*"],
                           allow_headers=["*"], expose_headers=["Location", "Retry-After", "Idempotent-Replayed", "ETag"])
    app.include_router(jobs.router)
    app.include_router(csg.router)
    app.include_router(events.router)
    app.include_router(artifacts.router)
    app.include_router(system.router)
    install_ui(app, settings.ui_dir)
    return app


def api_app(settings: Settings | None = None) -> FastAPI:
    """The app of one API process (uvicorn's factory when there are several): the settings from
    the environment unless given, freed upload buffers kept for reuse (``app/api/allocator.py``)."""
    keep_freed_memory()
    return create_app(settings)


def openapi_document() -> dict[str, Any]:
    # Defaults only: the schema must not depend on the environment it is generated in.
    return create_app(Settings.model_construct()).openapi()


if __name__ == "__main__":
    import yaml

    sys.stdout.write(yaml.safe_dump(openapi_document(), sort_keys=False, allow_unicode=True, width=100))
