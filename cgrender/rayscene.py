"""Rays against a triangle mesh from Python: the tracer's acceleration structures as an API.

For users who only need ray queries (as with trimesh's ``ray`` module) and for the
benchmarks::

    scene = cgrender.RayScene(vertices, faces, accel="bvh")   # builds once
    hits = scene.intersect(origins, directions)                # closest hits
    hits.t             # (m,) float64 ray parameter, inf on a miss
    hits.triangle      # (m,) int64 face index, -1 on a miss
    hits.barycentric   # (m, 2) float64 (b1, b2); hit = (1 - b1 - b2) P0 + b1 P1 + b2 P2
    blocked = scene.occluded(origins, directions, t_max)       # (m,) bool, any hit

Conventions: a ray is ``o + t d``; ``d`` need not be unit, so ``t`` is in units of
``|d|`` (the hit point is exactly ``o + t d``).  A hit needs ``t_min < t < t_max`` (open
at both ends).  Triangles are two-sided.  The closest hit is the smallest ``t``; among
equal ``t`` the lowest face index wins, and every ``accel`` ("bvh", "bvh-median",
"kdtree", "none" for brute force) returns the very same hits (see :mod:`cgrender.accel`).
Origins and directions may be float32 or float64 (arithmetic is float64 either way);
vertices are stored as float32, as the renderer stores them.  Batches run on all Numba
threads, with results independent of the thread count.  A zero or non-finite direction
is a miss.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .accel import ACCEL_KINDS, build_accel, intersect_rays_into, occluded_rays
from .errors import CgrenderError


class RayError(CgrenderError, ValueError):
    """Bad input to :class:`RayScene`: wrong shapes, face indices out of range, NaN."""


class Hits(NamedTuple):
    """Closest hits of a batch of rays (see the module docstring for conventions)."""

    t: np.ndarray            # (m,) float64, inf on a miss
    triangle: np.ndarray     # (m,) int64, -1 on a miss
    barycentric: np.ndarray  # (m, 2) float64, (b1, b2); 0 on a miss

    @property
    def hit(self) -> np.ndarray:
        """(m,) bool: the ray hit a triangle."""
        return self.triangle >= 0


def _rays(origins, directions, what: str):
    o = np.asarray(origins)
    d = np.asarray(directions)
    for name, a in (("origins", o), ("directions", d)):
        if a.ndim != 2 or a.shape[1] != 3:
            raise RayError(f"{what}: {name} must have shape (m, 3), got {a.shape}")
        if not (np.issubdtype(a.dtype, np.floating) or np.issubdtype(a.dtype, np.integer)):
            raise RayError(f"{what}: {name} must be numeric, got dtype {a.dtype}")
    if o.shape[0] != d.shape[0]:
        raise RayError(f"{what}: {o.shape[0]} origins but {d.shape[0]} directions")
    # one compiled kernel per dtype: float32 stays float32, everything else is float64
    o = np.ascontiguousarray(o, np.float32 if o.dtype == np.float32 else np.float64)
    d = np.ascontiguousarray(d, np.float32 if d.dtype == np.float32 else np.float64)
    if o.dtype != d.dtype:
        o = o.astype(np.float64)
        d = d.astype(np.float64)
    return o, d


def _bound(value, name: str) -> float:
    v = float(value)
    if v != v:
        raise RayError(f"{name} is NaN")
    return v


class RayScene:
    """A triangle mesh and its acceleration structure, built once, queried many times.

    vertices : (n, 3) float, finite;  faces : (m, 3) integer indices into vertices
    accel    : "bvh" (binned SAH, default) | "bvh-median" | "kdtree" | "none"
    """

    def __init__(self, vertices, faces, accel: str = "bvh"):
        v = np.asarray(vertices)
        f = np.asarray(faces)
        if v.ndim != 2 or v.shape[1] != 3:
            raise RayError(f"vertices must have shape (n, 3), got {v.shape}")
        if f.ndim != 2 or f.shape[1] != 3:
            raise RayError(f"faces must have shape (m, 3), got {f.shape}")
        if f.size and not np.issubdtype(f.dtype, np.integer):
            raise RayError(f"faces must be integer indices, got dtype {f.dtype}")
        if not np.all(np.isfinite(v)):
            raise RayError("vertices must be finite (found NaN or inf)")
        if f.size and (f.min() < 0 or f.max() >= v.shape[0]):
            raise RayError(f"faces index vertices 0..{v.shape[0] - 1}, found "
                           f"{int(f.min())}..{int(f.max())}")
        if accel not in ACCEL_KINDS:
            raise RayError(f"unknown accel {accel!r}; expected one of "
                           f"{', '.join(sorted(ACCEL_KINDS))}")
        self.vertices = np.ascontiguousarray(v, np.float32)
        self.faces = np.ascontiguousarray(f, np.int32).reshape(-1, 3)
        self.accel_kind = accel
        self.accel = build_accel(self.vertices, self.faces, accel)

    def __repr__(self) -> str:
        return (f"RayScene({self.vertices.shape[0]} vertices, {self.faces.shape[0]} faces, "
                f"accel={self.accel_kind!r})")

    def intersect(self, origins, directions, t_min: float = 0.0,
                  t_max: float = np.inf) -> Hits:
        """Closest hit of each ray ``o + t d`` with ``t_min < t < t_max`` -> :class:`Hits`."""
        o, d = _rays(origins, directions, "intersect")
        lo = _bound(t_min, "t_min")
        hi = _bound(t_max, "t_max")
        m = o.shape[0]
        tri = np.empty(m, np.int64)
        t = np.empty(m, np.float64)
        # (b1, b2) as two contiguous rows, returned transposed (an (m, 2) view, no copy):
        # the kernel always gets contiguous arrays, where the columns of an (m, 2) array
        # are strided, except for one ray (numpy calls a 1-element view contiguous),
        # which compiled a second variant of the whole ray kernel
        bary = np.empty((2, m), np.float64)
        intersect_rays_into(self.accel, self.vertices, self.faces, o, d, lo, hi,
                            tri, t, bary[0], bary[1])
        return Hits(t, tri, bary.T)

    def occluded(self, origins, directions, t_max=np.inf, t_min: float = 0.0) -> np.ndarray:
        """(m,) bool: some triangle is hit with ``t_min < t < t_max`` (shadow rays; stops
        at the first hit found).  ``t_max`` is a scalar or one value per ray, e.g. the
        distance to a light in units of ``|d|``."""
        o, d = _rays(origins, directions, "occluded")
        lo = _bound(t_min, "t_min")
        tm = np.asarray(t_max, np.float64)
        if tm.ndim == 0:
            tm = np.full(o.shape[0], float(tm))
        elif tm.shape != (o.shape[0],):
            raise RayError(f"occluded: t_max must be a scalar or have shape ({o.shape[0]},), "
                           f"got {tm.shape}")
        if np.isnan(tm).any():
            raise RayError("t_max is NaN")
        return occluded_rays(self.accel, self.vertices, self.faces, o, d, lo,
                             np.ascontiguousarray(tm))
