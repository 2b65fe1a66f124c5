"""The rasterizer's kernel contract: the named bundles its fragment kernels take.

- ``View`` (scene/arrays.py): the camera and its derived values;
- :class:`RasterSettings`: this render's options;
- :class:`Screen`: the screen triangles made by triangle setup (rasterize.py);
- :class:`VisBuffer`: the per-sample visibility buffer filled by the raster stage;
- :class:`RasterScene`: what shading reads (mesh, materials, lights, textures);
- ``FilmBuffers`` (film/film.py): the resolved outputs;
- :class:`FragmentScratch`: one band's scratch of the fragment stage.

Adding a material or light field changes scene/arrays.py, the loader and the build,
never a kernel signature.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ...scene.arrays import Lights, Materials, Mesh, Textures


class RasterSettings(NamedTuple):
    ssaa: int                 # N: N x N samples per pixel
    mode: int                 # fragment.FLAT | GOURAUD | PHONG
    ortho: bool               # the View is orthographic


class Screen(NamedTuple):
    """Screen triangles (rasterize.setup_triangles): fixed-point sample coordinates,
    perspective weights, depth, bounds, facing, source triangle and clip slots."""

    fx: np.ndarray            # (s, 3) int32 fixed-point x of the vertices
    fy: np.ndarray            # (s, 3) int32
    q: np.ndarray             # (s, 3) float32 1 / w of the vertices (perspective weights)
    dep: np.ndarray           # (s, 3) float32 depth of the vertices
    bbox: np.ndarray          # (s, 4) int32 sample bounds
    face: np.ndarray          # (s,) int8 +1 front-facing, -1 back-facing
    source: np.ndarray        # (s,) int32 mesh triangle of each screen triangle
    cslot: np.ndarray         # (s,) int32 clip slot (-1 none, CSLOT_SWAPPED, >= 0 cbary row)
    cbary: np.ndarray         # (c, 3, 3) float32 clipped vertices' source barycentrics


class Cutout(NamedTuple):
    """What the raster stage reads to drop cut-away samples (rasterize.raster_tiles):
    the source triangles' uvs and materials and the screen triangles' source mapping."""

    uvs: np.ndarray           # (n, 2) float32 mesh uvs
    indices: np.ndarray       # (m, 3) int32 mesh triangles
    material_id: np.ndarray   # (m,) int32
    source: np.ndarray        # (s,) int32 mesh triangle of each screen triangle
    cslot: np.ndarray         # (s,) int32 clip slot (Screen.cslot)
    cbary: np.ndarray         # (c, 3, 3) float32 (Screen.cbary)
    alpha: np.ndarray         # (k,) float32 Materials.alpha
    alpha_cutoff: np.ndarray  # (k,) float32 Materials.alpha_cutoff
    # (flat arrays: a parallel loop cannot take a bundle nested in a bundle)


def no_cutout(n_tri: int, n_screen: int) -> Cutout:
    """A Cutout that never cuts (tests driving the raster stage by hand; pass
    scene.arrays.no_textures(1) as the textures)."""
    return Cutout(uvs=np.zeros((1, 2), np.float32), indices=np.zeros((max(n_tri, 1), 3), np.int32),
                  material_id=np.zeros(max(n_tri, 1), np.int32),
                  source=np.zeros(max(n_screen, 1), np.int32),
                  cslot=np.full(max(n_screen, 1), -1, np.int32),
                  cbary=np.zeros((1, 3, 3), np.float32), alpha=np.ones(1, np.float32),
                  alpha_cutoff=np.zeros(1, np.float32))


class VisBuffer(NamedTuple):
    ids: np.ndarray           # (H N, W N) int32 screen triangle per sample, -1 background
    zbuf: np.ndarray          # (H N, W N) float32 camera-space depth per sample


class RasterScene(NamedTuple):
    mesh: Mesh
    materials: Materials
    lights: Lights
    textures: Textures
    frame_textures: Textures | None   # textures/surface.frame_textures(textures)
    vcolors: np.ndarray       # (2, n, 3) float32 Gouraud vertex colours (front, back side)
    background: np.ndarray    # (3,) float64 linear RGB


class FragmentScratch(NamedTuple):
    """One band's scratch of the fragment stage (fragment.shade_rows), made by the caller:
    the kernel allocates nothing."""

    vis: np.ndarray           # (l, 3) float64 ones: the rasterizer casts no shadows
    ti: np.ndarray            # (fragment.N_TI,) int64 per-triangle cache, integer part
    tf: np.ndarray            # (fragment.N_TF,) float64 per-triangle cache, float part
    # the batches only (fragment.shade_rows_batched):
    lanes: np.ndarray         # (fragment.N_LANE * fragment.SPAN,) float64 a batch's lanes
    lights: np.ndarray        # (l, fragment.N_LP) float64 the lights, packed for the batches
    todo: np.ndarray          # (W,) int64 the columns the batches left to the per-sample path
    slots_i: np.ndarray       # (fragment.N_SLOTS, N_TI) int64 per-triangle caches of the band
    slots_f: np.ndarray       # (fragment.N_SLOTS, N_TF) float64
