"""The match reports: matching's candidates and rejected runs with the selection's verdict."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from worker.repair.match.match import Match, MatchResult
from worker.repair.match.select import Selection
from worker.repair.report import MatchReport


def match_reports(
    matched: MatchResult, candidates: Sequence[Match], accepted: np.ndarray, selection: Selection,
    loop_component: np.ndarray,
) -> list[MatchReport]:
    """One report per candidate and per run rejected in matching, with the selection's verdict:
    accepted (n,) bool per candidate, the reason of each one refused."""
    reports = [r.model_copy() for r in matched.reports]
    by_id = {r.id: r for r in reports}
    reasons = list(selection.reasons) or [None] * len(candidates)
    for c, ok, why in zip(candidates, accepted, reasons, strict=True):
        r = by_id.get(c.id)
        if r is None:
            r = MatchReport(
                id=int(c.id), border_a=int(c.loop_a), border_b=int(c.loop_b),
                component_a=int(loop_component[c.loop_a]), component_b=int(loop_component[c.loop_b]),
                kind="inverted" if c.inverted else "direct", points=int(c.points), length=float(c.length),
                mean_gap=float(c.mean_gap), max_gap=float(c.max_gap), score=float(c.score), accepted=bool(ok),
                vertices_a=len(c.chain_a), vertices_b=len(c.chain_b),
            )
            reports.append(r)
        r.accepted = bool(ok)
        if not ok and r.reason is None:
            r.reason = why or "inconsistent with higher-scoring matches"
    return sorted(reports, key=lambda r: r.id)
