"""What the dashboard (/ui) uses of the public API, over real HTTP: ETag / If-None-Match → 304
on a job and on the list, list filters and totals, links, the input download, the events
stream (every stage in order, closed after the final state, resumed by Last-Event-ID), the
preview PNG and overlay GLB a succeeded repair gets, and /ui itself."""

from __future__ import annotations

import json
import struct
import threading
import time
from collections.abc import Iterator
from datetime import UTC, datetime
from pathlib import Path

import httpx
import numpy as np
import pytest

from app.core.settings import Settings
from app.main import create_services
from tests.meshes import cracked_cube_stl, cube_stl
from worker.executor import JobExecutor
from worker.render.png import decode_png
from worker.render.preview import PANEL, overlay_pixels

from .conftest import ApiThread

STL = {"Content-Type": "model/stl"}


def submit(client: httpx.Client, body: bytes | None = None, params: str = "") -> dict:
    r = client.post("/v1/jobs" + params, content=cube_stl() if body is None else body, headers=STL)
    assert r.status_code == 202, r.text
    return r.json()


def read_events(client: httpx.Client, job_id: str, last_event_id: str | None = None) -> list[dict]:
    """Every event of the job's stream until the server closes it."""
    headers = {"Last-Event-ID": last_event_id} if last_event_id else {}
    events, current = [], {}
    with client.stream("GET", f"/v1/jobs/{job_id}/events", headers=headers, timeout=60) as r:
        assert r.status_code == 200 and r.headers["content-type"].startswith("text/event-stream")
        for line in r.iter_lines():
            if not line:
                if "data" in current:
                    events.append({**current, "data": json.loads(current["data"])})
                current = {}
            elif not line.startswith(":"):
                field, _, value = line.partition(": ")
                current[field] = value
    return events


def _key(event: dict) -> tuple[int, ...]:
    return tuple(map(int, event["id"].split(".")))


@pytest.fixture
def worker(settings: Settings) -> Iterator[JobExecutor]:
    """A job executor on the API's data dir (real repair processes), run by the test."""
    services = create_services(settings)
    executor = JobExecutor(settings, services.store, services.blobs, services.queue)
    yield executor
    executor.shutdown()
    services.store.dispose()


# --- ETag / 304 -------------------------------------------------------------------------------

def test_get_job_answers_304_while_it_is_unchanged(client):
    job = submit(client)
    first = client.get(f"/v1/jobs/{job['id']}")
    etag = first.headers["etag"]
    assert first.status_code == 200 and etag.startswith('"') and "no-cache" in first.headers["cache-control"]
    again = client.get(f"/v1/jobs/{job['id']}", headers={"If-None-Match": etag})
    assert again.status_code == 304 and again.content == b"" and again.headers["etag"] == etag
    assert again.headers["retry-after"]  # still queued: when to poll
    assert client.get(f"/v1/jobs/{job['id']}", headers={"If-None-Match": f'W/{etag}, "other"'}).status_code == 304
    client.delete(f"/v1/jobs/{job['id']}")  # canceled: the job changed
    changed = client.get(f"/v1/jobs/{job['id']}", headers={"If-None-Match": etag})
    assert changed.status_code == 200 and changed.headers["etag"] != etag and changed.json()["status"] == "canceled"


def test_list_answers_304_until_a_job_changes(client):
    submit(client)
    first = client.get("/v1/jobs")
    assert first.status_code == 200
    etag = first.headers["etag"]
    assert client.get("/v1/jobs", headers={"If-None-Match": etag}).status_code == 304
    submit(client)
    assert client.get("/v1/jobs", headers={"If-None-Match": etag}).status_code == 200


# --- list filters and totals --------------------------------------------------------------------

