"""/ui: the dashboard (``ui/``, built by ``make ui`` into ``ui/dist``) as static files, or, when
it has not been built, a page that says how. It uses the public /v1 API only."""

from __future__ import annotations

from pathlib import Path

from fastapi import APIRouter, FastAPI
from fastapi.responses import HTMLResponse, RedirectResponse
from fastapi.staticfiles import StaticFiles

# ui/dist beside the app package (a source checkout; `make ui` builds it)
DEFAULT_UI_DIR = Path(__file__).resolve().parents[3] / "ui" / "dist"

_NOT_BUILT = """<!doctype html><meta charset="utf-8"><title>printprep dashboard</title>
<body style="font:15px/1.5 system-ui,sans-serif;max-width:40em;margin:3em auto;padding:0 1em">
<h1>The dashboard is not built</h1>
<p>It needs Node.js (20.19 or newer) and npm once, to fetch three.js and build the page:</p>
<pre style="background:#eee;padding:.6em 1em">make ui</pre>
<p>then reload this page. The API works without it:
<a href="/docs">/docs</a>, <a href="/openapi.json">/openapi.json</a>.</p>
<p><small>Looked for {where}</small></p>
"""


def install_ui(app: FastAPI, ui_dir: Path | None) -> None:
    """Serve the built dashboard at /ui/ (and send / there), or the how-to-build page."""
    where = ui_dir or DEFAULT_UI_DIR
    router = APIRouter(include_in_schema=False)

    @router.get("/")
    @router.get("/ui")
    def to_ui() -> RedirectResponse:
        return RedirectResponse("/ui/", status_code=307)

    if (where / "index.html").is_file():
        app.include_router(router)
        app.mount("/ui/", StaticFiles(directory=where, html=True), name="ui")
        return

    @router.get("/ui/{path:path}")
    def not_built(path: str) -> HTMLResponse:
        return HTMLResponse(_NOT_BUILT.format(where=where), status_code=503)

    app.include_router(router)
