"""End to end over real HTTP with real processes: ``printprep serve`` (API + worker in one
process tree, as ``make run`` starts it), uploads made here, results checked with manifold3d."""

from __future__ import annotations

import io
import json
import threading
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import httpx
import numpy as np
import pytest

from app.core.settings import Settings
from tests.meshes import cracked_cube_stl, cube, cube_missing_face_stl, cube_stl, obj_bytes, stl_bytes

from .conftest import FAST, Proc, free_port, wait_for_job, wait_until

STL = {"Content-Type": "model/stl"}


def manifold_of(data: bytes, file_type: str):
    """The result as manifold3d sees it (vertices welded exactly, as a slicer would load it)."""
    import manifold3d
    import trimesh

    mesh = trimesh.load(io.BytesIO(data), file_type=file_type, process=False, force="mesh")
    vertices, inverse = np.unique(np.asarray(mesh.vertices, dtype=np.float32), axis=0, return_inverse=True)
    faces = inverse.reshape(-1)[np.asarray(mesh.faces)].astype(np.uint32)
    return manifold3d.Manifold(manifold3d.Mesh(vert_properties=vertices, tri_verts=faces))


class Served:
    def __init__(self, tmp: Path, *extra_args: str):
        self.settings = Settings(data_dir=tmp / "data", port=free_port(), workers=2, **FAST)  # type: ignore[arg-type]
        self.url = f"http://127.0.0.1:{self.settings.port}"
        self.proc = Proc(["serve", "--port", str(self.settings.port), "--data-dir", str(self.settings.data_dir),
                          "--workers", "2", *extra_args], self.settings, tmp / "serve.log")
        self.client = httpx.Client(base_url=self.url, timeout=30)

    def wait_ready(self) -> None:
        def ready() -> bool:
            try:
                return self.client.get("/readyz").status_code == 200
            except httpx.HTTPError:
                return False

        wait_until(ready, 90, "printprep serve", self.proc)


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Served]:
    """One ``printprep serve`` for this module's tests (each test submits its own jobs)."""
    s = Served(tmp_path_factory.mktemp("served"))
    try:
        s.wait_ready()
        yield s
    finally:
        s.client.close()
        s.proc.stop()


def submit(client: httpx.Client, body: bytes, params: str = "", headers: dict | None = None) -> dict:
    r = client.post("/v1/jobs" + params, content=body, headers={**STL, **(headers or {})})
    assert r.status_code == 202, r.text
    return r.json()


def test_repair_cracked_cube_end_to_end(served):
    client = served.client
    job = submit(client, cracked_cube_stl(), "?format=stl&format=obj")
    done = wait_for_job(client, job["id"])
    assert done["status"] == "succeeded", done["error"]
    assert done["progress"] == 1.0 and done["attempts"] == 1 and done["links"]["result"]

    result = client.get(done["links"]["result"])
    assert result.status_code == 200 and result.headers["content-type"] == "model/stl"
    assert "attachment" in result.headers["content-disposition"]
    solid = manifold_of(result.content, "stl")
    assert solid.status().name == "NoError"
    assert solid.volume() == pytest.approx(20.0 ** 3, rel=0.01)
    obj = client.get(done["links"]["result"], params={"format": "obj"})
    assert obj.status_code == 200 and obj.headers["content-type"] == "model/obj"
    assert manifold_of(obj.content, "obj").status().name == "NoError"
    assert client.get(done["links"]["result"], params={"format": "ply"}).json()["code"] == "format_not_requested"

    report = client.get(done["links"]["report"])
    assert report.status_code == 200 and report.headers["content-type"] == "application/json"
    rep = report.json()
    assert rep["status"] == "repaired" and rep["verification"]["manifold3d_ok"] and rep["verification"]["watertight"]
    assert rep["topology"]["borders"] == 6  # each separately tessellated side is one open patch
    accepted = [m for m in rep["matches"] if m["accepted"]]
    assert len(accepted) >= 12  # each of the 12 cube edges is a crack between two patches
    # ... and every pair of adjacent sides (12 of the 15 pairs; opposite sides never meet) is stitched.
    assert len({frozenset((m["component_a"], m["component_b"])) for m in accepted}) == 12
    epsilon = rep["epsilon"]["value"] if rep["epsilon"] else 0.5
    assert all(0 < m["max_gap"] <= epsilon and m["points"] > 0 for m in accepted)
    # What the matches leave open are the 8 corners, where three sides meet: one small hole each.
    corners = np.array([[x, y, z] for x in (0, 20) for y in (0, 20) for z in (0, 20)], dtype=float)
    centroids = np.array([h["centroid"] for h in rep["holes"]]).reshape(-1, 3)
    assert len(centroids) == 8
    assert np.linalg.norm(centroids[:, None] - corners[None], axis=2).min(axis=0).max() < 0.1
    summary = done["summary"]
    assert summary["watertight"] and summary["matches"] == len(accepted) and summary["holes"] == len(rep["holes"])


