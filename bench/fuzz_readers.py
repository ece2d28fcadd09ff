"""Fuzz every mesh reader for minutes (CI runs a short seeded pass: tests/repair/test_fuzz_readers.py).

    python bench/fuzz_readers.py --minutes 5 [--seed 1]

Seeds from ../shared/corpus when present (else generated meshes), mutated by hypothesis; every
input must end as a mesh or one of our error codes within a second. Prints the inputs tried,
the outcome counts and the slowest read; exit 1 on the first input that breaks the property
(hypothesis prints it, shrunk).
"""

from __future__ import annotations

import argparse
import collections
import logging
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hypothesis import HealthCheck, given, seed, settings  # noqa: E402

from tests.repair.fuzz_readers import check_one, mutated, seeds, warm_up  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--minutes", type=float, default=5.0)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    logging.disable(logging.WARNING)  # the readers' per-file warnings ("bytes ignored", …)
    pool = seeds()
    warm_up()
    outcomes: collections.Counter[str] = collections.Counter()
    slowest = [0.0, ""]
    deadline = time.monotonic() + 60 * args.minutes

    def run(case: tuple[str, bytes]) -> None:
        t0 = time.perf_counter()
        outcomes[f"{case[0]}:{check_one(*case)}"] += 1
        if (took := time.perf_counter() - t0) > slowest[0]:
            slowest[:] = [took, f"{case[0]}, {len(case[1])} bytes"]

    started = time.monotonic()
    round_no = 0
    while time.monotonic() < deadline:  # rounds of 500 examples, each with its own seed
        seed(args.seed * 100_003 + round_no)(
            settings(max_examples=500, deadline=None, database=None,
                     suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])(
                given(case=mutated(pool))(run)))()
        round_no += 1
    total = sum(outcomes.values())
    print(f"fuzz_readers: {total} inputs from {len(pool)} seeds in {time.monotonic() - started:.0f} s; "
          f"slowest read {slowest[0] * 1000:.0f} ms ({slowest[1]})")
    for key, n in sorted(outcomes.items()):
        print(f"  {key:28} {n}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