def test_list_filters_by_status_and_time_with_totals_per_status(client):
    a, b, c = submit(client), submit(client), submit(client)
    client.delete(f"/v1/jobs/{b['id']}")
    listed = client.get("/v1/jobs").json()
    assert [j["id"] for j in listed["items"]] == [c["id"], b["id"], a["id"]]  # newest first
    assert listed["totals"] == {"queued": 2, "running": 0, "succeeded": 0, "failed": 0, "canceled": 1}
    queued = client.get("/v1/jobs", params={"status": "queued"}).json()
    assert [j["id"] for j in queued["items"]] == [c["id"], a["id"]]
    assert queued["totals"] == listed["totals"]  # the header's totals whatever the status filter
    both = client.get("/v1/jobs", params=[("status", "queued"), ("status", "canceled")]).json()
    assert len(both["items"]) == 3
    middle = datetime.fromisoformat(b["created_at"])
    later = client.get("/v1/jobs", params={"created_after": middle.isoformat()}).json()
    assert [j["id"] for j in later["items"]] == [c["id"], b["id"]]
    assert later["totals"] == {"queued": 1, "running": 0, "succeeded": 0, "failed": 0, "canceled": 1}
    earlier = client.get("/v1/jobs", params={"created_before": middle.isoformat()}).json()
    assert [j["id"] for j in earlier["items"]] == [a["id"]]
    naive = middle.astimezone(UTC).replace(tzinfo=None).isoformat()  # no zone: UTC
    assert [j["id"] for j in client.get("/v1/jobs", params={"created_before": naive}).json()["items"]] == [a["id"]]
    assert client.get("/v1/jobs", params={"created_after": "yesterday"}).status_code == 422


# --- links, input, pictures before success ----------------------------------------------------------

def test_a_created_at_sent_back_as_created_after_takes_its_own_job_in():
    # epoch seconds just under a microsecond: value * 1e6 in floats rounds up past it for some
    # (of these 2,000, on main 49 came back later than the job, so its own filter left it out)
    from app.api.routes.jobs import _epoch
    from app.core.views import _utc

    start = 1_765_000_000_123_456
    values = [float(np.nextafter(k / 1e6, -np.inf)) for k in range(start, start + 2000)]
    back = [_epoch(_utc(v)) for v in values]
    assert all(b <= v for b, v in zip(back, values, strict=True))  # created_after = it: taken in
    assert all(v - b < 1e-6 for b, v in zip(back, values, strict=True))  # truncated, not moved further


def test_a_queued_job_links_its_input_and_events_but_no_pictures(client):
    body = cube_stl()
    job = submit(client, body)
    links = job["links"]
    assert links["input"] == f"/v1/jobs/{job['id']}/input" and links["events"] == f"/v1/jobs/{job['id']}/events"
    assert links["preview"] is None and links["overlay"] is None
    upload = client.get(links["input"])
    assert upload.status_code == 200 and upload.content == body and upload.headers["content-type"] == "model/stl"
    for name in ("preview", "overlay"):
        r = client.get(f"/v1/jobs/{job['id']}/{name}")
        assert r.status_code == 409 and r.json()["code"] == "result_not_ready" and r.headers["retry-after"]
    assert client.get("/v1/jobs/00000000-0000-4000-8000-000000000000/events").status_code == 404


def test_an_analyze_job_has_no_pictures(client, worker):
    job = submit(client, cube_stl(), "?mode=analyze")
    worker.run(job["id"])
    done = client.get(f"/v1/jobs/{job['id']}").json()
    assert done["status"] == "succeeded" and done["links"]["preview"] is None
    assert client.get(f"/v1/jobs/{job['id']}/preview").json()["code"] == "analyze_has_no_result"


# --- a repair, followed by its events; its preview and overlay ---------------------------------------

def test_events_deliver_every_stage_in_order_then_the_job_and_close(client, worker):
    job = submit(client, cracked_cube_stl())
    got: list[dict] = []
    reader = threading.Thread(target=lambda: got.extend(read_events(client, job["id"])))
    reader.start()
    time.sleep(0.5)  # connected while queued
    worker.run(job["id"])
    reader.join(30)
    assert not reader.is_alive(), "the stream did not close after the final state"
    ids = [_key(e) for e in got]
    assert ids == sorted(ids) and len(set(ids)) == len(ids)
    assert [e["data"]["status"] for e in got if e["event"] == "status"] == ["queued", "running", "succeeded"]
    stages = [e["data"]["stage"] for e in got if e["event"] == "stage"]
    report = client.get(f"/v1/jobs/{job['id']}/report").json()
    pipeline = [s for s in report["timings"] if s != "total"]
    assert [s for s in stages if s in pipeline] == pipeline  # every stage the pipeline ran, in its order
    assert stages[-2:] == ["preview", "done"]
    progress = [e["data"]["progress"] for e in got if e["event"] == "progress"]
    assert progress == sorted(progress)
    assert got[-1]["event"] == "job" and got[-1]["data"] == client.get(f"/v1/jobs/{job['id']}").json()

    # a client that lost the stream after the third stage gets the rest, and nothing twice
    cut = next(i for i, e in enumerate(got) if e["event"] == "stage" and e["data"]["index"] == 3)
    rest = read_events(client, job["id"], last_event_id=got[cut]["id"])
    assert [e["data"].get("stage") for e in rest if e["event"] == "stage"] == stages[3:]
    assert rest[-1]["event"] == "job" and min(_key(e) for e in rest) > _key(got[cut])
    assert read_events(client, job["id"], last_event_id=got[-1]["id"]) == []  # seen it all: closes at once


