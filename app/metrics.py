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


def _label(value: str) -> str:
    return value.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")


def stage_increments(timings: Mapping[str, float]) -> dict[tuple[str, str], float]:
    """Histogram counter increments for one run's seconds per stage."""
    out: dict[tuple[str, str], float] = {}
    for stage, seconds in timings.items():
        if not math.isfinite(seconds) or seconds < 0:
            continue
        s = _label(stage)
        for le in STAGE_BUCKETS:
            if seconds <= le:
                out[(f"{STAGE}_bucket", f'stage="{s}",le="{le}"')] = 1.0
        out[(f"{STAGE}_bucket", f'stage="{s}",le="+Inf"')] = 1.0
        out[(f"{STAGE}_sum", f'stage="{s}"')] = seconds
        out[(f"{STAGE}_count", f'stage="{s}"')] = 1.0
    return out


def finished_increment(status: str, code: str | None) -> dict[tuple[str, str], float]:
    return {(FINISHED, f'status="{status}",code="{_label(code or "")}"'): 1.0}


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
        if kind == "counter" and not any(name == family for name, _ in counters):
            lines.append(f"{family} 0")
        for (name, labels), value in sorted(counters.items(), key=_sample_order):
            if name == family or (kind == "histogram" and name.startswith(family + "_")):
                lines.append(f"{name}{{{labels}}} {value:g}" if labels else f"{name} {value:g}")
    return "\n".join(lines) + "\n"


def _sample_order(item: tuple[tuple[str, str], float]) -> tuple:
    (name, labels), _ = item
    # Buckets in increasing le within a stage, then _sum and _count (as Prometheus lists them).
    stage, _, le = labels.partition(',le="')
    le_value = math.inf if le.startswith("+Inf") else float(le.rstrip('"')) if le else math.inf
    kind = {"_bucket": 0, "_sum": 1, "_count": 2}.get(name[name.rfind("_"):], 0)
    return (stage, kind, le_value, name)
