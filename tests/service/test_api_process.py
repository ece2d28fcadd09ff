"""How the API process is tuned: glibc keeps freed upload buffers (app.api.allocator), the startup
objects are frozen out of the garbage collector (app.main)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tests.malloc_churn import churn

REPO = Path(__file__).resolve().parents[2]

# What uvloop + httptools + uvicorn do with a 10 MB body: 40 chunks of 256 KiB, each copied
# into new buffers (bytes, a bytearray, bytes again) and freed once written.
_CHURN = """
import json, resource, sys
from app.api.allocator import keep_freed_memory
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
    return churn(_CHURN, arg, **env)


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


_STARTUP = """
import asyncio, gc, json, sys
from pathlib import Path
from app.main import create_app
from app.core.settings import Settings
app = create_app(Settings(data_dir=Path(sys.argv[1])))
async def main():
    before = gc.get_freeze_count()
    async with app.router.lifespan_context(app):
        print(json.dumps({"before": before, "frozen": gc.get_freeze_count()}))
asyncio.run(main())
"""


def test_api_startup_freezes_its_objects_out_of_the_collector(tmp_path):
    """After startup a full collection walks only what requests created, not the ~10^5 objects
    of the app itself (one such walk took 124 ms mid-benchmark)."""
    out = subprocess.run([sys.executable, "-c", _STARTUP, str(tmp_path / "data")], cwd=REPO,
                         capture_output=True, text=True, check=True)
    counts = json.loads(out.stdout)
    assert counts["before"] == 0 and counts["frozen"] > 50_000, counts
