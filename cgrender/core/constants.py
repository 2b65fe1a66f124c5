"""Epsilons and tolerances, in one place so every module agrees on them."""

# Fixed-point sub-sample precision of the rasterizer: vertex positions are snapped to
# 1 / SUBPIXEL_SCALE of a sample before the (exact, integer) edge functions are evaluated.
SUBPIXEL_BITS = 8
SUBPIXEL_SCALE = 1 << SUBPIXEL_BITS

# Largest |coordinate| in samples the rasterizer accepts after guard-band clipping:
# products of two fixed-point coordinates stay below 2**62, so int64 never overflows.
GUARD_BAND_SAMPLES = float(1 << 21)

# Below this |v + l| the Blinn-Phong half vector is undefined (light exactly behind the
# viewer's line of sight); the specular term is skipped.
HALF_VECTOR_EPS = 1e-12

# A normal shorter than this is treated as missing.
NORMAL_EPS = 1e-20

# --------------------------------------------------------------------- ray tracing (accel/)
# Möller–Trumbore is evaluated in float64; a hit needs b1, b2 >= -TRI_BARY_EPS and
# b1 + b2 <= 1 + TRI_BARY_EPS.  The margin (far above float64 rounding, ~1e-14 for the
# usual distance / edge ratios) keeps rays through a shared edge or vertex from slipping
# between the two triangles; both may then report the hit and the closest-hit tie rule
# picks one.
TRI_BARY_EPS = 1e-9

# BVH node boxes are padded outwards by this fraction of their largest extent (and then by
# one float32 ulp) so that the slab test stays conservative for hits inside the
# TRI_BARY_EPS margin, for float32 rounding of the boxes and for flat boxes.
ACCEL_BOX_PAD_REL = 1e-6
# The BVH's float32 slab test widens each box's entry / exit distances by this fraction
# (2**-20): more than the relative error of its three float32 roundings (1/d, p - o and
# the product, each 2**-24), so a box the exact test enters is never missed.
BOX_T_REL = 2.0 ** -20

# KD-tree traversal visits both children when the ray meets the split plane within this
# relative distance (in t) of the cell's t range, so rounding in t_split never skips a cell.
KD_T_EPS_REL = 1e-7

# Secondary and shadow rays start this far (relative to the scene's bounding-box
# diagonal) off the surface along the geometric normal, and ignore hits closer than it.
SELF_INTERSECTION_REL = 1e-5
