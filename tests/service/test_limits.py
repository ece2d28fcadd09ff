"""Bounded work per request and secure defaults (issue 12, findings 3-6): every bound the API
enforces is a setting, and each one answers a clean 4xx/5xx JSON error before it costs much."""

from __future__ import annotations

import io
import socket
import subprocess
import sys
import time
import zipfile

import httpx
import pytest

from tests.meshes import cube, cube_stl, threemf_bytes

from .conftest import REPO, ApiThread

STL = {"Content-Type": "model/stl"}


def _raw_post(port: int, headers: str, body: bytes) -> socket.socket:
    s = socket.create_connection(("127.0.0.1", port))
    s.sendall(f"POST /v1/jobs HTTP/1.1\r\nHost: x\r\n{headers}\r\n".encode() + body)
    return s


def _status_of(s: socket.socket, timeout: float) -> tuple[int, bytes]:
    s.settimeout(timeout)
    data = b""
    while b"\r\n\r\n" not in data:
        chunk = s.recv(65536)
        if not chunk:
            break
        data += chunk
    return int(data.split(b" ", 2)[1]), data


def test_a_3mf_of_many_empty_zip_entries_is_refused_from_its_directory_record(make_settings):
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        zf.writestr("3D/3dmodel.model", b"<model/>")
        for i in range(3000):
            zf.writestr(f"e/{i}", b"")
    with ApiThread(make_settings(zip_max_entries=1000)) as api:
        started = time.monotonic()
        r = httpx.post(api.url + "/v1/jobs", content=buf.getvalue(), headers={"Content-Type": "model/3mf"})
        assert r.status_code == 422 and r.json()["code"] == "invalid_3mf" and "1000 entries" in r.json()["message"]
        assert time.monotonic() - started < 5
        ok = httpx.post(api.url + "/v1/jobs", content=threemf_bytes(*cube()), headers={"Content-Type": "model/3mf"})
        assert ok.status_code == 202, ok.text


def test_a_long_part_content_type_is_a_422_before_the_database(client):
    files = {"file": ("part.stl", cube_stl(), "model/" + "x" * 308)}  # 314 characters
    r = client.post("/v1/jobs", files=files)
    assert r.status_code == 422 and r.json()["code"] == "invalid_request"


def test_a_long_part_content_type_is_a_422_on_postgresql_too(make_settings, pg_schema):
    url, schema = pg_schema  # varchar(255) there: this was a 500
    with ApiThread(make_settings(database_url=url, database_schema=schema)) as api:
        files = {"file": ("part.stl", cube_stl(), "model/" + "x" * 308)}
        r = httpx.post(api.url + "/v1/jobs", files=files)
        assert r.status_code == 422 and r.json()["code"] == "invalid_request"
        ok = httpx.post(api.url + "/v1/jobs", files={"file": ("part.stl", cube_stl(), "model/stl")})
        assert ok.status_code == 202, ok.text


def test_chunked_multipart_bytes_outside_the_file_part_count_against_the_cap(make_settings):
    boundary = "b0undary"
    head = (f"--{boundary}\r\nContent-Disposition: form-data; name=\"file\"; filename=\"a.stl\"\r\n"
            "Content-Type: model/stl\r\n\r\n").encode() + cube_stl() + f"\r\n--{boundary}--\r\n".encode()

    def body():
        yield head
        for _ in range(48):  # 3 MiB of epilogue after the closing boundary
            yield b"\0" * 65536

    with ApiThread(make_settings(max_upload_bytes=1024 * 1024)) as api:
        r = httpx.post(api.url + "/v1/jobs", content=body(),
                       headers={"Content-Type": f"multipart/form-data; boundary={boundary}"})
        assert r.status_code == 413 and r.json()["code"] == "upload_too_large"


def test_an_upload_that_stalls_is_cut_off_by_the_idle_timeout(make_settings):
    with ApiThread(make_settings(body_idle_timeout_s=0.5)) as api:
        s = _raw_post(api.settings.port, "Content-Type: model/stl\r\nContent-Length: 100000\r\n", b"x" * 10)
        started = time.monotonic()
        status, data = _status_of(s, 10)
        s.close()
        assert status == 408 and b"body_timeout" in data and time.monotonic() - started < 5


def test_uploads_past_the_concurrency_cap_answer_503_with_retry_after(make_settings):
    with ApiThread(make_settings(max_concurrent_uploads=1, body_idle_timeout_s=5)) as api:
        stalled = _raw_post(api.settings.port, "Content-Type: model/stl\r\nContent-Length: 100000\r\n", b"x" * 10)
        time.sleep(0.3)
        r = httpx.post(api.url + "/v1/jobs", content=cube_stl(), headers=STL)
        assert r.status_code == 503 and r.json()["code"] == "too_many_uploads" and int(r.headers["retry-after"]) >= 1
        stalled.close()
        time.sleep(0.3)
        assert httpx.post(api.url + "/v1/jobs", content=cube_stl(), headers=STL).status_code == 202


def test_one_key_cannot_fill_the_queue_for_the_others(make_settings):
    with ApiThread(make_settings(api_keys=["k1", "k2"], max_queued_per_key=2, quota_retry_after_s=7)) as api:
        def post(key: str) -> httpx.Response:
            return httpx.post(api.url + "/v1/jobs", content=cube_stl(), headers={**STL, "X-API-Key": key})

        assert [post("k1").status_code for _ in range(2)] == [202, 202]
        r = post("k1")
        assert r.status_code == 429 and r.json()["code"] == "quota_exceeded" and r.headers["retry-after"] == "7"
        assert post("k2").status_code == 202


def test_stored_bytes_quota(make_settings):
    size = len(cube_stl())
    with ApiThread(make_settings(api_keys=["k1"], max_stored_bytes_per_key=size + 1)) as api:
        def post() -> httpx.Response:
            return httpx.post(api.url + "/v1/jobs", content=cube_stl(), headers={**STL, "X-API-Key": "k1"})

        assert [post().status_code for _ in range(2)] == [202, 202]  # the second one passes the line
        assert post().json()["code"] == "quota_exceeded"


@pytest.mark.parametrize(("host", "keys", "insecure", "refused"), [
    ("127.0.0.1", [], False, False), ("localhost", [], False, False), ("::1", [], False, False),
    ("0.0.0.0", [], False, True), ("::", [], False, True), ("192.168.1.5", [], False, True),
    ("0.0.0.0", ["k"], False, False), ("0.0.0.0", [], True, False),
])
def test_serve_and_api_refuse_a_non_loopback_address_without_keys(host, keys, insecure, refused):
    from app.core.settings import Settings
    from worker.service_cli import refuse_open_bind

    why = refuse_open_bind(Settings(host=host, api_keys=keys, insecure_no_auth=insecure))
    assert (why is not None) == refused
    if refused:
        assert "--insecure-no-auth" in why


def test_printprep_api_exits_before_listening_on_0_0_0_0_without_keys(tmp_path):
    env = {"PATH": "/usr/bin:/bin", "PYTHONPATH": str(REPO), "PRINTPREP_DATA_DIR": str(tmp_path)}
    out = subprocess.run([sys.executable, "-m", "worker.cli", "api", "--host", "0.0.0.0", "--port", "1"],
                         capture_output=True, text=True, env=env, cwd=REPO, timeout=60)
    assert out.returncode == 2 and "--insecure-no-auth" in out.stderr
