"""Callbacks (issue 12, findings 1 and 2): the address policy, one bounded attempt, Standard
Webhooks signatures, and delivery by the queue exactly once across a worker restart.

Real connections go to 127.0.0.0/8 only (allow-listed in the test settings); private,
link-local and metadata addresses are checked against the policy with a stubbed resolver,
and no connection is attempted to them.
"""

from __future__ import annotations

import json
import random
import socket
import threading
import time
from collections.abc import Iterator
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import pytest
from standardwebhooks import Webhook

from app.core.settings import Settings
from app.main import create_services
from tests.meshes import cube_stl
from worker.address_policy import AddressPolicy, AddressRefused, system_resolver
from worker.callbacks import CallbackDelivery, backoff_s, parse_retry_after, post_once, webhook_secret

from .conftest import Service, wait_for_job, wait_until
from .test_executor import put_job

SECRET = "whsec_" + "MfKQ9r8GKYqrTwjUPD8ILPZIo2LaLaSw"
LOOPBACK = AddressPolicy.from_entries(["127.0.0.0/8"])


def stub(*addresses: str):
    calls: list[str] = []

    def resolve(host: str, port: int) -> list[str]:
        calls.append(host)
        return list(addresses)

    resolve.calls = calls  # type: ignore[attr-defined]
    return resolve


# --- the address policy -------------------------------------------------------------------------

@pytest.mark.parametrize("address", [
    "127.0.0.1", "127.1.2.3", "::1", "10.1.2.3", "172.16.0.1", "192.168.1.1", "169.254.169.254", "169.254.1.1",
    "fd00:ec2::254", "fe80::1", "fc00::1", "0.0.0.0", "::", "224.0.0.1", "ff02::1", "240.0.0.1", "100.64.0.1",
    "::ffff:127.0.0.1", "::ffff:10.0.0.1", "192.0.2.1",
])
def test_policy_refuses_internal_addresses(address):
    with pytest.raises(AddressRefused, match="refused by address policy"):
        AddressPolicy().resolve("hook.example", 80, stub(address))


def test_policy_permits_public_addresses_and_refuses_a_host_with_any_internal_one():
    assert AddressPolicy().resolve("hook.example", 443, stub("93.184.216.34")).address == "93.184.216.34"
    with pytest.raises(AddressRefused):
        AddressPolicy().resolve("hook.example", 443, stub("93.184.216.34", "10.0.0.5"))


def test_policy_allow_list_names_cidrs_addresses_and_hosts():
    policy = AddressPolicy.from_entries(["10.0.0.0/8", "169.254.169.254", "hooks.internal"])
    assert policy.resolve("a", 80, stub("10.9.8.7")).address == "10.9.8.7"
    assert policy.resolve("a", 80, stub("169.254.169.254")).address == "169.254.169.254"
    assert policy.resolve("hooks.internal", 80, stub("192.168.0.9")).address == "192.168.0.9"
    with pytest.raises(AddressRefused):
        policy.resolve("a", 80, stub("192.168.0.9"))


@pytest.mark.parametrize("spelling", ["2130706433", "0x7f000001", "0177.0.0.1", "127.1"])
def test_numeric_ipv4_spellings_are_normalised_by_the_resolver_and_refused(spelling):
    assert system_resolver(spelling, 80)[0] == "127.0.0.1"
    with pytest.raises(AddressRefused):
        AddressPolicy().resolve(spelling, 80)


def test_refused_targets_are_never_connected_to(monkeypatch):
    def no_connect(*args, **kwargs):
        raise AssertionError("a refused address was connected to")

    monkeypatch.setattr(socket, "create_connection", no_connect)
    for address in ("169.254.169.254", "10.0.0.1", "192.168.1.1", "fd00:ec2::254"):
        attempt = post_once("http://metadata.example/latest", b"{}", {}, policy=AddressPolicy(), deadline_s=1,
                            max_body_bytes=1024, resolver=stub(address))
        assert (attempt.delivered, attempt.error) == (False, "refused by address policy")


# --- one attempt against a local receiver -----------------------------------------------------

class Receiver:
    """A webhook receiver on 127.0.0.1 that verifies each request with standardwebhooks."""

    def __init__(self, secret: str = SECRET, statuses: tuple[int, ...] = (204,), retry_after: str | None = None):
        self.webhook = Webhook(secret)
        self.requests: list[dict] = []
        self.verified: list[tuple[str, dict]] = []
        self.statuses = list(statuses)
        outer = self

        class Handler(BaseHTTPRequestHandler):
            def do_POST(self):  # noqa: N802
                body = self.rfile.read(int(self.headers["Content-Length"]))
                headers = {k: v for k, v in self.headers.items()}
                outer.requests.append(headers)
                payload = outer.webhook.verify(body, headers)  # raises on a bad signature
                status = outer.statuses.pop(0) if len(outer.statuses) > 1 else outer.statuses[0]
                if 200 <= status < 300:
                    outer.verified.append((headers["webhook-id"], payload))
                self.send_response(status)
                if retry_after and status == 503:
                    self.send_header("Retry-After", retry_after)
                self.send_header("Content-Length", "0")
                self.end_headers()

            def log_message(self, *args):
                pass

        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.server.server_port}/hook"
        threading.Thread(target=self.server.serve_forever, daemon=True).start()

    def close(self) -> None:
        self.server.shutdown()
        self.server.server_close()


