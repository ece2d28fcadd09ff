"""Selecting a consistent subset of candidate matches (Barequet & Sharir §5.3).

Nodes of the match graph are the connected components, not the borders: all borders of
one component share its orientation, which is exactly what the paper's artificial,
dominating matches between the borders of one component enforce (step 1). The number of
such artificial matches (borders − 1 per component with several borders) is reported.

An inverted match keeps the two components' relative orientation (parity 0), a direct one
flips one of them (parity 1). Step 2: a DFS assigns parities and checks every back edge;
if all agree, every candidate is accepted. Otherwise steps 3–4: union–find with one
inconsistency bit per node relative to its parent (XOR along the find path), matches in
decreasing score order, a match inside one set accepted only if its parity agrees.

Step 5 (which side of each joined group is flipped) is free: orientation is relative and
the global outward decision is made later. The paper keeps each group consistent with its
root; when ``component_faces`` is given we instead flip whichever side of each group has
fewer faces (same matches accepted, fewer faces touched).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from worker.repair.report import SelectionReport
from worker.repair.topology.components import connected_labels


class _Candidate(Protocol):
    """What selection needs of a match (``match.Match`` satisfies it)."""

    @property
    def loop_a(self) -> int: ...
    @property
    def loop_b(self) -> int: ...
    @property
    def inverted(self) -> bool: ...
    @property
    def score(self) -> float: ...


@dataclass(frozen=True, eq=False)  # holds arrays: identity equality
class Selection:
    """accepted : (k,) bool per candidate. flip_component : (c,) bool, components whose faces
    must be reversed. parity : (c,) int64 orientation bit relative to the group root before
    the flip choice. group : (c,) int64 connected group (joined by accepted matches).
    reasons : per candidate, None when accepted."""

    accepted: np.ndarray
    flip_component: np.ndarray
    group: np.ndarray
    reasons: tuple[str | None, ...]
    report: SelectionReport


def select_consistent_matches(
    candidates: Sequence[_Candidate],
    loop_component: np.ndarray,
    n_components: int,
    *,
    component_faces: np.ndarray | None = None,
) -> Selection:
    """Choose a consistent subset of ``candidates`` and the components to flip (§5.3).

    loop_component : (b,) int64 component of each border loop. component_faces : optional
    (c,) int64 face count per component, used only to flip the smaller side of each group.
    """
    loop_component = np.asarray(loop_component, dtype=np.int64)
    k = len(candidates)
    ca = np.array([loop_component[m.loop_a] for m in candidates], dtype=np.int64)
    cb = np.array([loop_component[m.loop_b] for m in candidates], dtype=np.int64)
    par = np.array([0 if m.inverted else 1 for m in candidates], dtype=np.int64)
    score = np.array([m.score for m in candidates], dtype=np.float64)
    loops_per_comp = np.bincount(loop_component, minlength=n_components) if len(loop_component) else \
        np.zeros(n_components, np.int64)
    artificial = int(np.maximum(loops_per_comp - 1, 0).sum())

    parity, consistent = _dfs_parity(ca, cb, par, n_components)
    if consistent:
        accepted = np.ones(k, dtype=bool)
        method = "dfs"
    else:
        accepted, parity = _union_find(ca, cb, par, score, n_components)
        method = "union_find"

    group = _groups(ca[accepted], cb[accepted], n_components)
    flip = parity.astype(bool)
    if component_faces is not None:
        cf = np.asarray(component_faces, dtype=np.int64)
        flipped_faces = np.bincount(group, weights=cf * flip, minlength=n_components)
        total_faces = np.bincount(group, weights=cf, minlength=n_components)
        invert = flipped_faces * 2 > total_faces
        flip = flip ^ invert[group]
    reasons = tuple(None if a else "inconsistent orientation with higher-scoring matches" for a in accepted)
    report = SelectionReport(
        consistent=consistent,
        method=method,
        artificial_matches=artificial,
        rejected_inconsistent=int((~accepted).sum()),
        components_flipped=[int(c) for c in np.nonzero(flip)[0]],
        faces_flipped=int(np.asarray(component_faces)[flip].sum()) if component_faces is not None else 0,
    )
    return Selection(accepted, flip, group, reasons, report)


def _dfs_parity(ca: np.ndarray, cb: np.ndarray, par: np.ndarray, n: int) -> tuple[np.ndarray, bool]:
    """Step 2: parity of each node relative to the root of its DFS tree; all edges agree?"""
    adj: list[list[tuple[int, int]]] = [[] for _ in range(n)]
    for a, b, p in zip(ca.tolist(), cb.tolist(), par.tolist(), strict=True):
        adj[a].append((b, p))
        adj[b].append((a, p))
    parity = np.full(n, -1, dtype=np.int64)
    consistent = True
    for root in range(n):
        if parity[root] >= 0:
            continue
        parity[root] = 0
        stack = [root]
        while stack:
            x = stack.pop()
            for y, p in adj[x]:
                want = parity[x] ^ p
                if parity[y] < 0:
                    parity[y] = want
                    stack.append(y)
                elif parity[y] != want:
                    consistent = False
    return parity, consistent


def _union_find(ca: np.ndarray, cb: np.ndarray, par: np.ndarray, score: np.ndarray,
                n: int) -> tuple[np.ndarray, np.ndarray]:
    """Steps 3–4: greedy by decreasing score; returns accepted and parity to the set root."""
    parent = list(range(n))
    bit = [0] * n  # inconsistency with the parent
    rank = [0] * n

    def find(x: int) -> tuple[int, int]:
        path = []
        while parent[x] != x:
            path.append(x)
            x = parent[x]
        root, acc = x, 0
        for y in reversed(path):  # compress: each node points at the root with its XOR
            acc ^= bit[y]
            bit[y] = acc
            parent[y] = root
        return root, (bit[path[0]] if path else 0)

    accepted = np.zeros(len(ca), dtype=bool)
    for m in np.argsort(-score, kind="stable"):
        a, b, p = int(ca[m]), int(cb[m]), int(par[m])
        ra, pa = find(a)
        rb, pb = find(b)
        if ra != rb:
            if rank[ra] > rank[rb]:
                ra, rb, pa, pb = rb, ra, pb, pa
            parent[ra] = rb
            bit[ra] = pa ^ pb ^ p
            rank[rb] += rank[ra] == rank[rb]
            accepted[m] = True
        elif pa ^ pb == p:
            accepted[m] = True
    parity = np.array([find(x)[1] for x in range(n)], dtype=np.int64)
    return accepted, parity


def _groups(ca: np.ndarray, cb: np.ndarray, n: int) -> np.ndarray:
    """Connected groups of components joined by the given matches: (n,) int64 labels."""
    return connected_labels(ca, cb, n)[1]
