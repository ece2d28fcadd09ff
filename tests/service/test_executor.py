"""The job executor with real repair processes (forkserver children), real store, queue, blobs.

Jobs are put in place the way the API does it (record + upload file + queue message), then
run by ``JobExecutor.run`` in this process, as a queue worker thread would.
"""

from __future__ import annotations

import hashlib
import json
import os
import signal
import threading
import time

import pytest

from app.core.jobs import NewJob
from app.core.settings import Settings
from app.main import create_services
from tests.meshes import cube_missing_face_stl, cube_stl, sphere_stl_of_size, stl_bytes
from worker.executor import JobExecutor

from .conftest import wait_until

MiB = 1024 * 1024


def put_job(services, body: bytes, *, mode: str = "repair", formats: tuple[str, ...] = ("stl",),
            callback_url: str | None = None, hashed: bool = True) -> str:
    job = NewJob(owner="", mode=mode, options={"params": services.settings.repair.model_dump(mode="json")},  # type: ignore[arg-type]
                 formats=formats if mode == "repair" else (), upload_size=len(body),
                 upload_sha256=hashlib.sha256(body).hexdigest() if hashed else None, upload_format="stl",
                 upload_content_type="model/stl", callback_url=callback_url)
    rec, _ = services.store.create(job)
    path = services.blobs.input_path(rec.id, "stl")
    path.parent.mkdir(parents=True)
    path.write_bytes(body)
    return rec.id


@pytest.fixture
def executor_for(tmp_path):
    made: list[JobExecutor] = []

    def make(**overrides) -> tuple[JobExecutor, object]:
        settings = Settings(data_dir=tmp_path / "data", heartbeat_s=0.2, lease_s=2.0, **overrides)
        services = create_services(settings)
        executor = JobExecutor(settings, services.store, services.blobs, services.queue)
        made.append(executor)
        return executor, services

    yield make
    for executor in made:
        executor.shutdown()


def test_run_job_analyze_succeeds_with_report(executor_for):
    executor, services = executor_for()
    job_id = put_job(services, cube_stl(), mode="analyze")
    executor.run(job_id)
    rec = services.store.get(job_id)
    assert rec.status == "succeeded", rec
    assert rec.attempts == 1 and rec.progress == 1.0 and rec.lease_token is None
    assert rec.has_report and rec.summary["repair_status"] == "analyzed"
    report = json.loads(services.blobs.report_path(job_id).read_text())
    assert report["status"] == "analyzed" and report["input"]["triangles_read"] == 12
    assert rec.timings["run"] > 0 and rec.timings["queue_wait"] >= 0
    assert not list(services.blobs.job_dir(job_id).glob("run-*"))


def test_run_job_records_the_upload_digest_the_api_left_to_it(executor_for):
    executor, services = executor_for()
    body = cube_missing_face_stl()
    job_id = put_job(services, body, hashed=False)
    assert services.store.get(job_id).upload_sha256 is None
    executor.run(job_id)
    rec = services.store.get(job_id)
    assert rec.status == "succeeded" and rec.upload_sha256 == hashlib.sha256(body).hexdigest()


def test_queued_uploads_are_hashed_oldest_first_and_once(executor_for):
    executor, services = executor_for()
    bodies = [cube_stl(5.0 + i) for i in range(3)]
    ids = [put_job(services, body, hashed=False) for body in bodies]
    services.blobs.input_path(ids[1], "stl").unlink()  # deleted meanwhile: skipped
    hashed = put_job(services, cube_stl(), hashed=True)
    expected = [hashlib.sha256(body).hexdigest() for body in bodies]

    def digests() -> list[str | None]:
        return [services.store.get(job_id).upload_sha256 for job_id in ids]

    assert executor.hash_queued_uploads(limit=1) == 1 and digests() == [expected[0], None, None]
    assert executor.hash_queued_uploads(limit=10) == 1 and digests() == [expected[0], None, expected[2]]
    assert services.store.get(hashed).upload_sha256 == hashlib.sha256(cube_stl()).hexdigest()
    assert executor.hash_queued_uploads(limit=10) == 0  # nothing left that has a file


def test_a_started_worker_hashes_a_job_that_waits_in_the_queue(executor_for):
    executor, services = executor_for()
    executor.start()  # the digest thread; nothing consumes the queue here, so the job stays queued
    body = cube_missing_face_stl()
    job_id = put_job(services, body, hashed=False)
    rec = wait_until(lambda: (r := services.store.get(job_id)).upload_sha256 and r, 20, "the digest thread")
    assert rec.status == "queued" and rec.upload_sha256 == hashlib.sha256(body).hexdigest()


