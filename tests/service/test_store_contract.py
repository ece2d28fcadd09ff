"""The JobStore contract, written once, run against SQLite and PostgreSQL (own schema per test)."""

from __future__ import annotations

import subprocess
import sys
import threading
import time
from collections.abc import Iterator

import pytest

from app.core.jobs import STATUSES, InvalidCursor, NewJob, Outcome
from app.core.settings import Settings
from app.core.store import SqlJobStore, open_store


@pytest.fixture(params=["sqlite", "postgresql"])
def store(request, tmp_path) -> Iterator[SqlJobStore]:
    if request.param == "sqlite":
        s = open_store(Settings(data_dir=tmp_path))
    else:
        url, schema = request.getfixturevalue("pg_schema")
        s = open_store(Settings(data_dir=tmp_path, database_url=url, database_schema=schema))
    s.create_schema()
    s.create_schema()  # idempotent
    yield s
    s.dispose()


def new_job(owner: str = "", key: str | None = None, fingerprint: str = "f1", **kw) -> NewJob:
    values = dict(owner=owner, mode="repair", options={"params": {"epsilon": None}}, formats=("stl", "obj"),
                  upload_size=684, upload_sha256="ab" * 32, upload_format="stl", upload_content_type="model/stl",
                  upload_filename="part.stl", idempotency_key=key, fingerprint=fingerprint)
    values.update(kw)
    return NewJob(**values)  # type: ignore[arg-type]


