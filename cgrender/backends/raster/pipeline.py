"""The rasterizer driver: model -> view -> projection -> clip -> viewport -> raster -> film.

Stages, each a coarse @njit kernel; this module only sequences them (and reports
progress between batches of tiles and rows):

1. vertex stage: world positions -> clip space with P @ V (meshes are already in world
   space: the scene build applies each object's model matrix);
2. triangle setup (rasterize.setup_triangles): back-face culling, frustum rejection,
   homogeneous near/far/guard-band clipping (clip.py), projection to fixed-point sample
   coordinates;
3. visibility (visibility.py): draw order for the Z-buffer or the painter's algorithm;
4. binning into tiles and traversal with the top-left fill rule, the depth test of the
   Z-buffer (zbuffer.py) -> per-sample depth and triangle id (a visibility buffer);
   point clouds are then splatted into the same depth / id buffers (splat.py);
5. fragment stage (fragment.py): shade every visible sample once, resolve N x N samples
   per pixel into the film.
"""
from __future__ import annotations

import time

import numba
import numpy as np

from ...core import precompile
from ...core.constants import GUARD_BAND_SAMPLES
from ...core.jit import band, jit
from ...core.parallel import run_ranges, split
from ...film.film import Film, box_resolve, film_buffers
from ...scene.arrays import (
    PROJ_ORTHOGRAPHIC,
    SceneArrays,
    complete_materials,
    complete_textures,
    make_view,
)
from ...textures.surface import frame_textures
from .contract import Cutout, RasterScene, RasterSettings, Screen, VisBuffer
from .emitters import with_area_light_rectangles
from .fragment import (
    SHADING_CODES,
    batch_scratch,
    fragment_scratch,
    late_callees,
    shade_rows,
    shade_rows_batched,
    vertex_colors,
)
from .rasterize import bin_triangles, raster_tiles, setup_triangles
from .splat import resolve_splats, splat_points
from .visibility import processing_order
from .zbuffer import clear_buffers, frame_buffers

TILE = 64          # tile edge in samples
RASTER_TILES = 8   # tiles per range of the raster stage (taken dynamically by the threads)
SHADE_ROWS = 16    # pixel rows per band of the fragment stage
# Phong at one sample per pixel is shaded in batches (fragment.shade_rows_batched) from
# this many pixels on: a separate kernel, about 20 s of CPU more of first-run compile
# (a cold test run's compile profile, session 12), which a small render (the first
# picture, 160 x 120) does not pay
BATCH_MIN_PIXELS = 320 * 240


@band
def _vertex_range(v0, v1, positions, m, out):
    """out[v] = M @ [p_v, 1] for vertices v0..v1-1."""
    for i in range(v0, v1):
        x = positions[i, 0]
        y = positions[i, 1]
        z = positions[i, 2]
        for r in range(4):
            out[i, r] = m[r, 0] * x + m[r, 1] * y + m[r, 2] * z + m[r, 3]


VERTEX_RANGE = 1 << 16     # vertices per range of the vertex stage


def vertex_stage(positions, m):
    """clip = M @ [p, 1] for every vertex: (n, 3) float32 -> (n, 4) float64, over
    ranges on the thread pool (a ``prange`` kernel's parallel lowering cost about
    0.5 s of a first run's compile)."""
    out = np.empty((positions.shape[0], 4))
    run_ranges(_vertex_range, split(positions.shape[0], VERTEX_RANGE),
               (positions, np.ascontiguousarray(m, dtype=np.float64), out))
    return out


@jit
def _vertex_material(n_vertices, indices, material_id):
    """Material of one face using each vertex (-1 for unused vertices), for Gouraud."""
    out = np.full(n_vertices, -1, np.int32)
    for f in range(indices.shape[0]):
        for k in range(3):
            out[indices[f, k]] = material_id[f]
    return out


class _StageClock:
    """Accumulates stage wall times into a dict (no-op without one)."""

    def __init__(self, stats):
        self.stats = stats
        self.t = time.perf_counter()

    def lap(self, name):
        if self.stats is not None:
            now = time.perf_counter()
            self.stats[name] = self.stats.get(name, 0.0) + now - self.t
            self.t = now


