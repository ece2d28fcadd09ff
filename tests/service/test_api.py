"""The /v1 API over real HTTP (uvicorn in a thread, on a free port), without a worker:
submission, validation, bad inputs, limits, idempotency, auth, listing, cancel/delete, health."""

from __future__ import annotations

import struct
import time
import uuid

import httpx
import pytest

from app.api.framing import check_framing, is_framed_binary_stl
from tests.meshes import ascii_stl, cube, cube_stl, obj_bytes, sphere_stl_of_size, threemf_bytes

from .conftest import ApiThread

STL = {"Content-Type": "model/stl"}


def post_stl(client: httpx.Client, body: bytes | None = None, params: str = "", **headers: str) -> httpx.Response:
    return client.post("/v1/jobs" + params, content=cube_stl() if body is None else body, headers={**STL, **headers})


def assert_error(r: httpx.Response, status: int, code: str) -> dict:
    assert r.status_code == status, r.text
    body = r.json()
    assert body["code"] == code and isinstance(body["message"], str) and body["message"], body
    return body


def staging_files(settings) -> list:
    return list((settings.data_dir / "staging").glob("*"))


# --- submission -------------------------------------------------------------------------------

def test_submit_raw_stl_answers_202_with_location_and_retry_after(client, settings):
    body = cube_stl()
    r = post_stl(client, body, "?format=stl&format=3mf&epsilon=0.3&fill_holes=false")
    assert r.status_code == 202
    job = r.json()
    assert r.headers["location"] == f"/v1/jobs/{job['id']}" and int(r.headers["retry-after"]) >= 1
    assert uuid.UUID(job["id"]).version == 4
    assert (job["status"], job["mode"], job["formats"]) == ("queued", "repair", ["stl", "3mf"])
    assert job["options"]["params"]["epsilon"] == 0.3 and job["options"]["params"]["fill_holes"] is False
    # no Idempotency-Key: the digest is the worker's to compute (test_executor checks it)
    assert job["upload"] == {"filename": None, "size": len(body), "sha256": None,
                             "content_type": "model/stl", "format": "stl"}
    base = f"/v1/jobs/{job['id']}"
    assert job["links"] == {"self": base, "result": None, "results": None, "report": None, "preview": None, "overlay": None,
                            "input": f"{base}/input", "events": f"{base}/events"}
    got = client.get(r.headers["location"])
    assert got.status_code == 200 and got.json()["id"] == job["id"] and "retry-after" in got.headers
    stored = settings.data_dir / "jobs" / job["id"] / "input.stl"
    assert stored.read_bytes() == body and staging_files(settings) == []


@pytest.mark.parametrize("key", [None, "with-a-key"])
def test_upload_of_several_blocks_is_stored_whole(client, settings, key):
    import hashlib

    body = sphere_stl_of_size(3_500_000)  # blocks of ~1 MiB: written on the loop, or hashed in a thread
    r = post_stl(client, body, **({"Idempotency-Key": key} if key else {}))
    assert r.status_code == 202, r.text
    job = r.json()
    assert job["upload"]["size"] == len(body)
    assert job["upload"]["sha256"] == (hashlib.sha256(body).hexdigest() if key else None)
    assert (settings.data_dir / "jobs" / job["id"] / "input.stl").read_bytes() == body


@pytest.mark.parametrize("content_type, body, fmt", [
    ("model/stl", ascii_stl(*cube()), "stl"),
    ("application/sla", cube_stl(), "stl"),
    ("application/octet-stream", cube_stl(), "stl"),
    ("application/octet-stream", ascii_stl(*cube()), "stl"),
    ("model/3mf", threemf_bytes(*cube()), "3mf"),
    ("application/octet-stream", threemf_bytes(*cube()), "3mf"),
    ("model/obj", obj_bytes(*cube()), "obj"),
    ("application/octet-stream", obj_bytes(*cube()), "obj"),
])
def test_submit_accepts_each_media_type_and_sniffs_octet_stream(client, settings, content_type, body, fmt):
    r = client.post("/v1/jobs", content=body, headers={"Content-Type": content_type})
    assert r.status_code == 202, r.text
    assert r.json()["upload"]["format"] == fmt
    assert (settings.data_dir / "jobs" / r.json()["id"] / f"input.{fmt}").read_bytes() == body


