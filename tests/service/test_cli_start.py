"""The CLI's repair process starts as the service's repair processes do (worker/child.py)."""

from __future__ import annotations

import os

import pytest

from worker import cli


def test_one_repair_process_sets_single_threaded_numerics(monkeypatch: pytest.MonkeyPatch) -> None:
    for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "PYDANTIC_DISABLE_PLUGINS"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("MKL_NUM_THREADS", "4")  # the environment wins
    cli._one_repair_process()
    assert os.environ["OPENBLAS_NUM_THREADS"] == "1" and os.environ["OMP_NUM_THREADS"] == "1"
    assert os.environ["PYDANTIC_DISABLE_PLUGINS"] == "1"
    assert os.environ["MKL_NUM_THREADS"] == "4"
