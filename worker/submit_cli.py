"""``printprep submit FILE… [--url URL] [--key KEY] [--wait] [-o OUT] [--report R.json]``: a
print farm's client of a running service (``worker.client``).

Uploads each file (a directory: the mesh files in it) with an Idempotency-Key, retrying 429/503
per Retry-After; with ``--wait`` (implied by ``-o``/``--report``) shows a progress bar per job
(stage and progress from ``GET /v1/jobs/{id}``), downloads what was asked and, for several
files, prints a summary table. Exit status (the worst of the batch):

    0  every job succeeded (without --wait: every file was accepted)
    1  a job failed (refused, unverified, timeout, …) or was canceled
    2  a file is unreadable: refused by the API's framing check (422) or failed invalid_mesh and
       its refinements (empty_mesh, truncated_mesh, non_finite, unsupported_format, …)
    3  transport or service error: no answer, 401, 5xx, or 429/503 past the retries
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

EXIT_OK, EXIT_FAILED, EXIT_UNREADABLE, EXIT_TRANSPORT = 0, 1, 2, 3
MESH_EXTENSIONS = (".stl", ".3mf", ".obj", ".ply", ".off")
UNREADABLE_CODES = {"invalid_mesh", "empty_mesh", "truncated_mesh", "non_finite", "unsupported_format",
                    "invalid_3mf", "invalid_stl", "invalid_obj", "invalid_ply", "invalid_off", "not_a_mesh",
                    "empty_upload"}


def add_command(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("submit", help="submit files to a running service, wait, download (exit: the job's status)",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("files", nargs="+", metavar="FILE", help="mesh files, or directories of them (a batch)")
    p.add_argument("--url", default=os.environ.get("PRINTPREP_URL", "http://127.0.0.1:8000"),
                   help="the service (PRINTPREP_URL, default http://127.0.0.1:8000)")
    p.add_argument("--key", default=os.environ.get("PRINTPREP_API_KEY"), help="API key (PRINTPREP_API_KEY)")
    p.add_argument("--wait", action="store_true", help="wait for the jobs (implied by -o and --report)")
    p.add_argument("-o", "--output", metavar="OUT",
                   help="result file (one input) or directory (several); format by extension or --format")
    p.add_argument("--report", metavar="R.json", help="report file (one input) or directory (several)")
    p.add_argument("--format", action="append", choices=["stl", "3mf", "obj", "ply"],
                   help="output format(s), repeatable (default: by -o's extension, else the server's)")
    p.add_argument("--mode", choices=["repair", "analyze"], default="repair")
    p.add_argument("--epsilon", type=float, metavar="MM")
    p.add_argument("--discretization", type=float, metavar="MM")
    p.add_argument("--no-fill-holes", action="store_true")
    p.add_argument("--timeout", type=float, default=None, metavar="S", help="give up waiting after S seconds")
    p.add_argument("--poll", type=float, default=1.0, metavar="S", help="poll at most every S seconds (default 1)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


@dataclass
class Item:
    path: Path
    job: dict[str, Any] | None = None
    exit: int = EXIT_OK
    note: str = ""
    outputs: list[str] = field(default_factory=list)


def expand(paths: list[str]) -> list[Path]:
    out: list[Path] = []
    for name in paths:
        p = Path(name)
        if p.is_dir():
            out.extend(sorted(f for f in p.iterdir() if f.is_file() and f.suffix.lower() in MESH_EXTENSIONS))
        else:
            out.append(p)
    return out


def job_exit(job: dict[str, Any]) -> int:
    if job["status"] == "succeeded":
        return EXIT_OK
    code = (job.get("error") or {}).get("code", "")
    return EXIT_UNREADABLE if code in UNREADABLE_CODES else EXIT_FAILED


def _formats(args: argparse.Namespace, batch: bool) -> list[str] | None:
    if args.format:
        return list(dict.fromkeys(args.format))
    if args.output and not batch:
        ext = Path(args.output).suffix.lower().lstrip(".")
        if ext in ("stl", "3mf", "obj", "ply"):
            return [ext]
    return None


def run(args: argparse.Namespace) -> int:
    from worker.client import ApiError, Client, ClientError

    files = expand(args.files)
    if not files:
        print("printprep submit: no mesh files", file=sys.stderr)
        return EXIT_UNREADABLE
    batch = len(files) > 1 or any(Path(f).is_dir() for f in args.files)
    wait = args.wait or bool(args.output or args.report)
    formats = _formats(args, batch)
    options: dict[str, Any] = {"epsilon": args.epsilon, "discretization": args.discretization}
    if args.no_fill_holes:
        options["fill_holes"] = False
    items = [Item(f) for f in files]
    with Client(args.url, args.key) as pp:
        for item in items:
            try:
                item.job = pp.submit(item.path, formats=formats, mode=args.mode, **options)
            except OSError as exc:
                item.exit, item.note = EXIT_UNREADABLE, f"{type(exc).__name__}: {exc.strerror or exc}"
            except ApiError as exc:
                unreadable = exc.status in (415, 422) or exc.code in UNREADABLE_CODES
                item.exit, item.note = (EXIT_UNREADABLE if unreadable else EXIT_TRANSPORT), f"{exc.code}: {exc.message}"
            except ClientError as exc:
                item.exit, item.note = EXIT_TRANSPORT, str(exc)
        if wait:
            _wait_all(pp, [i for i in items if i.job], args)
            for item in items:
                if item.job and item.job["status"] in ("succeeded", "failed"):
                    _download(pp, item, args, batch)
    if not wait:
        for item in items:
            print(f"{item.path}\t{item.job['id'] if item.job else '-'}\t{item.note or 'accepted'}")
    elif batch or not args.quiet:
        _summary(items, batch)
    return max(i.exit for i in items)


def _wait_all(pp: Any, items: list[Item], args: argparse.Namespace) -> None:
    """Poll every job until finished, one progress bar each (rich, on stderr)."""
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from worker.client import ClientError

    console = Console(stderr=True)
    progress = Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.percentage:>3.0f}%"),
                        TextColumn("{task.fields[stage]}"), TimeElapsedColumn(), console=console,
                        disable=args.quiet, refresh_per_second=8)
    deadline = None if args.timeout is None else time.monotonic() + args.timeout
    with progress:
        tasks = {id(i): progress.add_task(i.path.name, total=1.0, stage="queued") for i in items}
        pending = list(items)
        while pending:
            for item in list(pending):
                assert item.job is not None
                try:
                    job = pp.get_job(item.job["id"])
                except ClientError as exc:
                    item.exit, item.note = EXIT_TRANSPORT, str(exc)
                    pending.remove(item)
                    continue
                item.job = job
                stage = job["status"] if job["status"] != "running" else (job.get("stage") or "running")
                progress.update(tasks[id(item)], completed=float(job.get("progress") or 0.0), stage=stage)
                if job["status"] in ("succeeded", "failed", "canceled"):
                    item.exit = job_exit(job)
                    err = job.get("error") or {}
                    item.note = f"{err.get('code')}: {err.get('message')}" if err else ""
                    pending.remove(item)
            if pending:
                if deadline is not None and time.monotonic() > deadline:
                    for item in pending:
                        item.exit, item.note = EXIT_TRANSPORT, f"still {item.job['status'] if item.job else '?'} " \
                                                               f"after {args.timeout:g} s"
                    return
                time.sleep(args.poll)


def _target(base: str, item: Item, batch: bool, suffix: str) -> Path:
    if not batch:
        return Path(base)
    folder = Path(base)
    folder.mkdir(parents=True, exist_ok=True)
    return folder / f"{item.path.stem}{suffix}"


def _download(pp: Any, item: Item, args: argparse.Namespace, batch: bool) -> None:
    from worker.client import ClientError

    assert item.job is not None
    job_id = item.job["id"]
    try:
        if args.output and item.job["status"] == "succeeded" and item.job["mode"] == "repair":
            for fmt in item.job["formats"] if batch else item.job["formats"][:1]:
                dest = _target(args.output, item, batch, f".repaired.{fmt}")
                pp.download_result(job_id, dest, format=fmt)
                item.outputs.append(str(dest))
        if args.report and item.job["links"].get("report"):
            dest = _target(args.report, item, batch, ".report.json")
            dest.write_text(json.dumps(pp.get_report(job_id), indent=1))
            item.outputs.append(str(dest))
    except (ClientError, OSError) as exc:
        item.exit, item.note = max(item.exit, EXIT_TRANSPORT), f"download: {exc}"


def _summary(items: list[Item], batch: bool) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"{len(items)} job(s)" if batch else None)
    for column in ("file", "job", "status", "exit", "matches", "holes", "note / outputs"):
        table.add_column(column)
    for item in items:
        job = item.job or {}
        summary = job.get("summary") or {}
        table.add_row(item.path.name, (job.get("id") or "-")[:8], job.get("status", "not submitted"), str(item.exit),
                      str(summary.get("matches", "")), str(summary.get("holes", "")),
                      item.note or ", ".join(item.outputs))
    Console(stderr=True, width=160).print(table)
