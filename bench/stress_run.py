"""Run ``printprep repair`` from a tree on every case ``stress_inputs.py`` wrote, and score each output.

    /tmp/benchvenv/bin/python bench/stress_run.py --tree /work/wt-robust1 --cases /tmp/robust1/stress \\
        --out /tmp/robust1/run-branch [--json R.json] [--only SUBSTRING] [--timeout 300]

Each case runs in its own process from the output directory (never inside a checkout), with
PYTHONPATH = the tree. Recorded per case: exit status (0 ok, 1 refused, 3 internal error; 2 =
unreadable input, never right here since every case is readable), the last stderr line, wall
and CPU seconds (SLOW: CPU > 30 s under 100k faces), and score.py's verdict, faithful (vs_input ``ref_to_out_outside_max_rel`` ≤ 0.01),
Hausdorff to the truth (relative to its diagonal) and self-intersecting pairs. Prints a line per
case and the counts by defect.
"""

from __future__ import annotations

import argparse
import collections
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

SCORE_DIR = Path(__file__).resolve().parents[2] / "shared" / "bench"
FAITHFUL_TOL = 0.01


def _child_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def run_case(tree: Path, case: Path, out_dir: Path, timeout: float) -> dict:
    meta = json.loads((case / "case.json").read_text())
    inp = case / meta["input"]
    out_dir.mkdir(parents=True, exist_ok=True)
    out, rep = out_dir / f"{case.name}.stl", out_dir / f"{case.name}.json"
    for p in (out, rep):
        p.unlink(missing_ok=True)
    cmd = ["nice", sys.executable, "-m", "worker.cli", "repair", str(inp), "-o", str(out), "--report", str(rep), "-q"]
    t0, c0 = time.perf_counter(), _child_cpu()
    try:
        proc = subprocess.run(cmd, cwd=out_dir, env={"PYTHONPATH": str(tree), "PATH": "/usr/bin:/bin"},
                              capture_output=True, text=True, timeout=timeout)
        code, err = proc.returncode, proc.stderr.strip().splitlines()
    except subprocess.TimeoutExpired:
        code, err = -1, ["timeout"]
    wall, cpu = time.perf_counter() - t0, _child_cpu() - c0
    row = {"case": case.name, "defects": meta["defects"], "format": meta["format"], "faces": meta["faces"],
           "exit": code, "stderr": err[-1][:300] if err else "", "wall": round(wall, 2), "cpu": round(cpu, 2),
           "traceback": any("Traceback" in line for line in err)}
    if out.is_file():
        import score

        ref = inp if inp.suffix == ".stl" else case / "input_ref.ply"  # score.py reads PLY in float64
        s = score.score_files(str(ref), str(out), truth_path=str(case / "truth.stl"))
        vi, vt = s.get("vs_input") or {}, s.get("vs_truth") or {}
        row.update(verdict=s["verdict"], fail=s.get("fail_reasons", []),
                   outside=vi.get("ref_to_out_outside_max_rel"), hausdorff=vt.get("hausdorff_rel"),
                   selfx=s.get("self_intersecting_pairs"))
        row["faithful"] = row["verdict"] == "pass" and (row["outside"] or 0.0) <= FAITHFUL_TOL
        row["clean"] = row["faithful"] and row["selfx"] == 0
    else:
        row.update(verdict="none", faithful=False, clean=False)
    return row


def summary(rows: list[dict]) -> dict[str, collections.Counter]:
    by: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
    for r in rows:
        keys = ["combo" if r["case"].startswith("combo") else "fmt_" + r["format"] if r["case"].startswith("fmt_")
                else r["defects"][0], "ALL"]
        for k in keys:
            c = by[k]
            c["n"] += 1
            c["pass"] += r["verdict"] == "pass"
            c["faithful"] += r["faithful"]
            c["clean"] += r["clean"]
            c["errors"] += r["exit"] not in (0, 1)
    return by


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tree", type=Path, required=True)
    ap.add_argument("--cases", type=Path, default=Path("/tmp/robust1/stress"))
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--json", type=Path)
    ap.add_argument("--only", default="")
    ap.add_argument("--timeout", type=float, default=300.0)
    args = ap.parse_args()
    sys.path.insert(0, str(SCORE_DIR))
    rows = []
    for case in sorted(p for p in args.cases.iterdir() if (p / "case.json").is_file() and args.only in p.name):
        r = run_case(args.tree.resolve(), case, args.out.resolve(), args.timeout)
        rows.append(r)
        flag = " SLOW" if r["cpu"] > 30 and r["faces"] < 100_000 else ""
        print(f"{r['case'][:70]:70s} exit {r['exit']:2d} {r['verdict']:4s} faithful {int(r['faithful'])} "
              f"clean {int(r['clean'])} out {r.get('outside')} haus {r.get('hausdorff')} selfx {r.get('selfx')} "
              f"{r['wall']:.1f}s cpu {r['cpu']:.1f}s{flag} {r['stderr'][:100] if r['exit'] not in (0,) else ''}", flush=True)
        if args.json:
            args.json.write_text(json.dumps(rows, indent=1))
    for k, c in sorted(summary(rows).items()):
        print(f"{k:18s} n {c['n']:3d} pass {c['pass']:3d} faithful {c['faithful']:3d} clean {c['clean']:3d} "
              f"errors {c['errors']:3d}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
