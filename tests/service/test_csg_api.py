"""POST /v1/csg end to end over real HTTP: ``printprep serve`` (API + worker), two or more solids
uploaded as file parts, results downloaded per operation and measured with manifold3d."""

from __future__ import annotations

import io
from collections.abc import Iterator
from pathlib import Path

import httpx
import numpy as np
import pytest

from app.core.settings import Settings
from tests.meshes import cube, cube_missing_face_stl, obj_bytes, sphere_stl_of_size, stl_bytes

from .conftest import FAST, Proc, free_port, wait_for_job, wait_until

A = stl_bytes(*cube(10.0))  # [0, 10]³
B = stl_bytes(cube(10.0)[0] + 5.0, cube(10.0)[1])  # [5, 15]³: the overlap is [5, 10]³, 125 mm³
OVERLAP = 125.0


def volume_of(data: bytes, file_type: str = "stl") -> float:
    """The downloaded result's volume as manifold3d sees it (vertices welded exactly); it must be a solid."""
    import manifold3d
    import trimesh

    mesh = trimesh.load(io.BytesIO(data), file_type=file_type, process=False, force="mesh")
    vertices, inverse = np.unique(np.asarray(mesh.vertices, dtype=np.float32), axis=0, return_inverse=True)
    faces = inverse.reshape(-1)[np.asarray(mesh.faces)].astype(np.uint32)
    solid = manifold3d.Manifold(manifold3d.Mesh(vert_properties=vertices, tri_verts=faces))
    assert solid.status().name == "NoError"
    return float(solid.volume())


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory) -> Iterator[httpx.Client]:
    tmp: Path = tmp_path_factory.mktemp("csg")
    settings = Settings(data_dir=tmp / "data", port=free_port(), workers=2, **FAST)  # type: ignore[arg-type]
    proc = Proc(["serve", "--port", str(settings.port), "--data-dir", str(settings.data_dir), "--workers", "2"],
                settings, tmp / "serve.log")
    client = httpx.Client(base_url=f"http://127.0.0.1:{settings.port}", timeout=30)

    def ready() -> bool:
        try:
            return client.get("/readyz").status_code == 200
        except httpx.HTTPError:
            return False

    try:
        wait_until(ready, 90, "printprep serve", proc)
        yield client
    finally:
        client.close()
        proc.stop()


def submit(client: httpx.Client, parts: list[tuple[str, bytes]], params: dict | None = None,
           data: dict | None = None, name: str = "file") -> httpx.Response:
    files = [(name, (filename, body, "application/octet-stream")) for filename, body in parts]
    return client.post("/v1/csg", files=files, params=params, data=data)


def accepted(r: httpx.Response) -> dict:
    assert r.status_code == 202, r.text
    assert r.headers["location"] == f"/v1/jobs/{r.json()['id']}"
    return r.json()


def test_csg_union_of_two_overlapping_cubes(served):
    job = accepted(submit(served, [("a.stl", A), ("b.stl", B)], params={"op": "union"}))
    assert job["mode"] == "csg" and job["options"]["operation"] == "union"
    assert [i["filename"] for i in job["inputs"]] == ["a.stl", "b.stl"] and job["upload"]["size"] == len(A) + len(B)
    done = wait_for_job(served, job["id"])
    assert done["status"] == "succeeded", done["error"]
    assert done["links"]["results"] == {"union": f"/v1/jobs/{job['id']}/result?op=union"}
    result = served.get(done["links"]["result"])
    assert result.status_code == 200 and result.headers["content-type"] == "model/stl"
    assert 'filename="a.union.stl"' in result.headers["content-disposition"]
    assert volume_of(result.content) == pytest.approx(1000 + 1000 - OVERLAP, rel=1e-6)
    report = served.get(done["links"]["report"]).json()
    assert report["kind"] == "csg" and report["status"] == "done" and report["operation"] == "union"
    assert [i["name"] for i in report["inputs"]] == ["a.stl", "b.stl"]
    assert not any(i["repaired_first"] for i in report["inputs"])


def test_csg_all_gives_three_results_whose_volumes_agree(served):
    job = accepted(submit(served, [("a.stl", A), ("b.stl", B)], data={"op": "all", "format": "stl,obj"}, name="files"))
    assert job["options"]["operation"] == "all" and job["formats"] == ["stl", "obj"]
    done = wait_for_job(served, job["id"])
    assert done["status"] == "succeeded", done["error"]
    links = done["links"]["results"]
    assert set(links) == {"union", "intersection", "difference"}
    vol = {op: volume_of(served.get(url).content) for op, url in links.items()}
    a = b = 1000.0
    assert vol["intersection"] == pytest.approx(OVERLAP, rel=1e-6)
    assert vol["union"] == pytest.approx(a + b - vol["intersection"], rel=1e-6)
    assert vol["difference"] == pytest.approx(a - vol["intersection"], rel=1e-6)
    obj = served.get(f"/v1/jobs/{job['id']}/result", params={"op": "difference", "format": "obj"})
    assert obj.headers["content-type"] == "model/obj" and volume_of(obj.content, "obj") == pytest.approx(875, rel=1e-6)
    missing = served.get(f"/v1/jobs/{job['id']}/result")  # after all, op is required
    assert missing.status_code == 422 and missing.json()["code"] == "invalid_option"
    assert all(op in missing.json()["message"] for op in links)
    assert served.get(f"/v1/jobs/{job['id']}/result", params={"op": "union", "format": "ply"}).json()["code"] == \
        "format_not_requested"
    assert set(served.get(done["links"]["report"]).json()["results"]) == set(links)


