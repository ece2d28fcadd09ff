"""Hypothesis fuzzing of every mesh reader (issue 12, "proof"): a seeded short run; each input
ends as a mesh or one of our error codes within a second. ``bench/fuzz_readers.py`` runs it for
minutes."""

from __future__ import annotations

import os

import pytest
from hypothesis import HealthCheck, given, settings

from .fuzz_readers import check_one, mutated, seeds, warm_up

POOL = seeds()


@pytest.fixture(scope="module", autouse=True)
def _warm() -> None:
    warm_up()
EXAMPLES = int(os.environ.get("PRINTPREP_FUZZ_EXAMPLES", "150"))


@pytest.mark.parametrize(("fmt", "data"), POOL, ids=[f"{fmt}-{i}" for i, (fmt, _) in enumerate(POOL)])
def test_every_seed_reads_as_a_mesh_or_our_error(fmt, data):
    check_one(fmt, data)


@settings(max_examples=EXAMPLES, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(case=mutated(POOL))
def test_mutated_inputs_end_as_a_mesh_or_our_error_code_within_a_second(case):
    check_one(*case)
