"""Scale-out on this machine's PostgreSQL and Redis: one API, two worker processes, 20 jobs,
every job done exactly once and none lost. This run's own schema, key prefix and huey name
keep parallel runs apart. Skipped when the services are unreachable, failed under CI=true."""

from __future__ import annotations

import re
from concurrent.futures import ThreadPoolExecutor

import httpx
import pytest

from tests.meshes import cracked_cube_stl, cube_stl

from .conftest import Service, wait_for_job

pytestmark = pytest.mark.scaleout


def test_two_workers_on_postgres_and_redis_do_every_job_exactly_once(make_settings, tmp_path, pg_schema,
                                                                      redis_queue):
    (pg_url, schema), (redis_url, name) = pg_schema, redis_queue
    settings = make_settings(database_url=pg_url, database_schema=schema, queue_url=redis_url,
                             queue_name=name)
    service = Service(settings, tmp_path)
    try:
        service.start_api()
        workers = [service.start_worker(), service.start_worker()]
        for w in workers:
            service.wait_worker_ready(w)
        bodies = [cube_stl(4.0 + i) if i % 2 else cracked_cube_stl(seed=i, counts=(2,)) for i in range(20)]
        with httpx.Client(base_url=service.url, timeout=60) as client:
            with ThreadPoolExecutor(max_workers=8) as pool:
                responses = list(pool.map(
                    lambda b: client.post("/v1/jobs?mode=analyze", content=b, headers={"Content-Type": "model/stl"}),
                    bodies))
            assert [r.status_code for r in responses] == [202] * 20
            ids = {r.json()["id"] for r in responses}
            done = [wait_for_job(client, job_id, timeout=120) for job_id in ids]
            assert [d["status"] for d in done] == ["succeeded"] * 20, [d["error"] for d in done]
            assert all(d["attempts"] == 1 for d in done)
            listed = client.get("/v1/jobs", params={"limit": 100}).json()["items"]
            assert {j["id"] for j in listed} == ids
            assert "printprep_queue_depth 0" in client.get("/metrics").text
        assert all("worker" not in d for d in done)  # the worker id stays internal (issue 12)
        for w in workers:
            w.stop()
        runs = [job_id for w in workers for job_id in re.findall(r"job (\S+): attempt \d+ on", w.log())]
        assert sorted(runs) == sorted(ids)  # each job started once, by one worker
        assert all(re.search(r"attempt \d+ on", w.log()) for w in workers)  # both took work
    finally:
        service.stop()