def test_repair_fills_the_hole_of_a_cube_missing_a_side(served):
    client = served.client
    done = wait_for_job(client, submit(client, cube_missing_face_stl())["id"])
    assert done["status"] == "succeeded", done["error"]
    rep = client.get(done["links"]["report"]).json()
    assert [(h["vertices"], h["triangles_added"]) for h in rep["holes"]] == [(4, 2)]
    assert rep["holes"][0]["fill_area"] == pytest.approx(100.0, rel=1e-6)
    assert [m for m in rep["matches"] if m["accepted"]] == []
    solid = manifold_of(client.get(done["links"]["result"]).content, "stl")
    assert solid.status().name == "NoError" and solid.volume() == pytest.approx(1000.0, rel=1e-6)


def test_analyze_changes_nothing_and_reports_the_input(served):
    client = served.client
    job = submit(client, cube_missing_face_stl(), "?mode=analyze")
    done = wait_for_job(client, job["id"])
    assert done["status"] == "succeeded" and done["links"]["result"] is None
    assert client.get(f"/v1/jobs/{job['id']}/result").json()["code"] == "analyze_has_no_result"
    rep = client.get(done["links"]["report"]).json()
    assert rep["status"] == "analyzed"
    assert len(rep["holes"]) == 1 and rep["topology"]["borders"] == 1
    assert rep["input_verification"] is not None and not rep["input_verification"]["watertight"]
    assert done["summary"]["watertight"] is False
    assert not list((served.settings.data_dir / "jobs" / job["id"]).glob("result.*"))


def test_unusable_mesh_fails_the_job_and_the_service_goes_on(served):
    client = served.client
    v, f = cube()
    v = v.copy()
    v[3] = np.nan
    bad = wait_for_job(client, submit(client, stl_bytes(v, f))["id"])
    assert bad["status"] == "failed" and bad["error"]["code"] in {"non_finite", "invalid_mesh"}, bad["error"]
    assert client.get(f"/v1/jobs/{bad['id']}/result").json()["code"] == "job_failed"
    dangling = obj_bytes(*cube())[:-1] + b"\nf 1 2 99\n"  # framed as OBJ, refers to no vertex 99
    bad_obj = wait_for_job(client, client.post("/v1/jobs", content=dangling,
                                               headers={"Content-Type": "model/obj"}).json()["id"])
    assert bad_obj["status"] == "failed" and bad_obj["error"]["code"] in {"invalid_mesh", "truncated_mesh"}
    good = wait_for_job(client, submit(client, cube_stl())["id"])
    assert good["status"] == "succeeded", good["error"]


def test_pathological_uploads_end_with_a_reason(served):
    client = served.client
    rng = np.random.default_rng(7)
    soup = rng.uniform(0, 50, size=(900, 3))  # 300 unrelated triangles
    degenerate = np.zeros((3000, 3))  # 1000 triangles, every one a point
    jobs = {
        "soup": submit(client, stl_bytes(soup, np.arange(900).reshape(-1, 3)))["id"],
        "degenerate": submit(client, stl_bytes(degenerate, np.arange(3000).reshape(-1, 3)))["id"],
    }
    ended = {name: wait_for_job(client, job_id, timeout=120) for name, job_id in jobs.items()}
    soup_job = ended["soup"]
    # A soup is closed into something that verifies, or refused; never a silent non-solid success.
    if soup_job["status"] == "succeeded":
        assert soup_job["summary"]["watertight"] and soup_job["summary"]["manifold3d_ok"]
        assert manifold_of(client.get(soup_job["links"]["result"]).content, "stl").status().name == "NoError"
    else:
        assert soup_job["error"]["code"] in {"refused", "unverified", "timeout", "memory_limit"}, soup_job["error"]
    assert ended["degenerate"]["status"] == "failed" and ended["degenerate"]["error"]["code"] in {
        "empty_mesh", "invalid_mesh", "refused"}, ended["degenerate"]["error"]
    assert wait_for_job(client, submit(client, cube_stl())["id"])["status"] == "succeeded"