def test_submit_multipart_with_options_as_fields(client, settings):
    r = client.post("/v1/jobs?epsilon=0.9", files={"file": ("../../etc/passwd part.stl", cube_stl(), "model/stl")},
                    data={"epsilon": "0.25", "format": "obj,ply", "mode": "repair"})
    assert r.status_code == 202, r.text
    job = r.json()
    assert job["options"]["params"]["epsilon"] == 0.25 and job["formats"] == ["obj", "ply"]
    assert job["upload"]["filename"] == "passwd part.stl"  # display name only
    assert [p.name for p in (settings.data_dir / "jobs" / job["id"]).iterdir()] == ["input.stl"]


def test_submit_analyze_mode_asks_for_no_output(client):
    r = post_stl(client, params="?mode=analyze&format=obj")
    assert r.status_code == 202 and r.json()["mode"] == "analyze" and r.json()["formats"] == []


def test_submit_stream_does_not_need_content_length(client, settings):
    body = cube_stl()

    def chunks():
        for i in range(0, len(body), 100):
            yield body[i:i + 100]

    r = client.post("/v1/jobs", content=chunks(), headers=STL)
    assert r.status_code == 202 and r.json()["upload"]["size"] == len(body)


# --- bad input: each with its status and code, the service answering afterwards --------------

def _binary_stl_with_wrong_count() -> bytes:
    body = bytearray(cube_stl())
    body[80:84] = struct.pack("<I", 13)
    return bytes(body)


BAD_UPLOADS = [
    ("empty raw body", "model/stl", b"", 422, "empty_upload"),
    ("text as stl", "model/stl", b"hello, world", 422, "invalid_stl"),
    ("binary STL size equation fails", "model/stl", _binary_stl_with_wrong_count(), 422, "invalid_stl"),
    ("truncated binary STL", "application/octet-stream", cube_stl()[:-7], 422, "not_a_mesh"),
    ("binary STL with 0 triangles", "model/stl", b"\0" * 80 + struct.pack("<I", 0), 422, "empty_mesh"),
    ("ASCII STL without facets", "model/stl", b"solid x\nendsolid x\n", 422, "invalid_stl"),
    ("zip without a model part", "model/3mf", b"PK\x03\x04" + b"\0" * 40, 422, "invalid_3mf"),
    ("OBJ without faces", "model/obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\n", 422, "invalid_obj"),
    ("PNG as octet-stream", "application/octet-stream", b"\x89PNG\r\n\x1a\n" + b"\0" * 100, 422, "not_a_mesh"),
    ("unsupported content type", "image/png", b"\x89PNG\r\n\x1a\n", 415, "unsupported_media_type"),
    ("no content type", "", cube_stl(), 415, "unsupported_media_type"),
]


@pytest.mark.parametrize("what, content_type, body, status, code", BAD_UPLOADS, ids=[b[0] for b in BAD_UPLOADS])
def test_submit_bad_upload_answers_its_code(client, settings, what, content_type, body, status, code):
    r = client.post("/v1/jobs", content=body, headers={"Content-Type": content_type} if content_type else {})
    assert_error(r, status, code)
    assert staging_files(settings) == [] and client.get("/v1/jobs").json()["items"] == []
    assert client.get("/healthz").status_code == 200


@pytest.mark.parametrize("body", [cube_stl(), _binary_stl_with_wrong_count(), cube_stl()[:-7],
                                  b"\0" * 80 + struct.pack("<I", 0), b"solid x\nfacet\n", b"\0" * 50])
