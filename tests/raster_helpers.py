"""Shared helpers for the rasterizer tests: scene arrays built by hand, camera rays through
pixel centres, brute-force ray-triangle hits and an independent sample-coverage counter.

Nothing here calls the loader: scenes are assembled from the kernel contract
(:mod:`cgrender.scene.arrays`) with the same builders the scene build uses
(make_camera, make_lights, make_materials), so these tests depend only on the pipeline.
"""
from __future__ import annotations

import math
from pathlib import Path

import numba
import numpy as np
from numba import njit

from cgrender.backends.raster.pipeline import vertex_stage
from cgrender.backends.raster.rasterize import edge_function, is_top_left, setup_triangles
from cgrender.core.constants import GUARD_BAND_SAMPLES, SUBPIXEL_SCALE
from cgrender.scene import arrays as A
from cgrender.scene import schema as S
from cgrender.scene.build import make_camera, make_lights, make_materials

REPO = Path(__file__).resolve().parents[1]
ASSETS = REPO / "assets"


# ------------------------------------------------------------------ scene arrays by hand

def camera(width, height, position=(0.0, 0.0, 5.0), look_at=(0.0, 0.0, 0.0),
           up=(0.0, 1.0, 0.0), fov=45.0, near=0.01, far=1000.0, type="perspective",
           ortho_height=2.0) -> A.Camera:
    return make_camera(S.Camera(type=type, position=tuple(position), look_at=tuple(look_at),
                                up=tuple(up), fov=fov, height=ortho_height, near=near,
                                far=far), width, height)


def materials(*specs) -> A.Materials:
    """Each spec a dict of schema.Material keyword arguments."""
    return make_materials([S.Material(name=f"m{i}", **s) for i, s in enumerate(specs)])


def lights(*specs) -> A.Lights:
    """Each spec a dict of schema.Light keyword arguments."""
    return make_lights([S.Light(**s) for s in specs])


def face_normals(positions, indices):
    p = np.asarray(positions, np.float64)
    f = np.asarray(indices)
    n = np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]])
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def mesh(positions, indices, normals=None, material_id=None) -> A.Mesh:
    """A world-space Mesh; without normals every vertex gets the normal of (one of) its
    faces, which for the flat test meshes used here is their plane normal."""
    p = np.ascontiguousarray(positions, np.float32)
    f = np.ascontiguousarray(indices, np.int32).reshape(-1, 3)
    if normals is None:
        fn = face_normals(p, f)
        normals = np.zeros_like(p, dtype=np.float64)
        for k in range(3):
            normals[f[:, k]] = fn
    m = f.shape[0]
    mid = np.zeros(m, np.int32) if material_id is None else np.asarray(material_id, np.int32)
    return A.Mesh(positions=p, normals=np.ascontiguousarray(normals, np.float32),
                  uvs=np.zeros((p.shape[0], 2), np.float32), indices=f,
                  material_id=np.ascontiguousarray(mid), object_id=np.zeros(m, np.int32))


def scene(mesh_, cam, mats=None, lts=None, background=(0.0, 0.0, 0.0)) -> A.SceneArrays:
    mats = materials({}) if mats is None else mats
    lts = lights() if lts is None else lts
    return A.SceneArrays(mesh=mesh_, materials=mats, lights=lts, camera=cam,
                         background=np.asarray(background, np.float32),
                         spheres=A.no_spheres())


def quad(p0, p1, p2, p3):
    """Positions and the two CCW triangles of the quad p0 p1 p2 p3 (CCW order)."""
    return np.array([p0, p1, p2, p3], np.float64), np.array([[0, 1, 2], [0, 2, 3]], np.int32)