def test_thirty_concurrent_uploads_all_accepted_and_completed(served):
    bodies = [cracked_cube_stl(seed=i, counts=(3,)) if i % 3 == 0 else cube_stl(5.0 + i) for i in range(30)]

    def one(body: bytes) -> httpx.Response:
        with httpx.Client(base_url=served.url, timeout=60) as c:
            return c.post("/v1/jobs", content=body, headers=STL)

    with ThreadPoolExecutor(max_workers=30) as pool:
        responses = list(pool.map(one, bodies))
    assert [r.status_code for r in responses] == [202] * 30
    ids = [r.json()["id"] for r in responses]
    assert len(set(ids)) == 30
    done = [wait_for_job(served.client, job_id, timeout=240) for job_id in ids]
    assert [d["status"] for d in done] == ["succeeded"] * 30, [d["error"] for d in done if d["error"]]
    assert all(d["attempts"] == 1 for d in done)
    metrics = served.client.get("/metrics").text
    assert 'printprep_stage_duration_seconds_count{stage="run"}' in metrics


def test_callback_receives_the_finished_job(served):
    from http.server import BaseHTTPRequestHandler, HTTPServer

    got: list[dict] = []
    arrived = threading.Event()

    class Hook(BaseHTTPRequestHandler):
        def do_POST(self):  # noqa: N802
            got.append(json.loads(self.rfile.read(int(self.headers["Content-Length"]))))
            self.send_response(200)
            self.end_headers()
            arrived.set()

        def log_message(self, *args):
            pass

    server = HTTPServer(("127.0.0.1", 0), Hook)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        url = f"http://127.0.0.1:{server.server_port}/done"
        job = submit(served.client, cube_stl(), f"?mode=analyze&callback_url={url}")
        assert arrived.wait(60)
        assert got[0]["id"] == job["id"] and got[0]["status"] == "succeeded" and got[0]["summary"]
        view = wait_until(lambda: (v := served.client.get(f"/v1/jobs/{job['id']}").json())["callback"]["status"]
                          == "delivered" and v, 20, "callback recorded")
        assert view["callback"]["attempts"] == 1
    finally:
        server.shutdown()
        server.server_close()


def _api_children(serve_pid: int) -> list[int]:
    """The API processes uvicorn spawned under ``serve`` (its children but the worker)."""
    pids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            ppid = int(stat.read_text().rsplit(")", 1)[1].split()[1])
            cmdline = (stat.parent / "cmdline").read_bytes()
        except (OSError, ValueError):
            continue
        if ppid == serve_pid and b"multiprocessing.spawn" in cmdline:
            pids.append(int(stat.parent.name))
    return pids


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads the process tree from /proc")
def test_serve_with_two_api_processes_shares_one_port_and_replaces_a_dead_one(tmp_path):
    import os
    import signal

    served = Served(tmp_path, "--api-processes", "2")
    try:
        served.wait_ready()
        wait_until(lambda: len(_api_children(served.proc.pid)) == 2, 30, "two API processes", served.proc)

        def one(body: bytes) -> str:
            with httpx.Client(base_url=served.url, timeout=60) as c:  # a connection each
                return submit(c, body)["id"]

        with ThreadPoolExecutor(max_workers=8) as pool:
            ids = list(pool.map(one, [cube_missing_face_stl(5.0 + i) for i in range(8)]))
        done = [wait_for_job(served.client, job_id, timeout=120) for job_id in ids]
        assert [d["status"] for d in done] == ["succeeded"] * 8, [d["error"] for d in done]
        assert all(d["summary"]["watertight"] and d["attempts"] == 1 for d in done)

        victim = _api_children(served.proc.pid)[0]
        os.kill(victim, signal.SIGKILL)
        wait_until(lambda: victim not in (pids := _api_children(served.proc.pid)) and len(pids) == 2, 60,
                   "a replacement API process", served.proc)
        for _ in range(6):  # fresh connections land on either process; every one is answered
            with httpx.Client(base_url=served.url, timeout=30) as c:
                assert c.get("/readyz").status_code == 200
        assert wait_for_job(served.client, one(cube_stl()), timeout=120)["status"] == "succeeded"
    finally:
        served.client.close()
        served.proc.stop()


def test_solidify_thicken_makes_a_refused_sheet_printable_end_to_end(served):
    from tests.meshes import flat_sheet

    client = served.client
    sheet = stl_bytes(*flat_sheet(6, 10.0))
    refused = wait_for_job(client, submit(client, sheet)["id"])
    assert refused["status"] == "failed" and refused["error"]["code"] == "refused"
    assert "solidify=thicken" in refused["error"]["message"]
    done = wait_for_job(client, submit(client, sheet, "?solidify=thicken&thickness=1.0")["id"])
    assert done["status"] == "succeeded", done["error"]
    rep = client.get(done["links"]["report"]).json()
    assert rep["status"] == "repaired" and rep["solidify"]["applied"] and rep["solidify"]["method"] == "thicken"
    solid = manifold_of(client.get(done["links"]["result"]).content, "stl")
    assert solid.status().name == "NoError"
    assert solid.volume() == pytest.approx(100.0 + 40 * np.pi / 8, rel=0.02)