def _fragment_proxies(mesh, mats, lights, textures, cam, mode, ssaa, ortho, aovs,
                      points):
    """The arguments of ``shade_rows`` as render_raster calls it below, with zero-size
    stand-ins of the same types for what the earlier stages make (the screen triangles,
    the visibility buffer, Gouraud's vertex colours), for core/precompile.py."""
    i4, f4 = np.int32, np.float32
    screen = Screen(fx=np.zeros((0, 3), i4), fy=np.zeros((0, 3), i4), q=np.zeros((0, 3), f4),
                    dep=np.zeros((0, 3), f4), bbox=np.zeros((0, 4), i4),
                    face=np.zeros(0, np.int8), source=np.zeros(0, i4), cslot=np.zeros(0, i4),
                    cbary=np.zeros((0, 3, 3), f4))
    zbuf, ids = clear_buffers(0, 0)
    film = Film(cam.width, cam.height, aovs)
    out = film_buffers(film, also=("Z",) if points and "N" in film.aovs else ())
    scene = RasterScene(mesh=mesh, materials=mats, lights=lights, textures=textures,
                        frame_textures=frame_textures(textures),
                        vcolors=np.zeros((2, 0, 3), f4),
                        background=np.zeros(3, np.float64))
    settings = RasterSettings(ssaa=int(ssaa), mode=mode, ortho=bool(ortho))
    args = (make_view(cam), settings, screen, VisBuffer(ids, zbuf), scene, out)
    return (0, 0, *args, fragment_scratch(*args))


def fragment_kernel(width: int, height: int, ssaa: int, shading: str, batches=None):
    """The fragment stage's kernel for a width x height image: fragment.shade_rows_batched
    for Phong at one sample per pixel when ``batches`` is True, or None and the image has
    at least BATCH_MIN_PIXELS pixels (where the batches pay for their compile), else
    fragment.shade_rows."""
    if batches is None:
        batches = width * height >= BATCH_MIN_PIXELS
    if batches and int(ssaa) == 1 and shading == "phong":
        return shade_rows_batched
    return shade_rows


