"""The app stays free of geometry: importing app.main (and building the app) pulls in no
numpy, trimesh, scipy or manifold3d."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def test_app_main_imports_no_geometry_library():
    code = ("import sys; import app.main; app.main.create_app(); from app.main import openapi_document; openapi_document(); "
            "heavy = sorted(m for m in ('numpy', 'trimesh', 'manifold3d', 'scipy') if m in sys.modules); "
            "print(','.join(heavy))")
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_repair_package_imports_nothing_from_the_service():
    for path in (REPO / "worker" / "repair").glob("*.py"):
        text = path.read_text()
        assert "from app" not in text and "import app" not in text, path
