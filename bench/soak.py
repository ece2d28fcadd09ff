"""Soak: many jobs from concurrent clients while workers are killed at random and restarted.

    python bench/soak.py                       # 1000 jobs, 8 clients, 2 workers, a kill -9 every 2-6 s
    python bench/soak.py --jobs 200 --kill-every 1 4

Runs ``printprep api`` and ``--workers`` ``printprep worker`` processes (each in its own
session, so ``kill -9`` of its group takes its forkserver and repair processes too) on the
embedded default (SQLite + SqliteHuey) in a temporary data dir, all on 127.0.0.1. The clients
submit small meshes (``--mode``: analyze by default, so that the run measures the service,
not the geometry). Then it checks, from the job records and the workers' logs:

- every submitted job ended (succeeded, or failed ``worker_lost`` after max_attempts), none
  still queued or running once the queue drained (stuck), none missing (lost);
- each ended exactly once: ``printprep_jobs_finished_total`` (added in the transaction that
  records the end) equals the number of jobs, and no job has two "finished" lines (a worker's
  result, or the reaper's worker_lost) over the workers' logs (a job may have none: its worker
  was killed between recording the end and logging it);

and prints throughput, submit p50/p99, the kills, and the attempts histogram. Exit 1 when a
check fails. Results: bench/README.md, "Soak".
"""

from __future__ import annotations

import argparse
import collections
import os
import random
import re
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import httpx

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from tests.meshes import cracked_cube_stl, cube_stl  # noqa: E402

