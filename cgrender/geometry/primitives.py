"""Analytic primitives tessellated into indexed triangle meshes.

Every function returns a :class:`~cgrender.geometry.mesh_io.MeshData` with all fields
filled: positions (n, 3) float64, faces (m, 3) int32, analytic unit normals (n, 3)
float64, uvs (n, 2) float64 and an empty ``warnings`` list.

Shared conventions
------------------
- Right-handed, +y up.  Triangles are counter-clockwise seen from outside (from the side
  the normals point to); no triangle has zero area.
- Longitude ``phi`` is the right-handed angle about +y measured from the -z axis, so the
  unit direction at longitude ``phi`` and latitude ``theta`` (0 at the equator) is::

      d(phi, theta) = (-sin(phi) cos(theta),  sin(theta),  -cos(phi) cos(theta))

  ``u = phi / (2 pi)``: the texture seam (u = 0 = 1) is at -z, the middle of the texture
  (u = 0.5) faces +z (the default camera), and u grows to the right seen from outside.
- uvs use the OBJ convention: v grows upwards in the image.
- Surfaces with a UV seam (UV sphere, cylinder side) or hard edges (box, cylinder caps)
  duplicate the vertices there, so they are closed surfaces geometrically but not by
  vertex index.  :func:`icosphere` shares all vertices (a closed 2-manifold).
"""
from __future__ import annotations

import math

import numpy as np

from .mesh_io import MeshData


def _mesh(positions, faces, normals, uvs) -> MeshData:
    return MeshData(
        positions=np.ascontiguousarray(positions, dtype=np.float64),
        faces=np.ascontiguousarray(faces, dtype=np.int32),
        normals=np.ascontiguousarray(normals, dtype=np.float64),
        uvs=np.ascontiguousarray(uvs, dtype=np.float64),
        warnings=[],
    )


def _vec3(v, name: str) -> np.ndarray:
    a = np.asarray(v, dtype=np.float64).reshape(-1)
    if a.shape != (3,):
        raise ValueError(f"{name} must be 3 numbers, got {v!r}")
    return a


def _grid_faces(rows: int, cols: int, first: int = 0) -> np.ndarray:
    """Two triangles per cell of a vertex grid indexed ``first + j * (cols + 1) + i``.

    Cell (j, i) with corners a = (j, i), b = (j, i+1), c = (j+1, i+1), d = (j+1, i) gives
    (a, b, c) and (a, c, d): counter-clockwise when i runs along the surface's u tangent,
    j along its v tangent and the front normal is T_u x T_v.
    """
    j, i = np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij")
    a = first + j * (cols + 1) + i
    b = a + 1
    d = a + (cols + 1)
    c = d + 1
    t1 = np.stack([a, b, c], axis=-1).reshape(-1, 3)
    t2 = np.stack([a, c, d], axis=-1).reshape(-1, 3)
    return np.stack([t1, t2], axis=1).reshape(-1, 3)


def _direction(phi, theta) -> np.ndarray:
    """d(phi, theta) of the module docstring, broadcast: (..., 3)."""
    ct = np.cos(theta)
    return np.stack(np.broadcast_arrays(-np.sin(phi) * ct, np.sin(theta), -np.cos(phi) * ct),
                    axis=-1)


# --------------------------------------------------------------------------- sphere


