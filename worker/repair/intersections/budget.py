"""A deterministic work budget for resolve: give up early (input returned, flagged) when the predicted
work is too large for a repair stage, counted in units, never timed.

Every limit is a count checked before the phase it predicts, scaled to the mesh size m (faces) so
that resolve costs about as much as the rest of the repair (whose phases are linear in m):

  faces            m                                   <= MAX_FACES
  candidate pairs  broad phase output                  <= PAIRS_PER_FACE * m + PAIRS_FLOOR
  segments         intersecting pairs                  <= SEGMENTS_PER_FACE * m + SEGMENTS_FLOOR
  coplanar pairs   before their segments are cut out   <= COPLANAR_PER_SEGMENT * the segment limit
  per-face work    sum over cut faces of (segments)^2  <= CUT_WORK_PER_FACE * m + CUT_WORK_FLOOR
                   (and on a lower bound before the broad phase: cut_probe.py)
  one face         segments inside a single face       <= MAX_SEGMENTS_PER_FACE
  far field        query points x clusters             <= FAR_PER_FACE * m + FAR_FLOOR
  near field       query points x faces summed exactly <= NEAR_PER_FACE * m + NEAR_FLOOR

The same input always makes the same decision (no clock, no load dependence).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from worker.repair.report import IntersectionReport
from worker.repair.topology import kernels

MAX_FACES = 150_000
# Pairs left after the box and plane tests, per face: 7-17 on the real files the stage resolves
# (box_overlapping 15.3, chair_soup 16.5); the support-structure 3MF has 21.7 (2.2M pairs for
# 102k faces: 1.8 GB and ~10 s in the narrow phase before a later budget gives up anyway).
PAIRS_PER_FACE = 18
PAIRS_FLOOR = 100_000
SEGMENTS_PER_FACE = 2.0
SEGMENTS_FLOOR = 2_000
# A face's segments are compared by their boxes (triple_points.py), no longer all pairs at once: a bar
# crossed by 100 cubes (faces cut 409 times, cut work 1.16M) cuts in 2.3 s at load 10 (bench/README.md).
# Coplanar pairs give 0 (flat neighbours) to 6 segments each: box_overlapping 42,917 pairs for
# 8,768 segments in all, prusa_coreone_gantry 687,340 for 264,742 (given up on after 30 s).
COPLANAR_PER_SEGMENT = 4.0
# Per face 20, not 100: the support-structure 3MF (102,362 faces, 1,188 support pieces on a
# cube) has cut work 8.6M, under 100/face; cutting took 28 s at load 2, and then the far field
# gave up anyway. At 20/face it gives up before the cut.
CUT_WORK_PER_FACE = 20.0
CUT_WORK_FLOOR = 2_000_000
MAX_SEGMENTS_PER_FACE = 2000
FAR_PER_FACE = 200
FAR_FLOOR = 2_000_000
NEAR_PER_FACE = 1000
NEAR_FLOOR = 8_000_000


def over_face_limit(m: int) -> str | None:
    """Why resolve would give up on a mesh of m faces before any work (``WorkBudget(m).faces()``), or None."""
    try:
        WorkBudget(m).faces()
    except WorkBudgetExceeded as e:
        return str(e)
    return None


def unresolved_report(vertices: np.ndarray, why: str, tolerance: float | None,
                      seen: dict[str, int] | None = None) -> IntersectionReport:
    """The report of a mesh returned unchanged: not resolved because of ``why`` (closed=False: keep the input).

    ``seen``: the counts the budget checked before giving up (``WorkBudget.used``); the intersecting
    pairs already found are reported, so a mesh kept with its crossings says it has them.
    """
    report = IntersectionReport(status="flagged", operation="resolve", note=f"not resolved: {why}; input returned",
                                tolerance=float(tolerance or 0.0), tolerance_derived=tolerance is None,
                                closed=False, flags_total=1,
                                pairs_intersecting=int((seen or {}).get("intersecting pairs", 0)))
    # compiled when built: numpy's mean over axis 0 makes one call per row (10 ms at 500k vertices)
    centre = kernels.column_means(vertices) if len(vertices) else np.zeros(3)
    if centre is None:
        centre = vertices.mean(axis=0)
    report.flags = [IntersectionReport.Flag(kind="not_resolved", faces=[], note=why,
                                            point=(float(centre[0]), float(centre[1]), float(centre[2])))]
    return report


class WorkBudgetExceeded(RuntimeError):
    """The predicted work of a phase exceeds the budget: resolve returns its input (flagged)."""


@dataclass
class WorkBudget:
    """Limits for one mesh of m faces (see the module docstring); scale multiplies every limit."""

    m: int
    scale: float = 1.0
    used: dict[str, int] = field(default_factory=dict)  # the counts checked so far (for reports and tests)
    gave_up: str | None = None  # why the work was given up on (a limit exceeded), once it was

    def _limit(self, per_face: float, floor: float) -> int:
        return int(self.scale * (per_face * self.m + floor))

    def _check(self, what: str, value: float, limit: float, key: str | None = None) -> None:
        self.used[key or what.split(" (")[0]] = int(value)
        if value > limit:
            raise WorkBudgetExceeded(f"work budget: {what} {int(value)} > {int(limit)} (mesh of {self.m} faces)")

    def faces(self) -> None:
        self._check("faces", self.m, self.scale * MAX_FACES)

    def pairs_limit(self) -> int:
        return self._limit(PAIRS_PER_FACE, PAIRS_FLOOR)

    def segments(self, n: int) -> None:
        self._check("intersecting pairs", n, self._limit(SEGMENTS_PER_FACE, SEGMENTS_FLOOR))

    def coplanar(self, n_pairs: int) -> None:
        """Checked before the coplanar pairs are cut out: their segments would exceed the segment limit."""
        self._check(f"coplanar pairs (/ {COPLANAR_PER_SEGMENT:g})", n_pairs / COPLANAR_PER_SEGMENT,
                    self._limit(SEGMENTS_PER_FACE, SEGMENTS_FLOOR))

    def cut(self, per_face: list[int]) -> None:
        if per_face:
            self._check("segments in one face", max(per_face), self.scale * MAX_SEGMENTS_PER_FACE)
        self._check("cut work (sum of squared segments per face)", sum(s * s for s in per_face),
                    self._limit(CUT_WORK_PER_FACE, CUT_WORK_FLOOR))

    def cut_floor(self, per_face: np.ndarray) -> None:
        """``cut`` on lower bounds of some faces' segment counts (cut_probe.py, before the broad phase):
        over a limit here, the cut's own check would be over it too."""
        if len(per_face):
            self._check("segments in one face at least", int(per_face.max()), self.scale * MAX_SEGMENTS_PER_FACE,
                        key="segments in one face (floor)")
        self._check("cut work (sum of squared segments per face) at least",
                    int(np.square(per_face, dtype=np.int64).sum()), self._limit(CUT_WORK_PER_FACE, CUT_WORK_FLOOR),
                    key="cut work (floor)")

    def cut_limit(self) -> int:
        return self._limit(CUT_WORK_PER_FACE, CUT_WORK_FLOOR)

    def far_field(self, n: int) -> None:
        self._check("winding-number far field (points x clusters)", n, self._limit(FAR_PER_FACE, FAR_FLOOR))

    def near_field(self, n: int) -> None:
        self._check("winding-number near field (points x nearby faces)", n, self._limit(NEAR_PER_FACE, NEAR_FLOOR))
