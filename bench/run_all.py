"""Run the repair benchmarks and print their tables: speed, scaling, peers (and a profile).

    python bench/run_all.py [--quick] [--repeat N] [--profile] [--skip scaling,peers]

``make bench`` runs this after installing the ``bench`` extras. Generated meshes are cached
in ``$PRINTPREP_BENCH_CACHE`` (default ``<tmp>/printprep-bench``); each tool runs in its own
process, and a result measured once (e.g. printprep on the 1M torus) is reused by the later
tables of the same run. The service benchmark is ``bench/service_bench.py`` (separate).
"""

from __future__ import annotations

import argparse
import datetime
import os
import subprocess
import sys
import time
from importlib import metadata
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import harness  # noqa: E402
import meshes  # noqa: E402
import peers  # noqa: E402
import scaling  # noqa: E402
import speed  # noqa: E402


def versions() -> str:
    parts = []
    for name in ("numpy", "scipy", "manifold3d", "trimesh", "pymeshfix"):
        try:
            parts.append(f"{name} {metadata.version(name)}")
        except metadata.PackageNotFoundError:
            parts.append(f"{name} missing")
    if harness.admesh_available():
        out = subprocess.run(["admesh", "--version"], capture_output=True, text=True).stdout.strip()
        parts.append(out.replace("ADMesh - version", "admesh") or "admesh")
    else:
        parts.append("admesh missing (apt-get install admesh)")
    return ", ".join(parts)


def header(args: argparse.Namespace) -> str:
    commit = subprocess.run(["git", "-C", str(harness.ROOT), "log", "-1", "--format=%h %s"],
                            capture_output=True, text=True).stdout.strip()
    pipeline = subprocess.run(["git", "-C", str(harness.ROOT), "log", "-1", "--format=%h", "--",
                               "worker/repair/pipeline.py"], capture_output=True, text=True).stdout.strip()
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    return "\n".join([
        f"printprep repair benchmarks — {datetime.datetime.now().isoformat(timespec='seconds')}",
        f"command: python bench/run_all.py {' '.join(sys.argv[1:])}".rstrip(),
        f"machine: {harness.machine()}; load average before: {load}",
        f"commit: {commit} (pipeline.py at {pipeline or '?'})",
        f"tools: {versions()}",
        f"cache: {meshes.cache_dir()}; printprep/admesh best of up to {args.repeat} runs (repeats while "
        f"< {harness.REPEAT_BUDGET_S:.0f} s spent), pymeshfix/trimesh once",
    ])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sizes: a smoke run of every table")
    ap.add_argument("--repeat", type=int, default=3, help="best of N runs for printprep and admesh")
    ap.add_argument("--profile", action="store_true", help="also profile the pipeline with pyinstrument (clean and cracked)")
    ap.add_argument("--wait-quiet", type=float, default=0, metavar="MIN",
                    help="first wait up to MIN minutes for the 1-minute load average to drop below 1")
    ap.add_argument("--skip", default="", help="comma list of tables to skip: speed, crack, scaling, peers")
    args = ap.parse_args(argv)
    skip = set(filter(None, args.skip.split(",")))
    deadline = time.monotonic() + 60 * args.wait_quiet
    while os.getloadavg()[0] >= 1.0 and time.monotonic() < deadline:
        time.sleep(10)
    print(header(args), end="\n\n", flush=True)
    runner = harness.Runner(meshes.cache_dir() / "runs", repeat=args.repeat)
    t0 = time.perf_counter()
    clean, cracked = meshes.clean_mesh(args.quick), meshes.cracked_mesh(args.quick)
    probe = runner.run("printprep", clean.path)
    if probe.report.get("reason") == "pipeline not implemented yet":
        print("WARNING: worker/repair/pipeline.py is still the temporary read+write body; "
              "these figures do not measure the repair.\n", flush=True)
    if "speed" not in skip:
        print(speed.clean_table(runner, clean, list(harness.TOOLS)), end="\n\n", flush=True)
    if "crack" not in skip:
        print(speed.crack_table(runner, cracked), end="\n\n", flush=True)
    if "scaling" not in skip:
        print(scaling.clean_scaling(runner, args.quick), end="\n\n", flush=True)
        print(scaling.crack_scaling(runner, args.quick), end="\n\n", flush=True)
    if "peers" not in skip:
        print(peers.peers_table(runner, peers.inputs(args.quick), list(harness.TOOLS)), end="\n\n", flush=True)
    if args.profile:
        print(speed.profile_pipeline(clean), end="\n\n", flush=True)
        print(speed.profile_pipeline(cracked), end="\n\n", flush=True)
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    print(f"benchmarks took {time.perf_counter() - t0:.0f} s; load average after: {load} "
          "(on 2 cores, a load above 2 means other work slowed the wall times; CPU s is less affected)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