@pytest.fixture
def receiver() -> Iterator[Receiver]:
    r = Receiver()
    yield r
    r.close()


def _raw_server(serve) -> Iterator[tuple[int, dict]]:
    """A socket server on 127.0.0.1 whose one connection ``serve(conn, stats)`` handles."""
    listener = socket.create_server(("127.0.0.1", 0))
    stats: dict = {"sent": 0}

    def run() -> None:
        conn, _ = listener.accept()
        conn.recv(65536)
        try:
            serve(conn, stats)
        except OSError:
            stats["cut"] = True
        finally:
            conn.close()

    threading.Thread(target=run, daemon=True).start()
    yield listener.getsockname()[1], stats
    listener.close()


@pytest.fixture
def trickler() -> Iterator[tuple[int, dict]]:
    def serve(conn, stats):
        conn.sendall(b"HTTP/1.1 200 OK\r\n")
        for _ in range(100):  # a header byte every 0.2 s: no read ever waits past its timeout
            conn.sendall(b"X")
            time.sleep(0.2)

    yield from _raw_server(serve)


@pytest.fixture
def flooder() -> Iterator[tuple[int, dict]]:
    def serve(conn, stats):
        conn.sendall(b"HTTP/1.1 200 OK\r\nContent-Length: 1610612736\r\n\r\n")  # 1.5 GiB announced
        block = b"\0" * 65536
        while stats["sent"] < 1610612736:
            conn.sendall(block)
            stats["sent"] += len(block)

    yield from _raw_server(serve)


def test_an_attempt_is_signed_per_standard_webhooks_and_pinned_to_the_checked_address(receiver, tmp_path):
    delivery = CallbackDelivery(Settings(data_dir=tmp_path, webhook_secret=SECRET), None, None)  # type: ignore[arg-type]
    body = b'{"id": "job-1", "status": "succeeded"}'
    resolve = stub("127.0.0.1")
    url = receiver.url.replace("127.0.0.1", "hooks.test")  # a name only the stub resolves
    attempt = post_once(url, body, delivery.signed_headers("job-1", body), policy=LOOPBACK, deadline_s=5,
                        max_body_bytes=1024, resolver=resolve)
    assert attempt.delivered, attempt
    assert resolve.calls == ["hooks.test"]  # resolved once, then connected to that address
    (headers,) = receiver.requests
    assert headers["Host"].startswith("hooks.test:") and headers["webhook-id"] == "job-1"
    assert receiver.verified == [("job-1", {"id": "job-1", "status": "succeeded"})]


def test_a_trickling_receiver_is_cut_off_by_the_total_deadline(trickler):
    port, _ = trickler
    started = time.monotonic()
    attempt = post_once(f"http://127.0.0.1:{port}/", b"{}", {}, policy=LOOPBACK, deadline_s=1.0,
                        max_body_bytes=65536)
    assert time.monotonic() - started < 2.5
    assert (attempt.delivered, attempt.error) == (False, "timed out")


def test_a_huge_response_body_is_read_only_up_to_the_cap(flooder):
    port, stats = flooder
    started = time.monotonic()
    attempt = post_once(f"http://127.0.0.1:{port}/", b"{}", {}, policy=LOOPBACK, deadline_s=10,
                        max_body_bytes=65536)
    assert attempt.delivered and time.monotonic() - started < 5
    wait_until(lambda: stats.get("cut"), 10, "the receiver to see the connection closed")
    assert stats["sent"] < 64 * 1024 * 1024  # socket buffers, not the 1.5 GiB


def test_errors_carry_no_network_detail():
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    attempt = post_once(f"http://127.0.0.1:{port}/", b"{}", {}, policy=LOOPBACK, deadline_s=2, max_body_bytes=1)
    assert attempt.error == "connection failed"
    assert post_once("http://no-such-host.invalid/", b"{}", {}, policy=LOOPBACK, deadline_s=2,
                     max_body_bytes=1).error == "connection failed"


def test_retry_after_and_jittered_backoff():
    assert parse_retry_after("7") == 7.0
    assert parse_retry_after("Wed, 21 Oct 2015 07:28:00 GMT", now=1445412470.0) == pytest.approx(10.0)
    assert parse_retry_after("soon") is None
    s = Settings(callback_backoff_s=2.0)
    delays = [backoff_s(s, 3, random.Random(seed)) for seed in range(20)]
    assert all(4.0 <= d <= 12.0 for d in delays) and len(set(delays)) == 20


