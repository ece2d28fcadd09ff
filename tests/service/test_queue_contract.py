"""The JobQueue contract on SqliteHuey (data dir) and RedisHuey (own huey name = key prefix)."""

from __future__ import annotations

import uuid
from collections.abc import Callable, Iterator

import pytest

from app.core.queue import HueyJobQueue, build_huey


@pytest.fixture(params=["sqlite", "redis"])
def make_queue(request, tmp_path) -> Iterator[Callable[..., HueyJobQueue]]:
    url, name = (None, "printprep") if request.param == "sqlite" else request.getfixturevalue("redis_queue")
    made: list[HueyJobQueue] = []

    def make(handler=None, suffix: str = "") -> HueyJobQueue:
        q = HueyJobQueue(build_huey(url, name + suffix, tmp_path), handler)
        made.append(q)
        return q

    yield make
    for q in made:
        q.huey.flush()
        q.close()


def drain(queue: HueyJobQueue) -> int:
    """Run every waiting message as a worker thread would; return how many ran."""
    ran = 0
    while (task := queue.huey.dequeue()) is not None:
        queue.huey.execute(task)
        ran += 1
    return ran


def test_enqueued_ids_reach_the_handler_in_order(make_queue):
    seen: list[str] = []
    producer, consumer = make_queue(), make_queue(handler=seen.append)
    ids = [str(uuid.uuid4()) for _ in range(5)]
    for job_id in ids:
        producer.enqueue(job_id)
    assert producer.pending() == consumer.pending() == 5
    assert drain(consumer) == 5
    assert seen == ids and producer.pending() == 0


def test_messages_outlive_the_process_that_enqueued_them(make_queue):
    first = make_queue()
    first.enqueue("job-1")
    first.close()
    seen: list[str] = []
    assert drain(make_queue(handler=seen.append)) == 1 and seen == ["job-1"]


def test_queues_with_other_names_are_isolated(make_queue):
    mine, theirs = make_queue(), make_queue(suffix="_other")
    mine.enqueue("a")
    assert (mine.pending(), theirs.pending()) == (1, 0)


def test_ping_answers(make_queue):
    make_queue().ping()
