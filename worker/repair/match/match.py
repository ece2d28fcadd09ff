"""Matching border portions (Barequet & Sharir §5.1–5.2).

Every border loop is discretized into equally spaced footprints (§5.1). Footprint pairs
closer than ε vote for a (border pair, kind, shift) alignment (§5.2); vote peaks — runs of
adjacent shifts — are extended into matches that tolerate up to ``max_mismatches``
successive unmatched footprints, scored Σ 1/(d + offset) (§8), thresholded (more than
``min_votes`` matched footprints, score above ``min_score``), and portions claimed by
several significant candidates are resolved (§5.2, last paragraph; see below).
Each surviving candidate is mapped back to the ORIGINAL border vertices it covers, which
is what the stitcher joins (no vertex is moved or added).

Beyond the paper:

* range search is a ``scipy.spatial.cKDTree`` (not the projection heuristic);
* each pair votes for ONE kind, chosen by the footprint tangents: anti-parallel tangents
  vote inverted, parallel ones direct, near-perpendicular ones (crack junctions) do not
  vote. The paper lets every pair vote for both kinds and relies on the peaks;
* side test (when ``faces`` is given, see ``side_ok``): a pair does not vote when each
  footprint lies in front of the other's face — two sides of a crack face away from each
  other, whereas the two edges of an acute face corner or of a face strip thinner than ε
  face each other and must not be sewn. Same-loop footprints then vote from 1.5 s of arc
  apart (slits and near-duplicate spikes are zipped to their tip); without faces, only
  from 2ε apart (hairpins of one border are ambiguous);
* a match that runs across the point where loop a's numbering wraps is found as two
  vote peaks (§5.2 breaks every cycle at an arbitrary vertex) and joined again;
* a footprint claimed by several significant candidates stays with the highest-scoring
  one instead of being removed from all of them (§5.2, last paragraph). On the corpus
  this leaves fewer and smaller holes, most of all where near-duplicate vertices make
  many short candidates around the long true ones;
* a match side that maps to a single vertex (a match lying within one edge of a coarse
  chord) takes the whole enclosing edge, and every border edge goes to one candidate
  only (better first; ends shortened, else dropped): each stitch strip shares an edge
  with both sides and none hangs by a vertex (a pinch, which hole filling can turn into
  a handle);
* a second voting round at the paper's ε/s ratio among the footprints the first round
  left uncovered, between different components only (see ``match_border_portions``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from worker.repair.match.chord import widening
from worker.repair.match.footprints import BorderSamples, sample_borders
from worker.repair.match.runs import Runs, RunStats
from worker.repair.match.spans import Span, claim_loop_edges, run_spans
from worker.repair.match.voting import MatchThresholds, vote_and_extend
from worker.repair.report import MatchReport
from worker.repair.tolerances import (
    WIDE_EPSILON_STEPS,
)


@dataclass(frozen=True, eq=False)  # holds arrays: identity equality
class Match:
    """One candidate match, mapped back to original border vertices.

    chain_a : (ka,) int64 vertex ids along loop a, in loop-a order.
    chain_b : (kb,) int64 vertex ids of loop b running alongside chain_a (reversed loop-b
    order when ``inverted``). ``cyclic``: both whole loops matched end to end; the chains
    close on themselves (chain[-1] is followed by chain[0]). points : matched footprint
    pairs (votes); length : arc length on loop a; gaps : footprint pair distances.
    """

    id: int
    loop_a: int
    loop_b: int
    component_a: int
    component_b: int
    inverted: bool
    chain_a: np.ndarray
    chain_b: np.ndarray
    cyclic: bool
    score: float
    points: int
    length: float
    mean_gap: float
    max_gap: float


@dataclass(frozen=True, eq=False)  # holds arrays: identity equality
class MatchResult:
    """candidates : matches that passed the thresholds and the overlap removal (ids 0..k-1).

    reports : one MatchReport per candidate (same order and id, accepted=True), then one
    per significant run rejected here (reason filled, ids k, k+1, ...).
    n_points : footprints over all loops; n_pairs : voting footprint pairs within ε;
    n_peaks : vote peaks; n_small : runs dropped for too few votes (both rounds).
    epsilon_wide : ε of the second round (= epsilon when it did not run).
    """

    candidates: tuple[Match, ...]
    reports: tuple[MatchReport, ...]
    n_points: int
    n_pairs: int
    n_peaks: int
    n_small: int
    epsilon: float
    discretization: float
    epsilon_wide: float


def match_border_portions(
    vertices: np.ndarray,
    loops: tuple[np.ndarray, ...] | list[np.ndarray],
    loop_component: np.ndarray,
    *,
    epsilon: float,
    discretization: float,
    max_mismatches: int = 2,
    min_votes: int = 10,
    min_score: float = 25.0,
    score_offset: float = 0.1,
    faces: np.ndarray | None = None,
    loop_edges: tuple[np.ndarray, ...] | None = None,
    wide_factor: float = WIDE_EPSILON_STEPS,
    local_epsilon: bool = False,
    samples: BorderSamples | None = None,
) -> MatchResult:
    """Find candidate matches between border portions (§5.1–5.2).

    vertices : (n, 3) float64. loops : b int64 arrays of vertex ids, each a directed simple
    cycle following the border edge direction in its face. loop_component : (b,) int64.
    faces : optional (m, 3) int64 faces the loops were found in; enables the side test.
    loop_edges : optional, the face owning each loop edge (``BorderLoops.loop_edges``).
    Lengths (epsilon, discretization, score_offset) are in the units of ``vertices``.

    Inverted matches are allowed anywhere; direct matches only between different
    components (accepting one means flipping one component, decided by ``select``).

    A second round (beyond the paper) votes again with ε₂ = max(ε, wide_factor · s) — the
    paper's ε/s ratio — among the footprints no first-round candidate covers, between
    different components only: where two patches' tessellations of one curved edge differ
    by more than ε (a coarse chord against a fine arc), never competing with the clean
    first-round matches. wide_factor = 0: off.

    local_epsilon (beyond the paper): in both rounds a pair votes within ε plus a multiple of
    the larger local chord error of its two footprints (``chord``): the crack between two
    tessellations of a curved edge is as wide as the coarser one's sagitta there. Off by
    default: on cad/exhaust_c__holes the longer matches it makes along curved rims are
    refused by the zipper (they would drop input surface) and their strips cross.

    samples : the loops' footprints at ``discretization`` (and in-face directions, with faces) made
    by the caller already (``sample_borders``).
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    loop_component = np.asarray(loop_component, dtype=np.int64)
    loops = [np.asarray(lp, dtype=np.int64) for lp in loops]
    border = sample_borders(vertices, loops, discretization, faces if faces is not None and len(faces) else None,
                            loop_edges, given=samples)
    fp = border.footprints
    n = len(fp.points)
    max_step = max_mismatches + 1
    if n < 2:
        return MatchResult((), (), n, 0, 0, 0, epsilon, discretization, epsilon)
    inward = border.inward
    thresholds = MatchThresholds(min_votes, min_score, score_offset, max_step, discretization)

    widen = widening(vertices, loops, fp, inward) if local_epsilon else None
    rounds = [vote_and_extend(fp, np.ones(n, dtype=bool), epsilon=epsilon, loop_component=loop_component,
                              inward=inward, thresholds=thresholds, widen=widen)]
    eps2 = max(epsilon, wide_factor * discretization)
    if wide_factor > 0 and eps2 > epsilon:
        free = ~rounds[0].covered(fp, max_step)
        if free.sum() >= 2:
            rounds.append(vote_and_extend(fp, free, epsilon=eps2, loop_component=loop_component, inward=inward,
                                          thresholds=thresholds, cross_only=True, widen=widen))

    # ---- map back to original border vertices; border edges go to the better candidate
    todo: list[tuple[int, Span]] = []
    for k, rd in enumerate(rounds):
        sel = np.flatnonzero(rd.final)
        sel = sel[np.argsort(-rd.trimmed_stats.score[sel], kind="stable")]
        todo += [(k, sp) for sp in run_spans(rd.trimmed, sel, fp, loops, vertices, max_step)]
    claim_loop_edges([sp for _, sp in todo], [int(rounds[k].trimmed.loop_a[sp.run]) for k, sp in todo],
                      [int(rounds[k].trimmed.loop_b[sp.run]) for k, sp in todo], loops)
    todo.sort(key=lambda x: (x[0], x[1].run))
    candidates: list[Match] = []
    reports: list[MatchReport] = []
    rejected: list[tuple[Runs, RunStats, int, str]] = []
    for k, sp in todo:
        rd = rounds[k]
        tr, st2, r = rd.trimmed, rd.trimmed_stats, sp.run
        if sp.dropped:
            rejected.append((tr, st2, r, sp.dropped))
            continue
        a, b = int(tr.loop_a[r]), int(tr.loop_b[r])
        chain_a, chain_b = sp.chains(loops[a], loops[b], bool(tr.inverted[r]))
        m = Match(
            id=len(candidates), loop_a=a, loop_b=b, component_a=int(loop_component[a]),
            component_b=int(loop_component[b]), inverted=bool(tr.inverted[r]), chain_a=chain_a,
            chain_b=chain_b, cyclic=sp.cyclic, score=float(st2.score[r]), points=int(st2.points[r]),
            length=float(st2.length[r]), mean_gap=float(st2.mean_gap[r]), max_gap=float(st2.max_gap[r]),
        )
        candidates.append(m)
        reports.append(_report(m.id, tr, st2, r, loop_component, True, None, m))
    for rd in rounds:
        for r in np.flatnonzero(rd.sig & ~rd.survived).tolist():
            rejected.append((rd.runs, rd.stats, r, "overlaps other candidates"))
    for runs, st, r, why in rejected:
        reports.append(_report(len(reports), runs, st, r, loop_component, False, why))
    return MatchResult(tuple(candidates), tuple(reports), n, sum(rd.n_pairs for rd in rounds),
                       sum(rd.n_peaks for rd in rounds), sum(rd.n_small for rd in rounds), epsilon,
                       discretization, eps2 if len(rounds) > 1 else epsilon)


def _report(rid: int, runs: Runs, st: RunStats, r: int, loop_component: np.ndarray, accepted: bool,
            reason: str | None, m: Match | None = None) -> MatchReport:
    a, b = int(runs.loop_a[r]), int(runs.loop_b[r])
    return MatchReport(
        id=rid, border_a=a, border_b=b, component_a=int(loop_component[a]), component_b=int(loop_component[b]),
        kind="inverted" if runs.inverted[r] else "direct", points=int(st.points[r]), length=float(st.length[r]),
        mean_gap=float(st.mean_gap[r]), max_gap=float(st.max_gap[r]), score=float(st.score[r]),
        accepted=accepted, reason=reason,
        vertices_a=len(m.chain_a) if m is not None else 0, vertices_b=len(m.chain_b) if m is not None else 0,
    )
