"""``printprep serve | api | worker | check``: the service commands.

``serve`` runs the API in this process and a worker as a child process (restarted if it
dies), the command behind ``make run``; ``api`` and ``worker`` run each alone, for scale-out;
``check`` probes the job store, the queue and the data dir (the worker image's healthcheck).
Options override the matching ``PRINTPREP_*`` environment variables.
"""

from __future__ import annotations

import argparse
import importlib.util
import logging
import os
import signal
import subprocess
import sys
import threading
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # imported lazily at run time: `printprep repair` needs none of the service
    from app.core.settings import Settings

log = logging.getLogger("printprep")


def add_commands(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Register the service subcommands on the ``printprep`` parser."""
    serve = sub.add_parser("serve", help="run the API and a worker (embedded default: SQLite + SqliteHuey)")
    _http_options(serve)
    serve.add_argument("--workers", type=int, help="jobs run at a time (PRINTPREP_WORKERS, default 1)")
    serve.set_defaults(func=_cmd_serve)

    api = sub.add_parser("api", help="run the HTTP API only")
    _http_options(api)
    api.set_defaults(func=_cmd_api)

    worker = sub.add_parser("worker", help="run a queue worker only")
    worker.add_argument("--data-dir", help="blob (and embedded database/queue) directory (PRINTPREP_DATA_DIR)")
    worker.add_argument("--workers", type=int, help="jobs run at a time (PRINTPREP_WORKERS, default 1)")
    worker.set_defaults(func=_cmd_worker)

    check = sub.add_parser("check", help="exit 0 when the job store, the queue and the data dir answer "
                                         "(the worker image's healthcheck)")
    check.add_argument("--data-dir", help="blob (and embedded database/queue) directory (PRINTPREP_DATA_DIR)")
    check.set_defaults(func=_cmd_check)


def _http_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--host", help="listen address (PRINTPREP_HOST, default 127.0.0.1)")
    p.add_argument("--insecure-no-auth", action="store_const", const=True, dest="insecure_no_auth",
                   help="listen on a non-loopback address without API keys: every job, upload and result is "
                        "open to anyone who reaches the port (PRINTPREP_INSECURE_NO_AUTH)")
    p.add_argument("--port", type=int, help="listen port (PRINTPREP_PORT, default 8000)")
    p.add_argument("--data-dir", help="blob (and embedded database/queue) directory (PRINTPREP_DATA_DIR)")
    p.add_argument("--api-processes", type=int,
                   help="API processes sharing the listening socket (PRINTPREP_API_PROCESSES, default 1)")


_FROM_OPTIONS = ("host", "port", "data_dir", "workers", "api_processes", "insecure_no_auth")


def _settings(args: argparse.Namespace) -> Settings:
    from app.core.settings import Settings

    given = {k: getattr(args, k, None) for k in _FROM_OPTIONS}
    return Settings(**{k: v for k, v in given.items() if v is not None})


def _export_options(settings: Settings) -> None:
    """Put the values the command line may have set into the environment, where the API
    processes that uvicorn spawns read their settings."""
    for name in _FROM_OPTIONS:
        os.environ[f"PRINTPREP_{name.upper()}"] = str(getattr(settings, name))


def _logging(level: str) -> None:
    logging.basicConfig(level=level.upper(), format="%(asctime)s %(levelname)s %(name)s[%(process)d]: %(message)s")


def _serve_api(settings: Settings) -> None:
    """Run the API: in this process, or in ``settings.api_processes`` processes that uvicorn
    spawns and supervises (restarting one that dies), all accepting on one socket. Each has
    its own event loop and GIL, so concurrent uploads are received on several cores; the
    processes share nothing but the job store, the queue and the data dir."""
    import uvicorn

    from app.main import api_app

    # Named rather than "auto", so that a missing extension fails loudly instead of falling back to
    # h11 / the pure-Python loop (several times the CPU per upload). uvloop has no Windows build.
    loop = "uvloop" if importlib.util.find_spec("uvloop") else "asyncio"
    common: dict[str, Any] = dict(host=settings.host, port=settings.port, log_level=settings.log_level,
                                  http="httptools", loop=loop, timeout_graceful_shutdown=5)
    if settings.api_processes == 1:
        uvicorn.run(api_app(settings), **common)
        return
    _export_options(settings)
    uvicorn.run("app.main:api_app", factory=True, workers=settings.api_processes, **common)


def is_loopback_host(host: str) -> bool:
    """``localhost`` or a loopback address (127.0.0.0/8, ::1); anything else may be reachable from outside."""
    import ipaddress

    if host.lower().rstrip(".") == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def refuse_open_bind(settings: Settings) -> str | None:
    """Why ``settings`` must not be served (None: it may): a non-loopback listen address without
    API keys, unless the operator said --insecure-no-auth."""
    if settings.api_keys or settings.insecure_no_auth or is_loopback_host(settings.host):
        return None
    return (f"refusing to listen on {settings.host} without API keys: set PRINTPREP_API_KEYS, or pass "
            "--insecure-no-auth (PRINTPREP_INSECURE_NO_AUTH=true) to serve every job to anyone who reaches the port")


def _cmd_api(args: argparse.Namespace) -> int:
    settings = _settings(args)
    _logging(settings.log_level)
    if (why := refuse_open_bind(settings)) is not None:
        log.error("%s", why)
        return 2
    _serve_api(settings)
    return 0


def _cmd_worker(args: argparse.Namespace) -> int:
    from worker.child import start_forkserver

    start_forkserver()  # its pipeline imports overlap ours
    settings = _settings(args)
    _logging(settings.log_level)
    from worker.main import run_worker

    run_worker(settings)
    return 0


def _cmd_check(args: argparse.Namespace) -> int:
    from app.core.blobs import BlobStore
    from app.core.queue import open_queue
    from app.core.readiness import probe_dependencies
    from app.core.store import open_store

    settings = _settings(args)

    def database() -> None:
        store = open_store(settings)
        try:
            store.ping()
        finally:
            store.dispose()

    def queue() -> None:
        q = open_queue(settings)
        try:
            q.ping()
        finally:
            q.close()

    checks = probe_dependencies({"database": database, "queue": queue,
                                 "storage": BlobStore(settings.data_dir).probe})
    for name, state in checks.items():
        print(f"{name}: {state}")
    return 0 if all(state == "ok" for state in checks.values()) else 1


class _WorkerChild:
    """The worker of ``serve``: a child process, restarted (with backoff) if it dies."""

    def __init__(self, settings: Settings):
        self.cmd = [sys.executable, "-m", "worker.cli", "worker", "--data-dir", str(settings.data_dir),
                    "--workers", str(settings.workers)]
        self.proc: subprocess.Popen[bytes] | None = None
        self.stopping = threading.Event()
        self.thread = threading.Thread(target=self._watch, name="worker-watch", daemon=True)

    def start(self) -> None:
        self.proc = subprocess.Popen(self.cmd)
        self.thread.start()

    def _watch(self) -> None:
        delay = 1.0
        while not self.stopping.is_set():
            assert self.proc is not None
            code = self.proc.wait()
            if self.stopping.is_set():
                return
            log.error("worker exited with status %s; restarting in %.0f s", code, delay)
            if self.stopping.wait(delay):
                return
            delay = min(delay * 2, 30.0)
            self.proc = subprocess.Popen(self.cmd)

    def stop(self) -> None:
        self.stopping.set()
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                self.proc.kill()


def _cmd_serve(args: argparse.Namespace) -> int:
    settings = _settings(args)
    _logging(settings.log_level)
    if (why := refuse_open_bind(settings)) is not None:
        log.error("%s", why)
        return 2
    worker = _WorkerChild(settings)

    def _exit(signum: int, frame: object) -> None:
        raise SystemExit(0)

    # uvicorn restores these handlers when it stops and re-raises the signal it caught:
    # turn that into SystemExit so the worker is stopped below.
    signal.signal(signal.SIGTERM, _exit)
    signal.signal(signal.SIGINT, _exit)
    worker.start()
    try:
        _serve_api(settings)
    finally:
        worker.stop()
    return 0
