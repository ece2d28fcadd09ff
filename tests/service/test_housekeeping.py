"""The reaper's other rounds (issue 12): retention, worker liveness; and queue messages as JSON."""

from __future__ import annotations

import json
import pickle
import time

import pytest

from app.core.jobs import Outcome
from app.core.queue import JsonSerializer, build_huey
from app.core.views import JobView
from tests.meshes import cube_stl

from .test_executor import executor_for, put_job  # noqa: F401  (executor_for is a fixture)


def _finish(services, job_id: str) -> None:
    rec = services.store.claim(job_id, worker="w", lease_s=30)
    assert services.store.finish(job_id, rec.lease_token, Outcome("succeeded"))


def test_finished_jobs_expire_after_the_retention_and_are_swept_with_their_files(executor_for):  # noqa: F811
    executor, services = executor_for(retention_s=60.0)
    old, fresh, queued = (put_job(services, cube_stl()) for _ in range(3))
    _finish(services, old)
    _finish(services, fresh)
    rec = services.store.get(old)
    view = JobView.from_record(rec)
    assert view.expires_at is not None and view.expires_at.timestamp() == pytest.approx(rec.finished_at + 60.0)
    assert JobView.from_record(services.store.get(queued)).expires_at is None
    executor.housekeep(now=time.time() + 30)  # within the retention: nothing goes
    assert services.store.get(old) is not None
    executor.housekeep(now=time.time() + 61)
    assert services.store.get(old) is None and services.store.get(fresh) is None
    assert not services.blobs.job_dir(old).exists()
    assert services.store.get(queued) is not None  # never a job that has not finished
    assert services.store.stored_bytes() == len(cube_stl())


def test_housekeeping_beats_the_workers_liveness(executor_for):  # noqa: F811
    executor, services = executor_for()
    assert services.store.workers_seen(time.time() - 2.0) == 0
    executor.housekeep()
    assert services.store.workers_seen(time.time() - 2.0) == 1
    services.store.forget_worker(executor.worker_id)
    assert services.store.workers_seen(0) == 0


def test_queue_messages_are_json_and_pickles_are_refused(tmp_path):
    huey = build_huey(None, "t", tmp_path)
    from app.core.queue import HueyJobQueue

    queue = HueyJobQueue(huey, handler=lambda job_id: None, callback_handler=lambda job_id: None)
    queue.enqueue("job-1")
    queue.enqueue_callback("job-2", 5.0)
    raw = [huey.storage.dequeue(), huey.storage.dequeue()]
    messages = [json.loads(r) for r in raw]
    assert [m["args"] for m in messages] == [["job-1"], ["job-2"]]
    assert "__datetime__" in json.dumps(messages[1]["eta"])
    task = huey.deserialize_task(raw[1])
    assert task.args == ("job-2",) and task.eta is not None
    with pytest.raises(ValueError):  # json.JSONDecodeError: a pickle is never unpickled
        JsonSerializer().deserialize(pickle.dumps({"evil": 1}))


def test_a_queued_job_whose_message_died_with_its_worker_is_enqueued_again(executor_for):  # noqa: F811
    """Huey has no acknowledgements: a worker killed between the dequeue and the claim takes the
    message with it and leaves the job queued, attempts 0 (found by bench/soak.py)."""
    executor, services = executor_for()
    lost = put_job(services, cube_stl())  # a record, no message: as after such a death
    waiting = put_job(services, cube_stl())
    services.queue.enqueue(waiting)
    later = time.time() + services.settings.lease_s + 1
    assert executor.rescue_lost_messages(now=time.time()) == []  # too recent to judge
    assert executor.rescue_lost_messages(now=later) == [lost]
    assert services.queue.pending_job_ids() == {lost, waiting}
    assert executor.rescue_lost_messages(now=later) == []  # its message is there now
    executor.run(lost)
    assert services.store.get(lost).status == "succeeded"
