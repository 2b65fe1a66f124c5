"""Visibility: the Z-buffer and the painter's algorithm.

Z-buffer (default; zbuffer.py holds the buffers and the depth test)
    Every sample keeps the smallest camera-space depth seen so far and the triangle that
    produced it; a fragment is written only when its depth is strictly smaller, so of two
    fragments at exactly equal depth the triangle that comes first in the mesh wins.
    Correct for any arrangement of triangles, including cyclic overlaps and
    interpenetration.  Triangles are drawn in mesh order.

Painter's algorithm
    Triangles are sorted by the mean camera-space depth of their (clipped) vertices, far
    to near, in O(n log n), then drawn in that order with no depth test: each later
    triangle overwrites the earlier ones.  One depth per triangle cannot order triangles
    that overlap cyclically (A over B over C over A) or that interpenetrate, and there it
    paints the wrong triangle on top; scenes/painter_vs_zbuffer.yaml shows such a case.
    Ties in the sort keep mesh order (stable sort), so the result is deterministic.
"""
from __future__ import annotations

import numpy as np

ZBUFFER = "zbuffer"
PAINTER = "painter"


def processing_order(depth: np.ndarray, visibility: str) -> np.ndarray:
    """Order in which screen triangles are drawn, from their (T, 3) vertex depths: mesh
    order for the Z-buffer, far to near (descending mean depth, stable) for the
    painter's algorithm."""
    if visibility == PAINTER:
        key = depth.astype(np.float64).sum(axis=1)
        return np.argsort(-key, kind="stable").astype(np.int32)
    if visibility == ZBUFFER:
        return np.arange(depth.shape[0], dtype=np.int32)
    raise ValueError(f"unknown visibility mode {visibility!r}")