def test_run_job_repair_writes_every_requested_format(executor_for):
    import trimesh

    executor, services = executor_for()
    formats = ("stl", "obj", "ply", "3mf")
    job_id = put_job(services, cube_missing_face_stl(), formats=formats)
    executor.run(job_id)
    rec = services.store.get(job_id)
    assert rec.status == "succeeded", (rec.error_code, rec.error_message)
    assert rec.summary["watertight"] and rec.summary["holes"] == 1
    for fmt in ("stl", "obj", "ply"):
        mesh = trimesh.load(services.blobs.result_path(job_id, fmt), process=True, force="mesh")
        assert mesh.is_watertight and mesh.volume == pytest.approx(1000.0, rel=1e-6), fmt
    assert services.blobs.result_path(job_id, "3mf").read_bytes()[:2] == b"PK"


def test_run_job_over_wall_clock_fails_with_timeout(executor_for):
    executor, services = executor_for(child_delay_s=30.0, job_timeout_s=0.5)
    job_id = put_job(services, cube_stl())
    executor.run(job_id)
    rec = services.store.get(job_id)
    assert (rec.status, rec.error_code) == ("failed", "timeout")
    assert rec.timings["run"] < 5  # killed at 0.5 s, not after the 30 s sleep
    assert "0.5 s" in rec.error_message and not rec.has_report


def test_run_job_over_memory_limit_fails_with_memory_limit(executor_for):
    # 64 MiB of address space is less than the preloaded interpreter already maps, so the
    # first sizeable allocation (loading a 5 MB mesh) fails.
    executor, services = executor_for(job_memory_limit_bytes=64 * MiB)
    job_id = put_job(services, sphere_stl_of_size(5 * MiB))
    executor.run(job_id)
    rec = services.store.get(job_id)
    assert (rec.status, rec.error_code) == ("failed", "memory_limit"), rec.error_message


def _run_in_thread(executor, job_id) -> threading.Thread:
    t = threading.Thread(target=executor.run, args=(job_id,), daemon=True)
    t.start()
    return t


def test_run_job_child_killed_by_signal_fails_with_worker_crash(executor_for):
    executor, services = executor_for(child_delay_s=30.0)
    job_id = put_job(services, cube_stl())
    t = _run_in_thread(executor, job_id)
    pid = wait_until(lambda: executor.child_pids().get(job_id), 20, "repair process")
    os.kill(pid, signal.SIGSEGV)
    t.join(20)
    rec = services.store.get(job_id)
    assert (rec.status, rec.error_code) == ("failed", "worker_crash")
    assert "SIGSEGV" in rec.error_message


def test_run_job_unusable_mesh_fails_with_its_invalid_mesh_code(executor_for):
    import numpy as np

    executor, services = executor_for()
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [np.nan, 0, 1]], dtype=np.float64)
    job_id = put_job(services, stl_bytes(v, np.array([[0, 1, 2], [0, 1, 3], [1, 2, 3], [0, 2, 3]])))
    executor.run(job_id)
    rec = services.store.get(job_id)
    assert rec.status == "failed"
    assert rec.error_code in {"invalid_mesh", "non_finite"}, (rec.error_code, rec.error_message)


def test_run_job_canceled_while_running_ends_canceled(executor_for):
    executor, services = executor_for(child_delay_s=30.0)
    job_id = put_job(services, cube_stl())
    t = _run_in_thread(executor, job_id)
    wait_until(lambda: executor.child_pids().get(job_id), 20, "repair process")
    assert services.store.cancel(job_id).cancel_requested
    t.join(10)
    assert not t.is_alive()
    rec = services.store.get(job_id)
    assert (rec.status, rec.error_code) == ("canceled", "canceled")


def _nice_of(pid: int) -> int:
    """Niceness of a running process, as the kernel reports it (/proc/<pid>/stat, field 19)."""
    with open(f"/proc/{pid}/stat") as fh:
        return int(fh.read().rsplit(")", 1)[1].split()[16])


