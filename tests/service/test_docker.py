"""docker/: checked statically (these machines have no Docker engine): one Dockerfile whose
targets install from the lock with hashes, run as a non-root user and have a healthcheck each;
compose builds those targets; the build context leaves out what an image must not carry."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest
import yaml

REPO = Path(__file__).resolve().parents[2]
DOCKERFILE = REPO / "docker" / "Dockerfile"
COMPOSE = REPO / "docker" / "compose.yaml"


def _stages(text: str) -> dict[str, list[str]]:
    """Instructions per stage (continuation lines joined), keyed by the stage's name."""
    lines = re.sub(r"\\\n\s*", " ", text).splitlines()
    stages: dict[str, list[str]] = {}
    current: list[str] = []
    for line in (raw.strip() for raw in lines):
        if not line or line.startswith("#"):
            continue
        if m := re.match(r"FROM\s+(\S+)\s+AS\s+(\S+)", line, re.IGNORECASE):
            current = stages.setdefault(m.group(2), [f"FROM {m.group(1)}"])
        else:
            current.append(line)
    return stages


def _chain(stages: dict[str, list[str]], name: str) -> list[str]:
    """A stage's instructions after those of the stages it is built FROM."""
    parent = stages[name][0].split()[1]
    return (_chain(stages, parent) if parent in stages else []) + stages[name]


def _compose_available() -> bool:
    if shutil.which("docker") is None:
        return False
    return subprocess.run(["docker", "compose", "version"], capture_output=True).returncode == 0


def test_dockerfile_installs_only_from_the_lock_with_hashes():
    stages = _stages(DOCKERFILE.read_text())
    installs = [i for s in stages.values() for i in s if re.search(r"\bpip (install|download|wheel)\b", i)]
    assert installs
    for cmd in installs:
        for part in re.split(r"&&", cmd):
            if "pip download" in part or ("pip install" in part and " -r " in part):
                assert "--require-hashes" in part and "requirements/runtime.lock" in part, part
            elif "pip install" in part or "pip wheel" in part:
                assert "--no-index" in part or "--no-deps" in part, part  # nothing resolved from an index
    assert (REPO / "requirements" / "runtime.lock").is_file()


def test_dockerfile_targets_are_non_root_multi_stage_with_healthchecks():
    stages = _stages(DOCKERFILE.read_text())
    assert {"build", "api", "worker"} <= set(stages)
    for target, command in (("api", "api"), ("worker", "worker")):
        chain = _chain(stages, target)
        assert not any(i.startswith("RUN") and "pip" in i for i in chain), "runtime stages install nothing"
        assert any(i.startswith("COPY --from=build") for i in chain), "the runtime copies the built venv"
        users = [i.split()[1] for i in chain if i.startswith("USER ")]
        assert users and users[-1] not in ("root", "0"), target
        assert any(i.startswith("HEALTHCHECK") for i in stages[target]), target
        assert chain[-1] == f'CMD ["printprep", "{command}"]'


def test_dockerignore_keeps_the_context_small():
    rules = [r for r in (REPO / ".dockerignore").read_text().splitlines() if r and not r.startswith("#")]
    assert rules[0] == "*"  # everything out, then the sources back in
    allowed = {r[1:].rstrip("/") for r in rules if r.startswith("!")}
    assert allowed <= {"pyproject.toml", "README.md", "requirements/runtime.lock", "app", "worker"}
    assert not allowed & {".venv", ".git", "data", "tests", ".hypothesis"}


@pytest.mark.skipif(not _compose_available(), reason="no `docker compose` client on this machine")
def test_docker_compose_config_validates():
    out = subprocess.run(["docker", "compose", "-f", str(COMPOSE), "config", "--quiet"], capture_output=True,
                         text=True)
    assert out.returncode == 0, out.stderr


def test_compose_file_has_api_scalable_worker_redis_and_postgres():
    spec = yaml.safe_load(COMPOSE.read_text())
    services = spec["services"]
    assert set(services) == {"secrets", "api", "worker", "redis", "postgres"}
    stages = _stages(DOCKERFILE.read_text())
    for name in ("api", "worker"):
        svc = services[name]
        dockerfile = (COMPOSE.parent / svc["build"]["context"] / svc["build"]["dockerfile"]).resolve()
        assert dockerfile == DOCKERFILE.resolve()
        assert svc["build"]["target"] == name and name in stages
        env = svc["environment"]
        script = " ".join(svc["entrypoint"])  # URLs with the generated passwords, made at start
        assert 'PRINTPREP_DATABASE_URL="postgresql://printprep:$$(cat /secrets/postgres_password)@postgres:' in script
        assert 'PRINTPREP_QUEUE_URL="redis://:$$(cat /secrets/redis_password)@redis:' in script
        assert 'PRINTPREP_API_KEYS="$$(cat /secrets/api_key)"' in script and svc["command"] == ["printprep", name]
        assert "blobs:/data" in svc["volumes"] and env["PRINTPREP_DATA_DIR"] == "/data"  # the shared blob volume
        assert "secrets:/secrets:ro" in svc["volumes"]
        assert set(svc["depends_on"]) == {"secrets", "redis", "postgres"}
    worker = services["worker"]
    assert "container_name" not in worker and "ports" not in worker  # so `--scale worker=N` works
    assert worker["deploy"]["replicas"] >= 2
    assert services["api"]["ports"] == ["127.0.0.1:8000:8000"]
    for infra in ("redis", "postgres"):
        assert "healthcheck" in services[infra] and ":" in services[infra]["image"]
        assert "ports" not in services[infra]
    # secure by default (issue 12, finding 4): no password in the file, Redis requires one
    text = COMPOSE.read_text()
    assert "POSTGRES_PASSWORD:" not in text and services["postgres"]["environment"]["POSTGRES_PASSWORD_FILE"]
    assert "--requirepass" in " ".join(services["redis"]["command"])
    init = " ".join(services["secrets"]["command"])
    assert "/dev/urandom" in init and "[ -s /secrets/$$name ]" in init  # made once, on first start
    assert all("PRINTPREP_INSECURE_NO_AUTH" not in svc.get("environment", {}) for svc in services.values())
    declared = set(spec["volumes"])
    used = {v.split(":")[0] for svc in services.values() for v in svc.get("volumes", [])}
    assert used <= declared
