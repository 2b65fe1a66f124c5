"""The Z-buffer: per-sample depth and triangle id, and the depth test.

Every sample keeps the smallest camera-space depth seen so far (``zbuf``, (H·n, W·n)
float32, cleared to +inf) and the screen triangle that produced it (``ids``, int32,
cleared to -1: the background).  A fragment at depth d is written only when
``d < zbuf[sy, sx]`` (strictly), so of two fragments at exactly equal depth the one drawn
first wins: the triangle that comes first in the mesh.  The depth is rounded to float32
before the test, so a tie with a stored (rounded) depth is a tie, not a win for the
later one.  Correct for any arrangement of triangles, including cyclic overlaps and
interpenetration (visibility.py compares it with the painter's algorithm).

The raster stage (rasterize.raster_tiles) calls :func:`depth_test` and :func:`depth_write`
inside its per-sample loop; both are inlined there, where they compile to a compare and
two stores.  The two buffers together are the visibility buffer (contract.VisBuffer)
the fragment stage shades from.
"""
from __future__ import annotations

import numpy as np

from ...core.jit import jit_inline


def clear_buffers(hs: int, ws: int):
    """(zbuf, ids) of hs x ws samples: depth +inf, triangle id -1 (background)."""
    return np.full((hs, ws), np.inf, np.float32), np.full((hs, ws), -1, np.int32)


@jit_inline
def depth_test(zbuf, sy, sx, d, painter):
    """True when a fragment at float32 depth d is in front of sample (sx, sy)'s stored
    depth (the painter's algorithm passes every fragment: later ones are nearer)."""
    return painter or d < zbuf[sy, sx]


@jit_inline
def depth_write(zbuf, ids, sy, sx, d, t):
    """Store depth d and screen triangle t at sample (sx, sy)."""
    zbuf[sy, sx] = d
    ids[sy, sx] = t
