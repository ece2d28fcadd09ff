"""Intersection removal and CSG after Segal & Sequin, "Partitioning Polyhedral Objects into
Nonintersecting Parts" (shared/papers/intersections-csg-segal-sequin.txt).

``resolve_intersections`` returns the boundary of the union of what one mesh encloses;
``boolean_meshes`` / ``boolean_all`` compute union, intersection and difference of solids.
Modules, in the order the engine runs them:
- broad (box pairs on grids; pair_tests: the tests a candidate pair passes; box_sweep: the pairs
  of a few faces), narrow (segments per pair; endpoints: a face against the other's plane),
  points (shared vertices, merges), segments (the merged segments, which faces they cut, the
  points they share with edges);
- triple_points (T-contacts and crossings of segments in a face), cut (per-face arrangement and
  triangulation; chords: the faces cut by one chord);
- classify (patches, Table 1; point_winding: the winding numbers at their query points);
- arrangement (the phases from input faces to classified patches), selection (one operation's
  result from them; pockets: resolve's clean-up of slivers and touching shells; verdict: whether a
  result is trusted), result (the result type), engine (the entry points, resolve's retries);
- tolerances (every tolerance and its reason), budget (the work budget).

The engine (scipy.sparse, scipy.spatial, manifold3d: ~0.5 s of imports) loads on first use of
these names, so a caller that only reads the budget (a mesh over it) does not pay for it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .engine import IntersectionResult, boolean_all, boolean_meshes, resolve_intersections, split_sheet

__all__ = ["IntersectionResult", "boolean_all", "boolean_meshes", "resolve_intersections", "split_sheet"]


def __getattr__(name: str) -> Any:
    if name in __all__:
        from . import engine

        return getattr(engine, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
