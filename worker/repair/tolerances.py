"""Tolerances and thresholds of the repair stages, each with the reason for its value.

Lengths are relative (to the discretization s, to ε, to a box diagonal or a coordinate's
magnitude) unless their name ends in ``_MM``; the per-job parameters (ε, s, votes, score,
weights) are fields of ``params.RepairParams``, not here. Algorithm budgets internal to one
numerical method (the surface fit's start counts, the fairing's relaxation passes) stay in
their module next to that method.
"""

from __future__ import annotations

import numpy as np

# ---------------------------------------------------------------- units and scale (§8)

# The paper's discretization step s for parts of 2–200 mm (Barequet & Sharir §8).
DEFAULT_DISCRETIZATION_MM = 0.1
# Part sizes the paper's millimetre defaults were chosen for; outside it they scale.
PAPER_SIZE_RANGE_MM = (2.0, 200.0)
# s is raised (and the report says so) when the borders would get more footprints than this:
# voting memory grows with the footprint count.
MAX_BORDER_POINTS = 2_000_000
# The footprints (§5.1) are the border polygons' signatures. Where the borders' typical edge (half
# the border length lies on edges at least that long) holds fewer than this many steps s, the
# defaults are out of proportion to the part: the paper's 0.1 mm on its 2–20 cm CAD parts leaves
# several per edge (the corpus's cracked millimetre parts: 3.4 at least), the same parts written
# in inches or metres got 0.2–1.5 (bench/README.md) ...
MIN_FOOTPRINTS_PER_EDGE = 2.0
# ... and s is then that edge over this: the paper's proportion, 0.1 mm against the ~1 mm chords of
# a CAD tessellation of a 2–20 cm part. 4 left the chair seat in inches with 230 crossing pairs.
FOOTPRINTS_PER_EDGE = 10.0

# ---------------------------------------------------------------- cleanup

# Relative error bound of the float64 cross product below which the exact collinearity test decides.
CROSS_ERROR_BOUND = 8 * np.finfo(np.float64).eps

# ---------------------------------------------------------------- nearby border vertices

# Default merge radius: this fraction of the bounding-box diagonal (a float32 export's
# near-duplicates are ~1e-7 of it apart), and at most this share of s (never a footprint step).
RADIUS_DIAGONAL_FRACTION = 1e-4
RADIUS_MAX_STEPS = 0.25

# ---------------------------------------------------------------- matching (§5.1–5.2)

# |cos| of the tangent angle above which a footprint pair votes (60°): below it the two
# footprints do not run along each other (typically a crack junction).
TANGENT_COS = 0.5
# Side test: a pair is refused when, across the border (tangent removed), each footprint lies
# within 60° of the other's in-face direction and more than a quarter step into it.
SIDE_COS = 0.5
SIDE_TOL_STEPS = 0.25
# With the side test, same-loop footprints vote from this many s of arc apart: slits and
# near-duplicate spikes are zipped to their tip.
SAME_LOOP_ARC_STEPS = 1.5
# Without the side test, same-loop footprints closer than this many ε along the loop are
# neighbours around a hairpin, not two sides of a crack.
SAME_LOOP_ARC_EPS = 2.0
# Empty shift bins tolerated inside one vote peak (arc-length drift between the two sides).
PEAK_BIN_GAP = 1
# Runs whose scores agree within this fraction of the largest are a tie (the same footprints at the same
# distances, summed in another order: a border pair matching either way round, zero gap): the inverted
# run, which keeps the input's own orientation, claims the footprints first (boolean_glb's plate and
# block, touching along an edge, were otherwise joined with the block inside out by 3e-13 of score).
SCORE_TIE_FRACTION = 1e-9
# Second voting round at ε₂ = max(ε, this × s): the paper's ε/s ratio (0.5 mm / 0.1 mm).
WIDE_EPSILON_STEPS = 5.0

