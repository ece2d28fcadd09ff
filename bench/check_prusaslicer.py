#!/usr/bin/env python3
"""Repair meshes with `printprep repair` to 3MF and STL and read every output with PrusaSlicer's CLI.

    python bench/check_prusaslicer.py ../shared/corpus/real [../shared/corpus/3mf ...] [--timeout 120]

For each input that printprep repairs (exit 0), both outputs go through `prusa-slicer --info`;
an output agrees when PrusaSlicer reports every object `manifold = yes` and prints no error.
An output 3MF is also checked for its thumbnail (Metadata/thumbnail.png, a PNG). Prints one line
per input and a summary; exit 0 when every repaired output agrees. Needs `prusa-slicer` on PATH
(Debian: apt-get install prusa-slicer).
"""

from __future__ import annotations

import argparse
import glob
import os
import shutil
import subprocess
import sys
import tempfile
import time
import zipfile

EXTS = (".stl", ".3mf", ".obj", ".ply", ".off")


def prusa_info(path: str, timeout: float) -> tuple[bool, str]:
    """(every object manifold and no error, a one-line note)."""
    try:
        cp = subprocess.run(["prusa-slicer", "--info", path], capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return False, "prusa-slicer timed out"
    out = cp.stdout + cp.stderr
    manifold = [line.split("=", 1)[1].strip() for line in out.splitlines() if line.startswith("manifold =")]
    errors = [line for line in out.splitlines() if "error" in line.lower()]
    ok = cp.returncode == 0 and bool(manifold) and all(m == "yes" for m in manifold) and not errors
    return ok, f"manifold {','.join(manifold) or '?'}" + (f"; {errors[0][:80]}" if errors else "")


def thumbnail_ok(path: str) -> bool:
    with zipfile.ZipFile(path) as zf:
        names = {n.lower(): n for n in zf.namelist()}
        name = names.get("metadata/thumbnail.png")
        return name is not None and zf.read(name)[:8] == b"\x89PNG\r\n\x1a\n"


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("folders", nargs="+")
    ap.add_argument("--timeout", type=float, default=120.0)
    a = ap.parse_args()
    if not shutil.which("prusa-slicer"):
        print("prusa-slicer is not on PATH (apt-get install prusa-slicer)")
        return 2
    cli = os.path.abspath(".venv/bin/printprep") if os.access(".venv/bin/printprep", os.X_OK) else "printprep"
    files = sorted(f for d in a.folders for f in glob.glob(os.path.join(d, "*")) if f.lower().endswith(EXTS))
    tmp = tempfile.mkdtemp(prefix="check-prusa-")
    repaired = agree = thumbs = skipped = 0
    for path in files:
        name = os.path.basename(path)
        out3, outs = os.path.join(tmp, name + ".3mf"), os.path.join(tmp, name + ".stl")
        t0 = time.time()
        try:
            rc = subprocess.run([cli, "repair", path, "-o", out3, "-q"], capture_output=True,
                                timeout=a.timeout).returncode
            if rc == 0:
                rc = subprocess.run([cli, "repair", path, "-o", outs, "-q"], capture_output=True,
                                    timeout=a.timeout).returncode
        except subprocess.TimeoutExpired:
            rc = -1
        if rc != 0:
            skipped += 1
            print(f"skip  {time.time() - t0:6.1f}s {name:50} printprep exit {rc}", file=sys.stderr)
            continue
        repaired += 1
        ok3, note3 = prusa_info(out3, a.timeout)
        oks, notes = prusa_info(outs, a.timeout)
        thumb = thumbnail_ok(out3)
        agree += ok3 and oks
        thumbs += thumb
        print(f"{'ok' if ok3 and oks else 'FAIL':5} {time.time() - t0:6.1f}s {name:50} 3mf {note3}; stl {notes}; "
              f"thumbnail {'yes' if thumb else 'no'}", file=sys.stderr)
    print(f"prusaslicer: {agree}/{repaired} repaired files read as manifold in both 3MF and STL, "
          f"{thumbs}/{repaired} 3MF with a PNG thumbnail; {skipped} not repaired (printprep exit != 0)")
    return 0 if agree == repaired else 1


if __name__ == "__main__":
    sys.exit(main())
