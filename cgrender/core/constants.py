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