# Zipping (match/zipper.py): a chain vertex moves onto the other chain by at most this many
# times the match's largest footprint gap (its width varies between footprints).
ZIP_GAP_FACTOR = 2.0
# A match is zipped when no moved vertex or rerouted edge of the side that moves leaves the
# plane of a face beside it by more than this fraction of the bounding-box diagonal (nor the
# move limit above); else the merge rule's strip keeps both sides where they were. A plane's
# border slides within its plane for free; a coarse chord of a curve rerouted along a fine
# one, or a jittered border, bends its facets. A quarter of the 1e-3 the corpus's faithful
# gate allows (bench/README.md).
ZIP_DIAGONAL_FRACTION = 2.5e-4
# Nor when the side that moves would retreat into its own faces (rerouted through the other
# side's vertices, or moved back) by more than this fraction of the diagonal where no face
# of the other side lies over what it leaves: that input surface would be gone. Half the
# 1e-3 of the faithful gate; the measure (vertices and inserted points against the chain
# edges beside them) is an upper bound of what the gate's sampling sees.
ZIP_RETREAT_FRACTION = 5e-4
# A vertex becomes the other chain's vertex when it falls within this fraction of both
# vertices' edges of it: splitting an edge that close would leave a sliver.
ZIP_MERGE_EDGE_FRACTION = 0.3
# A moved or split face must keep its normal within 60° of the input face's.
ZIP_FACE_COS = 0.5
# Rounds of zipping, each without the matches whose zip failed a check in the one before.
ZIP_ROUNDS = 4

# Local chord error (match/chord.py): a border vertex turning by less than this (radians)
# lies on a curve its edges cut into chords; one turning more is a corner of the part.
CHORD_MAX_TURN = 0.6
# A footprint pair votes within ε + this × the larger chord error (sagitta) of the two
# footprints' border edges: the crack between a coarse chord and a fine arc of one curved
# edge is the coarse chord's sagitta (plus the finer side's), wherever ε was set.
CHORD_EPSILON_FACTOR = 2.0
# A border bending away from its own face by more than 60° from the in-face direction is a
# concave rim: no widening (its coarse chords overlap the other side's face).
CHORD_CONCAVE_COS = 0.5

# ---------------------------------------------------------------- ε estimate

# floor = 1.5 s: zero-width cracks and T-junctions have gap 0, but their two sides'
# footprints are up to s/2 apart, and jitter adds to that.
EPSILON_FLOOR_STEPS = 1.5
# cap = 5 s: the paper's ε/s (0.5 mm for s = 0.1 mm).
EPSILON_CAP_STEPS = 5.0
# ε = this × the 95th percentile of the lower mode: the crack widths vary along a crack.
EPSILON_SAFETY = 2.0
# Borders at least 50 s long are patch boundaries, not specks.
EPSILON_LONG_LOOP_STEPS = 50
# Log-histogram bin width of the distance distribution, in decades.
EPSILON_BIN_DECADES = 0.1
# The lower mode ends where the density falls below 10 % of its peak.
EPSILON_VALLEY = 0.1

# ---------------------------------------------------------------- hole filling (§6.2)

# Edge ratio R of a triangle with a (near) zero-length edge; keeps F finite (§8's R).
MAX_EDGE_RATIO = 1e6
# A surface fits a loop when every loop vertex is within this share of the loop's box diagonal,
# or of its largest coordinate (what float32 or 6-digit ASCII STL keep): a CAD tessellation's
# vertices lie on their surfaces to ~1e-6 of the loop, a scan's or a jittered mesh's do not.
FIT_TOLERANCE = 1e-5
COORDINATE_PRECISION = 2e-6
# A face tessellates a surface when its normal is within this of the surface normal at its corners.
MAX_FACET_ANGLE = np.radians(30.0)
# Tubes (two loops around one cylinder or cone): loops of at least this many vertices, at most
# this many candidate loops (the pair test is quadratic), centroid line within this angle of
# each loop's normal, sizes within this ratio, length at most this many sizes (a loop's size is its
# box diagonal, ≈ 1.4 diameters: a hole of some 28 diameters through a part; the band's emptiness and
# the cylinder or cone fit decide the rest). 40 gave the same outputs and cost the support-structure
# 3MF's 1,768 small holes 0.9 s more in pairs to rule out (bench/README.md, 2026-12-18 12:30).
TUBE_MIN_VERTICES = 6
TUBE_MAX_LOOPS = 2000
TUBE_MAX_TILT = np.radians(20.0)
# A band between two loops is taken as there (not dropped) when a mesh vertex lies within this
# share of its radius of it, farther than this share of its length from both loops: tube walls.
BAND_CLEARANCE = 0.05
TUBE_MAX_SIZE_RATIO = 5.0
TUBE_MAX_LENGTH = 20.0
# Shortest seam candidates tried to join an inner loop of a planar face to its outer loop.
SEAM_TRIES = 64
# Chord count that rules a chord out of the DP (one crossing the developed polygon's outside):
# more than any loop has chords that duplicate a mesh edge.
OUTSIDE_CHORD = 1 << 20
# Planar loops up to this many vertices are filled in bulk by the DP in their plane, unrefined
# (holes/small_planar.py): the supports' open ends of a 3MF build have 16–28; a planar patch
# lies on its plane whatever its triangles, and refining each cost ~30 ms (bench/README.md).
SMALL_PLANAR_MAX_VERTICES = 28

