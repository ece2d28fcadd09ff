"""Fixtures of the service tests: settings on tmp_path, an API on a free port (in a thread or
as a real process), workers (in-process or real processes), and the PostgreSQL / Redis of
the machine, each test in its own schema, key prefix and huey name.

The scale-out backends are skipped when unreachable, except under CI=true, where that fails.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path

import httpx
import pytest

from app.core.settings import Settings
from app.main import create_app

REPO = Path(__file__).resolve().parents[2]
PG_URL = os.environ.get("PRINTPREP_TEST_PG_URL", "postgresql://postgres@127.0.0.1:5432/test")
REDIS_URL = os.environ.get("PRINTPREP_TEST_REDIS_URL", "redis://127.0.0.1:6379/0")
IN_CI = os.environ.get("CI", "").lower() in ("1", "true", "yes")

FAST = {"heartbeat_s": 0.3, "lease_s": 4.0, "retry_after_s": 1, "callback_backoff_s": 0.05,
        "callback_timeout_s": 2.0, "job_timeout_s": 60.0,
        "callback_allow": ["127.0.0.0/8"]}  # the tests' webhook receivers listen on loopback


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def make_settings(tmp_path: Path) -> Callable[..., Settings]:
    """Settings on this test's tmp_path with fast leases; keyword arguments override."""

    def make(**overrides: object) -> Settings:
        values: dict[str, object] = {"data_dir": tmp_path / "data", "port": free_port(), **FAST}
        values.update(overrides)
        return Settings(**values)  # type: ignore[arg-type]

    return make


@pytest.fixture
def settings(make_settings: Callable[..., Settings]) -> Settings:
    return make_settings()


class ApiThread:
    """The app under uvicorn in a thread of the test process: real HTTP on a free port."""

    def __init__(self, settings: Settings):
        import uvicorn

        self.settings = settings
        self.url = f"http://127.0.0.1:{settings.port}"
        config = uvicorn.Config(create_app(settings), host="127.0.0.1", port=settings.port, log_level="warning",
                                lifespan="on")
        self.server = uvicorn.Server(config)
        self.thread = threading.Thread(target=self.server.run, name="api", daemon=True)

    def __enter__(self) -> ApiThread:
        self.thread.start()
        deadline = time.monotonic() + 30
        while not self.server.started:
            if not self.thread.is_alive() or time.monotonic() > deadline:
                raise RuntimeError("the API did not start")
            time.sleep(0.01)
        return self

    def __exit__(self, *exc: object) -> None:
        self.server.should_exit = True
        self.thread.join(10)


@pytest.fixture
def api(settings: Settings) -> Iterator[ApiThread]:
    with ApiThread(settings) as server:
        yield server


@pytest.fixture
def client(api: ApiThread) -> Iterator[httpx.Client]:
    with httpx.Client(base_url=api.url, timeout=30) as c:
        yield c


class Proc:
    """A ``printprep`` command as a real process (own session, so it can be killed whole)."""

    def __init__(self, args: list[str], settings: Settings, log: Path, extra_env: dict[str, str] | None = None):
        env = {**os.environ, **settings_env(settings), **(extra_env or {})}
        env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
        self.log_path = log
        self._log = open(log, "ab")  # noqa: SIM115  (closed in stop)
        self.popen = subprocess.Popen([sys.executable, "-m", "worker.cli", *args], env=env, cwd=REPO,
                                      stdout=self._log, stderr=subprocess.STDOUT, start_new_session=True)

    @property
    def pid(self) -> int:
        return self.popen.pid

    def kill9(self) -> None:
        os.killpg(self.popen.pid, signal.SIGKILL)
        self.popen.wait(10)

    def stop(self, timeout: float = 20) -> None:
        if self.popen.poll() is None:
            self.popen.send_signal(signal.SIGTERM)
            try:
                self.popen.wait(timeout)
            except subprocess.TimeoutExpired:
                pass
        try:
            os.killpg(self.popen.pid, signal.SIGKILL)  # stragglers of the group (forkserver, children)
        except ProcessLookupError:
            pass
        self.popen.wait(10)
        self._log.close()

    def log(self) -> str:
        return self.log_path.read_text(errors="replace")


def settings_env(settings: Settings) -> dict[str, str]:
    """The PRINTPREP_* variables that make a child process see ``settings``."""
    env: dict[str, str] = {}
    for name, value in settings.model_dump(exclude={"repair"}).items():
        if value is None:
            continue
        env[f"PRINTPREP_{name.upper()}"] = ",".join(value) if isinstance(value, list) else str(value)
    return env


