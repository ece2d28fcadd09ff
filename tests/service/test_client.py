"""Clients against a real ``printprep serve`` on loopback: a client generated from openapi.yaml
(openapi-python-client), ``worker.client`` (sync and async), ``printprep submit`` (a batch, exit
status per job, the progress bar under tmux), raw-body filenames, PLY and OFF uploads."""

from __future__ import annotations

import asyncio
import importlib
import json
import os
import shutil
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import numpy as np
import pytest

from tests.meshes import cracked_cube, cracked_cube_stl, cube, cube_stl, flat_sheet, obj_bytes, stl_bytes
from worker.client import ApiError, AsyncClient, Client, filename_from_disposition

from .conftest import REPO, settings_env
from .test_e2e import Served

BIN = Path(sys.executable).parent


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Served]:
    s = Served(tmp_path_factory.mktemp("served-client"))
    try:
        s.wait_ready()
        yield s
    finally:
        s.client.close()
        s.proc.stop()


def ply_bytes(vertices: np.ndarray, faces: np.ndarray) -> bytes:
    head = (f"ply\nformat ascii 1.0\nelement vertex {len(vertices)}\nproperty float x\nproperty float y\n"
            f"property float z\nelement face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n")
    body = "".join(f"{x} {y} {z}\n" for x, y, z in vertices) + "".join(f"3 {a} {b} {c}\n" for a, b, c in faces)
    return (head + body).encode()


def off_bytes(vertices: np.ndarray, faces: np.ndarray) -> bytes:
    body = "".join(f"{x} {y} {z}\n" for x, y, z in vertices) + "".join(f"3 {a} {b} {c}\n" for a, b, c in faces)
    return f"OFF\n{len(vertices)} {len(faces)} 0\n{body}".encode()


def test_generated_client_submits_polls_and_downloads(served, tmp_path):
    """openapi.yaml -> openapi-python-client (offline) -> import -> submit, poll, download."""
    env = {**os.environ, "PATH": f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}"}
    out = tmp_path / "printprep_api"
    gen = subprocess.run([str(BIN / "openapi-python-client"), "generate", "--path", str(REPO / "openapi.yaml"),
                          "--meta", "none", "--output-path", str(out)], capture_output=True, text=True, env=env,
                         cwd=tmp_path, timeout=120)
    assert gen.returncode == 0 and (out / "api" / "jobs" / "submit_job.py").exists(), gen.stdout + gen.stderr
    sys.path.insert(0, str(tmp_path))
    try:
        pkg = importlib.import_module("printprep_api")
        submit_job = importlib.import_module("printprep_api.api.jobs.submit_job")
        get_job = importlib.import_module("printprep_api.api.jobs.get_job")
        get_result = importlib.import_module("printprep_api.api.jobs.get_result")
        get_report = importlib.import_module("printprep_api.api.jobs.get_report")
        types = importlib.import_module("printprep_api.types")
        models = importlib.import_module("printprep_api.models")
        client = pkg.Client(base_url=served.url)
        body = models.SubmitJobFilesBody(file=types.File(payload=cracked_cube_stl(), file_name="gen.stl",
                                                         mime_type="model/stl"))
        job = submit_job.sync(client=client, body=body)
        assert isinstance(job, models.JobView), job
        deadline = time.monotonic() + 60
        while (job := get_job.sync(job.id, client=client)).status.value not in ("succeeded", "failed"):
            assert time.monotonic() < deadline, job
            time.sleep(0.2)
        assert job.status.value == "succeeded" and job.upload.filename == "gen.stl"
        result = get_result.sync_detailed(job.id, client=client)
        assert result.status_code == 200 and len(result.content) > 84
        assert 'gen.repaired.stl' in result.headers["content-disposition"]
        report = get_report.sync_detailed(job.id, client=client)
        assert report.status_code == 200 and report.parsed.status.value == "repaired"
        missing = get_job.sync("00000000-0000-4000-8000-000000000000", client=client)
        assert isinstance(missing, models.ErrorBody) and missing.code == models.ErrorBodyCode.JOB_NOT_FOUND
    finally:
        sys.path.remove(str(tmp_path))
        for name in [m for m in sys.modules if m.startswith("printprep_api")]:
            del sys.modules[name]