# ---------------------------------------------------------------- shells

# Border footprints the crack-region count looks at, at most (evenly strided): a crack is many
# footprints long, so a stride still finds it, and the neighbour search stays small.
REGION_MAX_FOOTPRINTS = 200_000
# The region count lists every footprint pair where a footprint's search finds at most this many
# points on average (so at most 32 pairs, 512 bytes, per footprint: the support 3MF's open pieces find
# ~25; a coarse printer bed's widened rims ~1,000, joined by nearest-neighbour rounds instead), the
# mean taken over this many footprints.
REGION_LISTED_BALL = 64
REGION_BALL_SAMPLES = 2_000

# Vertices sampled per shell for the winding-number nesting test.
SAMPLES_PER_SHELL = 32
# Share of a shell's samples that must lie inside another for it to be nested there.
NESTED_FRACTION = 1.0
# A point on the holder's own surface has winding number 1/2: only clearly inside counts.
INSIDE_WINDING = 0.75

# ---------------------------------------------------------------- refusal

# A closed shell whose added triangles (stitches and hole fills) outweigh its input surface
# was invented around loose pieces, not repaired (an open bowl adds 0.5, a shallow dish ~1).
MAX_ADDED_AREA_RATIO = 1.0
# Refuse when the shells that do enclose a solid hold less than this share of the input surface.
MIN_SOLID_INPUT_FRACTION = 0.5
# A shell with |volume| below this × area^1.5 encloses nothing (a sphere has 0.094).
MIN_SHELL_COMPACTNESS = 1e-5

# ---------------------------------------------------------------- float32 round trip

# A shell whose volume is below this many float32 rounding steps × its area is flat too.
FLOAT32_NOISE_STEPS = 4
# Touching copies of a split vertex are pushed this fraction of the bounding-box diagonal
# apart, and at least this many float32 ulps, so the float32 file keeps them distinct.
PUSH_DIAGONAL_FRACTION = 1e-6
PUSH_MIN_ULPS = 32
# Where a copy's push makes its faces cross another face (a copy on a wedge thinner than the push's
# aim: generated cylinder s3_009), the push is halved up to this many times (32 ulps -> 2: more than
# one float32 step on some axis, so the copies stay distinct).
PUSH_HALVINGS = 4
# After rounding, an edge of a crossing face pair shorter than this many float32 steps (at its
# coordinates) may be collapsed: a cut sliver that narrow has no room in float32 anyway, and the
# surface moves by less than that (far below any print tolerance).
ROUNDING_COLLAPSE_ULPS = 16.0
# When no float32 point around a moved corner (each coordinate rounded down or up) clears a crossing
# pair, nor both ends of an edge, nor a collapse: the float32 points this many steps farther out on
# each axis are tried for one corner, nearest first (a cut vertex 0.6 steps off an input edge that
# its thin faces run along, every bracket on the wrong side: bench/README.md, branch idler2).
ROUNDING_WIDE_STEPS = 2
# Of those, the nearest placements that clear the pair tried at most per corner (each is checked
# against the faces around it).
ROUNDING_WIDE_TRIES = 8
# Pairs left after the other fixes at most for the wide placements to be tried (a few stuck cut
# vertices; the contact faces of solids touching face to face leave hundreds, none of which any
# placement clears: prusa_sovol_sv06_bed's 336 cost 10 s of CPU for nothing).
ROUNDING_WIDE_PAIRS = 16
# Rounds of fixing and re-checking around the fixes before the pairs still crossing are left.
ROUNDING_FIX_ROUNDS = 8
# More crossing pairs than this after rounding is not a few cut slivers (each fix is tens of ms of
# local work): they are left, and reported, rather than spending minutes on them.
ROUNDING_MAX_PAIRS = 500
# Checks around a placement (each a box query and a crossing test over the faces near a corner)
# spent at most on one pair's re-rounding, and on all of them: where the float32 points around a
# corner do not clear a pair within that many, more rarely do (the corpus's fixes succeed within 16),
# and contact faces that no placement clears cost minutes of them (an unseen CAD part: 24,432 checks,
# 330 s of CPU, 124 pairs left either way: bench/README.md, round1). The pairs left are reported.
ROUNDING_CHECKS_PER_PAIR = 64
ROUNDING_CHECKS = 2000