def _run_in_threads(target, count: int) -> None:
    threads = [threading.Thread(target=target) for _ in range(count)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()


def test_create_then_get_roundtrips_every_field(store):
    rec, created = store.create(new_job(callback_url="http://example.test/hook"))
    assert created
    got = store.get(rec.id)
    assert got == rec
    assert (got.status, got.attempts, got.progress, got.formats) == ("queued", 0, 0.0, ("stl", "obj"))
    assert got.options == {"params": {"epsilon": None}} and got.callback_status == "pending"
    assert store.get("00000000-0000-0000-0000-000000000000") is None


def test_create_with_same_idempotency_key_returns_existing(store):
    first, created = store.create(new_job(key="k1"))
    again, created_again = store.create(new_job(key="k1", fingerprint="other"))
    assert created and not created_again and again.id == first.id and again.fingerprint == "f1"
    other_owner, created_other = store.create(new_job(owner="o2", key="k1"))
    assert created_other and other_owner.id != first.id
    assert store.create(new_job())[1] and store.create(new_job())[1]  # no key: always new


def test_create_counts_in_the_same_transaction_only_when_it_creates(store):
    counts = {("uploads_total", ""): 1, ("upload_bytes_total", ""): 684}
    _, created = store.create(new_job(key="k1"), counters=counts)
    _, created_again = store.create(new_job(key="k1"), counters=counts)  # a replay counts nothing
    assert created and not created_again
    assert store.counters() == {("uploads_total", ""): 1.0, ("upload_bytes_total", ""): 684.0}
    store.create(new_job(), counters=counts)
    assert store.counters()[("uploads_total", "")] == 2.0


def test_list_is_newest_first_with_cursor_pages(store):
    ids = [store.create(new_job())[0].id for _ in range(7)]
    store.create(new_job(owner="someone-else"))
    seen, cursor = [], None
    while True:
        page = store.list_jobs(owner="", status=None, limit=3, cursor=cursor)
        seen += [r.id for r in page.items]
        cursor = page.next_cursor
        if cursor is None:
            break
    assert seen == ids[::-1]
    with pytest.raises(InvalidCursor):
        store.list_jobs(owner="", status=None, limit=3, cursor="!!not-a-cursor")


def test_list_filters_by_status(store):
    a = store.create(new_job())[0]
    store.create(new_job())
    store.cancel(a.id)
    assert [r.id for r in store.list_jobs(owner="", status="canceled", limit=10, cursor=None).items] == [a.id]
    assert store.count_by_status() == {**dict.fromkeys(STATUSES, 0), "queued": 1, "canceled": 1}
    assert store.count_queued() == 1


def test_claim_is_exclusive_under_concurrency(store):
    rec = store.create(new_job())[0]
    wins: list[object] = []
    barrier = threading.Barrier(8)

    def claim():
        barrier.wait()
        if (got := store.claim(rec.id, worker="w", lease_s=30)) is not None:
            wins.append(got)

    _run_in_threads(claim, 8)
    assert len(wins) == 1
    got = store.get(rec.id)
    assert (got.status, got.attempts, got.lease_owner) == ("running", 1, "w")


def test_heartbeat_and_finish_need_the_current_token(store):
    rec = store.claim(store.create(new_job())[0].id, worker="w", lease_s=30)
    beat = store.heartbeat(rec.id, rec.lease_token, lease_s=30, stage="match", progress=0.4)
    assert beat.owned and not beat.cancel_requested
    assert (store.get(rec.id).stage, store.get(rec.id).progress) == ("match", 0.4)
    assert not store.heartbeat(rec.id, "wrong-token", lease_s=30).owned
    assert not store.finish(rec.id, "wrong-token", Outcome("succeeded"))
    summary = {"watertight": True}
    assert store.finish(rec.id, rec.lease_token, Outcome("succeeded", summary=summary, timings={"run": 1.5},
                                                         has_report=True))
    done = store.get(rec.id)
    assert (done.status, done.summary, done.timings, done.has_report, done.lease_token) == (
        "succeeded", summary, {"run": 1.5}, True, None)
    assert done.finished_at is not None and done.progress == 1.0
    assert not store.finish(rec.id, rec.lease_token, Outcome("failed", "x", "y"))  # once only


def test_cancel_queued_now_running_on_request(store):
    queued = store.create(new_job())[0]
    assert store.cancel(queued.id).status == "canceled"
    running = store.claim(store.create(new_job())[0].id, worker="w", lease_s=30)
    after = store.cancel(running.id)
    assert after.status == "running" and after.cancel_requested
    assert store.heartbeat(running.id, running.lease_token, lease_s=30).cancel_requested


def test_delete_only_finished_jobs(store):
    rec = store.create(new_job())[0]
    assert not store.delete(rec.id)
    store.cancel(rec.id)
    assert store.delete(rec.id) and store.get(rec.id) is None


def test_reap_requeues_expired_leases_then_fails_after_max_attempts(store):
    rec = store.create(new_job())[0]
    fresh = store.claim(store.create(new_job())[0].id, worker="alive", lease_s=60)
    for attempt in (1, 2):
        claimed = store.claim(rec.id, worker="dead", lease_s=0.01)
        assert claimed.attempts == attempt
        time.sleep(0.03)
        reaped = store.reap(max_attempts=2)
        assert [(r.job_id, r.status) for r in reaped] == [(rec.id, "queued" if attempt == 1 else "failed")]
    dead = store.get(rec.id)
    assert (dead.status, dead.error_code, dead.attempts) == ("failed", "worker_lost", 2)
    assert store.get(fresh.id).status == "running"  # an unexpired lease is left alone


def test_reap_of_cancel_requested_job_cancels(store):
    rec = store.claim(store.create(new_job())[0].id, worker="dead", lease_s=0.01)
    store.cancel(rec.id)
    time.sleep(0.03)
    assert [r.status for r in store.reap(max_attempts=3)] == ["canceled"]


def test_release_gives_job_back_without_counting_the_attempt(store):
    rec = store.claim(store.create(new_job())[0].id, worker="w", lease_s=30)
    assert store.release(rec.id, rec.lease_token)
    back = store.get(rec.id)
    assert (back.status, back.attempts, back.lease_token) == ("queued", 0, None)


def test_counters_add_up(store):
    store.add_counters({("a_total", ""): 2, ("b", 'stage="x"'): 0.5})
    store.add_counters({("a_total", ""): 3})
    assert store.counters() == {("a_total", ""): 5.0, ("b", 'stage="x"'): 0.5}


def test_finish_adds_its_counters_in_the_same_transaction_and_only_once(store):
    rec = store.create(new_job())[0]
    claimed = store.claim(rec.id, worker="w", lease_s=30)
    counters = {("printprep_jobs_finished_total", 'status="succeeded",code=""'): 1.0}
    assert not store.finish(rec.id, "wrong-token", Outcome("succeeded"), counters=counters)
    assert store.counters() == {}
    assert store.finish(rec.id, claimed.lease_token, Outcome("succeeded"), counters=counters)
    assert not store.finish(rec.id, claimed.lease_token, Outcome("succeeded"), counters=counters)
    assert store.counters() == counters  # a worker killed right after finish() counted it once


def test_callback_claims_due_callbacks_and_workers_beat(store):
    import time

    rec = store.create(new_job(callback_url="http://h/"))[0]
    claimed = store.claim(rec.id, worker="w", lease_s=30)
    assert store.claim_callback(rec.id, now=time.time(), lease_s=10) is None  # not finished: nothing due
    assert store.finish(rec.id, claimed.lease_token, Outcome("succeeded"))
    now = time.time() + 0.01
    assert store.claim_callback(rec.id, now=now, lease_s=10) is not None
    assert store.claim_callback(rec.id, now=now, lease_s=10) is None  # claimed: a duplicate finds nothing
    assert store.due_callbacks(now + 11) == [rec.id]  # its claim ran out: the reaper may rescue it
    store.beat_worker("host:1", now=now)
    assert store.workers_seen(now - 1) == 1 and store.workers_seen(now + 1) == 0


def test_callback_state_is_recorded(store):
    rec = store.create(new_job(callback_url="http://h/")) [0]
    store.set_callback(rec.id, status="failed", attempts=3, error="HTTP 500")
    got = store.get(rec.id)
    assert (got.callback_status, got.callback_attempts, got.callback_error) == ("failed", 3, "HTTP 500")


def test_ping_answers(store):
    store.ping()


def test_sqlite_reads_do_not_wait_for_another_writer(tmp_path):
    """WAL readers: polls, counts and the cancel check go on while another process writes."""
    import sqlite3

    store = open_store(Settings(data_dir=tmp_path))
    store.create_schema()
    rec, _ = store.create(new_job())
    other = sqlite3.connect(tmp_path / "jobs.sqlite3", isolation_level=None)
    other.execute("BEGIN IMMEDIATE")  # another process holds the write lock
    try:
        started = time.monotonic()
        assert store.get(rec.id) == rec
        assert store.count_by_status()["queued"] == 1 and store.count_queued() == 1
        assert [r.id for r in store.list_jobs(owner="", status=None, limit=5, cursor=None).items] == [rec.id]
        store.ping()
        assert time.monotonic() - started < 1.0  # a write would wait for the lock (busy_timeout 30 s)
    finally:
        other.execute("ROLLBACK")
        other.close()
        store.dispose()


def test_sqlite_writers_in_one_process_take_turns(tmp_path):
    store = open_store(Settings(data_dir=tmp_path))
    store.create_schema()
    barrier = threading.Barrier(8)
    errors: list[BaseException] = []

    def write() -> None:
        try:
            barrier.wait()
            for _ in range(10):
                store.create(new_job(), counters={("n_total", ""): 1})
        except BaseException as exc:  # noqa: BLE001
            errors.append(exc)

    _run_in_threads(write, 8)
    assert not errors and store.counters() == {("n_total", ""): 80.0}
    assert store.count_by_status()["queued"] == 80
    store.dispose()


def test_sqlite_event_loop_count_does_not_wait_for_the_thread_pool(tmp_path):
    """The inline depth check has its own connection: worker threads holding every pooled one
    (a burst of requests) do not stall the event loop."""
    store = open_store(Settings(data_dir=tmp_path))
    store.create_schema()
    store.create(new_job())
    held = [store.engine.connect() for _ in range(store.engine.pool.size() + store.engine.pool._max_overflow)]
    try:
        started = time.monotonic()
        assert store.count_queued(on_loop=True) == 1
        assert time.monotonic() - started < 1.0  # the shared pool would wait 30 s for a connection
    finally:
        for conn in held:
            conn.close()
        store.dispose()


def test_create_schema_lets_a_legacy_table_take_jobs_without_a_digest(store):
    """Tables made before the worker hashed uploads had upload_sha256 NOT NULL; their rows survive."""
    import sqlalchemy as sa

    from app.core.store.schema import tables

    _, legacy, _, _ = tables(store.schema)
    legacy.c.upload_sha256.nullable = False
    with store.engine.begin() as conn:
        store.jobs.drop(conn)
        legacy.create(conn)
    old, _ = store.create(new_job(key="before"))
    with pytest.raises(sa.exc.IntegrityError):
        store.create(new_job(upload_sha256=None))
    store.create_schema()
    rec, created = store.create(new_job(upload_sha256=None))
    assert created and store.get(rec.id).upload_sha256 is None
    assert store.get(old.id) == old
    again, created_again = store.create(new_job(key="before"))  # the unique key survived the rebuild
    assert not created_again and again.id == old.id
    store.set_upload_sha256(rec.id, "cd" * 32)
    store.set_upload_sha256(rec.id, "ef" * 32)  # the first digest stays
    assert store.get(rec.id).upload_sha256 == "cd" * 32


@pytest.mark.skipif(sys.platform == "win32", reason="flock")
def test_sqlite_writers_of_all_processes_queue_on_one_file_lock(tmp_path):
    """Another process (an API process, a worker) holding the write lock: a write here waits for it
    (on the lock, not in SQLite's busy handler) and then goes through."""
    s = open_store(Settings(data_dir=tmp_path))
    s.create_schema()
    assert s._lock_path == str(tmp_path.resolve() / "jobs.sqlite3.lock")
    holder = subprocess.Popen([sys.executable, "-c", (
        "import fcntl, sys, time\n"
        "f = open(sys.argv[1], 'a'); fcntl.flock(f, fcntl.LOCK_EX); print('held', flush=True); time.sleep(1.0)"),
        s._lock_path], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        started = time.monotonic()
        rec, created = s.create(new_job())
        waited = time.monotonic() - started
    finally:
        holder.wait(10)
    assert created and s.get(rec.id) == rec
    assert waited > 0.5  # the holder let go only when it exited, 1 s after taking the lock
    s.dispose()


def test_queued_without_digest_lists_only_unhashed_queued_jobs_oldest_first(store):
    first, _ = store.create(new_job(upload_sha256=None))
    store.create(new_job())  # hashed already
    canceled, _ = store.create(new_job(upload_sha256=None))
    store.cancel(canceled.id)
    last, _ = store.create(new_job(upload_sha256=None, upload_format="obj"))
    assert store.queued_without_digest(10) == [(first.id, "stl"), (last.id, "obj")]
    assert store.queued_without_digest(1) == [(first.id, "stl")]
    store.set_upload_sha256(first.id, "cd" * 32)
    assert store.queued_without_digest(10) == [(last.id, "obj")]


def test_create_then_get_roundtrips_a_csg_jobs_inputs(store):
    from app.core.jobs import InputFile

    inputs = (InputFile("a.stl", 684, "ab" * 32, "stl", "model/stl"), InputFile(None, 900, "cd" * 32, "obj", "model/obj"))
    rec, _ = store.create(new_job(mode="csg", options={"operation": "all"}, upload_size=1584, inputs=inputs))
    got = store.get(rec.id)
    assert got == rec and got.mode == "csg" and got.inputs == inputs
    assert store.get(store.create(new_job())[0].id).inputs == ()


def test_create_schema_adds_the_columns_a_table_made_before_them_lacks(store):
    """A jobs table without the columns added since (callback_next_at, stages, artifacts, inputs): its
    rows survive, read with the columns' defaults, and new jobs store them."""
    import sqlalchemy as sa

    from app.core.jobs import InputFile
    from app.core.store.schema import _ADDED_COLUMNS

    old, _ = store.create(new_job(key="before"))
    table = store.engine.dialect.identifier_preparer.format_table(store.jobs)
    with store.engine.begin() as conn:
        for name in _ADDED_COLUMNS:
            conn.execute(sa.text(f"ALTER TABLE {table} DROP COLUMN {name}"))
    store.create_schema()
    assert store.get(old.id) == old
    inputs = (InputFile("a.stl", 1, None, "stl", "model/stl"), InputFile("b.stl", 2, None, "stl", "model/stl"))
    rec, _ = store.create(new_job(mode="csg", inputs=inputs))
    assert store.get(rec.id).inputs == inputs