def test_client_submit_wait_download_sync_and_async(served, tmp_path):
    src = tmp_path / "cracked.stl"
    src.write_bytes(cracked_cube_stl())
    seen: list[str] = []
    with Client(served.url) as pp:
        job = pp.submit(src, formats=["stl", "3mf"])
        done = pp.wait(job["id"], timeout=60, poll_s=0.2, on_update=lambda j: seen.append(j["status"]))
        assert done["status"] == "succeeded" and seen[-1] == "succeeded"
        assert done["upload"]["filename"] == "cracked.stl"
        path = pp.download_result(job["id"], tmp_path / "out.3mf", format="3mf")
        assert path.read_bytes()[:2] == b"PK"
        assert pp.get_report(job["id"])["status"] == "repaired"
        with pytest.raises(ApiError) as err:
            pp.get_job("00000000-0000-4000-8000-000000000000")
        assert err.value.status == 404 and err.value.code == "job_not_found"

    async def run() -> dict:
        async with AsyncClient(served.url) as apc:
            job = await apc.submit(cube_stl(), filename="async cube.stl")
            return await apc.wait(job["id"], timeout=60, poll_s=0.2)

    done = asyncio.run(run())
    assert done["status"] == "succeeded" and done["upload"]["filename"] == "async cube.stl"


def test_client_retries_429_per_retry_after():
    calls = []

    def handler(request: httpx.Request) -> httpx.Response:
        calls.append(request.headers.get("idempotency-key"))
        if len(calls) < 3:
            return httpx.Response(429, headers={"Retry-After": "0"}, json={"code": "queue_full", "message": "full"})
        return httpx.Response(202, json={"id": "x", "status": "queued"})

    with Client("http://test", transport=httpx.MockTransport(handler)) as pp:
        assert pp.submit(b"solid x facet", filename="x.stl")["id"] == "x"
    assert len(calls) == 3 and len(set(calls)) == 1  # one Idempotency-Key for every retry


@pytest.mark.parametrize("how", ["query", "disposition", "disposition*"])
def test_raw_body_upload_names_its_file_and_the_result_follows(served, how):
    params, headers = "", {"Content-Type": "model/stl"}
    if how == "query":
        params = "?filename=../../etc/bracket%20v2.stl"
    elif how == "disposition":
        headers["Content-Disposition"] = 'attachment; filename="C:\\parts\\bracket v2.stl"'
    else:
        headers["Content-Disposition"] = "attachment; filename*=UTF-8''bracket%20v2.stl"
    r = served.client.post("/v1/jobs" + params, content=cube_stl(), headers=headers)
    assert r.status_code == 202, r.text
    job = r.json()
    assert job["upload"]["filename"] == "bracket v2.stl"
    with Client(served.url) as pp:
        assert pp.wait(job["id"], timeout=60, poll_s=0.2)["status"] == "succeeded"
    result = served.client.get(f"/v1/jobs/{job['id']}/result")
    assert filename_from_disposition(result.headers["content-disposition"]) == "bracket v2.repaired.stl"


@pytest.mark.parametrize("fmt", ["ply", "off"])
def test_ply_and_off_uploads_are_framed_and_repaired(served, fmt):
    v, f = cracked_cube()
    data = ply_bytes(v, f) if fmt == "ply" else off_bytes(v, f)
    r = served.client.post("/v1/jobs", content=data, headers={"Content-Type": "application/octet-stream"})
    assert r.status_code == 202, r.text
    assert r.json()["upload"]["format"] == fmt
    with Client(served.url) as pp:
        assert pp.wait(r.json()["id"], timeout=60, poll_s=0.2)["status"] == "succeeded"
    bad = served.client.post("/v1/jobs", content=b"ply\nformat ascii 1.0\nend_header\n",
                             headers={"Content-Type": "application/octet-stream"})
    assert bad.status_code == 422 and bad.json()["code"] == "invalid_ply"


def _submit_cmd(served: Served, *args: str) -> list[str]:
    return [sys.executable, "-m", "worker.cli", "submit", "--url", served.url, "--poll", "0.2", *args]


