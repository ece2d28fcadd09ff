"""Service benchmark: drive a running printprep over loopback with concurrent uploads.

    python bench/service_bench.py --spawn                 # start `printprep serve` in a temp dir
    python bench/service_bench.py --url http://127.0.0.1:8000

Two loads at once, as a print farm would put them on the service:

1. **throughput** — ``--clients`` clients each submit corpus files (``../shared/corpus``
   when present, else generated cracked tori) and poll each job to its end before the
   next: jobs per minute, p50/p99 end-to-end time (submit → finished);
2. **submit latency** — once a worker is busy with those, ``--submitters`` clients (each its
   own process) upload a ``--size-mb`` file ``--uploads`` times each: p50/p99 of the time to
   the 202. These jobs are canceled right away, so they never take the worker from the
   throughput load, and deleted after the timing.

The issue's target: submit p99 < 100 ms for a 10 MB upload with 4 concurrent clients
while a worker is busy. Results, and what they led to: bench/README.md, "Service benchmark".
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import httpx
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import meshes  # noqa: E402  (bench/meshes.py: generated tori)

REPO = Path(__file__).resolve().parents[1]
DEFAULT_CORPUS = REPO.parent / "shared" / "corpus"
STL = {"Content-Type": "model/stl"}


def percentile(values: list[float], q: float) -> float:
    """Nearest-rank percentile (q in 0–100) of a non-empty sample."""
    ordered = sorted(values)
    rank = max(1, int(np.ceil(q / 100 * len(ordered))))
    return ordered[rank - 1]


def load_corpus(root: Path, limit: int) -> list[tuple[str, bytes]]:
    """Corpus STLs (synthetic, cad, real), else generated cracked tori (bench/meshes.py)."""
    files = sorted(root.glob("synthetic/*/case.stl")) + sorted(root.glob("cad/*/case.stl")) + sorted(
        root.glob("real/*.stl"))
    if not files:
        cuts = [(cu, cv) for cu in range(2, 12) for cv in (1, 2, 3)][:limit]
        files = [meshes.cracked_torus(cu, cv, nu=120, nv=48).path for cu, cv in cuts]
    return [(p.parent.name if p.name == "case.stl" else p.stem, p.read_bytes()) for p in files[:limit]]


def big_upload(size_mb: float) -> bytes:
    """A clean torus of about ``size_mb`` MB as binary STL (50 bytes a triangle)."""
    return meshes.clean_torus_triangles(int(size_mb * 1e6 / 50)).path.read_bytes()


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process so far (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def api_cpu_seconds(serve_pid: int) -> float:
    """CPU time of the API: the ``serve`` process and the API processes it spawned (its
    children but the worker)."""
    total = cpu_seconds(serve_pid)
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            ppid = int(stat.read_text().rsplit(")", 1)[1].split()[1])
            if ppid == serve_pid and b"worker.cli\0worker" not in (stat.parent / "cmdline").read_bytes():
                total += cpu_seconds(int(stat.parent.name))
        except (OSError, ValueError, IndexError):  # the process ended meanwhile
            pass
    return total


@contextmanager
def spawned_service(workers: int, extra_env: dict[str, str]) -> Iterator[tuple[str, int | None]]:
    port = free_port()
    with tempfile.TemporaryDirectory(prefix="printprep-bench-") as tmp:
        env = {**os.environ, **extra_env, "PYTHONPATH": str(REPO), "PRINTPREP_LOG_LEVEL": "warning"}
        log = open(Path(tmp) / "serve.log", "wb")  # noqa: SIM115
        proc = subprocess.Popen([sys.executable, "-m", "worker.cli", "serve", "--port", str(port), "--data-dir",
                                 str(Path(tmp) / "data"), "--workers", str(workers)], env=env, cwd=REPO,
                                stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        url = f"http://127.0.0.1:{port}"
        try:
            deadline = time.monotonic() + 120
            while True:
                try:
                    if httpx.get(url + "/readyz", timeout=2).status_code == 200:
                        break
                except httpx.HTTPError:
                    pass
                if proc.poll() is not None or time.monotonic() > deadline:
                    raise SystemExit(f"printprep serve did not start:\n{(Path(tmp) / 'serve.log').read_text()}")
                time.sleep(0.1)
            yield url, proc.pid  # `serve` runs the API in this process (the worker is its child)
        finally:
            proc.terminate()
            try:
                proc.wait(20)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, 9)
            log.close()


class Throughput:
    """Clients that submit corpus files one after another, each polled to its end."""

    def __init__(self, url: str, corpus: list[tuple[str, bytes]], clients: int, mode: str, poll_s: float):
        self.url, self.corpus, self.clients, self.mode, self.poll_s = url, corpus, clients, mode, poll_s
        self.e2e: list[float] = []
        self.outcomes: dict[str, int] = {}
        self.failures: list[str] = []
        self._next = 0
        self._lock = threading.Lock()
        self.started = self.finished = 0.0

    def _take(self) -> tuple[str, bytes] | None:
        with self._lock:
            if self._next >= len(self.corpus):
                return None
            self._next += 1
            return self.corpus[self._next - 1]

    def _client(self) -> None:
        with httpx.Client(base_url=self.url, timeout=120) as c:
            while (item := self._take()) is not None:
                name, body = item
                t0 = time.perf_counter()
                r = c.post("/v1/jobs", params={"mode": self.mode}, content=body, headers=STL)
                if r.status_code != 202:
                    with self._lock:
                        self.outcomes[f"http_{r.status_code}"] = self.outcomes.get(f"http_{r.status_code}", 0) + 1
                    continue
                job_id = r.json()["id"]
                while (view := c.get(f"/v1/jobs/{job_id}").json())["status"] in ("queued", "running"):
                    time.sleep(self.poll_s)
                with self._lock:
                    self.e2e.append(time.perf_counter() - t0)
                    key = view["status"] if not view["error"] else f"{view['status']}:{view['error']['code']}"
                    self.outcomes[key] = self.outcomes.get(key, 0) + 1
                    if view["status"] != "succeeded":
                        self.failures.append(f"{name}: {key}: {(view['error'] or {}).get('message', '')[:200]}")
                c.delete(f"/v1/jobs/{job_id}")

    def run(self) -> threading.Thread:
        threads = [threading.Thread(target=self._client, daemon=True) for _ in range(self.clients)]

        def all_of_them() -> None:
            self.started = time.perf_counter()
            for t in threads:
                t.start()
            for t in threads:
                t.join()
            self.finished = time.perf_counter()

        runner = threading.Thread(target=all_of_them, daemon=True)
        runner.start()
        return runner


def _submitter(url: str, body_path: str, uploads: int, start_at: float, out) -> None:  # type: ignore[no-untyped-def]
    """One large-upload client (its own process, as real clients are): time each POST to its 202."""
    body = Path(body_path).read_bytes()
    latencies, errors, jobs = [], [], []
    with httpx.Client(base_url=url, timeout=60) as c:
        c.get("/healthz")  # connection up before timing
        time.sleep(max(0.0, start_at - time.time()))
        for _ in range(uploads):
            t0 = time.perf_counter()
            r = c.post("/v1/jobs", params={"mode": "analyze"}, content=body, headers=STL)
            elapsed = time.perf_counter() - t0
            if r.status_code == 202:
                latencies.append(elapsed)
                jobs.append(r.json()["id"])
                c.delete(f"/v1/jobs/{jobs[-1]}")  # canceled at once: these never take the worker
            else:
                errors.append(f"HTTP {r.status_code}: {r.text[:100]}")
        for job in jobs:  # deleted (with their files) once the timing is over
            c.delete(f"/v1/jobs/{job}")
    out.put((latencies, errors))


def submit_latency(url: str, body: bytes, submitters: int, uploads: int) -> tuple[list[float], list[str]]:
    ctx = multiprocessing.get_context("spawn")
    out = ctx.Queue()
    with tempfile.NamedTemporaryFile(suffix=".stl") as fh:
        fh.write(body)
        fh.flush()
        start_at = time.time() + 3.0  # every submitter process started and connected by then
        procs = [ctx.Process(target=_submitter, args=(url, fh.name, uploads, start_at, out))
                 for _ in range(submitters)]
        for p in procs:
            p.start()
        results = [out.get() for _ in procs]
        for p in procs:
            p.join()
    latencies = [x for lat, _ in results for x in lat]
    errors = [e for _, err in results for e in err]
    return latencies, errors


def wait_busy(url: str, timeout: float = 120) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if httpx.get(url + "/v1/jobs", params={"status": "running", "limit": 1}).json()["items"]:
            return True
        time.sleep(0.05)
    return False


def ms(seconds: float) -> str:
    return f"{seconds * 1000:.0f} ms"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    where = p.add_mutually_exclusive_group()
    where.add_argument("--url", default="http://127.0.0.1:8000", help="a running service (default %(default)s)")
    where.add_argument("--spawn", action="store_true", help="start `printprep serve` in a temp dir for the run")
    p.add_argument("--workers", type=int, default=1, help="with --spawn: jobs run at a time (default 1)")
    p.add_argument("--corpus", type=Path, default=DEFAULT_CORPUS, help="corpus dir (default ../shared/corpus)")
    p.add_argument("--jobs", type=int, default=40, help="corpus jobs of the throughput load (default 40)")
    p.add_argument("--clients", type=int, default=2, help="throughput clients (default 2)")
    p.add_argument("--mode", choices=["repair", "analyze"], default="repair")
    p.add_argument("--poll", type=float, default=0.25, help="throughput clients' polling interval, s (default 0.25)")
    p.add_argument("--submitters", type=int, default=4, help="concurrent large-upload clients (default 4)")
    p.add_argument("--uploads", type=int, default=25, help="large uploads per submitter (default 25)")
    p.add_argument("--size-mb", type=float, default=10.0, help="large upload size, MB (default 10)")
    p.add_argument("--env", action="append", default=[], metavar="NAME=VALUE",
                   help="with --spawn: a setting for the service, e.g. PRINTPREP_API_PROCESSES=2 (repeatable)")
    p.add_argument("--wait-quiet", type=float, default=0, metavar="S",
                   help="first wait up to S seconds for the 1-minute load average to fall below 1")
    args = p.parse_args(argv)
    if args.wait_quiet:
        deadline = time.monotonic() + args.wait_quiet
        while os.getloadavg()[0] >= 1.0 and time.monotonic() < deadline:
            time.sleep(5)
    load_before = os.getloadavg()[0]

    corpus = load_corpus(args.corpus, args.jobs)
    big = big_upload(args.size_mb)
    service_env = dict(item.split("=", 1) for item in args.env)
    context = spawned_service(args.workers, service_env) if args.spawn else _existing(args.url)
    with context as (url, api_pid):
        print(f"printprep service benchmark: {url}, {os.cpu_count()} CPUs"
              + (f", spawned with {args.workers} worker slot(s)" if args.spawn else "")
              + "".join(f", {k}={v}" for k, v in service_env.items()))
        print(f"corpus: {len(corpus)} files, {sum(len(b) for _, b in corpus) / 1e6:.1f} MB "
              f"({'from ' + str(args.corpus) if args.corpus.exists() else 'generated cracked tori'}), "
              f"mode={args.mode}, {args.clients} clients")
        load = Throughput(url, corpus, args.clients, args.mode, args.poll)
        runner = load.run()
        busy = wait_busy(url)
        api_cpu = api_cpu_seconds(api_pid) if api_pid else None
        latencies, errors = submit_latency(url, big, args.submitters, args.uploads)
        if api_pid and api_cpu is not None:
            api_cpu = (api_cpu_seconds(api_pid) - api_cpu) / max(len(latencies), 1)  # incl. polls meanwhile
        still_busy = runner.is_alive()
        runner.join()

    print(f"machine load average (1 min): {load_before:.2f} at start, {os.getloadavg()[0]:.2f} at end")
    elapsed = load.finished - load.started
    done = len(load.e2e)
    print(f"throughput: {done / elapsed * 60:.1f} jobs/min ({done} jobs in {elapsed:.1f} s; "
          + ", ".join(f"{k} {v}" for k, v in sorted(load.outcomes.items())) + ")")
    if load.e2e:
        print(f"end-to-end: p50 {statistics.median(load.e2e):.2f} s, p99 {percentile(load.e2e, 99):.2f} s, "
              f"max {max(load.e2e):.2f} s")
    if latencies:
        p99 = percentile(latencies, 99)
        print(f"submit {len(big) / 1e6:.1f} MB x {len(latencies)} ({args.submitters} concurrent clients, worker "
              f"{'busy' if busy and still_busy else 'NOT busy throughout'}): p50 {ms(statistics.median(latencies))}, "
              f"p99 {ms(p99)}, max {ms(max(latencies))}  [target p99 < 100 ms: {'met' if p99 < 0.1 else 'MISSED'}]")
        if api_cpu is not None:
            print(f"API CPU per large upload (with its cancel and delete, and the polls meanwhile): {ms(api_cpu)}")
    for line in errors[:5] + load.failures[:10]:
        print("  " + line)
    return 0 if latencies and not errors else 1


@contextmanager
def _existing(url: str) -> Iterator[tuple[str, int | None]]:
    httpx.get(url + "/readyz", timeout=5).raise_for_status()
    yield url, None


if __name__ == "__main__":
    sys.exit(main())
