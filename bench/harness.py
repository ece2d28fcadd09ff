"""Run one tool on one file in its own child process; measure wall time, CPU time and peak RSS.

Each run is a fresh process reaped with ``os.wait4``, so the rusage (CPU, ``ru_maxrss``)
is that run's alone. Tools: ``printprep`` (the CLI, ``printprep repair IN -o OUT --report``),
``admesh`` (the Debian binary, all its default checks and fixes), ``pymeshfix``
(``MeshFix(v, f).repair()``) and ``trimesh`` (``load`` + ``fill_holes`` + ``fix_normals`` +
``is_watertight``); the two Python peers run through ``bench/peers.py --child``, and so does
``printprep-api`` (``repair_file`` called from a bare Python process, no CLI).
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

BENCH = Path(__file__).resolve().parent
ROOT = BENCH.parent
VENV_BIN = ROOT / ".venv" / "bin"
REPEAT_BUDGET_S = 30.0
TOOLS = ("printprep", "admesh", "pymeshfix", "trimesh")
#: Exit codes: printprep exits 1 when it wrote a file it could not verify (report says why).


@dataclass
class Run:
    tool: str
    wall: float = float("nan")
    cpu: float = float("nan")
    peak_rss_mb: float = float("nan")
    returncode: int | None = None
    ok: bool = False
    error: str = ""
    report: dict = field(default_factory=dict)
    inner: dict = field(default_factory=dict)
    output: Path | None = None


def python() -> str:
    exe = VENV_BIN / "python"
    return str(exe) if exe.exists() else sys.executable


def printprep_exe() -> list[str]:
    exe = VENV_BIN / "printprep"
    if exe.exists():
        return [str(exe)]
    found = shutil.which("printprep")
    return [found] if found else [python(), "-m", "worker.cli"]


TIME = Path("/usr/bin/time")

_compiled = False


def ensure_bytecode() -> None:
    """Compile printprep's modules (``worker``, ``app``, as a printprep child imports them: from
    ``ROOT``) to bytecode once, as ``pip install`` does for an installed package.

    An editable install run with ``PYTHONDONTWRITEBYTECODE=1`` (the sessions' environment, and the
    Docker image's, whose wheel install compiled them) never writes ``__pycache__``, so each run would
    compile ~50 of our modules from source: ~0.07 s of CPU per run (bench/README.md).
    The ``__pycache__`` directories are git-ignored. A failure only leaves the runs compiling.
    """
    global _compiled
    if _compiled:
        return
    _compiled = True
    code = ("import compileall, os, app, worker; "
            "[compileall.compile_dir(os.path.dirname(m.__file__), quiet=1) for m in (worker, app)]")
    subprocess.run([python(), "-c", code], cwd=ROOT, check=False, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL, timeout=300)


def measure(cmd: list[str], *, timeout: float, cwd: Path = ROOT) -> tuple[float, float, float, int, str]:
    """Run ``cmd``; return (wall s, user+sys CPU s, peak RSS MB, exit code, last stderr line).

    Peak RSS comes from GNU time (``/usr/bin/time``, Debian package ``time``) when present:
    Linux carries the high-water RSS of the *forking* process across exec, so the child's own
    ``ru_maxrss`` would include this (large) benchmark process. GNU time is a tiny process,
    so what it reports is the tool's own peak. Without it, ``os.wait4``'s figure is an upper bound.
    """
    with tempfile.TemporaryDirectory() as tmp:
        usage_file = Path(tmp) / "usage"
        full = [str(TIME), "-f", "%U %S %M", "-o", str(usage_file), *cmd] if TIME.exists() else cmd
        with open(Path(tmp) / "err", "w+b") as err:
            t0 = time.perf_counter()
            proc = subprocess.Popen(full, cwd=cwd, stdout=subprocess.DEVNULL, stderr=err,
                                    stdin=subprocess.DEVNULL, start_new_session=True)
            timer = threading.Timer(timeout, lambda: os.killpg(proc.pid, signal.SIGKILL))
            timer.start()
            try:
                _, status, usage = os.wait4(proc.pid, 0)
            finally:
                timer.cancel()
            wall = time.perf_counter() - t0
            proc.returncode = os.waitstatus_to_exitcode(status)
            err.seek(0)
            lines = [ln for ln in err.read().decode(errors="replace").splitlines()
                     if ln.strip() and not ln.startswith("Command exited with non-zero status")]
        cpu, rss_kb = usage.ru_utime + usage.ru_stime, float(usage.ru_maxrss)
        fields = usage_file.read_text().split() if usage_file.exists() else []
        if len(fields) >= 3:
            cpu, rss_kb = float(fields[-3]) + float(fields[-2]), float(fields[-1])
    tail = lines[-1].strip()[:100] if lines else ""
    if proc.returncode in (-signal.SIGKILL, 128 + signal.SIGKILL) and wall >= timeout:
        tail = f"timed out after {timeout:.0f} s"
    return wall, cpu, rss_kb / 1024.0, proc.returncode, tail


def admesh_available() -> bool:
    return shutil.which("admesh") is not None


def run_tool(tool: str, path: Path, workdir: Path, *, timeout: float = 600.0) -> Run:
    """Run ``tool`` on the STL at ``path``, writing its output under ``workdir``."""
    workdir.mkdir(parents=True, exist_ok=True)
    out = workdir / f"{path.stem}.{tool}.stl"
    out.unlink(missing_ok=True)
    run = Run(tool=tool, output=out)
    inner_json = workdir / f"{path.stem}.{tool}.json"
    inner_json.unlink(missing_ok=True)
    if tool.startswith("printprep"):
        ensure_bytecode()
    if tool == "printprep":
        cmd = [*printprep_exe(), "repair", str(path), "-o", str(out), "--report", str(inner_json), "-q"]
    elif tool == "admesh":
        if not admesh_available():
            run.error = "admesh not installed (apt-get install admesh)"
            return run
        # No fix flags = admesh's full default: exact + nearby weld, remove unconnected,
        # fill holes, fix normal directions and values.
        cmd = ["admesh", f"--write-binary-stl={out}", str(path)]
    elif tool in ("pymeshfix", "trimesh", "printprep-api"):
        cmd = [python(), str(BENCH / "peers.py"), "--child", tool, str(path), str(out), str(inner_json)]
    else:
        raise ValueError(f"unknown tool {tool!r}")
    run.wall, run.cpu, run.peak_rss_mb, run.returncode, run.error = measure(cmd, timeout=timeout)
    if inner_json.exists():
        data = json.loads(inner_json.read_text())
        if tool.startswith("printprep"):
            run.report = data
        else:
            run.inner = data
    run.ok = out.exists() and (run.returncode == 0 or (tool.startswith("printprep") and run.returncode == 1))
    if run.ok:
        run.error = ""
    return run


class Runner:
    """Runs tools on mesh files, best of ``repeat`` runs each, and remembers the results.

    Repeats stop once a tool has spent ``REPEAT_BUDGET_S`` on a file.
    The best (shortest wall time) run is kept: the machine is shared, and the minimum is the
    least disturbed measurement. Slow peers (pymeshfix, trimesh) run once.
    """

    def __init__(self, workdir: Path, *, repeat: int = 1, timeout: float = 600.0):
        self.workdir, self.repeat, self.timeout = workdir, repeat, timeout
        self._done: dict[tuple[str, Path], Run] = {}

    def run(self, tool: str, path: Path, *, repeat: int | None = None) -> Run:
        key = (tool, path)
        if key not in self._done:
            n = repeat or (self.repeat if tool in ("printprep", "admesh") else 1)
            runs = [run_tool(tool, path, self.workdir, timeout=self.timeout)]
            # repeat only runs that are cheap to repeat: the repeats are there to shave noise
            # off second-scale timings, not to triple a slow benchmark
            while len(runs) < n and runs[-1].ok and sum(r.wall for r in runs) < REPEAT_BUDGET_S:
                runs.append(run_tool(tool, path, self.workdir, timeout=self.timeout))
            self._done[key] = min(runs, key=lambda r: (not r.ok, r.wall))
        return self._done[key]


def fmt(value: float, digits: int = 2) -> str:
    if value != value:  # NaN
        return "-"
    return f"{value:.{digits}f}"


def ratio(a: float, b: float) -> str:
    if a != a or b != b or b == 0:
        return "-"
    return f"{a / b:.2f}x"


def table(headers: list[str], rows: list[list[str]], title: str = "", left: tuple[int, ...] = (0,)) -> str:
    """A plain fixed-width text table; columns in ``left`` left-aligned, the rest right-aligned."""
    cells = [headers, *rows]
    widths = [max(len(str(r[i])) for r in cells) for i in range(len(headers))]

    def line(row: list[str]) -> str:
        return "  ".join(str(c).ljust(w) if i in left else str(c).rjust(w)
                         for i, (c, w) in enumerate(zip(row, widths, strict=True))).rstrip()

    out = [title] if title else []
    out += [line(headers), "  ".join("-" * w for w in widths), *map(line, rows)]
    return "\n".join(out)


def machine() -> str:
    import platform

    return f"{platform.node()} {platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"