def render_raster(arrays: SceneArrays, *, shading: str = "phong", ssaa: int = 1,
                  visibility: str = "zbuffer", cull: str = "none", aovs=(),
                  progress=None, stats: dict | None = None,
                  batches: bool | None = None) -> Film:
    """Rasterize ``arrays`` into a new :class:`Film`.

    shading: flat | gouraud | phong; ssaa: N for N x N samples per pixel;
    visibility: zbuffer | painter; cull: none | back; aovs: subset of
    ("depth", "normal", "albedo", "overdraw"); progress: optional callable(done, total)
    in work units; stats: optional dict that receives the wall time of each stage in seconds;
    batches: whether Phong at one sample per pixel is shaded in batches of lanes
    (fragment.shade_rows_batched) or pixel by pixel (fragment.shade_rows), the same image
    to the last bit; None (default) batches images of at least BATCH_MIN_PIXELS pixels.
    """
    clock = _StageClock(stats)
    mesh, mats, lights, cam = arrays.mesh, arrays.materials, arrays.lights, arrays.camera
    mats = complete_materials(mats)
    textures = complete_textures(arrays.textures, mats.kd.shape[0])
    # area lights facing the camera are drawn as emissive rectangles (emitters.py)
    mesh, mats, textures = with_area_light_rectangles(mesh, mats, textures, lights, cam)
    if shading not in SHADING_CODES:
        raise ValueError(f"unknown shading mode {shading!r}")
    n = int(ssaa)
    width, height = cam.width, cam.height
    ws, hs = width * n, height * n
    ortho = cam.projection == PROJ_ORTHOGRAPHIC
    eye = np.ascontiguousarray(cam.position, dtype=np.float64)
    forward = np.ascontiguousarray(cam.forward, dtype=np.float64)
    # Camera-space depth as an affine function of clip z and w (see transform.py):
    # perspective w = depth; orthographic z_clip = (-2 z_cam - (f + n)) / (f - n).
    if ortho:
        depth_a, depth_b = (cam.far - cam.near) / 2.0, (cam.far + cam.near) / 2.0
    else:
        depth_a, depth_b = 0.0, 1.0
    guard = max(1.0, GUARD_BAND_SAMPLES / (max(ws, hs) / 2.0))

    ntx = (ws + TILE - 1) // TILE
    nty = (hs + TILE - 1) // TILE
    tile_ranges = split(ntx * nty, RASTER_TILES)
    total = len(tile_ranges) + -(-height // SHADE_ROWS)

    kernel = fragment_kernel(width, height, n, shading, batches)
    batched = kernel is shade_rows_batched

    if precompile.armed():      # cold cache: the fragment stage compiles on the other core
        proxies = _fragment_proxies(mesh, mats, lights, textures, cam, SHADING_CODES[shading],
                                    n, ortho, aovs, bool(arrays.points.radius.size))
        precompile.start([(kernel, proxies)],
                         own=late_callees(proxies[4], proxies[6], proxies[5], proxies[7],
                                          batched))

    clip = vertex_stage(mesh.positions, np.ascontiguousarray(cam.proj @ cam.view))
    clock.lap("vertex")
    fx, fy, q, dep, bbox, face, source, cslot, cbary = setup_triangles(
        clip, mesh.positions, mesh.indices, eye, forward, ortho, cull == "back",
        ws, hs, guard, depth_a, depth_b)
    clock.lap("setup")
    order = processing_order(dep, visibility)
    nchunks = 4 * numba.get_num_threads()
    tile_start, tile_list = bin_triangles(order, bbox, TILE, ntx, nty, nchunks)
    clock.lap("bin")

    zbuf, ids = frame_buffers(hs, ws)     # cleared tile by tile by raster_tiles
    painter = visibility == "painter"
    cutout = Cutout(uvs=mesh.uvs, indices=mesh.indices, material_id=mesh.material_id,
                    source=source, cslot=cslot, cbary=cbary, alpha=mats.alpha,
                    alpha_cutoff=mats.alpha_cutoff)
    film = Film(width, height, aovs)
    # overdraw AOV: fragments per sample, counted by the raster stage (empty: not counted)
    counted = "overdraw" in film.aovs
    overdraw = np.zeros((hs, ws) if counted else (0, 0), np.int32)
    run_ranges(raster_tiles, tile_ranges, (TILE, ntx, tile_start, tile_list, fx, fy, q, dep,
                                           bbox, zbuf, ids, overdraw, painter, cutout,
                                           textures),
               progress, done0=0, total=total)
    done = len(tile_ranges)
    clock.lap("raster")
    pts = arrays.points
    if pts.radius.size:     # point clouds: disk splats into the same buffers (splat.py)
        pid = np.full((hs, ws), -1, np.int32)
        off_x = np.zeros((hs, ws), np.float32)
        off_y = np.zeros((hs, ws), np.float32)
        splat_points(pts.center, pts.radius, pts.normal,
                     np.ascontiguousarray(cam.proj @ cam.view),
                     np.ascontiguousarray(cam.view, np.float64), float(cam.proj[1, 1]),
                     eye, forward, ortho, ws, hs, float(cam.near), float(cam.far), zbuf, ids,
                     pid, off_x, off_y)
        clock.lap("splat")

    mode = SHADING_CODES[shading]
    view = make_view(cam)
    if mode == SHADING_CODES["gouraud"]:
        vmat = _vertex_material(mesh.positions.shape[0], mesh.indices, mesh.material_id)
        vcolors = vertex_colors(mesh, vmat, mats, lights, view)
    else:
        vcolors = np.zeros((2, 0, 3), np.float32)

    # splats (splat.resolve_splats) find the front-most sample's normal through Z
    out = film_buffers(film, also=("Z",) if pts.radius.size and "N" in film.aovs else ())
    z_out, n_out, albedo_out = out.z, out.n, out.albedo
    background = np.ascontiguousarray(arrays.background, dtype=np.float64)
    scene = RasterScene(mesh=mesh, materials=mats, lights=lights, textures=textures,
                        frame_textures=frame_textures(textures),
                        vcolors=vcolors, background=background)
    screen = Screen(fx=fx, fy=fy, q=q, dep=dep, bbox=bbox, face=face, source=source,
                    cslot=cslot, cbary=cbary)
    settings = RasterSettings(ssaa=n, mode=mode, ortho=bool(ortho))
    # bands of a few rows, taken dynamically: rows differ a lot in cost (background vs.
    # dense geometry)
    precompile.wait()
    run_ranges(kernel, split(height, SHADE_ROWS), (view, settings, screen,
                                                   VisBuffer(ids, zbuf), scene, out),
               progress, done0=done, total=done + -(-height // SHADE_ROWS),
               scratch=batch_scratch if batched else fragment_scratch)
    if pts.radius.size:
        resolve_splats(n, pid, zbuf, off_x, off_y, pts, mats, lights, view, background, out)
    clock.lap("fragment")
    film.set_aovs(z_out, n_out, albedo_out)
    if counted:
        film.aovs["overdraw"][...] = box_resolve(
            overdraw.astype(np.float32).reshape(hs, ws, 1), n)[:, :, 0]
    return film
