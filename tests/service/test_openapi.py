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
    assert {"RepairReport", "MatchReport", "HoleReport", "JobView", "ErrorBody"} <= schemas.keys()
    report = spec["paths"]["/v1/jobs/{job_id}/report"]["get"]["responses"]
    assert report["200"]["content"]["application/json"]["schema"]["$ref"] == "#/components/schemas/RepairReport"
    assert report["409"]["content"]["application/json"]["schema"]["$ref"] == "#/components/schemas/ErrorBody"
