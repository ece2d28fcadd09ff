"""openapi.yaml is generated from the app (``make openapi``) and must not drift from it."""

from __future__ import annotations

import json
from pathlib import Path

import yaml

from app.openapi_dump import openapi_document

SPEC = Path(__file__).resolve().parents[2] / "openapi.yaml"


def test_openapi_yaml_matches_the_app():
    checked_in = yaml.safe_load(SPEC.read_text())
    generated = json.loads(json.dumps(openapi_document()))
    assert checked_in == generated, "openapi.yaml is stale: run `make openapi` and commit it"


def test_openapi_json_served_equals_openapi_yaml(client):
    assert client.get("/openapi.json").json() == yaml.safe_load(SPEC.read_text())


def test_openapi_documents_the_report_and_errors():
    spec = yaml.safe_load(SPEC.read_text())
    schemas = spec["components"]["schemas"]
    assert {"RepairReport", "MatchReport", "HoleReport", "JobView", "ErrorBody"} <= schemas.keys()
    report = spec["paths"]["/v1/jobs/{job_id}/report"]["get"]["responses"]
    assert report["200"]["content"]["application/json"]["schema"]["$ref"] == "#/components/schemas/RepairReport"
    assert report["409"]["content"]["application/json"]["schema"]["$ref"] == "#/components/schemas/ErrorBody"
