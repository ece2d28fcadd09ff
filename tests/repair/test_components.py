"""connected_labels: scipy's components and numbering, without scipy on the way."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from worker.repair.topology import components
from worker.repair.topology.components import connected_labels


def _scipy(lo: np.ndarray, hi: np.ndarray, n: int) -> tuple[int, np.ndarray]:
    k, labels = connected_components(coo_matrix((np.ones(len(lo)), (lo, hi)), shape=(n, n)), directed=False)
    return int(k), labels


@pytest.mark.parametrize("rounds", [components.MAX_ROUNDS, 1, 0])
def test_connected_labels_random_graphs_match_scipy(monkeypatch: pytest.MonkeyPatch, rounds: int) -> None:
    monkeypatch.setattr(components, "MAX_ROUNDS", rounds)  # 1 and 0: the scipy finish
    rng = np.random.default_rng(7)
    for _ in range(60):
        n = int(rng.integers(1, 300))
        e = int(rng.integers(0, 2 * n))
        lo, hi = rng.integers(0, n, e), rng.integers(0, n, e)
        k, labels = connected_labels(lo, hi, n)
        k_ref, ref = _scipy(lo, hi, n)
        assert k == k_ref
        np.testing.assert_array_equal(labels, ref)


def test_connected_labels_long_path_in_random_order() -> None:
    order = np.random.default_rng(3).permutation(50_000)
    k, labels = connected_labels(order[:-1], order[1:], 50_000)
    assert k == 1 and not labels.any()


def test_connected_labels_numbers_components_by_smallest_node() -> None:
    k, labels = connected_labels(np.array([4, 1]), np.array([2, 3]), 5)
    assert k == 3
    np.testing.assert_array_equal(labels, [0, 1, 2, 1, 2])