class Service:
    """An API (uvicorn in a thread of the test process: real HTTP, no interpreter start) and
    workers as real processes, started, killed and stopped by the test."""

    def __init__(self, settings: Settings, tmp_path: Path):
        self.settings = settings
        self.tmp_path = tmp_path
        self.url = f"http://127.0.0.1:{settings.port}"
        self.api: ApiThread | None = None
        self.procs: list[Proc] = []

    def start_api(self) -> ApiThread:
        self.api = ApiThread(self.settings).__enter__()
        return self.api

    def stop_api(self) -> None:
        if self.api is not None:
            self.api.__exit__()
            self.api = None

    def start_worker(self, **overrides: object) -> Proc:
        settings = self.settings.model_copy(update=overrides)
        proc = Proc(["worker"], settings, self.tmp_path / f"worker-{len(self.procs)}.log")
        self.procs.append(proc)
        return proc

    @staticmethod
    def wait_worker_ready(proc: Proc, timeout: float = 120) -> None:
        """Until the worker has preloaded the pipeline and consumes the queue (its log says so)."""
        wait_until(lambda: "slot(s), queue" in proc.log(), timeout, "worker ready", proc)

    def stop(self) -> None:
        for proc in reversed(self.procs):
            proc.stop()
        self.stop_api()

    def logs(self) -> str:
        return "\n".join(f"--- {p.log_path.name}\n{p.log()[-4000:]}" for p in self.procs)


def wait_until(predicate: Callable[[], object], timeout: float, what: str, proc: Proc | None = None) -> object:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        if proc is not None and proc.popen.poll() is not None:
            raise AssertionError(f"{what}: process exited ({proc.popen.returncode})\n{proc.log()[-3000:]}")
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


@pytest.fixture
def service(settings: Settings, tmp_path: Path, request: pytest.FixtureRequest) -> Iterator[Service]:
    svc = Service(settings, tmp_path)
    try:
        yield svc
    finally:
        svc.stop()
        if request.node.rep_call.failed if hasattr(request.node, "rep_call") else False:
            print(svc.logs())


@pytest.hookimpl(wrapper=True, tryfirst=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo):  # type: ignore[no-untyped-def]
    rep = yield
    setattr(item, f"rep_{rep.when}", rep)
    return rep


def wait_for_job(client: httpx.Client, job_id: str, timeout: float = 90.0, headers: dict | None = None) -> dict:
    """Poll until the job is finished; return its view."""
    deadline = time.monotonic() + timeout
    while True:
        view = client.get(f"/v1/jobs/{job_id}", headers=headers).json()
        if view["status"] not in ("queued", "running"):
            return view
        if time.monotonic() > deadline:
            raise AssertionError(f"job {job_id} still {view['status']} after {timeout} s: {view}")
        time.sleep(0.05)


# --- scale-out backends ---------------------------------------------------------------------

def _unreachable(what: str, exc: BaseException) -> None:
    message = f"{what} unreachable: {type(exc).__name__}: {exc}"
    if IN_CI:
        pytest.fail(message + " (CI=true: scale-out backends are required)")
    pytest.skip(message)


@pytest.fixture
def pg_schema() -> Iterator[tuple[str, str]]:
    """(PostgreSQL URL, a fresh schema name), the schema dropped afterwards."""
    import sqlalchemy as sa

    from app.core.settings import Settings as S

    url = S(database_url=PG_URL).sqlalchemy_url
    schema = f"pp_test_{uuid.uuid4().hex[:12]}"
    try:
        engine = sa.create_engine(url)
        with engine.connect() as conn:
            conn.execute(sa.text("SELECT 1"))
    except Exception as exc:
        _unreachable(f"PostgreSQL at {PG_URL}", exc)
    try:
        yield PG_URL, schema
    finally:
        with engine.begin() as conn:
            conn.execute(sa.text(f'DROP SCHEMA IF EXISTS "{schema}" CASCADE'))
        engine.dispose()


@pytest.fixture
def redis_queue() -> Iterator[tuple[str, str]]:
    """(Redis URL, a fresh huey name = key prefix), its keys deleted afterwards."""
    import redis

    name = f"pp_test_{uuid.uuid4().hex[:12]}"
    try:
        conn = redis.Redis.from_url(REDIS_URL, socket_timeout=3)
        conn.ping()
    except Exception as exc:
        _unreachable(f"Redis at {REDIS_URL}", exc)
    try:
        yield REDIS_URL, name
    finally:
        keys = list(conn.scan_iter(match=f"huey.*{name}*"))
        if keys:
            conn.delete(*keys)
        conn.close()
