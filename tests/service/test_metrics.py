"""Prometheus rendering of the shared counters: cumulative stage histograms, exact counters."""

from __future__ import annotations

from app.core import metrics


def _samples(text: str) -> dict[str, float]:
    out = {}
    for line in text.splitlines():
        if line and not line.startswith("#"):
            key, value = line.rsplit(" ", 1)
            out[key] = float(value)
    return out


def test_render_accumulates_stage_buckets_and_counts():
    counters: dict[tuple[str, str], float] = {}
    for timings in ({"match": 0.2, "read": 0.003}, {"match": 7.0}, {"match": 0.2}, {"match": 9999.0}):
        for key, value in metrics.stage_increments(timings).items():
            counters[key] = counters.get(key, 0.0) + value
    s = _samples(metrics.render({"queued": 2}, 5, counters))
    b = 'printprep_stage_duration_seconds_bucket{stage="match",le="%s"}'
    assert (s[b % "0.1"], s[b % "0.25"], s[b % "5.0"], s[b % "10.0"], s[b % "600.0"], s[b % "+Inf"]) == (
        0, 2, 2, 3, 3, 4)
    assert s['printprep_stage_duration_seconds_count{stage="match"}'] == 4
    assert s['printprep_stage_duration_seconds_sum{stage="match"}'] == 0.2 + 7.0 + 0.2 + 9999.0
    assert s['printprep_stage_duration_seconds_count{stage="read"}'] == 1
    assert s['printprep_jobs{status="queued"}'] == 2 and s["printprep_queue_depth"] == 5


def test_render_keeps_large_counters_exact():
    text = metrics.render({}, 0, {(metrics.UPLOAD_BYTES, ""): 123456789.0})
    assert "printprep_upload_bytes_total 123456789\n" in text and "printprep_uploads_total 0\n" in text
