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

import threading

import numpy as np

from ...core.jit import jit_inline

#: frame_buffers keeps a thread's last pair of buffers up to this many samples (128 MB)
KEEP_SAMPLES = 1 << 24


def clear_buffers(hs: int, ws: int):
    """(zbuf, ids) of hs x ws samples: depth +inf, triangle id -1 (background)."""
    return np.full((hs, ws), np.inf, np.float32), np.full((hs, ws), -1, np.int32)


_kept = threading.local()


def frame_buffers(hs: int, ws: int):
    """(zbuf, ids) of hs x ws samples, not cleared: rasterize.raster_tiles clears each
    tile before it draws into it (on the thread pool, while the tile is in cache).
    The calling thread's last pair when it has this shape and at most KEEP_SAMPLES
    samples.  Filling two new 1080p buffers (np.full) took 3.7 ms of CPU on one
    thread before the raster stage could start (10 ms of wall time on the loaded
    machine); the tiles' clears run on every thread, on lines the tile then uses."""
    kept = getattr(_kept, "buffers", None)
    if kept is not None and kept[0].shape == (hs, ws):
        return kept
    kept = np.empty((hs, ws), np.float32), np.empty((hs, ws), np.int32)
    _kept.buffers = kept if hs * ws <= KEEP_SAMPLES else None
    return kept


@jit_inline
def clear_tile(zbuf, ids, y0, y1, x0, x1):
    """Depth +inf and triangle id -1 (background) at samples y0..y1, x0..x1 (inclusive,
    clamped to the buffers)."""
    y1 = min(y1, zbuf.shape[0] - 1)
    x1 = min(x1, zbuf.shape[1] - 1)
    inf = np.float32(np.inf)
    for sy in range(y0, y1 + 1):
        # slices: an indexed loop stored sample by sample (each index checked for
        # wraparound), slices are filled with vector stores
        zbuf[sy, x0:x1 + 1] = inf
        ids[sy, x0:x1 + 1] = -1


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


@jit_inline
def depth_select(zbuf, ids, sy, sx, d, t, painter):
    """:func:`depth_test`, then :func:`depth_write` when it passes, as selects: both
    samples are stored either way (the old values when the fragment is behind)."""
    z = zbuf[sy, sx]
    front = painter or d < z
    zbuf[sy, sx] = d if front else z
    # the id as a blend by a mask: as a select, LLVM made it a branch again
    m = -np.int32(front)
    ids[sy, sx] = (np.int32(t) & m) | (ids[sy, sx] & ~m)