def test_the_webhook_secret_is_generated_once_and_kept(tmp_path):
    s = Settings(data_dir=tmp_path)
    first = webhook_secret(s)
    assert first.startswith("whsec_") and webhook_secret(s) == first
    assert (tmp_path / "webhook_secret").stat().st_mode & 0o777 == 0o600
    Webhook(first)  # a valid secret for the reference implementation


# --- delivery as a queued task ----------------------------------------------------------------

class _Queue:
    def __init__(self) -> None:
        self.scheduled: list[tuple[str, float]] = []

    def enqueue_callback(self, job_id: str, delay_s: float = 0.0) -> None:
        self.scheduled.append((job_id, delay_s))


def _finished_job(services, url: str) -> str:
    job_id = put_job(services, cube_stl(), mode="analyze", callback_url=url)
    rec = services.store.claim(job_id, worker="w", lease_s=30)
    from app.core.jobs import Outcome

    assert services.store.finish(job_id, rec.lease_token, Outcome("succeeded"))
    return job_id


def test_a_failed_attempt_honours_retry_after_and_a_duplicate_message_does_nothing(tmp_path):
    r = Receiver(statuses=(503, 204), retry_after="3")
    try:
        settings = Settings(data_dir=tmp_path / "data", webhook_secret=SECRET, callback_allow=["127.0.0.0/8"],
                            callback_backoff_s=0.01)
        services = create_services(settings)
        queue = _Queue()
        delivery = CallbackDelivery(settings, services.store, queue)
        job_id = _finished_job(services, r.url)
        assert not delivery.deliver(job_id)
        rec = services.store.get(job_id)
        assert (rec.callback_status, rec.callback_attempts, rec.callback_error) == ("pending", 1, "HTTP 503")
        assert queue.scheduled == [(job_id, pytest.approx(3.0, abs=0.1))]
        assert rec.callback_next_at - time.time() > 2.5
        from app.core.views import JobView

        assert JobView.from_record(rec).callback.next_attempt_at is not None
        assert not delivery.deliver(job_id)  # early or duplicate: not due, nothing sent
        assert len(r.requests) == 1
        services.store.set_callback(job_id, status="pending", attempts=1, error="HTTP 503", next_at=time.time())
        assert delivery.deliver(job_id) and not delivery.deliver(job_id)
        assert services.store.get(job_id).callback_status == "delivered" and len(r.requests) == 2
    finally:
        r.close()


def test_userinfo_in_a_callback_url_is_refused_at_submit(client):
    r = client.post("/v1/jobs?callback_url=http://user:pass@127.0.0.1:9/hook", content=cube_stl(),
                    headers={"Content-Type": "model/stl"})
    assert r.status_code == 422 and r.json()["code"] == "invalid_option" and "credentials" in r.json()["message"]
    assert "pass" not in r.json()["message"].replace("password", "")


def test_delivery_is_exactly_once_across_a_worker_killed_after_the_first_attempt(make_settings, tmp_path):
    r = Receiver(statuses=(503, 204), retry_after="2")
    settings = make_settings(webhook_secret=SECRET)
    svc = Service(settings, tmp_path)
    try:
        svc.start_api()
        first = svc.start_worker()
        svc.wait_worker_ready(first)
        import httpx

        with httpx.Client(base_url=svc.url, timeout=30) as http:
            job = http.post(f"/v1/jobs?mode=analyze&callback_url={r.url}", content=cube_stl(),
                            headers={"Content-Type": "model/stl"}).json()
            wait_for_job(http, job["id"])
            wait_until(lambda: len(r.requests) >= 1, 30, "the first attempt")
            first.kill9()  # the retry is scheduled in the queue, or its message dies with the worker
            second = svc.start_worker()
            svc.wait_worker_ready(second)
            view = wait_until(lambda: (v := http.get(f"/v1/jobs/{job['id']}").json())["callback"]["status"]
                              == "delivered" and v, 60, "delivery by the new worker")
        assert view["callback"]["attempts"] == 2 and view["callback"]["error"] is None
        time.sleep(1.0)  # nothing else arrives
        assert [vid for vid, _ in r.verified] == [job["id"]]
        assert r.verified[0][1]["status"] == "succeeded" and "worker" not in r.verified[0][1]
        assert len(r.requests) == 2
    finally:
        svc.stop()
        r.close()


def test_lost_callback_messages_are_rescued_by_the_reaper(tmp_path):
    settings = Settings(data_dir=tmp_path / "data", webhook_secret=SECRET, lease_s=1.0)
    services = create_services(settings)
    queue = _Queue()
    delivery = CallbackDelivery(settings, services.store, queue)
    job_id = _finished_job(services, "http://127.0.0.1:9/hook")
    assert delivery.rescue() == []  # just due: its message is on its way
    time.sleep(1.1)
    assert delivery.rescue() == [job_id] and queue.scheduled == [(job_id, 0.0)]
    json.dumps(queue.scheduled)
