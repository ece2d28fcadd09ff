"""Imports run one way (DESIGN.md): ``app.api → app.core → worker.repair.{params, report}`` and
``worker → app.core + worker.repair``; ``worker.repair`` imports neither the app nor the worker;
only the command line builds the app. Every module of ``app/`` and ``worker/`` is scanned (its
AST, so lazy and TYPE_CHECKING imports count too); the app, once imported and built, holds no
geometry library."""

from __future__ import annotations

import ast
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
GEOMETRY = ("numpy", "scipy", "trimesh", "manifold3d")
WEB = ("fastapi", "starlette")
APP_FACTORY_USERS = {"worker.cli", "worker.service_cli"}


def module_name(path: Path) -> str:
    parts = path.relative_to(REPO).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported_modules(path: Path) -> Iterator[str]:
    """Every module ``path`` imports, relative imports resolved (``from x import y`` yields x and x.y)."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            yield base
            yield from (f"{base}.{alias.name}" for alias in node.names)


def within(module: str, *packages: str) -> bool:
    return any(module == p or module.startswith(p + ".") for p in packages)


def forbidden(importer: str, imported: str) -> str | None:
    """Why ``importer`` may not import ``imported`` (None: it may)."""
    if within(importer, "worker.repair"):
        if within(imported, "app") or (within(imported, "worker") and not within(imported, "worker.repair")):
            return "worker.repair imports no app and no worker outside worker.repair"
        return None
    if within(imported, "app.main") and importer != "app.main" and importer not in APP_FACTORY_USERS:
        return "only worker/cli.py and worker/service_cli.py import the app factory (app.main)"
    if within(importer, "app.core"):
        if within(imported, "app.api"):
            return "app.core imports no app.api"
        if within(imported, *WEB, *GEOMETRY):
            return "app.core imports no web framework and no geometry library"
        if within(imported, "worker") and not within(imported, "worker.repair.params", "worker.repair.report"):
            return "app.core imports nothing of worker but worker.repair.params and worker.repair.report"
    if within(importer, "app.api", "app.main"):
        if within(imported, *GEOMETRY):
            return "app.api imports no geometry library"
        if within(imported, "worker") and not within(imported, "worker.repair.params", "worker.repair.report"):
            return "app.api imports nothing of worker but worker.repair.params and worker.repair.report"
    if within(importer, "worker") and within(imported, "app.api"):
        return "worker imports app.core, never app.api"
    return None


def violations(paths: list[Path]) -> list[str]:
    found = []
    for path in paths:
        importer = module_name(path)
        reported: list[str] = []
        for imported in dict.fromkeys(imported_modules(path)):
            why = forbidden(importer, imported)
            if why and not within(imported, *reported):  # x.y after x: one line per import
                reported.append(imported)
                found.append(f"{path.relative_to(REPO)}: imports {imported}: {why}")
    return found


def all_modules() -> list[Path]:
    return sorted(p for top in ("app", "worker") for p in (REPO / top).rglob("*.py"))


def test_every_module_keeps_the_import_rules():
    paths = all_modules()
    assert len(paths) > 30 and any("repair" in p.parts for p in paths)
    found = violations(paths)
    assert not found, "forbidden imports:\n" + "\n".join(found)


@pytest.mark.parametrize(("importer", "imported"), [
    ("worker.repair.pipeline", "app.core.formats"),
    ("worker.repair.holes", "worker.executor"),
    ("app.core.blobs", "app.api.errors"),
    ("app.core.store.sql", "fastapi"),
    ("app.core.formats", "numpy"),
    ("app.core.jobs", "worker.repair.pipeline"),
    ("app.api.routes.jobs", "worker.executor"),
    ("app.api.uploads", "trimesh"),
    ("worker.executor", "app.api.schemas"),
    ("worker.executor", "app.main"),
    ("app.api.deps", "app.main"),
])
def test_forbidden_imports_are_caught(importer: str, imported: str):
    assert forbidden(importer, imported)


@pytest.mark.parametrize(("importer", "imported"), [
    ("worker.repair.pipeline", "worker.repair.params"),
    ("app.core.formats", "worker.repair.params"),
    ("app.api.routes.jobs", "worker.repair.report"),
    ("worker.executor", "app.core.store"),
    ("worker.service_cli", "app.main"),
    ("worker.cli", "app.main"),
])
def test_allowed_imports_pass(importer: str, imported: str):
    assert forbidden(importer, imported) is None


def test_relative_imports_are_resolved(tmp_path: Path):
    assert module_name(REPO / "app" / "api" / "routes" / "jobs.py") == "app.api.routes.jobs"
    imported = set(imported_modules(REPO / "app" / "api" / "routes" / "jobs.py"))
    assert {"app.api.deps", "app.api.errors.QueueFull", "app.core.metrics"} <= imported


def test_app_main_imports_no_geometry_library():
    code = ("import sys; import app.main; app.main.create_app(); app.main.openapi_document(); "
            "heavy = sorted(m for m in ('numpy', 'trimesh', 'manifold3d', 'scipy') if m in sys.modules); "
            "print(','.join(heavy))")
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