def sphere(radius: float = 1.0, center=(0.0, 0.0, 0.0), segments: int = 48) -> MeshData:
    """UV sphere: ``segments`` longitude divisions, ``max(segments // 2, 2)`` latitude bands.

    Vertices: ``nlat - 1`` interior rings of ``segments + 1`` vertices (the seam column is
    duplicated, u = i / segments), plus one pole vertex per longitude cell at each pole
    (u = (i + 0.5) / segments), so uvs are continuous and the pole rows are triangles::

        position = center + radius d(phi, theta)       normal = d = (p - center) / radius
        u = phi / (2 pi)                               v = (theta + pi/2) / pi   (0 south, 1 north)

    Counts: n = 2 segments + (nlat - 1)(segments + 1), m = 2 segments (nlat - 1).
    """
    segments = int(segments)
    if segments < 3:
        raise ValueError(f"sphere segments must be >= 3, got {segments}")
    if not radius > 0:
        raise ValueError(f"sphere radius must be > 0, got {radius}")
    c = _vec3(center, "center")
    nlon, nlat = segments, max(segments // 2, 2)

    # interior rings j = 1 .. nlat-1
    v_ring = np.arange(1, nlat) / nlat
    u_ring = np.arange(nlon + 1) / nlon
    vv, uu = np.meshgrid(v_ring, u_ring, indexing="ij")
    ring_uv = np.stack([uu.ravel(), vv.ravel()], axis=1)
    # poles: one vertex per longitude cell, u at the cell centre
    u_pole = (np.arange(nlon) + 0.5) / nlon
    south_uv = np.stack([u_pole, np.zeros(nlon)], axis=1)
    north_uv = np.stack([u_pole, np.ones(nlon)], axis=1)
    uvs = np.concatenate([south_uv, ring_uv, north_uv])

    d = _direction(2.0 * math.pi * uvs[:, 0], math.pi * (uvs[:, 1] - 0.5))
    # exact poles (cos(+-pi/2) is 6e-17, not 0)
    d[:nlon] = (0.0, -1.0, 0.0)
    d[-nlon:] = (0.0, 1.0, 0.0)

    first_ring = nlon
    last_ring = nlon + (nlat - 2) * (nlon + 1)
    north = nlon + (nlat - 1) * (nlon + 1)
    i = np.arange(nlon)
    south_tris = np.stack([i, first_ring + i + 1, first_ring + i], axis=1)
    band_tris = _grid_faces(nlat - 2, nlon, first=first_ring)
    north_tris = np.stack([last_ring + i, last_ring + i + 1, north + i], axis=1)
    faces = np.concatenate([south_tris, band_tris, north_tris])

    return _mesh(c + radius * d, faces, d, uvs)


# --------------------------------------------------------------------------- box

# (normal, u tangent, v tangent) per face with t_u x t_v = normal, so (0,0) (1,0) (1,1)
# is counter-clockwise from outside.  Side faces read upright (v = +y); the top is seen
# with -z up, the bottom with +z up.
_BOX_FACES = (
    ((1, 0, 0), (0, 0, -1), (0, 1, 0)),    # +x
    ((-1, 0, 0), (0, 0, 1), (0, 1, 0)),    # -x
    ((0, 1, 0), (1, 0, 0), (0, 0, -1)),    # +y
    ((0, -1, 0), (1, 0, 0), (0, 0, 1)),    # -y
    ((0, 0, 1), (1, 0, 0), (0, 1, 0)),     # +z
    ((0, 0, -1), (-1, 0, 0), (0, 1, 0)),   # -z
)


def box(size=(1.0, 1.0, 1.0), center=(0.0, 0.0, 0.0)) -> MeshData:
    """Axis-aligned box of edge lengths ``size``: 24 vertices (4 per face, flat normals),
    12 triangles, counter-clockwise from outside.

    Faces in order +x, -x, +y, -y, +z, -z; face k owns vertices 4k .. 4k+3 with uvs
    (0,0) (1,0) (1,1) (0,1).  Each face has a u tangent t_u and v tangent t_v with
    t_u x t_v = n: sides have t_v = +y (t_u = -z, +z, +x, -x for +x, -x, +z, -z), the top
    t_u = +x, t_v = -z, the bottom t_u = +x, t_v = +z::

        p = center + (n + (2u - 1) t_u + (2v - 1) t_v) * size / 2
    """
    s = _vec3(size, "size")
    if not np.all(s > 0):
        raise ValueError(f"box size must be > 0, got {size!r}")
    c = _vec3(center, "center")
    half = s / 2.0
    corner_uv = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    pos, nrm, uvs, faces = [], [], [], []
    for k, (n, tu, tv) in enumerate(_BOX_FACES):
        n, tu, tv = (np.array(x, dtype=np.float64) for x in (n, tu, tv))
        for u, v in corner_uv:
            pos.append(c + (n + (2 * u - 1) * tu + (2 * v - 1) * tv) * half)
            nrm.append(n)
            uvs.append((u, v))
        faces += [(4 * k, 4 * k + 1, 4 * k + 2), (4 * k, 4 * k + 2, 4 * k + 3)]
    return _mesh(np.array(pos), np.array(faces), np.array(nrm), np.array(uvs))


# --------------------------------------------------------------------------- plane


def plane(size=(1.0, 1.0), center=(0.0, 0.0, 0.0), segments: int = 1) -> MeshData:
    """Rectangle in the plane y = center.y, normal +y, a ``segments x segments`` grid.

    ``size = (sx, sz)``.  Vertex (j, i), i, j in 0 .. segments, is index
    ``j (segments + 1) + i``::

        u = i / segments,  v = j / segments   (in [0, 1])
        p = center + ((u - 1/2) sx,  0,  (1/2 - v) sz)

    so u runs along +x and v along -z: seen from above with -z pointing up the screen the
    texture is upright.  Triangles are counter-clockwise seen from +y (t_u x t_v =
    x x (-z) = +y); n = (segments + 1)^2, m = 2 segments^2.
    """
    segments = int(segments)
    if segments < 1:
        raise ValueError(f"plane segments must be >= 1, got {segments}")
    s = np.asarray(size, dtype=np.float64).reshape(-1)
    if s.shape != (2,) or not np.all(s > 0):
        raise ValueError(f"plane size must be two numbers > 0, got {size!r}")
    sx, sz = float(s[0]), float(s[1])
    c = _vec3(center, "center")
    t = np.arange(segments + 1) / segments
    vv, uu = np.meshgrid(t, t, indexing="ij")
    u, v = uu.ravel(), vv.ravel()
    pos = c + np.stack([(u - 0.5) * sx, np.zeros_like(u), (0.5 - v) * sz], axis=1)
    nrm = np.tile([0.0, 1.0, 0.0], (len(u), 1))
    return _mesh(pos, _grid_faces(segments, segments), nrm, np.stack([u, v], axis=1))


# --------------------------------------------------------------------------- cylinder


def cylinder(radius: float = 0.5, height: float = 1.0, center=(0.0, 0.0, 0.0),
             segments: int = 48, caps: bool = True) -> MeshData:
    """Cylinder with axis +y from center.y - height/2 to center.y + height/2.

    Side: two rings of ``segments + 1`` vertices (seam duplicated), smooth radial
    normals::

        p = center + (radius d(phi, 0)_x, (v - 1/2) height, radius d(phi, 0)_z)
        n = d(phi, 0) = (-sin phi, 0, -cos phi),   u = phi / (2 pi),  v = 0 bottom .. 1 top

    Caps (if ``caps``): a centre vertex and a ring of ``segments`` vertices each, flat
    normals +y / -y, separate from the side's vertices; planar uvs
    ``u = 1/2 + x / (2 radius)`` and ``v = 1/2 - z / (2 radius)`` (top, seen from above
    with -z up) or ``v = 1/2 + z / (2 radius)`` (bottom, seen from below).  All triangles
    counter-clockwise from outside.  Counts: side 2 (segments + 1) vertices and
    2 segments triangles; each cap segments + 1 vertices and segments triangles.
    """
    segments = int(segments)
    if segments < 3:
        raise ValueError(f"cylinder segments must be >= 3, got {segments}")
    if not (radius > 0 and height > 0):
        raise ValueError(f"cylinder radius and height must be > 0, got {radius}, {height}")
    c = _vec3(center, "center")
    r, h = float(radius), float(height)

    u = np.arange(segments + 1) / segments
    d = _direction(2.0 * math.pi * u, 0.0)
    d[:, 1] = 0.0
    side_pos = [c + r * d + (0.0, -h / 2, 0.0), c + r * d + (0.0, h / 2, 0.0)]
    pos = [np.concatenate(side_pos)]
    nrm = [np.concatenate([d, d])]
    uvs = [np.concatenate([np.stack([u, np.zeros_like(u)], 1), np.stack([u, np.ones_like(u)], 1)])]
    faces = [_grid_faces(1, segments)]
    count = 2 * (segments + 1)

    if caps:
        ring = d[:segments]
        i = np.arange(segments)
        for sign in (1.0, -1.0):
            centre = c + (0.0, sign * h / 2, 0.0)
            cap_pos = np.concatenate([centre[None], centre + r * ring])
            cap_nrm = np.tile([0.0, sign, 0.0], (segments + 1, 1))
            cap_uv = np.stack([0.5 + (cap_pos[:, 0] - c[0]) / (2 * r),
                               0.5 - sign * (cap_pos[:, 2] - c[2]) / (2 * r)], axis=1)
            ring_idx = count + 1 + i
            next_idx = count + 1 + (i + 1) % segments
            centre_idx = np.full(segments, count)
            # the ring runs counter-clockwise seen from +y
            tri = (np.stack([centre_idx, ring_idx, next_idx], 1) if sign > 0
                   else np.stack([centre_idx, next_idx, ring_idx], 1))
            pos.append(cap_pos)
            nrm.append(cap_nrm)
            uvs.append(cap_uv)
            faces.append(tri)
            count += segments + 1

    return _mesh(np.concatenate(pos), np.concatenate(faces), np.concatenate(nrm),
                 np.concatenate(uvs))


# --------------------------------------------------------------------------- icosphere

_PHI = (1.0 + math.sqrt(5.0)) / 2.0
_ICO_VERTICES = np.array([
    [-1, _PHI, 0], [1, _PHI, 0], [-1, -_PHI, 0], [1, -_PHI, 0],
    [0, -1, _PHI], [0, 1, _PHI], [0, -1, -_PHI], [0, 1, -_PHI],
    [_PHI, 0, -1], [_PHI, 0, 1], [-_PHI, 0, -1], [-_PHI, 0, 1],
], dtype=np.float64)
_ICO_FACES = np.array([
    [0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11],
    [1, 5, 9], [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8],
    [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9],
    [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1],
], dtype=np.int64)


def icosphere(subdivisions: int = 3, radius: float = 1.0, center=(0.0, 0.0, 0.0)) -> MeshData:
    """Geodesic sphere: an icosahedron split ``subdivisions`` times, all vertices on the sphere.

    Each level splits every triangle (a, b, c) at its edge midpoints::

              c
             / \\
          ca ---- bc        ->  (a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca)
           / \\  / \\
          a -- ab -- b

    and pushes the midpoints onto the unit sphere.  Midpoints are shared between the two
    triangles of an edge by deduplicating the sorted edge keys ``min * N + max`` with
    ``np.unique``, so the result is a closed 2-manifold with shared vertices:
    m = 20 * 4^k triangles, n = 10 * 4^k + 2 vertices (k = 8: 1.31M triangles in ~1 s).
    Normals are (p - center) / radius; uvs are the spherical (u, v) of the UV sphere, but
    since the seam is not split, triangles straddling u = 0 interpolate across the whole
    texture.
    """
    k = int(subdivisions)
    if k < 0:
        raise ValueError(f"icosphere subdivisions must be >= 0, got {k}")
    if not radius > 0:
        raise ValueError(f"icosphere radius must be > 0, got {radius}")
    c = _vec3(center, "center")
    v = _ICO_VERTICES / np.linalg.norm(_ICO_VERTICES, axis=1, keepdims=True)
    f = _ICO_FACES.copy()
    for _ in range(k):
        n = len(v)
        edges = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
        lo, hi = np.minimum(edges[:, 0], edges[:, 1]), np.maximum(edges[:, 0], edges[:, 1])
        keys, first, inverse = np.unique(lo * n + hi, return_index=True, return_inverse=True)
        mid = v[lo[first]] + v[hi[first]]
        mid /= np.linalg.norm(mid, axis=1, keepdims=True)
        v = np.concatenate([v, mid])
        m = len(f)
        ab, bc, ca = (n + inverse[j * m:(j + 1) * m] for j in range(3))
        a, b, cc = f[:, 0], f[:, 1], f[:, 2]
        f = np.stack([
            np.stack([a, ab, ca], 1), np.stack([ab, b, bc], 1),
            np.stack([ca, bc, cc], 1), np.stack([ab, bc, ca], 1),
        ], axis=1).reshape(-1, 3)
    # u from phi = atan2(-x, -z) in [0, 2 pi), v from the latitude
    u = np.mod(np.arctan2(-v[:, 0], -v[:, 2]), 2.0 * math.pi) / (2.0 * math.pi)
    vv = np.arcsin(np.clip(v[:, 1], -1.0, 1.0)) / math.pi + 0.5
    return _mesh(c + radius * v, f, v, np.stack([u, vv], axis=1))


# --------------------------------------------------------------------------- dispatch

_BUILDERS = {
    "sphere": (sphere, ("radius", "center", "segments")),
    "box": (box, ("size", "center")),
    "plane": (plane, ("size", "center", "segments")),
    "cylinder": (cylinder, ("radius", "height", "center", "segments", "caps")),
    "icosphere": (icosphere, ("subdivisions", "radius", "center")),
}


def triangle_mesh_from_params(kind: str, params: dict) -> MeshData:
    """Tessellate a :class:`~cgrender.scene.schema.PrimitiveObject` from its ``params``.

    ``kind`` is one of sphere, box, plane, cylinder (and icosphere); ``params`` holds the
    keys listed in the PrimitiveObject docstring (missing ones take this module's
    defaults).  The loader has validated them, so an unknown kind or key here is a bug
    and raises ValueError.
    """
    try:
        fn, keys = _BUILDERS[kind]
    except KeyError:
        raise ValueError(f"unknown primitive {kind!r}; known: {', '.join(_BUILDERS)}") from None
    extra = set(params) - set(keys)
    if extra:
        raise ValueError(f"{kind}: unknown parameters {sorted(extra)}; expected {list(keys)}")
    return fn(**params)
