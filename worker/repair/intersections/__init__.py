"""Intersection removal and CSG after Segal & Sequin, "Partitioning Polyhedral Objects into
Nonintersecting Parts" (shared/papers/intersections-csg-segal-sequin.txt).

``resolve_intersections`` returns the boundary of the union of what one mesh encloses;
``boolean_meshes`` / ``boolean_all`` compute union, intersection and difference of solids.
Modules: broad (box pairs), narrow (segments per pair), points (shared vertices, merges),
cut (per-face arrangement and triangulation), classify (patches, winding numbers, Table 1),
engine (the recipe), tolerances (every tolerance and its reason).
"""

from .engine import IntersectionResult, boolean_all, boolean_meshes, resolve_intersections

__all__ = ["IntersectionResult", "boolean_all", "boolean_meshes", "resolve_intersections"]
