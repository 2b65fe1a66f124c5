"""The tracer's kernel contract: the named bundles every trace kernel takes.

A trace kernel takes a handful of these, passed whole and read by field name:

- ``View`` (scene/arrays.py): the camera and its derived values;
- :class:`TraceSettings`: the integrator's parameters for this render;
- :class:`TraceScene`: everything a ray can hit or be lit by;
- :class:`TraceWork`: one thread's scratch (allocated once per band of rows);
- ``FilmBuffers`` (film/film.py): the resolved outputs.

Adding a material or light field changes scene/arrays.py, the loader and the build,
never a kernel signature.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ...accel import Accel, Scratch
from ...scene.arrays import Lights, Materials, Mesh, Spheres, Textures
from .shapes import Shapes, ShapeScratch


class TraceSettings(NamedTuple):
    mode: int                 # whitted.MODE_CAST | MODE_WHITTED
    max_depth: int            # rule DEPTH: the primary ray has depth 0
    min_weight: float         # rule WEIGHT
    shadows: bool             # trace shadow rays (False: every light visible)
    flat: bool                # face normals instead of interpolated vertex normals
    eps: float                # self-intersection offset, world units
    spp: int                  # samples per pixel
    seed: int
    s_first: int              # samples s_first .. s_last - 1 of each pixel are traced
    s_last: int               # (-1: up to spp), each weighted 1 / spp
    row0: int                 # image row stored at index 0 of the outputs (a tile's top)
    cone0: float              # texture footprint: ray-cone width at the eye ...
    spread: float             # ... growing by this much per unit of path length


class Optics(NamedTuple):
    """The material fields of Whitted's child rays (scene/arrays.py's Materials)."""

    reflectance: np.ndarray   # (n, 3) mirror reflectance kr
    transmission: np.ndarray  # (n, 3) transmission kt
    ior: np.ndarray           # (n,) index of refraction


class TraceScene(NamedTuple):
    accel: Accel              # over mesh.indices (accel/)
    mesh: Mesh                # the traced triangles (analytic spheres and implicits dropped)
    spheres: Spheres          # analytic spheres
    materials: Materials
    lights: Lights
    textures: Textures
    frame_textures: Textures | None   # textures/surface.frame_textures(textures)
    shapes: Shapes | None     # implicit surfaces and points (shapes.py); None: neither
    background: np.ndarray    # (3,) float64 linear RGB
    # Features a scene may not use, None when it does not: their code is then not
    # compiled (a None-typed argument prunes the callee's body; runtime tests do not)
    area_lights: Lights | None   # ``lights`` when one is an area light, else None
    optics: Optics | None     # when a Whitted render may spawn a child ray (a material
    #                           reflects or transmits), else None


class TraceWork(NamedTuple):
    """One thread's scratch.  ``lights`` is the scene's Lights with ``position`` replaced
    by a buffer of the light positions the current camera sample sees (area lights: the
    sample's point of the rectangle, rays.light_sample), used by its whole ray tree."""

    lights: Lights
    vis: np.ndarray           # (l, 3) float64 shadow transmittance per light
    stack: np.ndarray         # (2 max_depth + 4, 11) float64 ray stack
    counts: np.ndarray        # (N_COUNTS,) int64 termination and ray counters
    scratch: Scratch          # traversal stack of the accel
    shape_scratch: ShapeScratch | None
