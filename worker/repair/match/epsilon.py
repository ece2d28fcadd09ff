"""Estimating the voting threshold ε from the border gaps (beyond Barequet & Sharir).

The paper takes ε as the user's a-priori guess of the gap width (§5.2) and names a badly
chosen ε as its main failure mode (§8). Here, when the caller gives none, ε is read from
the data: for sampled border footprints (§5.1), the distance to the nearest footprint
that could vote with it — the same tests as in ``match`` (tangents parallel or
anti-parallel, direct only between components, the side test when faces are given, not
a neighbour along the same loop). Preferably only partners between long borders of
different components count (the patch-to-patch cracks the matching is for): the
near-duplicate vertices and tiny holes inside patches give many short, unrelated
borders. These distances have a strong mode at the crack width plus the discretization
offset; ε is a safety factor times the 95th percentile of that lower mode, between a
floor (zero-width cracks, T-junctions: the gap is 0 but footprints of the two sides are
up to s/2 apart) and a cap (the paper's ε/s = 0.5 mm / 0.1 mm).
"""

from __future__ import annotations

import numpy as np

from worker.repair.match.footprints import BorderSamples, sample_borders, side_ok
from worker.repair.report import EpsilonEstimate
from worker.repair.tolerances import (
    EPSILON_BIN_DECADES,
    EPSILON_CAP_STEPS,
    EPSILON_FLOOR_STEPS,
    EPSILON_LONG_LOOP_STEPS,
    EPSILON_SAFETY,
    EPSILON_VALLEY,
    SAME_LOOP_ARC_EPS,
    SAME_LOOP_ARC_STEPS,
    TANGENT_COS,
)


def estimate_epsilon(
    vertices: np.ndarray,
    loops: tuple[np.ndarray, ...] | list[np.ndarray],
    *,
    discretization: float,
    loop_component: np.ndarray | None = None,
    faces: np.ndarray | None = None,
    loop_edges: tuple[np.ndarray, ...] | None = None,
    max_samples: int = 10000,
    samples: BorderSamples | None = None,
) -> EpsilonEstimate:
    """Estimate ε (in the units of ``vertices``) from the border geometry.

    vertices : (n, 3) float64; loops : border loops as for ``match_border_portions``;
    loop_component : optional (b,) int64 (enables the component rules); faces : optional
    (m, 3) int64 (enables the side test); loop_edges : optional, the face owning each loop
    edge (``BorderLoops.loop_edges``). Deterministic: samples are evenly strided. samples : the
    loops' footprints (and in-face directions) made by the caller already (``sample_borders``).
    """
    s = float(discretization)
    floor, cap = EPSILON_FLOOR_STEPS * s, EPSILON_CAP_STEPS * s
    loops = [np.asarray(lp, dtype=np.int64) for lp in loops]
    with_faces = faces is not None and len(faces) > 0
    border = sample_borders(np.asarray(vertices, dtype=np.float64), loops, s, faces if with_faces else None, loop_edges,
                            given=samples)
    fp = border.footprints
    n = len(fp.points)
    detail: dict[str, float] = {"floor": floor, "cap": cap, "footprints": float(n)}
    method = (f"{EPSILON_SAFETY:g} × p95 of the lower mode of nearest-partner footprint distances, "
              f"clipped to [{EPSILON_FLOOR_STEPS:g} s, {EPSILON_CAP_STEPS:g} s]")
    if n < 2:
        return EpsilonEstimate(value=floor, method=method + "; no border: floor", samples=0, detail=detail)

    sample = np.arange(0, n, max(1, n // max_samples))
    from scipy.spatial import cKDTree  # 75 ms of import: only inputs with borders need it

    m = cKDTree(fp.points[sample]).sparse_distance_matrix(fp.tree, cap, output_type="ndarray")
    qi, qj, d = sample[m["i"]].astype(np.int64), m["j"].astype(np.int64), m["v"]
    la, lb = fp.loop[qi], fp.loop[qj]
    cos = np.einsum("ij,ij->i", fp.tangent[qi], fp.tangent[qj])
    comp = np.asarray(loop_component, dtype=np.int64) if loop_component is not None else np.arange(len(loops))
    cross = comp[la] != comp[lb]
    ok = (cos < -TANGENT_COS) | ((cos > TANGENT_COS) & cross)
    min_arc = SAME_LOOP_ARC_STEPS * s if with_faces else SAME_LOOP_ARC_EPS * cap
    cnt = fp.count[la]
    dk = (fp.index[qj] - fp.index[qi]) % cnt
    ok &= (la != lb) | (np.minimum(dk, cnt - dk) * fp.step[la] > min_arc)
    if border.inward is not None and with_faces:
        idx = np.flatnonzero(ok)
        ok[idx] = side_ok(fp, border.inward, qi[idx], qj[idx], s)

    long_loop = fp.perimeter >= EPSILON_LONG_LOOP_STEPS * s
    crack = ok & cross & long_loop[la] & long_loop[lb]
    nearest_all = _nearest(len(sample), m["i"][ok], d[ok])
    nearest_crack = _nearest(len(sample), m["i"][crack], d[crack])
    n_crack = int(np.isfinite(nearest_crack).sum())
    use_crack = n_crack >= max(100, 0.05 * len(sample))
    dist = nearest_crack if use_crack else nearest_all
    dist = dist[np.isfinite(dist)]
    detail.update(samples_with_partner=float(len(dist)), samples_between_patches=float(n_crack),
                  fraction_with_partner=float(np.isfinite(nearest_all).mean()))
    if len(dist) == 0:
        return EpsilonEstimate(value=floor, method=method + "; no border pair within the cap: floor",
                               samples=len(sample), detail=detail)

    upper = _lower_mode_upper(dist, s, cap)
    low = dist[dist <= upper]
    p95 = float(np.quantile(low, 0.95))
    value = float(np.clip(EPSILON_SAFETY * p95, floor, cap))
    detail.update(median=float(np.median(dist)), lower_mode_upper=upper, lower_mode_fraction=len(low) / len(dist),
                  p95_lower_mode=p95)
    which = "between long borders of different components" if use_crack else "between any borders"
    return EpsilonEstimate(value=value, method=f"{method}; partners {which}", samples=len(sample), detail=detail)


def _nearest(k: int, idx: np.ndarray, d: np.ndarray) -> np.ndarray:
    """(k,) smallest d per sample index (inf where none)."""
    out = np.full(k, np.inf)
    np.minimum.at(out, idx, d)
    return out


def _lower_mode_upper(dist: np.ndarray, s: float, cap: float) -> float:
    """Upper end of the lowest strong mode of ``dist`` (> 0), in a log histogram: from the
    highest bin, right until the (3-bin smoothed) density falls below EPSILON_VALLEY × peak."""
    lo = np.log10(s * 1e-3)
    hi = np.log10(cap)
    edges = np.arange(lo, hi + EPSILON_BIN_DECADES, EPSILON_BIN_DECADES)
    h, _ = np.histogram(np.log10(np.maximum(dist, s * 1e-3)), bins=edges)
    sm = np.convolve(h, np.ones(3) / 3, mode="same")
    k = int(np.argmax(sm))
    below = np.flatnonzero(sm[k:] < EPSILON_VALLEY * sm[k])
    if len(below) == 0:
        return float(cap)
    return float(10 ** edges[k + int(below[0])])
