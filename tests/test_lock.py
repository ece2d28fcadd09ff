"""The environment is the lock: every pinned distribution is installed at its pinned version,
and the lock satisfies pyproject.toml's ranges. `make test-latest` and `make test-lowest`
run on purpose without the lock and skip the first check."""

from __future__ import annotations

import importlib.metadata
import os
import re
import tomllib
from pathlib import Path

import pytest
from packaging.requirements import Requirement

REPO = Path(__file__).resolve().parents[1]
LOCKS = [REPO / "requirements" / "dev.lock", REPO / "requirements" / "runtime.lock"]


def _pins(lock: Path) -> dict[str, str]:
    pins = re.findall(r"^([A-Za-z0-9_.\-]+)==([^\s\\;]+)", lock.read_text(), re.MULTILINE)
    return {re.sub(r"[-_.]+", "-", name).lower(): version for name, version in pins}


def _requirements() -> list[Requirement]:
    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    return [Requirement(r) for r in project["dependencies"] + project["optional-dependencies"]["dev"]]


@pytest.mark.skipif(os.environ.get("PRINTPREP_UNLOCKED") == "1", reason="an unlocked environment on purpose")
def test_installed_versions_equal_the_lock():
    wrong = {name: (version, importlib.metadata.version(name))
             for name, version in _pins(LOCKS[0]).items() if importlib.metadata.version(name) != version}
    assert not wrong, f"installed differs from requirements/dev.lock (pinned, installed): {wrong}"


def test_lock_satisfies_pyproject_ranges_and_runtime_agrees_with_dev():
    dev, runtime = _pins(LOCKS[0]), _pins(LOCKS[1])
    for req in _requirements():
        name = re.sub(r"[-_.]+", "-", req.name).lower()
        if req.marker is not None and not req.marker.evaluate({"extra": "dev"}):
            continue
        assert name in dev, f"{name} is not in the lock"
        assert req.specifier.contains(dev[name], prereleases=True), f"{name}=={dev[name]} outside {req.specifier}"
    assert {k: v for k, v in dev.items() if k in runtime} == runtime
    assert "--hash=sha256:" in LOCKS[0].read_text() and "--hash=sha256:" in LOCKS[1].read_text()