def uv_sphere(radius=1.0, center=(0.0, 0.0, 0.0), nlon=12, nlat=6, axis="z"):
    """UV sphere with single pole vertices on ``axis`` (poles at +-radius along it),
    triangles CCW seen from outside; returns (positions, indices, unit normals)."""
    verts = [(0.0, 0.0, -1.0)]
    for j in range(1, nlat):
        theta = math.pi * j / nlat - math.pi / 2  # latitude from the -pole
        for i in range(nlon):
            phi = 2 * math.pi * i / nlon
            verts.append((math.cos(theta) * math.cos(phi), math.cos(theta) * math.sin(phi),
                          math.sin(theta)))
    verts.append((0.0, 0.0, 1.0))
    d = np.array(verts)
    if axis == "y":
        d = d[:, [1, 2, 0]]
    elif axis != "z":
        raise ValueError(axis)
    faces = []
    south, north = 0, len(verts) - 1

    def ring(j, i):
        return 1 + (j - 1) * nlon + (i % nlon)

    for i in range(nlon):
        faces.append((south, ring(1, i + 1), ring(1, i)))
        for j in range(1, nlat - 1):
            a, b = ring(j, i), ring(j, i + 1)
            c, e = ring(j + 1, i + 1), ring(j + 1, i)
            faces += [(a, b, c), (a, c, e)]
        faces.append((ring(nlat - 1, i), ring(nlat - 1, i + 1), north))
    faces = np.array(faces, np.int32)
    p = np.asarray(center, np.float64) + radius * d
    # CCW from outside: (p1 - p0) x (p2 - p0) points away from the centre
    n = np.cross(p[faces[:, 1]] - p[faces[:, 0]], p[faces[:, 2]] - p[faces[:, 0]])
    outward = np.einsum("ij,ij->i", n, p[faces].mean(axis=1) - np.asarray(center))
    faces[outward < 0] = faces[outward < 0][:, ::-1]
    return p, faces, d


def read_obj(path):
    """Minimal OBJ reader for the generated test assets (v and triangle f lines)."""
    v, f = [], []
    for line in Path(path).read_text().splitlines():
        parts = line.split()
        if not parts:
            continue
        if parts[0] == "v":
            v.append([float(x) for x in parts[1:4]])
        elif parts[0] == "f":
            f.append([int(x.split("/")[0]) - 1 for x in parts[1:4]])
    return np.array(v), np.array(f, np.int32)


# ------------------------------------------------------------------ rays

def pixel_rays(cam: A.Camera, n: int = 1):
    """World-space ray origins and directions through every sample centre of an
    n x n supersampled grid, shape (H n, W n, 3); directions are scaled so that their
    component along ``forward`` is 1 (perspective: the ray parameter is the depth)."""
    ws, hs = cam.width * n, cam.height * n
    sx = (np.arange(ws) + 0.5) / ws * 2.0 - 1.0          # NDC x of sample centres
    sy = 1.0 - (np.arange(hs) + 0.5) / hs * 2.0          # NDC y (row 0 at the top)
    X, Y = np.meshgrid(sx, sy)
    aspect = cam.width / cam.height
    right, up, fwd = (np.asarray(v, np.float64) for v in (cam.right, cam.up, cam.forward))
    if cam.projection == A.PROJ_ORTHOGRAPHIC:
        hh = cam.ortho_height / 2.0
        o = (cam.position + (X * hh * aspect)[..., None] * right
             + (Y * hh)[..., None] * up)
        d = np.broadcast_to(fwd, o.shape).copy()
    else:
        t = math.tan(cam.fov_y / 2.0)
        d = ((X * t * aspect)[..., None] * right + (Y * t)[..., None] * up + fwd)
        o = np.broadcast_to(np.asarray(cam.position, np.float64), d.shape).copy()
    return o, d


