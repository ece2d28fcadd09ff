"""How the API process is tuned: glibc keeps freed upload buffers (app.allocator)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]

# What uvloop + httptools + uvicorn do with a 10 MB body: 40 chunks of 256 KiB, each copied
# into new buffers (bytes, a bytearray, bytes again) and freed once written.
_CHURN = """
import json, resource, sys
from app.allocator import keep_freed_memory
tuned = keep_freed_memory() if sys.argv[1] == "tune" else None
source = bytearray(256 * 1024)
def upload():
    for _ in range(40):
        data = bytes(source)
        body = bytearray()
        body += data
        chunk = bytes(body)
        del data, body, chunk
upload()  # warm up
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(10):
    upload()
print(json.dumps({"tuned": tuned, "faults": resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before}))
"""


def _churn(arg: str, **env: str) -> dict:
    clean = {k: v for k, v in os.environ.items() if not k.startswith("MALLOC_")}
    out = subprocess.run([sys.executable, "-c", _CHURN, arg], cwd=REPO, env={**clean, **env},
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc mallopt")
def test_api_allocator_reuses_freed_body_buffers():
    default = _churn("default")
    tuned = _churn("tune")
    assert tuned["tuned"] is True
    # 100 MB of chunk copies: thousands of fresh pages with glibc's defaults, next to none tuned.
    assert default["faults"] > 2000, default
    assert tuned["faults"] < default["faults"] / 10, (tuned, default)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc mallopt")
def test_api_allocator_leaves_explicit_malloc_environment_alone():
    assert _churn("tune", MALLOC_TRIM_THRESHOLD_="131072")["tuned"] is False
