"""worker.allocator: a repair process takes big arrays from the heap and reuses freed pages."""

from __future__ import annotations

import sys

import pytest

from tests.malloc_churn import churn

# A stage's worth of churn: 20 arrays of 40 MB, each written once and freed.
_CHURN = """
import json, resource, sys
import numpy as np
from worker.allocator import keep_heap_for_reuse
tuned = keep_heap_for_reuse() if sys.argv[1] == "tune" else None
np.ones(5_000_000)  # warm up
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(20):
    np.ones(5_000_000)
print(json.dumps({"tuned": tuned, "faults": resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before}))
"""


def _churn(arg: str, **env: str) -> dict:
    return churn(_CHURN, arg, **env)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc mallopt")
def test_keep_heap_for_reuse_faults_freed_arrays_in_once() -> None:
    default, tuned = _churn("default"), _churn("tune")
    assert tuned["tuned"] is True
    assert tuned["faults"] * 10 < default["faults"]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc mallopt")
def test_keep_heap_for_reuse_leaves_an_environment_setting_alone() -> None:
    assert _churn("tune", MALLOC_MMAP_MAX_="65536")["tuned"] is False
