"""Where one ``printprep repair`` of a file spends its time, stage by stage, in this process.

    python bench/clean_stages.py IN.stl [--threads on|off|auto] [--out OUT.stl]

Runs the CLI's repair (``worker.cli.main``, the process settings and imports included, the exit
at once left out) and prints, for the start-up and each stage: wall seconds, the main thread's
CPU seconds, the whole process's CPU seconds (the pipeline's threads and manifold3d's check
beside it), minor page faults (thousands) and system seconds; then when each background thread
(``worker.repair.background.Background``) ran. ``--threads`` forces those threads on or off
(``background.THREADS``); auto leaves them to the load, as a run from the shell does. Run it from
outside the tree with ``PYTHONPATH=<tree>`` to time that tree (bench/README.md, branch speed5).
"""

from __future__ import annotations

import time

T0 = time.perf_counter()

import argparse  # noqa: E402
import resource  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("input")
    ap.add_argument("--threads", choices=("on", "off", "auto"), default="auto")
    ap.add_argument("--out", help="output STL (default: a temporary file)")
    args = ap.parse_args(argv)
    marks: list[tuple[str, float, float, float, int, float]] = []

    def mark(name: str) -> None:
        use = resource.getrusage(resource.RUSAGE_SELF)
        marks.append((name, time.perf_counter(), time.thread_time(), time.process_time(), use.ru_minflt,
                      use.ru_stime))

    mark("start")
    from worker import cli, startup
    from worker.repair import background

    spans: list[tuple[str, float, float, float]] = []
    run = background.Background._run

    def timed_run(self: background.Background) -> None:
        begin, cpu = time.perf_counter(), time.thread_time()
        run(self)
        spans.append((getattr(self._function, "__qualname__", "?"), begin - T0, time.perf_counter() - T0,
                      time.thread_time() - cpu))

    background.Background._run = timed_run  # type: ignore[method-assign]
    settings = cli._one_repair_process

    def one_repair_process() -> None:
        settings()
        mark("imports")
        background.THREADS = {"on": True, "off": False}.get(args.threads)

    cli._one_repair_process = one_repair_process  # type: ignore[assignment]
    cli._stderr_progress = lambda quiet: (lambda stage, fraction: mark(stage))  # type: ignore[assignment]
    startup.exit_at_once = lambda code: None  # type: ignore[assignment]
    with tempfile.TemporaryDirectory() as tmp:
        out = args.out or str(Path(tmp) / "out.stl")
        code = cli.main(["repair", args.input, "-o", out, "--report", out + ".json", "-q"])
    mark("end")
    print(f"{'stage':14s} {'wall s':>7s} {'main CPU':>8s} {'proc CPU':>8s} {'kfaults':>7s} {'sys s':>6s}")
    for (name, *a), (_, *b) in zip(marks, marks[1:], strict=False):
        print(f"{name:14s} {b[0] - a[0]:7.3f} {b[1] - a[1]:8.3f} {b[2] - a[2]:8.3f} {(b[3] - a[3]) // 1000:7d} "
              f"{b[4] - a[4]:6.3f}")
    print(f"{'total':14s} {marks[-1][1] - T0:7.3f} {'':8s} {time.process_time():8.3f}   (from this script's start "
          "to the end of the write; exit code " f"{code})")
    for name, begin, end, cpu in spans:
        print(f"  thread {name}: {begin:.3f}-{end:.3f} s ({end - begin:.3f} wall, {cpu:.3f} CPU)")
    return code


if __name__ == "__main__":
    sys.exit(main())