def test_submit_batch_exit_status_per_job(served, tmp_path):
    batch = tmp_path / "batch"
    batch.mkdir()
    (batch / "good.stl").write_bytes(cracked_cube_stl())
    (batch / "solid.obj").write_bytes(obj_bytes(*cube()))
    (batch / "sheet.stl").write_bytes(stl_bytes(*flat_sheet()))  # refused: bounds no volume
    nan = cube()[0].copy()
    nan[0, 0] = np.nan
    (batch / "nan.stl").write_bytes(stl_bytes(nan, cube()[1]))  # non_finite: unreadable
    (batch / "junk.stl").write_bytes(b"not a mesh at all\n")  # refused by the API's framing
    env = {**os.environ, "PYTHONPATH": str(REPO), "COLUMNS": "200", **{k: v for k, v in settings_env(
        served.settings).items() if k == "PRINTPREP_DATA_DIR"}}
    cp = subprocess.run(_submit_cmd(served, str(batch), "-o", str(tmp_path / "out"), "--report",
                                    str(tmp_path / "reports"), "-q"),
                        capture_output=True, text=True, env=env, cwd=REPO, timeout=90)
    assert cp.returncode == 2, cp.stderr  # the worst of the batch
    for name, exit_code in {"good.stl": 0, "solid.obj": 0, "sheet.stl": 1, "nan.stl": 2, "junk.stl": 2}.items():
        row = next(line for line in cp.stderr.splitlines() if name in line)
        assert f"│ {exit_code}" in row, (name, row)
    assert (tmp_path / "out" / "good.repaired.stl").stat().st_size > 84
    assert json.loads((tmp_path / "reports" / "good.report.json").read_text())["status"] == "repaired"
    assert json.loads((tmp_path / "reports" / "sheet.report.json").read_text())["status"] == "refused"

    one = subprocess.run(_submit_cmd(served, str(batch / "good.stl"), "-o", str(tmp_path / "one.3mf"), "-q"),
                         capture_output=True, text=True, env=env, cwd=REPO, timeout=60)
    assert one.returncode == 0 and (tmp_path / "one.3mf").read_bytes()[:2] == b"PK", one.stderr
    dead = subprocess.run([sys.executable, "-m", "worker.cli", "submit", "--url", "http://127.0.0.1:9", "--wait",
                           str(batch / "good.stl")], capture_output=True, text=True, env=env, cwd=REPO, timeout=60)
    assert dead.returncode == 3, dead.stderr


@pytest.mark.skipif(shutil.which("tmux") is None, reason="tmux is not installed")
def test_submit_progress_bar_under_tmux(served, tmp_path):
    src = tmp_path / "big.stl"
    src.write_bytes(stl_bytes(*cracked_cube(counts=(30, 31, 32, 33, 34, 35))))
    session = f"pp-{os.getpid()}"
    log = tmp_path / "pane.txt"
    cmd = " ".join(_submit_cmd(served, str(src), "--wait")) + f"; echo EXIT=$? >> {log}; sleep 30"
    subprocess.run(["tmux", "new-session", "-d", "-s", session, "-x", "160", "-y", "20",
                    f"cd {REPO} && PYTHONPATH={REPO} {cmd}"], check=True)
    try:
        seen = ""
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            seen = subprocess.run(["tmux", "capture-pane", "-p", "-t", session], capture_output=True,
                                  text=True).stdout
            if "big.stl" in seen and "%" in seen and log.exists():
                break
            time.sleep(0.2)
        assert "big.stl" in seen and "100%" in seen and ("━" in seen or "─" in seen), seen
        assert "EXIT=0" in log.read_text()
    finally:
        subprocess.run(["tmux", "kill-session", "-t", session], capture_output=True)


def test_plate_3mf_job_keeps_objects_and_hostile_3mf_fails_invalid_3mf(served, tmp_path):
    from tests.repair.test_threemf import NS, lib3mf_file, package, read_back

    v, f = cracked_cube(size=10.0)
    plate = lib3mf_file(tmp_path / "plate.3mf", [("left", v, f, (0, 0, 0)), ("right", *cube(10.0), (30, 0, 0))],
                        unit="CentiMeter")
    bomb = package(f'<?xml version="1.0"?><model unit="millimeter" {NS}><resources>'
                   + '<object id="1" type="model">' * 300_000)
    with Client(served.url) as pp:
        job = pp.submit(plate, formats=["3mf"])
        bad = pp.submit(bomb, filename="bomb.3mf")
        done = pp.wait(job["id"], timeout=60, poll_s=0.2)
        assert done["status"] == "succeeded", done["error"]
        pp.download_result(job["id"], tmp_path / "out.3mf")
        report = pp.get_report(job["id"])
        failed = pp.wait(bad["id"], timeout=30, poll_s=0.2)
    assert [o["name"] for o in report["objects"]] == ["left", "right"] and report["input"]["unit"] == "centimeter"
    unit, placed, meta, thumb = read_back(tmp_path / "out.3mf")
    assert [n for n, _ in placed] == ["left", "right"] and placed[1][1] == pytest.approx((300.0, 0, 0))
    assert meta["job_id"] == job["id"] and meta["Title"] == "plate" and thumb
    assert failed["status"] == "failed" and failed["error"]["code"] == "invalid_3mf"
    assert failed["timings"].get("run", 0) < 5