@pytest.mark.parametrize("job_nice", [None, 3, 0])
def test_repair_process_runs_at_the_configured_niceness(executor_for, job_nice):
    overrides = {} if job_nice is None else {"job_nice": job_nice}
    executor, services = executor_for(child_delay_s=30.0, **overrides)
    own = os.getpriority(os.PRIO_PROCESS, 0)
    expected = max(own, 10 if job_nice is None else job_nice)  # default PRINTPREP_JOB_NICE = 10
    job_id = put_job(services, cube_stl())
    t = _run_in_thread(executor, job_id)
    pid = wait_until(lambda: executor.child_pids().get(job_id), 20, "repair process")
    wait_until(lambda: _nice_of(pid) == expected, 10, f"repair process at nice {expected}")
    assert os.getpriority(os.PRIO_PROCESS, pid) == expected
    assert os.getpriority(os.PRIO_PROCESS, 0) == own  # only the repair process is niced, not its supervisor
    executor.shutdown()
    t.join(10)


def test_run_job_canceled_before_it_ran_is_skipped(executor_for):
    executor, services = executor_for()
    job_id = put_job(services, cube_stl())
    services.store.cancel(job_id)
    executor.run(job_id)
    rec = services.store.get(job_id)
    assert rec.status == "canceled" and rec.attempts == 0


def test_shutdown_hands_running_job_back_to_the_queue(executor_for):
    executor, services = executor_for(child_delay_s=30.0)
    job_id = put_job(services, cube_stl())
    t = _run_in_thread(executor, job_id)
    wait_until(lambda: executor.child_pids().get(job_id), 20, "repair process")
    executor.shutdown()
    t.join(10)
    rec = services.store.get(job_id)
    assert (rec.status, rec.attempts, rec.lease_token) == ("queued", 0, None)
    assert services.queue.pending() == 1


def test_reap_requeues_a_dead_workers_job_then_fails_it(executor_for):
    executor, services = executor_for(max_attempts=2)
    job_id = put_job(services, cube_stl())
    for attempt in (1, 2):
        rec = services.store.claim(job_id, worker="dead-worker", lease_s=0.05)  # never renewed
        assert rec.attempts == attempt
        time.sleep(0.1)
        [reaped] = executor.reap()
        assert reaped.job_id == job_id
    rec = services.store.get(job_id)
    assert (rec.status, rec.error_code) == ("failed", "worker_lost")
    assert services.queue.pending() == 1  # re-enqueued once, after the first death


@pytest.mark.parametrize("how", ["SIGSEGV", "SIGKILL"])
def test_child_dying_by_a_signal_after_its_address_space_ran_out_is_memory_limit(executor_for, monkeypatch, how):
    """Native code that gets NULL from malloc under RLIMIT_AS segfaults or aborts instead of raising:
    the supervisor tells it from a crash by the child's peak address space (issue 12, finding 3)."""
    import worker.executor

    from . import children

    monkeypatch.setattr(worker.executor, "run_child", getattr(children, f"exhaust_then_{how.lower()}"))
    executor, services = executor_for(job_memory_limit_bytes=512 * MiB)
    job_id = put_job(services, cube_stl())
    executor.run(job_id)
    rec = services.store.get(job_id)
    assert (rec.status, rec.error_code) == ("failed", "memory_limit"), rec.error_message
    assert "512 MiB" in rec.error_message


def test_child_crashing_far_below_its_limit_is_still_worker_crash(executor_for, monkeypatch):
    import worker.executor

    from . import children

    monkeypatch.setattr(worker.executor, "run_child", children.crash_at_once)
    executor, services = executor_for(job_memory_limit_bytes=4096 * MiB)
    job_id = put_job(services, cube_stl())
    executor.run(job_id)
    rec = services.store.get(job_id)
    assert (rec.status, rec.error_code) == ("failed", "worker_crash") and "SIGSEGV" in rec.error_message


def test_consumer_stop_hands_jobs_back_and_honours_graceful(monkeypatch):
    import signal

    from huey import MemoryHuey
    from huey.consumer import Consumer

    from worker.main import _Consumer

    calls: list[object] = []

    class Executor:
        def shutdown(self) -> None:
            calls.append("shutdown")

    monkeypatch.setattr(Consumer, "stop", lambda self, graceful=False: calls.append(graceful))
    consumer = _Consumer(MemoryHuey(), Executor(), workers=1, worker_type="thread")
    consumer.stop(graceful=False)
    consumer.stop(graceful=True)
    assert calls == ["shutdown", False, "shutdown", True]
    assert consumer._signal_actions[signal.SIGTERM] == (False, True)  # docker stop waits for the hand-back
