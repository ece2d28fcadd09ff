"""Schemathesis against the running API from openapi.yaml (issue 12, "proof"): every operation,
with and without API keys, a bounded number of examples each; no 5xx, every response matches
the schema (status code, content type, body). ``bench/fuzz_api.py`` runs the same for longer."""

from __future__ import annotations

import os
from collections.abc import Iterator

import pytest
import schemathesis
from hypothesis import HealthCheck, settings
from schemathesis.checks import not_a_server_error
from schemathesis.specs.openapi.checks import (
    content_type_conformance,
    response_schema_conformance,
    status_code_conformance,
)

from app.core.formats import UPLOAD_MEDIA_TYPES
from app.core.settings import Settings
from app.core.store import open_store

from .conftest import FAST, REPO, ApiThread, free_port

CHECKS = [not_a_server_error, status_code_conformance, content_type_conformance, response_schema_conformance]
EXAMPLES = int(os.environ.get("PRINTPREP_FUZZ_EXAMPLES", "5"))
KEY = "fuzz-key"

# Mesh uploads are bytes: sent as schemathesis sends application/octet-stream.
schemathesis.serializer.alias(sorted(set(UPLOAD_MEDIA_TYPES) - {"application/octet-stream"}),
                              "application/octet-stream")
schema = schemathesis.openapi.from_path(REPO / "openapi.yaml")


@pytest.fixture(scope="module", params=["no-keys", "keys"])
def api(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[ApiThread, dict]]:
    keys = [KEY] if request.param == "keys" else []
    s = Settings(data_dir=tmp_path_factory.mktemp("fuzz") / "data", port=free_port(), api_keys=keys,  # type: ignore[arg-type]
                 max_upload_bytes=1024 * 1024, **{**FAST, "lease_s": 3600.0})
    with ApiThread(s) as server:
        store = open_store(s)
        store.beat_worker("fuzz")  # /readyz is ready (its 503 is documented, but not what we fuzz)
        store.dispose()
        yield server, ({"X-API-Key": KEY} if keys else {})


@schema.parametrize()
@settings(max_examples=EXAMPLES, deadline=None, derandomize=True,
          suppress_health_check=list(HealthCheck))
def test_every_operation_answers_within_its_schema_and_never_5xx(case, api):
    server, headers = api
    for auth in ({}, headers) if headers else ({},):  # with keys: the 401 path and the authorised one
        case.call_and_validate(base_url=server.url, headers=auth, checks=CHECKS, timeout=30)
