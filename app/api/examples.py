"""Request and response examples for openapi.yaml (generated clients and their docs show them).

Each example is validated against its model by tests/service/test_openapi.py, so none drifts.
"""

from __future__ import annotations

from typing import Any

JOB_ID = "3f2b8c1e-5d4a-4e7b-9c3d-2a1f0e9b8c7d"

QUEUED_JOB: dict[str, Any] = {
    "id": JOB_ID, "status": "queued", "mode": "repair", "stage": None, "progress": 0.0, "formats": ["stl", "3mf"],
    "options": {"params": {"epsilon": None, "discretization": None, "fill_holes": True}},
    "upload": {"filename": "bracket.stl", "size": 684284, "sha256": None, "content_type": "model/stl",
               "format": "stl"},
    "attempts": 0, "cancel_requested": False, "created_at": "2026-12-17T03:00:00Z",
    "started_at": None, "finished_at": None, "timings": {}, "summary": None, "error": None, "callback": None,
    "links": {"self": f"/v1/jobs/{JOB_ID}", "result": None, "report": None, "input": f"/v1/jobs/{JOB_ID}/input",
              "events": f"/v1/jobs/{JOB_ID}/events"},
}

SUCCEEDED_JOB: dict[str, Any] = {
    **QUEUED_JOB, "status": "succeeded", "stage": "done", "progress": 1.0, "attempts": 1,
    "upload": {**QUEUED_JOB["upload"], "sha256": "9f86d081884c7d659a2feaa0c55ad015a3bf4f1b2b0b822cd15d6c15b0f00a08"},
    "started_at": "2026-12-17T03:00:01Z", "finished_at": "2026-12-17T03:00:03Z",
    "timings": {"queue_wait": 0.8, "run": 1.9, "matching": 0.6, "holes": 0.4},
    "summary": {"repair_status": "repaired", "reason": None, "watertight": True, "manifold3d_ok": True,
                "manifold3d_status": "no_error", "volume": 35210.5, "borders": 4, "matches": 2,
                "matches_considered": 3, "holes": 2, "flips": 0, "components_flipped": 0, "nonmanifold_edges": 0},
    "links": {**QUEUED_JOB["links"], "result": f"/v1/jobs/{JOB_ID}/result", "report": f"/v1/jobs/{JOB_ID}/report"},
}

FAILED_JOB: dict[str, Any] = {
    **QUEUED_JOB, "status": "failed", "stage": "read", "progress": 0.0, "attempts": 1,
    "finished_at": "2026-12-17T03:00:02Z",
    "error": {"code": "invalid_mesh", "message": "3mf: build references object '7', which is not defined"},
}

CSG_ID = "7c1d9e2a-4b3f-4a8e-9d6c-5e0f1a2b3c4d"
QUEUED_CSG_JOB: dict[str, Any] = {
    **QUEUED_JOB, "id": CSG_ID, "mode": "csg", "formats": ["stl"],
    "options": {"operation": "all", "params": {"epsilon": None, "fill_holes": True}},
    "upload": {"filename": "housing.stl", "size": 1368568,
               "sha256": "2c26b46b68ffc68ff99b453c1d30413413422d706483bfa0f98a5e886266e7ae",
               "content_type": "model/stl", "format": "stl"},
    "inputs": [{"filename": "housing.stl", "size": 684284, "sha256": "9f86d081884c7d659a2feaa0c55ad015a3bf4f1b2b0b822cd15d6c15b0f00a08",
                "content_type": "model/stl", "format": "stl"},
               {"filename": "bore.stl", "size": 684284, "sha256": "fcde2b2edba56bf408601fb721fe9b5c338d10ee429ea04fae5511b68fbf8fb9",
                "content_type": "model/stl", "format": "stl"}],
    "links": {"self": f"/v1/jobs/{CSG_ID}", "result": None, "results": None, "report": None,
              "input": f"/v1/jobs/{CSG_ID}/input", "events": f"/v1/jobs/{CSG_ID}/events"},
}

ERRORS: dict[int, dict[str, Any]] = {
    401: {"code": "unauthorized", "message": "a valid API key is required (Authorization: Bearer KEY or X-API-Key: KEY)"},
    404: {"code": "job_not_found", "message": f"no job '{JOB_ID}'"},
    409: {"code": "result_not_ready", "message": f"the job is running; poll /v1/jobs/{JOB_ID}"},
    413: {"code": "upload_too_large", "message": "the upload is larger than the limit of 536870912 bytes"},
    415: {"code": "unsupported_media_type", "message": "unsupported content type 'text/html'"},
    422: {"code": "invalid_stl", "message": "not an STL: as binary STL it would be 84 + 50·12 = 684 bytes, it is 700 bytes"},
    429: {"code": "queue_full", "message": "1000 jobs are waiting (limit 1000); retry later"},
    503: {"code": "unavailable", "message": "the queue is unreachable (ConnectionError); retry later"},
    507: {"code": "insufficient_storage", "message": "no space left for uploads; retry later"},
}
