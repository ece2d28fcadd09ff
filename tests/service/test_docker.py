"""docker/compose.yaml: validated by `docker compose config` where the client can do it
offline, and always checked for the structure scale-out relies on."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest
import yaml

REPO = Path(__file__).resolve().parents[2]
COMPOSE = REPO / "docker" / "compose.yaml"


def _compose_available() -> bool:
    if shutil.which("docker") is None:
        return False
    return subprocess.run(["docker", "compose", "version"], capture_output=True).returncode == 0


@pytest.mark.skipif(not _compose_available(), reason="no `docker compose` client on this machine")
def test_docker_compose_config_validates():
    out = subprocess.run(["docker", "compose", "-f", str(COMPOSE), "config", "--quiet"], capture_output=True,
                         text=True)
    assert out.returncode == 0, out.stderr


def test_compose_file_has_api_scalable_worker_redis_and_postgres():
    spec = yaml.safe_load(COMPOSE.read_text())
    services = spec["services"]
    assert set(services) == {"api", "worker", "redis", "postgres"}
    for name in ("api", "worker"):
        svc = services[name]
        dockerfile = (COMPOSE.parent / svc["build"]["context"] / svc["build"]["dockerfile"]).resolve()
        assert dockerfile.is_file(), dockerfile
        assert f'"{name}"]' in dockerfile.read_text()  # CMD ["printprep", "api" | "worker"]
        env = svc["environment"]
        assert env["PRINTPREP_DATABASE_URL"].startswith("postgresql://") and "@postgres:" in env["PRINTPREP_DATABASE_URL"]
        assert env["PRINTPREP_QUEUE_URL"].startswith("redis://redis:")
        assert "blobs:/data" in svc["volumes"] and env["PRINTPREP_DATA_DIR"] == "/data"  # the shared blob volume
        assert set(svc["depends_on"]) == {"redis", "postgres"}
    worker = services["worker"]
    assert "container_name" not in worker and "ports" not in worker  # so `--scale worker=N` works
    assert worker["deploy"]["replicas"] >= 2
    assert services["api"]["ports"] == ["8000:8000"]
    for infra in ("redis", "postgres"):
        assert "healthcheck" in services[infra] and ":" in services[infra]["image"]
    declared = set(spec["volumes"])
    used = {v.split(":")[0] for svc in services.values() for v in svc.get("volumes", [])}
    assert used <= declared