def test_a_succeeded_repair_links_its_preview_and_overlay(client, worker):
    job = submit(client, cracked_cube_stl())
    worker.run(job["id"])
    done = client.get(f"/v1/jobs/{job['id']}").json()
    assert done["status"] == "succeeded", done["error"]
    assert done["links"]["preview"] and done["links"]["overlay"]

    png = client.get(done["links"]["preview"])
    assert png.status_code == 200 and png.headers["content-type"] == "image/png"
    assert "immutable" in png.headers["cache-control"]
    image = decode_png(png.content)
    assert image.shape == (PANEL, 2 * PANEL, 4)
    assert overlay_pixels(image[:, :PANEL]) == 0 and overlay_pixels(image[:, PANEL:]) > 100

    glb = client.get(done["links"]["overlay"])
    assert glb.status_code == 200 and glb.headers["content-type"] == "model/gltf-binary"
    magic, _, length = struct.unpack("<4sII", glb.content[:12])
    assert magic == b"glTF" and length == len(glb.content)
    size = struct.unpack("<I", glb.content[12:16])[0]
    nodes = {n["name"] for n in json.loads(glb.content[20:20 + size])["nodes"]}
    report = client.get(done["links"]["report"]).json()
    assert nodes >= {"original", "stitch"} and ("hole" in nodes) == any(h["triangles_added"] for h in report["holes"])
    assert report["timings"]["preview"] > 0


def test_a_solid_input_gets_a_preview_without_overlay_colour(client, worker):
    job = submit(client, cube_stl())
    worker.run(job["id"])
    done = client.get(f"/v1/jobs/{job['id']}").json()
    assert done["summary"]["repair_status"] == "already_solid"
    image = decode_png(client.get(done["links"]["preview"]).content)
    assert overlay_pixels(image) == 0 and (image[..., 3] > 0).sum() > 1000


def test_previews_off_leaves_them_out(make_settings):
    settings = make_settings(previews=False)
    services = create_services(settings)
    executor = JobExecutor(settings, services.store, services.blobs, services.queue)
    try:
        with ApiThread(settings) as api, httpx.Client(base_url=api.url, timeout=30) as client:
            job = submit(client, cracked_cube_stl())
            executor.run(job["id"])
            done = client.get(f"/v1/jobs/{job['id']}").json()
            assert done["status"] == "succeeded" and done["links"]["preview"] is None
            assert client.get(f"/v1/jobs/{job['id']}/overlay").json()["code"] == "preview_unavailable"
    finally:
        executor.shutdown()
        services.store.dispose()


# --- /ui ----------------------------------------------------------------------------------------------

def test_ui_without_a_build_says_how_to_make_it(make_settings, tmp_path: Path):
    with ApiThread(make_settings(ui_dir=tmp_path / "nothing")) as api, httpx.Client(base_url=api.url) as client:
        assert client.get("/").headers["location"] == "/ui/"
        page = client.get("/ui/")
        assert page.status_code == 503 and "make ui" in page.text
        assert client.get("/healthz").status_code == 200  # the API runs regardless


def test_ui_serves_the_built_files(make_settings, tmp_path: Path):
    dist = tmp_path / "dist"
    (dist / "assets").mkdir(parents=True)
    (dist / "index.html").write_text("<!doctype html><title>printprep</title>")
    (dist / "assets" / "app.js").write_text("console.log('ui')")
    with ApiThread(make_settings(ui_dir=dist)) as api, httpx.Client(base_url=api.url, follow_redirects=True) as client:
        assert "<title>printprep</title>" in client.get("/ui").text
        js = client.get("/ui/assets/app.js")
        assert js.status_code == 200 and "javascript" in js.headers["content-type"]
        assert "/ui" not in json.dumps(client.get("/openapi.json").json()["paths"])  # not part of the API


def test_overlay_pixels_of_a_blank_panel_are_zero():
    assert overlay_pixels(np.zeros((4, 4, 4), np.uint8)) == 0