def ray_triangles(o, d, positions, indices):
    """Brute force: for rays (..., 3) and triangles, the parameter t (inf on a miss) and
    barycentrics (..., T, 3) of every ray-triangle hit (Moller-Trumbore, float64)."""
    p = np.asarray(positions, np.float64)[np.asarray(indices)]          # (T, 3, 3)
    e1 = p[:, 1] - p[:, 0]
    e2 = p[:, 2] - p[:, 0]
    o = o[..., None, :]
    d = d[..., None, :]
    pv = np.cross(d, e2)
    det = np.einsum("...k,...k->...", e1, pv)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / det
        tv = o - p[:, 0]
        u = np.einsum("...k,...k->...", tv, pv) * inv
        qv = np.cross(tv, e1)
        v = np.einsum("...k,...k->...", d, qv) * inv
        t = np.einsum("...k,...k->...", e2, qv) * inv
    bary = np.stack([1.0 - u - v, u, v], axis=-1)
    hit = (np.abs(det) > 1e-15) & (bary.min(axis=-1) >= 0.0) & (t > 0.0)
    return np.where(hit, t, np.inf), bary


# ------------------------------------------------------------------ raster stages

def guard_for(ws, hs):
    return max(1.0, GUARD_BAND_SAMPLES / (max(ws, hs) / 2.0))


def screen_triangles(arrays: A.SceneArrays, ssaa: int = 1, cull: bool = False):
    """The pipeline's setup stage on ``arrays`` (as render_raster runs it)."""
    cam = arrays.camera
    ws, hs = cam.width * ssaa, cam.height * ssaa
    ortho = cam.projection == A.PROJ_ORTHOGRAPHIC
    if ortho:
        da, db = (cam.far - cam.near) / 2.0, (cam.far + cam.near) / 2.0
    else:
        da, db = 0.0, 1.0
    clip = vertex_stage(arrays.mesh.positions, np.ascontiguousarray(cam.proj @ cam.view))
    return setup_triangles(clip, arrays.mesh.positions, arrays.mesh.indices,
                           np.asarray(cam.position, np.float64),
                           np.asarray(cam.forward, np.float64), ortho, cull, ws, hs,
                           guard_for(ws, hs), da, db)


def live_slots(st) -> int:
    """Screen triangles of a setup_triangles result that are drawn (not dead slots)."""
    from cgrender.backends.raster.rasterize import CSLOT_EMPTY
    return int((st[7] != CSLOT_EMPTY).sum())


@njit(cache=True)
def coverage_count(fx, fy, ws, hs):
    """Independent coverage counter: for every sample, how many screen triangles own its
    centre under the top-left rule, evaluated directly (no bounding box, no tiles, no
    incremental stepping) with rasterize.edge_function / is_top_left; also the last
    owner found (-1 where none)."""
    count = np.zeros((hs, ws), np.int32)
    owner = np.full((hs, ws), -1, np.int32)
    for t in range(fx.shape[0]):
        X0 = np.int64(fx[t, 0])
        X1 = np.int64(fx[t, 1])
        X2 = np.int64(fx[t, 2])
        Y0 = np.int64(fy[t, 0])
        Y1 = np.int64(fy[t, 1])
        Y2 = np.int64(fy[t, 2])
        if edge_function(X0, Y0, X1, Y1, X2, Y2) <= 0:
            continue
        for sy in range(hs):
            py = np.int64(sy) * SUBPIXEL_SCALE + SUBPIXEL_SCALE // 2
            for sx in range(ws):
                px = np.int64(sx) * SUBPIXEL_SCALE + SUBPIXEL_SCALE // 2
                inside = True
                for (ax, ay, bx, by) in ((X1, Y1, X2, Y2), (X2, Y2, X0, Y0),
                                         (X0, Y0, X1, Y1)):
                    e = edge_function(ax, ay, bx, by, px, py)
                    if e < 0 or (e == 0 and not is_top_left(ax, ay, bx, by)):
                        inside = False
                if inside:
                    count[sy, sx] += 1
                    owner[sy, sx] = t
    return count, owner


class threads:
    """Context manager: run with ``n`` Numba threads, then restore the previous count."""

    def __init__(self, n):
        self.n = n

    def __enter__(self):
        self.old = numba.get_num_threads()
        numba.set_num_threads(self.n)

    def __exit__(self, *exc):
        numba.set_num_threads(self.old)
