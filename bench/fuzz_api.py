"""Schemathesis against the API for longer than CI: every operation of openapi.yaml, with and
without API keys, ``--examples`` generated requests each (CI runs 5; tests/service/test_schemathesis.py).

    python bench/fuzz_api.py --examples 200

Fails (exit 1) on any 5xx or any response outside the schema; prints the wall time.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--examples", type=int, default=200, help="examples per operation and key setting")
    args = ap.parse_args()
    env = {**os.environ, "PRINTPREP_FUZZ_EXAMPLES": str(args.examples)}
    started = time.monotonic()
    code = subprocess.call([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                            "tests/service/test_schemathesis.py"], cwd=REPO, env=env)
    print(f"fuzz_api: {args.examples} examples per operation, exit {code}, {time.monotonic() - started:.0f} s")
    return code


if __name__ == "__main__":
    sys.exit(main())