def test_binary_stl_fast_path_agrees_with_the_full_framing_check(tmp_path, body):
    """Uploads framed as binary STL skip the (threaded) file check; it would have said the same."""
    path = tmp_path / "upload.part"
    path.write_bytes(body)
    if is_framed_binary_stl(len(body), body[:4096]):
        assert check_framing(path, len(body), body[:4096], "stl") == "stl"
    else:
        assert body != cube_stl()


@pytest.mark.parametrize("query, what", [
    ("?epsilon=-1", "epsilon"), ("?epsilon=abc", "epsilon"), ("?format=step", "format"),
    ("?mode=fix", "mode"), ("?min_votes=0", "min_votes"), ("?callback_url=ftp://x/", "callback_url"),
    ("?fill_holes=maybe", "fill_holes"),
])
def test_submit_bad_option_answers_invalid_option(client, query, what):
    body = assert_error(post_stl(client, params=query), 422, "invalid_option")
    assert what in body["message"]


def test_submit_multipart_bad_option_and_missing_file(client, settings):
    assert_error(client.post("/v1/jobs", files={"file": ("a.stl", cube_stl())}, data={"epsilon": "-2"}),
                 422, "invalid_option")
    assert_error(client.post("/v1/jobs", files={"upload": ("a.stl", cube_stl())}), 422, "missing_file")
    assert_error(client.post("/v1/jobs", data={"epsilon": "1"}, files={}), 415, "unsupported_media_type")
    assert_error(client.post("/v1/jobs", content=b"--x\r\nbroken", headers={
        "Content-Type": "multipart/form-data; boundary=x"}), 422, "missing_file")
    assert staging_files(settings) == []


def test_upload_over_limit_is_refused_and_removed(make_settings):
    settings = make_settings(max_upload_bytes=10_000)
    big = b"\0" * 80 + struct.pack("<I", 400) + b"\0" * 50 * 400  # 20 084 bytes, well framed
    with ApiThread(settings) as api, httpx.Client(base_url=api.url) as client:
        assert_error(post_stl(client, big), 413, "upload_too_large")  # by Content-Length, unread

        def chunks():  # no Content-Length: refused while streaming
            for i in range(0, len(big), 1000):
                yield big[i:i + 1000]

        assert_error(client.post("/v1/jobs", content=chunks(), headers=STL), 413, "upload_too_large")
        assert_error(client.post("/v1/jobs", content=chunks(), headers={**STL, "Idempotency-Key": "k"}), 413,
                     "upload_too_large")  # hashed on the way: written in a worker thread
        assert_error(client.post("/v1/jobs", files={"file": ("a.stl", big)}), 413, "upload_too_large")
        assert staging_files(settings) == []
        assert post_stl(client).status_code == 202  # still answering


def test_queue_over_depth_answers_429_with_retry_after(make_settings):
    settings = make_settings(max_queue_depth=2, queue_full_retry_after_s=7)
    with ApiThread(settings) as api, httpx.Client(base_url=api.url) as client:
        assert [post_stl(client).status_code for _ in range(2)] == [202, 202]
        r = post_stl(client)
        assert_error(r, 429, "queue_full")
        assert r.headers["retry-after"] == "7"
        client.delete(client.get("/v1/jobs").json()["items"][0]["links"]["self"])
        assert post_stl(client).status_code == 202


# --- idempotency ------------------------------------------------------------------------------

def test_idempotency_key_replays_the_same_job(client):
    import hashlib

    first = post_stl(client, **{"Idempotency-Key": "abc-1"})
    again = post_stl(client, **{"Idempotency-Key": "abc-1"})
    assert first.status_code == again.status_code == 202
    assert first.json()["upload"]["sha256"] == hashlib.sha256(cube_stl()).hexdigest()  # hashed on the way in
    assert again.json()["id"] == first.json()["id"] and again.headers["idempotent-replayed"] == "true"
    assert len(client.get("/v1/jobs").json()["items"]) == 1


