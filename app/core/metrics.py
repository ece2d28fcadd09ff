"""Prometheus metrics, kept in the job store so that every API and worker process adds to
the same numbers (``metric_counters``), rendered in the text exposition format on scrape."""

from __future__ import annotations

import math
from collections.abc import Mapping

STAGE_BUCKETS = (0.01, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0, 30.0, 60.0, 300.0, 600.0)
STAGE = "printprep_stage_duration_seconds"
UPLOAD_BYTES = "printprep_upload_bytes_total"
UPLOADS = "printprep_uploads_total"
FINISHED = "printprep_jobs_finished_total"


def _num(value: float) -> str:
    return str(int(value)) if float(value).is_integer() else repr(float(value))


def _label(value: str) -> str:
    return value.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")


def stage_increments(timings: Mapping[str, float]) -> dict[tuple[str, str], float]:
    """Counter increments for one run's seconds per stage: one (non-cumulative) bucket and the
    sum per stage; :func:`render` accumulates the buckets as Prometheus wants them."""
    out: dict[tuple[str, str], float] = {}
    for stage, seconds in timings.items():
        if not math.isfinite(seconds) or seconds < 0:
            continue
        le = next((f"{b}" for b in STAGE_BUCKETS if seconds <= b), "+Inf")
        out[(f"{STAGE}_bucket", f'stage="{_label(stage)}",le="{le}"')] = 1.0
        out[(f"{STAGE}_sum", f'stage="{_label(stage)}"')] = seconds
    return out


def _stage_histogram(counters: Mapping[tuple[str, str], float]) -> list[str]:
    buckets: dict[str, dict[str, float]] = {}
    sums: dict[str, float] = {}
    for (name, labels), value in counters.items():
        if name == f"{STAGE}_bucket":
            stage, _, le = labels.partition(',le="')
            buckets.setdefault(stage, {})[le.rstrip('"')] = value
        elif name == f"{STAGE}_sum":
            sums[labels] = value
    lines = []
    for stage in sorted(buckets):
        running = 0.0
        for le in [*(f"{b}" for b in STAGE_BUCKETS), "+Inf"]:
            running += buckets[stage].get(le, 0.0)
            lines.append(f'{STAGE}_bucket{{{stage},le="{le}"}} {_num(running)}')
        lines.append(f"{STAGE}_sum{{{stage}}} {_num(sums.get(stage, 0.0))}")
        lines.append(f"{STAGE}_count{{{stage}}} {_num(running)}")
    return lines


def finished_increment(status: str, code: str | None) -> dict[tuple[str, str], float]:
    return {(FINISHED, f'status="{status}",code="{_label(code or "")}"'): 1.0}


def render_gauges(gauges: Mapping[str, tuple[str, float]]) -> str:
    """Gauges computed at scrape time: name → (help, value)."""
    lines: list[str] = []
    for name, (help_text, value) in gauges.items():
        lines += [f"# HELP {name} {help_text}", f"# TYPE {name} gauge", f"{name} {_num(value)}"]
    return "\n".join(lines) + "\n"


def render(jobs_by_status: Mapping[str, int], queue_depth: int, counters: Mapping[tuple[str, str], float]) -> str:
    lines = [
        "# HELP printprep_jobs Jobs by status.", "# TYPE printprep_jobs gauge",
        *(f'printprep_jobs{{status="{s}"}} {n}' for s, n in jobs_by_status.items()),
        "# HELP printprep_queue_depth Messages waiting in the queue.", "# TYPE printprep_queue_depth gauge",
        f"printprep_queue_depth {queue_depth}",
    ]
    families = {
        UPLOAD_BYTES: ("counter", "Bytes of accepted uploads."),
        UPLOADS: ("counter", "Accepted uploads."),
        FINISHED: ("counter", "Jobs finished, by status and error code."),
        STAGE: ("histogram", "Seconds per pipeline stage."),
    }
    for family, (kind, help_text) in families.items():
        lines += [f"# HELP {family} {help_text}", f"# TYPE {family} {kind}"]
        if kind == "histogram":
            lines += _stage_histogram(counters)
            continue
        samples = sorted((labels, value) for (name, labels), value in counters.items() if name == family)
        lines += [f"{family}{{{labels}}} {_num(value)}" if labels else f"{family} {_num(value)}"
                  for labels, value in samples]
        if not samples:
            lines.append(f"{family} 0")
    return "\n".join(lines) + "\n"