def test_csg_repairs_an_open_operand_first(served):
    job = accepted(submit(served, [("open.stl", cube_missing_face_stl()), ("b.stl", B)]))
    done = wait_for_job(served, job["id"])
    assert done["status"] == "succeeded", done["error"]
    report = served.get(done["links"]["report"]).json()
    first, second = report["inputs"]
    assert first["repaired_first"] and first["repair_status"] == "repaired" and not first["verification"]["watertight"]
    assert not second["repaired_first"]
    assert volume_of(served.get(done["links"]["result"]).content) == pytest.approx(2000 - OVERLAP, rel=1e-6)
    wrong_op = served.get(done["links"]["result"], params={"op": "intersection"})
    assert wrong_op.status_code == 422 and "union" in wrong_op.json()["message"]


def test_csg_with_one_operand_is_refused(served):
    r = submit(served, [("a.stl", A)], params={"op": "union"})
    assert r.status_code == 422 and r.json()["code"] == "missing_file", r.text
    raw = served.post("/v1/csg", content=A, headers={"Content-Type": "model/stl"})
    assert raw.status_code == 415
    bad_op = submit(served, [("a.stl", A), ("b.stl", B)], data={"op": "xor"})
    assert bad_op.status_code == 422 and bad_op.json()["code"] == "invalid_option"


def test_csg_with_an_unreadable_operand_fails_naming_it(served):
    dangling = obj_bytes(*cube())[:-1] + b"\nf 1 2 99\n"  # framed as OBJ, refers to no vertex 99
    job = accepted(submit(served, [("a.stl", A), ("broken.obj", dangling)]))
    done = wait_for_job(served, job["id"])
    assert done["status"] == "failed" and done["error"]["code"] == "invalid_mesh", done["error"]
    assert "operand 2 (broken.obj)" in done["error"]["message"]
    not_a_mesh = submit(served, [("a.stl", A), ("notes.stl", b"hello, not a mesh at all")])
    assert not_a_mesh.status_code == 422 and "operand 2 (notes.stl)" in not_a_mesh.json()["message"]


def test_csg_parts_count_together_against_the_upload_cap(make_settings):
    from .conftest import ApiThread

    settings = make_settings(max_upload_bytes=len(A) + len(B) // 2)  # each part fits, both do not
    with ApiThread(settings) as api, httpx.Client(base_url=api.url, timeout=30) as client:
        r = submit(client, [("a.stl", A), ("b.stl", B)])
        assert r.status_code == 413 and r.json()["code"] == "upload_too_large", r.text
        assert not list((settings.data_dir / "staging").glob("*.part"))  # partial files removed
        assert client.get("/v1/jobs").json()["items"] == []



def put_csg_job(services, parts: list[bytes], op: str = "union") -> str:
    """A CSG job put in place as the API does it (record, operand files), for JobExecutor.run."""
    import hashlib

    from app.core.jobs import InputFile, NewJob

    inputs = tuple(InputFile(f"{i}.stl", len(p), hashlib.sha256(p).hexdigest(), "stl", "model/stl")
                   for i, p in enumerate(parts))
    rec, _ = services.store.create(NewJob(
        owner="", mode="csg", options={"operation": op, "params": {}}, formats=("stl",),
        upload_size=sum(map(len, parts)), upload_sha256="ab" * 32, upload_format="stl",
        upload_content_type="model/stl", inputs=inputs))
    for i, body in enumerate(parts):
        path = services.blobs.operand_path(rec.id, i, "stl")
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(body)
    return rec.id


@pytest.mark.parametrize(("limits", "code"), [({"child_delay_s": 30.0, "job_timeout_s": 0.5}, "timeout"),
                                              ({"job_memory_limit_bytes": 64 * 2**20}, "memory_limit"),
                                              ({"child_delay_s": 30.0}, "canceled")])
def test_csg_job_runs_under_the_repair_process_limits(tmp_path, limits, code):
    """The repair process's wall clock, address-space limit and cancel apply to a CSG run."""
    import threading

    from app.main import create_services
    from worker.executor import JobExecutor

    settings = Settings(data_dir=tmp_path / "data", heartbeat_s=0.2, lease_s=2.0, **limits)  # type: ignore[arg-type]
    services = create_services(settings)
    executor = JobExecutor(settings, services.store, services.blobs, services.queue)
    try:
        # reading a 5 MB operand alone needs more than 64 MiB of address space
        first = sphere_stl_of_size(5 * 2**20) if code == "memory_limit" else A
        job_id = put_csg_job(services, [first, B], op="all")
        run = threading.Thread(target=executor.run, args=(job_id,), daemon=True)
        run.start()
        if code == "canceled":
            wait_until(lambda: executor.child_pids().get(job_id), 20, "repair process")
            services.store.cancel(job_id)
        run.join(30)
        rec = services.store.get(job_id)
        assert (rec.status, rec.error_code) == ("canceled" if code == "canceled" else "failed", code), rec.error_message
        assert not list(services.blobs.job_dir(job_id).glob("result.*"))
    finally:
        executor.shutdown()