def test_idempotency_key_reused_with_other_body_or_options_is_409(client, settings):
    post_stl(client, **{"Idempotency-Key": "abc-2"})
    assert_error(post_stl(client, ascii_stl(*cube()), **{"Idempotency-Key": "abc-2"}), 409,
                 "idempotency_key_reused")
    assert_error(post_stl(client, params="?epsilon=0.2", **{"Idempotency-Key": "abc-2"}), 409,
                 "idempotency_key_reused")
    assert len(client.get("/v1/jobs").json()["items"]) == 1 and staging_files(settings) == []


# --- reading, listing, cancel and delete -----------------------------------------------------

def test_unknown_job_is_404_everywhere(client):
    for path in ("/v1/jobs/{}", "/v1/jobs/{}/result", "/v1/jobs/{}/report"):
        for job_id in (str(uuid.uuid4()), "not-a-uuid"):
            assert_error(client.get(path.format(job_id)), 404, "job_not_found")
        assert client.get(path.format("..%2F..%2Fetc")).status_code == 404
    assert_error(client.delete(f"/v1/jobs/{uuid.uuid4()}"), 404, "job_not_found")
    assert_error(client.get("/v2/nothing"), 404, "not_found")
    assert_error(client.put("/v1/jobs"), 405, "method_not_allowed")


def test_result_and_report_of_queued_job_are_409_with_retry_after(client):
    job = post_stl(client).json()
    for what in ("result", "report"):
        r = client.get(f"/v1/jobs/{job['id']}/{what}")
        assert_error(r, 409, "result_not_ready")
        assert "retry-after" in r.headers
    analyze = post_stl(client, params="?mode=analyze").json()
    assert_error(client.get(f"/v1/jobs/{analyze['id']}/result"), 409, "analyze_has_no_result")


def test_list_jobs_newest_first_paginated_and_filtered(client):
    ids = [post_stl(client).json()["id"] for _ in range(5)]
    client.delete(f"/v1/jobs/{ids[1]}")  # canceled
    page = client.get("/v1/jobs?limit=2").json()
    assert [j["id"] for j in page["items"]] == [ids[4], ids[3]]
    seen = [j["id"] for j in page["items"]]
    while page["next_cursor"]:
        page = client.get("/v1/jobs", params={"limit": 2, "cursor": page["next_cursor"]}).json()
        seen += [j["id"] for j in page["items"]]
    assert seen == ids[::-1]
    canceled = client.get("/v1/jobs?status=canceled").json()["items"]
    assert [j["id"] for j in canceled] == [ids[1]] and canceled[0]["error"]["code"] == "canceled"
    assert_error(client.get("/v1/jobs?cursor=zzz"), 422, "invalid_option")
    assert_error(client.get("/v1/jobs?limit=0"), 422, "invalid_option")
    assert_error(client.get("/v1/jobs?status=lost"), 422, "invalid_option")


def test_delete_cancels_queued_job_then_deletes_it(client, settings):
    job = post_stl(client).json()
    r = client.delete(f"/v1/jobs/{job['id']}")
    assert r.status_code == 202 and r.json()["status"] == "canceled"
    assert_error(client.get(f"/v1/jobs/{job['id']}/result"), 409, "job_canceled")
    assert client.delete(f"/v1/jobs/{job['id']}").status_code == 204
    assert_error(client.get(f"/v1/jobs/{job['id']}"), 404, "job_not_found")
    assert not (settings.data_dir / "jobs" / job["id"]).exists()


# --- API keys, CORS ---------------------------------------------------------------------------