_END_LINE = re.compile(r"job (\S+): (succeeded|failed|canceled)\b|job (\S+): lease expired, now (failed|canceled)")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Proc:
    def __init__(self, args: list[str], env: dict[str, str], log: Path):
        self.args, self.env, self.log_path = args, env, log
        self.popen: subprocess.Popen[bytes] | None = None
        self.start()

    def start(self) -> None:
        with open(self.log_path, "ab") as fh:
            self.popen = subprocess.Popen([sys.executable, "-m", "worker.cli", *self.args], env=self.env, cwd=REPO,
                                          stdout=fh, stderr=subprocess.STDOUT, start_new_session=True)

    def kill9(self) -> None:
        assert self.popen is not None
        try:
            os.killpg(self.popen.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        self.popen.wait(10)

    def stop(self) -> None:
        if self.popen is None or self.popen.poll() is not None:
            return
        self.popen.send_signal(signal.SIGTERM)
        try:
            self.popen.wait(20)
        except subprocess.TimeoutExpired:
            pass
        self.kill9()

    def log(self) -> str:
        return self.log_path.read_text(errors="replace")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--jobs", type=int, default=1000)
    ap.add_argument("--clients", type=int, default=8)
    ap.add_argument("--workers", type=int, default=2, help="worker processes (one job each at a time)")
    ap.add_argument("--kill-every", type=float, nargs=2, default=(2.0, 6.0), metavar=("MIN_S", "MAX_S"))
    ap.add_argument("--mode", choices=("analyze", "repair"), default="analyze")
    ap.add_argument("--timeout", type=float, default=1800.0, help="seconds to wait for the queue to drain")
    ap.add_argument("--seed", type=int, default=12)
    args = ap.parse_args()
    rng = random.Random(args.seed)

    tmp = Path(tempfile.mkdtemp(prefix="printprep-soak-"))
    port = _free_port()
    env = {**os.environ, "PYTHONPATH": str(REPO), "PRINTPREP_DATA_DIR": str(tmp / "data"),
           "PRINTPREP_PORT": str(port), "PRINTPREP_LEASE_S": "3", "PRINTPREP_HEARTBEAT_S": "0.5",
           "PRINTPREP_MAX_ATTEMPTS": "20", "PRINTPREP_MAX_QUEUE_DEPTH": str(args.jobs + 100),
           "PRINTPREP_LOG_LEVEL": "info"}
    api = Proc(["api"], env, tmp / "api.log")
    workers = [Proc(["worker"], env, tmp / f"worker-{i}.log") for i in range(args.workers)]
    url = f"http://127.0.0.1:{port}"
    client = httpx.Client(base_url=url, timeout=60)
    deadline = time.monotonic() + 120
    while True:
        try:
            if client.get("/readyz").status_code == 200:
                break
        except httpx.HTTPError:
            pass
        if time.monotonic() > deadline:
            print(api.log()[-3000:], *(w.log()[-2000:] for w in workers), sep="\n")
            raise SystemExit("the service did not become ready")
        time.sleep(0.2)

    bodies = [cube_stl(5.0 + i % 7) if i % 3 else cracked_cube_stl(seed=i % 50, counts=(2,)) for i in range(64)]
    ids: list[str] = []
    submit_s: list[float] = []
    lock = threading.Lock()
    stop_killing = threading.Event()
    kills = [0]

    def killer() -> None:
        while not stop_killing.wait(rng.uniform(*args.kill_every)):
            w = rng.choice(workers)
            w.kill9()
            kills[0] += 1
            time.sleep(rng.uniform(0.2, 1.0))
            w.start()

    def submit_many(n: int, offset: int) -> None:
        with httpx.Client(base_url=url, timeout=60) as c:
            for i in range(n):
                body = bodies[(offset + i) % len(bodies)]
                t0 = time.perf_counter()
                r = c.post(f"/v1/jobs?mode={args.mode}", content=body, headers={"Content-Type": "model/stl"})
                took = time.perf_counter() - t0
                if r.status_code != 202:
                    raise SystemExit(f"submit answered {r.status_code}: {r.text}")
                with lock:
                    ids.append(r.json()["id"])
                    submit_s.append(took)

    kill_thread = threading.Thread(target=killer, daemon=True)
    kill_thread.start()
    started = time.monotonic()
    per_client = [args.jobs // args.clients + (1 if i < args.jobs % args.clients else 0) for i in range(args.clients)]
    with ThreadPoolExecutor(args.clients) as pool:
        list(pool.map(submit_many, per_client, [sum(per_client[:i]) for i in range(args.clients)]))
    submitted_at = time.monotonic()

    def unfinished() -> int:
        counts = collections.Counter()
        cursor = None
        while True:
            page = client.get("/v1/jobs", params={"limit": 200, **({"cursor": cursor} if cursor else {})}).json()
            counts.update(j["status"] for j in page["items"])
            cursor = page["next_cursor"]
            if not cursor:
                break
        return counts["queued"] + counts["running"]

    drain_deadline = time.monotonic() + args.timeout
    while (left := unfinished()) and time.monotonic() < drain_deadline:
        time.sleep(1.0)
    finished_at = time.monotonic()
    stop_killing.set()
    kill_thread.join(30)
    for w in workers:
        if w.popen is not None and w.popen.poll() is not None:
            w.start()  # a worker the killer left down: let it log its shutdown cleanly below
    views = {}
    with ThreadPoolExecutor(8) as pool:
        for view in pool.map(lambda job_id: client.get(f"/v1/jobs/{job_id}").json(), ids):
            views[view["id"]] = view
    metrics = client.get("/metrics").text
    for w in workers:
        w.stop()
    api.stop()
    client.close()

    ends: collections.Counter[str] = collections.Counter()
    for w in workers:
        for m in _END_LINE.finditer(w.log()):
            ends[m.group(1) or m.group(3)] += 1
    statuses = collections.Counter(v.get("status", "missing") for v in views.values())
    codes = collections.Counter((v.get("error") or {}).get("code") for v in views.values() if v.get("error"))
    attempts = collections.Counter(v.get("attempts") for v in views.values())
    finished_total = sum(float(line.rsplit(" ", 1)[1]) for line in metrics.splitlines()
                         if line.startswith("printprep_jobs_finished_total{"))
    problems = []
    if len(ids) != args.jobs or len(set(ids)) != args.jobs:
        problems.append(f"{len(set(ids))} distinct ids for {args.jobs} submits")
    if left:
        problems.append(f"{left} jobs still queued or running after {args.timeout:.0f} s (stuck)")
    if missing := [i for i in ids if views.get(i, {}).get("status") is None]:
        problems.append(f"{len(missing)} jobs missing (lost)")
    if twice := [i for i in ids if ends[i] > 1]:
        problems.append(f"{len(twice)} jobs ended more than once, e.g. {twice[:3]}")
    unlogged = sum(1 for i in ids if ends[i] == 0)
    if finished_total != args.jobs:
        problems.append(f"printprep_jobs_finished_total = {finished_total:g}, not {args.jobs}")

    run_s = finished_at - started
    q = statistics.quantiles(submit_s, n=100, method="inclusive")
    print(f"soak: {args.jobs} {args.mode} jobs from {args.clients} clients, {args.workers} workers, "
          f"{kills[0]} kill -9 (every {args.kill_every[0]:g}-{args.kill_every[1]:g} s)")
    print(f"  submitted in {submitted_at - started:.1f} s; all finished after {run_s:.1f} s: "
          f"{args.jobs / run_s * 60:.0f} jobs/min")
    print(f"  submit p50 {statistics.median(submit_s) * 1000:.1f} ms, p99 {q[98] * 1000:.1f} ms, "
          f"max {max(submit_s) * 1000:.1f} ms")
    print(f"  statuses {dict(statuses)}; error codes {dict(codes)}; attempts {dict(sorted(attempts.items()))}")
    print(f"  jobs_finished_total {finished_total:g}; end logged once: {sum(1 for i in ids if ends[i] == 1)}, "
          f"twice or more: {sum(1 for i in ids if ends[i] > 1)}, not logged (killed right after recording it): "
          f"{unlogged}; logs in {tmp}")
    for p in problems:
        print("  FAIL:", p)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
