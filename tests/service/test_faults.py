"""Faults with real processes: a worker killed with -9 mid-job, a job past its time limit,
restarts of the API and of the worker with jobs queued and running.

Jobs are analyze jobs of a clean cube: what is under test is the job lifecycle, and a
deterministic slowness comes from ``child_delay_s`` (each repair process sleeps first).
"""

from __future__ import annotations

import httpx
import pytest

from tests.meshes import cube_stl

from .conftest import Service, wait_for_job, wait_until

STL = {"Content-Type": "model/stl"}


def submit(client: httpx.Client, params: str = "?mode=analyze") -> str:
    r = client.post("/v1/jobs" + params, content=cube_stl(), headers=STL)
    assert r.status_code == 202, r.text
    return r.json()["id"]


def status_of(client: httpx.Client, job_id: str) -> dict:
    return client.get(f"/v1/jobs/{job_id}").json()


@pytest.fixture
def http(service: Service):
    with httpx.Client(base_url=service.url, timeout=30) as c:
        yield c


def test_worker_killed_mid_job_is_noticed_and_the_job_rerun(service: Service, http):
    service.start_api()
    doomed = service.start_worker(child_delay_s=60.0)
    job_id = submit(http)
    running = wait_until(lambda: (v := status_of(http, job_id))["status"] == "running" and v, 90,
                         "job running", doomed)
    assert running["attempts"] == 1
    doomed.kill9()  # the worker, its forkserver and the repair process: the whole group
    assert status_of(http, job_id)["status"] == "running"  # nobody has noticed yet
    rescuer = service.start_worker()
    done = wait_for_job(http, job_id, timeout=90)
    assert done["status"] == "succeeded", done["error"]
    assert done["attempts"] == 2 and "worker" not in done  # the worker id stays internal (issue 12)
    assert f"job {job_id}: attempt 2 on " in rescuer.log()


def test_worker_lost_more_than_max_attempts_fails_the_job(http_for):
    service, http = http_for(max_attempts=1)
    service.start_api()
    doomed = service.start_worker(child_delay_s=60.0)
    job_id = submit(http)
    wait_until(lambda: status_of(http, job_id)["status"] == "running", 90, "job running", doomed)
    doomed.kill9()
    service.start_worker()
    done = wait_for_job(http, job_id, timeout=90)
    assert (done["status"], done["error"]["code"], done["attempts"]) == ("failed", "worker_lost", 1)


def test_job_over_its_time_limit_fails_with_timeout_and_the_worker_goes_on(service: Service, http):
    service.start_api()
    service.start_worker(child_delay_s=60.0, job_timeout_s=1.5)
    first, second = submit(http), submit(http)
    for job_id in (first, second):
        done = wait_for_job(http, job_id, timeout=90)
        assert (done["status"], done["error"]["code"]) == ("failed", "timeout")
        assert "1.5 s" in done["error"]["message"] and done["timings"]["run"] < 10


def test_restarts_lose_no_queued_or_running_job(service: Service, http):
    service.start_api()
    queued = [submit(http) for _ in range(3)]
    service.stop_api()
    service.start_api()  # the API restarted; its jobs are still queued
    assert [status_of(http, j)["status"] for j in queued] == ["queued"] * 3
    slow = service.start_worker(child_delay_s=60.0)
    wait_until(lambda: any(status_of(http, j)["status"] == "running" for j in queued), 90, "a job running", slow)
    slow.stop()  # SIGTERM: the running job is handed back, not lost
    states = [status_of(http, j) for j in queued]
    assert [s["status"] for s in states] == ["queued"] * 3 and all(s["attempts"] == 0 for s in states)
    service.start_worker()
    done = [wait_for_job(http, j, timeout=90) for j in queued]
    assert [(d["status"], d["attempts"]) for d in done] == [("succeeded", 1)] * 3


@pytest.fixture
def http_for(make_settings, tmp_path):
    made: list[tuple[Service, httpx.Client]] = []

    def make(**overrides):
        service = Service(make_settings(**overrides), tmp_path)
        client = httpx.Client(base_url=service.url, timeout=30)
        made.append((service, client))
        return service, client

    yield make
    for service, client in made:
        client.close()
        service.stop()