def test_api_keys_required_and_each_key_sees_its_own_jobs(make_settings):
    settings = make_settings(api_keys=["key-a", "key-b"])
    with ApiThread(settings) as api, httpx.Client(base_url=api.url) as client:
        r = post_stl(client)
        assert_error(r, 401, "unauthorized")
        assert r.headers["www-authenticate"] == "Bearer"
        assert_error(post_stl(client, Authorization="Bearer nope"), 401, "unauthorized")
        a = post_stl(client, Authorization="Bearer key-a").json()
        b = post_stl(client, **{"X-API-Key": "key-b"}).json()
        assert client.get(f"/v1/jobs/{a['id']}", headers={"X-API-Key": "key-a"}).status_code == 200
        assert_error(client.get(f"/v1/jobs/{a['id']}", headers={"X-API-Key": "key-b"}), 404, "job_not_found")
        assert_error(client.delete(f"/v1/jobs/{a['id']}", headers={"X-API-Key": "key-b"}), 404, "job_not_found")
        listed = client.get("/v1/jobs", headers={"Authorization": "Bearer key-b"}).json()["items"]
        assert [j["id"] for j in listed] == [b["id"]]
        assert_error(client.get("/v1/jobs"), 401, "unauthorized")
        assert client.get("/healthz").status_code == 200


def test_cors_preflight_allows_configured_origin(make_settings):
    settings = make_settings(cors_origins=["https://slicer.example"])
    with ApiThread(settings) as api, httpx.Client(base_url=api.url) as client:
        r = client.options("/v1/jobs", headers={"Origin": "https://slicer.example",
                                                "Access-Control-Request-Method": "POST"})
        assert r.status_code == 200 and r.headers["access-control-allow-origin"] == "https://slicer.example"
        r = post_stl(client, Origin="https://slicer.example")
        assert "location" in r.headers["access-control-expose-headers"].lower()
        r = client.options("/v1/jobs", headers={"Origin": "https://evil.example",
                                                "Access-Control-Request-Method": "POST"})
        assert "access-control-allow-origin" not in r.headers


# --- health and metrics -----------------------------------------------------------------------

def test_healthz_readyz_and_metrics(client, api):
    from app.core.store import open_store

    assert client.get("/healthz").json() == {"status": "ok", "checks": {}}
    ready = client.get("/readyz")  # no worker has beaten yet
    assert ready.status_code == 503
    assert ready.json()["checks"] == {"database": "ok", "queue": "ok", "storage": "ok",
                                      "worker": "none seen within lease"}
    store = open_store(api.settings)
    store.beat_worker("test-worker")
    ready = client.get("/readyz")
    assert ready.status_code == 200 and set(ready.json()["checks"].values()) == {"ok"}
    post_stl(client)
    text = client.get("/metrics").text
    assert 'printprep_jobs{status="queued"} 1' in text and "printprep_queue_depth 1" in text
    assert f"printprep_upload_bytes_total {len(cube_stl())}" in text
    assert "# TYPE printprep_stage_duration_seconds histogram" in text
    assert "printprep_workers_alive 1" in text and f"printprep_storage_bytes {len(cube_stl())}" in text
    age = float(next(line for line in text.splitlines() if line.startswith("printprep_oldest_queued_age_seconds ")
                     ).split()[1])
    assert 0 <= age < 30
    store.beat_worker("test-worker", now=time.time() - 2 * api.settings.lease_s)  # stopped beating
    assert client.get("/readyz").status_code == 503
    assert "printprep_workers_alive 0" in client.get("/metrics").text
    store.dispose()


def test_readyz_reports_an_unreachable_queue(make_settings):
    settings = make_settings(queue_url="redis://127.0.0.1:9/0")
    with ApiThread(settings) as api:
        r = httpx.get(api.url + "/readyz")
        assert r.status_code == 503 and r.json()["status"] == "unavailable"
        checks = r.json()["checks"]
        assert checks["database"] == "ok" and checks["queue"] == "unavailable"  # which one, not how
        assert "127.0.0.1" not in r.text and "Error" not in r.text
        r = httpx.post(api.url + "/v1/jobs", content=cube_stl(), headers=STL)
        assert_error(r, 503, "unavailable")
        assert httpx.get(api.url + "/v1/jobs").json()["items"] == []


def test_openapi_json_is_served(client):
    spec = client.get("/openapi.json").json()
    assert spec["info"]["title"] == "printprep" and "/v1/jobs/{job_id}/report" in spec["paths"]
    assert spec["paths"]["/v1/jobs"]["post"]["requestBody"]["content"].keys() >= {"multipart/form-data", "model/stl"}
