"""Run a page-fault churn script in a fresh interpreter with no ``MALLOC_*`` settings but the
ones given (the allocator tests of the API and of the repair process)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def churn(script: str, arg: str, **env: str) -> dict:
    """The JSON the script prints, run as ``python -c script arg`` from the repository."""
    clean = {k: v for k, v in os.environ.items() if not k.startswith("MALLOC_")}
    out = subprocess.run([sys.executable, "-c", script, arg], cwd=REPO, env={**clean, **env},
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout)
