"""openapi.yaml is generated from the app (``make openapi``) and must not drift from it."""

from __future__ import annotations

import difflib
import json
from pathlib import Path

import pytest
import yaml

from app.main import openapi_document

SPEC = Path(__file__).resolve().parents[2] / "openapi.yaml"


def _drift(checked_in: dict, current: dict) -> str:
    lines = difflib.unified_diff(yaml.safe_dump(checked_in, sort_keys=False).splitlines(),
                                 yaml.safe_dump(current, sort_keys=False).splitlines(),
                                 "openapi.yaml", "the app", lineterm="", n=2)
    return "\n".join(list(lines)[:60])


def test_openapi_yaml_matches_the_app():
    checked_in = yaml.safe_load(SPEC.read_text())
    generated = json.loads(json.dumps(openapi_document()))
    if checked_in != generated:
        pytest.fail("openapi.yaml is stale: run `make openapi` and commit it\n" + _drift(checked_in, generated))


def test_openapi_json_served_equals_openapi_yaml(client):
    served, checked_in = client.get("/openapi.json").json(), yaml.safe_load(SPEC.read_text())
    if served != checked_in:
        pytest.fail("/openapi.json differs from openapi.yaml\n" + _drift(checked_in, served))


def test_openapi_documents_the_report_and_errors():
    spec = yaml.safe_load(SPEC.read_text())
    schemas = spec["components"]["schemas"]
    assert {"RepairReport", "MatchReport", "HoleReport", "CsgReport", "JobView", "ErrorBody"} <= schemas.keys()
    report = spec["paths"]["/v1/jobs/{job_id}/report"]["get"]["responses"]
    assert [s["$ref"] for s in report["200"]["content"]["application/json"]["schema"]["anyOf"]] == [
        "#/components/schemas/RepairReport", "#/components/schemas/CsgReport"]
    assert report["409"]["content"]["application/json"]["schema"]["$ref"] == "#/components/schemas/ErrorBody"


def test_openapi_examples_are_valid_models():
    from app.api import examples
    from app.api.errors import ERROR_CODES, ErrorBody
    from app.core.views import JobView

    for job in (examples.QUEUED_JOB, examples.SUCCEEDED_JOB, examples.FAILED_JOB, examples.QUEUED_CSG_JOB):
        JobView.model_validate(job)
    for body in examples.ERRORS.values():
        assert ErrorBody.model_validate(body).code in ERROR_CODES


def test_openapi_has_operation_ids_security_callbacks_and_every_error_code():
    from app.api.errors import ERROR_CODES

    spec = yaml.safe_load(SPEC.read_text())
    ops = {op["operationId"] for path in spec["paths"].values() for op in path.values() if "operationId" in op}
    assert {"submit_job", "get_job", "list_jobs", "cancel_job", "get_result", "get_report"} <= ops
    assert spec["components"]["securitySchemes"].keys() >= {"BearerKey", "ApiKeyHeader"}
    assert spec["components"]["securitySchemes"]["ApiKeyHeader"]["name"] == "X-API-Key"
    submit = spec["paths"]["/v1/jobs"]["post"]
    assert "{$request.query.callback_url}" in submit["callbacks"]["job_finished"]
    enum = spec["components"]["schemas"]["ErrorBody"]["properties"]["code"]["enum"]
    assert enum == list(ERROR_CODES) and {"invalid_3mf", "invalid_ply", "queue_full", "unauthorized"} <= set(enum)


def test_every_error_code_raised_in_the_api_is_in_the_enum():
    """A `code="…"` given at a raise is declared in the hierarchy (ApiError.refinements)."""
    import ast

    from app.api.errors import ERROR_CODES

    root = SPEC.parent / "app"
    for path in root.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.keyword) and node.arg == "code" and isinstance(node.value, ast.Constant):
                assert node.value.value in ERROR_CODES, f"{path}: code={node.value.value!r} is not in ERROR_CODES"
