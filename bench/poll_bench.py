"""Poll benchmark: what a dashboard's polling costs when nothing changes.

    python bench/poll_bench.py                    # starts `printprep api` in a temp dir
    python bench/poll_bench.py --url http://127.0.0.1:8000 [--key KEY]

One job is submitted and left queued (no worker runs: it never changes); then ``--polls``
GETs of ``/v1/jobs/{id}`` with ``If-None-Match`` set to its ETag, one after the other on one
keep-alive connection, each timed from send to the end of the response. Every answer must be
304 with no body. Prints p50 / p95 / p99 / max, and the same for the list (``/v1/jobs`` with
its ETag) and, for comparison, for plain 200 GETs of the job; with the API spawned here, also the
API process's CPU time per request (user + system, from /proc: what a poll costs the server,
whatever else the machine runs). Results: bench/README.md, "Polling".
"""

from __future__ import annotations

import argparse
import os
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import httpx
import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
from tests.meshes import cracked_cube_stl  # noqa: E402


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def cpu_seconds(pid: int | None) -> float:
    """User + system CPU seconds of a process so far (0 when unknown)."""
    if pid is None:
        return 0.0
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


@contextmanager
def spawned_api() -> Iterator[tuple[str, int]]:
    """``printprep api`` (the HTTP API alone: no worker, so the job stays as it is) in a temp dir."""
    with tempfile.TemporaryDirectory(prefix="printprep-poll-") as tmp:
        port = free_port()
        with open(Path(tmp) / "api.log", "wb") as log:
            proc = subprocess.Popen([sys.executable, "-m", "worker.cli", "api", "--port", str(port),
                                     "--data-dir", str(Path(tmp) / "data")], cwd=REPO, stdout=log,
                                    stderr=subprocess.STDOUT)
            url = f"http://127.0.0.1:{port}"
            try:
                deadline = time.monotonic() + 60
                while True:
                    try:
                        if httpx.get(f"{url}/healthz", timeout=1).status_code == 200:
                            break
                    except httpx.HTTPError:
                        pass
                    if proc.poll() is not None or time.monotonic() > deadline:
                        raise SystemExit(f"printprep api did not start:\n{(Path(tmp) / 'api.log').read_text()}")
                    time.sleep(0.1)
                yield url, proc.pid
            finally:
                proc.terminate()
                proc.wait(10)


def timed(client: httpx.Client, path: str, polls: int, etag: str | None, expect: int) -> np.ndarray:
    headers = {"If-None-Match": etag} if etag else {}
    seconds = np.empty(polls)
    for i in range(polls):
        t0 = time.perf_counter()
        r = client.get(path, headers=headers)
        seconds[i] = time.perf_counter() - t0
        if r.status_code != expect or (expect == 304 and r.content):
            raise SystemExit(f"poll {i} of {path}: {r.status_code} with {len(r.content)} bytes, expected {expect}")
    return seconds


def summary(name: str, seconds: np.ndarray, cpu: float) -> str:
    ms = seconds * 1000
    p50, p95, p99 = np.percentile(ms, [50, 95, 99])
    line = f"{name:<32} n={len(ms):>5}  p50 {p50:6.2f} ms  p95 {p95:6.2f} ms  p99 {p99:6.2f} ms  max {ms.max():6.2f} ms"
    return line + (f"  server CPU {cpu / len(ms) * 1000:.2f} ms/request" if cpu else "")


def run(url: str, polls: int, key: str | None, pid: int | None = None) -> None:
    headers = {"X-API-Key": key} if key else {}
    with httpx.Client(base_url=url, headers=headers, timeout=30) as client:
        r = client.post("/v1/jobs?mode=analyze", content=cracked_cube_stl(), headers={"Content-Type": "model/stl"})
        r.raise_for_status()
        job = f"/v1/jobs/{r.json()['id']}"
        etag = client.get(job).headers["etag"]
        list_etag = client.get("/v1/jobs").headers["etag"]
        timed(client, job, 50, etag, 304)  # warm the connection and the API's caches
        # interleaved rounds, so that a change in the machine's load hits every series alike
        cases = {"GET job, If-None-Match → 304": (job, etag, 304),
                 "GET list, If-None-Match → 304": ("/v1/jobs", list_etag, 304),
                 "GET job, no ETag → 200": (job, None, 200)}
        series: dict[str, list[np.ndarray]] = {name: [] for name in cases}
        cpu = dict.fromkeys(cases, 0.0)
        rounds = 10
        for _ in range(rounds):
            for name, (path, tag, status) in cases.items():
                c0 = cpu_seconds(pid)
                series[name].append(timed(client, path, polls // rounds, tag, status))
                cpu[name] += cpu_seconds(pid) - c0
        results = [summary(name, np.concatenate(parts), cpu[name]) for name, parts in series.items()]
        client.delete(job)
    print(f"{polls} sequential polls on one keep-alive connection to {url} (load average "
          f"{os.getloadavg()[0]:.1f}):")
    for line in results:
        print("  " + line)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--url", help="a running printprep (default: start `printprep api` in a temp dir)")
    p.add_argument("--key", help="API key, when the server wants one")
    p.add_argument("--polls", type=int, default=1000)
    args = p.parse_args(argv)
    if args.url:
        run(args.url, args.polls, args.key)
    else:
        with spawned_api() as (url, pid):
            run(url, args.polls, args.key, pid)


if __name__ == "__main__":
    main()
