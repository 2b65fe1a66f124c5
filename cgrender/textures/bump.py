"""Bump mapping and tangent-space normal mapping: perturbed shading normals.

Tangent frame
-------------
For a triangle with positions p_k and uvs (u_k, v_k), the tangents dp/du and dp/dv are
the constant solution of ``p_k - p_0 = (u_k - u_0) dp/du + (v_k - v_0) dp/dv`` (k = 1, 2)::

    e1 = p1 - p0, e2 = p2 - p0, (du1, dv1) = uv1 - uv0, (du2, dv2) = uv2 - uv0
    det = du1 dv2 - du2 dv1
    dp/du = (dv2 e1 - dv1 e2) / det,   dp/dv = (du1 e2 - du2 e1) / det

A triangle whose uvs are degenerate (det = 0) gets an arbitrary orthonormal frame
around n (its bump is then undefined; it shades unperturbed in practice since dh = 0
along a collapsed uv).

Bump mapping
------------
A height texture h (its red channel, linear) moves the surface to p + c h n without
changing the geometry; the shading normal becomes::

    n' = normalize(n - c (dh/du) t - c (dh/dv) b)

where t and b are the surface gradients of u and of v: the dual basis of
(dp/du, dp/dv) in the tangent plane (t . dp/du = 1, t . dp/dv = 0, ...), which is
``dp/du / |dp/du|^2`` and ``dp/dv / |dp/dv|^2`` for an orthogonal frame.  With this
choice c is in world units per unit of h, the same scale as the ``scale`` of a
displacement map, and bump mapping with strength c is the first-order (flat surface,
small slope) shading of displacing by c h.  It is the textbook 2-D rule n = (-dp, 1)
normalised, dp = c (h(p + 1) - h(p)), in the surface's own frame.  dh/du and dh/dv are
central differences of the filtered height over max(one texel, half the footprint)::

    dh/du = (h(u + du, v) - h(u - du, v)) / (2 du)

so a linear height ramp gives its exact slope (bilinear interpolation of a ramp is the
ramp).

Normal maps (tangent space, OpenGL convention)
---------------------------------------------
A linear RGB normal map stores n_ts = 2 rgb - 1 in the tangent frame (T, B, N):
red = +T along +u, green = +B along +v (the image's *up* direction, as OpenGL and
Blender; DirectX-style maps have green flipped), blue = +N out of the surface::

    T = normalize(dp/du - (N . dp/du) N),  B = N x T  (negated when B . dp/dv < 0, for
    mirrored uvs),  n' = normalize(x T + y B + z N)

The flat colour (0.5, 0.5, 1) leaves the normal unchanged.
"""
from __future__ import annotations

from ..core.jit import hot
from ..core.vec import cross3, normalize3
from ..scene.arrays import TEX_CHECKER
from .lookup import sample


@hot
def uv_tangents(p0x, p0y, p0z, p1x, p1y, p1z, p2x, p2y, p2z, u0, v0, u1, v1, u2, v2):
    """(dp/du (3), dp/dv (3), ok) of a triangle; ok is False for degenerate uvs."""
    e1x = p1x - p0x
    e1y = p1y - p0y
    e1z = p1z - p0z
    e2x = p2x - p0x
    e2y = p2y - p0y
    e2z = p2z - p0z
    du1 = u1 - u0
    dv1 = v1 - v0
    du2 = u2 - u0
    dv2 = v2 - v0
    det = du1 * dv2 - du2 * dv1
    if abs(det) < 1e-20:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, False
    inv = 1.0 / det
    return ((dv2 * e1x - dv1 * e2x) * inv, (dv2 * e1y - dv1 * e2y) * inv,
            (dv2 * e1z - dv1 * e2z) * inv, (du1 * e2x - du2 * e1x) * inv,
            (du1 * e2y - du2 * e1y) * inv, (du1 * e2z - du2 * e1z) * inv, True)


@hot
def fallback_tangents(nx, ny, nz):
    """An orthonormal (t, b) with t x b = n, for triangles without usable uvs."""
    if abs(nx) < 0.9:
        tx, ty, tz = normalize3(0.0, nz, -ny)      # x axis cross n
    else:
        tx, ty, tz = normalize3(-nz, 0.0, nx)      # y axis cross n
    bx, by, bz = cross3(nx, ny, nz, tx, ty, tz)
    return tx, ty, tz, bx, by, bz


@hot
def dual_basis(ax, ay, az, bx, by, bz):
    """The gradients of u and v on the surface: (g_u (3), g_v (3)) with
    g_u . a = 1, g_u . b = 0, g_v . a = 0, g_v . b = 1, both in the plane of a, b."""
    aa = ax * ax + ay * ay + az * az
    ab = ax * bx + ay * by + az * bz
    bb = bx * bx + by * by + bz * bz
    det = aa * bb - ab * ab
    if det <= 1e-30 * max(aa * bb, 1e-300):
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    inv = 1.0 / det
    i00 = bb * inv
    i01 = -ab * inv
    i11 = aa * inv
    return (i00 * ax + i01 * bx, i00 * ay + i01 * by, i00 * az + i01 * bz,
            i01 * ax + i11 * bx, i01 * ay + i11 * by, i01 * az + i11 * bz)


@hot
def height_gradient(tex, t, u, v, dudx, dvdx, dudy, dvdy):
    """(dh/du, dh/dv) of texture t's red channel by central differences (module docs)."""
    if tex.kind[t] == TEX_CHECKER:
        su = 1e-3 / max(float(tex.params[t, 0]), 1e-12)
        sv = 1e-3 / max(float(tex.params[t, 1]), 1e-12)
    else:
        lv = tex.first_level[t]
        su = 1.0 / tex.level_width[lv]
        sv = 1.0 / tex.level_height[lv]
    du = max(0.5 * (abs(dudx) + abs(dudy)), su)
    dv = max(0.5 * (abs(dvdx) + abs(dvdy)), sv)
    hu1 = sample(tex, t, u + du, v, dudx, dvdx, dudy, dvdy)[0]
    hu0 = sample(tex, t, u - du, v, dudx, dvdx, dudy, dvdy)[0]
    hv1 = sample(tex, t, u, v + dv, dudx, dvdx, dudy, dvdy)[0]
    hv0 = sample(tex, t, u, v - dv, dudx, dvdx, dudy, dvdy)[0]
    return (hu1 - hu0) / (2.0 * du), (hv1 - hv0) / (2.0 * dv)


@hot
def bump_normal(nx, ny, nz, gux, guy, guz, gvx, gvy, gvz, dhdu, dhdv, c):
    """n' = normalize(n - c dh/du g_u - c dh/dv g_v) (g_u, g_v from :func:`dual_basis`)."""
    return normalize3(nx - c * (dhdu * gux + dhdv * gvx),
                      ny - c * (dhdu * guy + dhdv * gvy),
                      nz - c * (dhdu * guz + dhdv * gvz))


@hot
def normal_map_normal(nx, ny, nz, dux, duy, duz, dvx, dvy, dvz, r, g, b, scale):
    """Tangent-space normal map texel (r, g, b) in [0, 1] applied to unit normal n with
    tangents dp/du, dp/dv (OpenGL convention, module docstring); the tangent-space x and
    y are multiplied by ``scale`` before normalising (glTF normalTexture.scale)."""
    d = nx * dux + ny * duy + nz * duz
    tx, ty, tz = normalize3(dux - d * nx, duy - d * ny, duz - d * nz)
    if tx == 0.0 and ty == 0.0 and tz == 0.0:
        tx, ty, tz, _bx, _by, _bz = fallback_tangents(nx, ny, nz)
    bx, by, bz = cross3(nx, ny, nz, tx, ty, tz)
    if bx * dvx + by * dvy + bz * dvz < 0.0:
        bx, by, bz = -bx, -by, -bz
    x = (2.0 * r - 1.0) * scale
    y = (2.0 * g - 1.0) * scale
    z = 2.0 * b - 1.0
    out = normalize3(x * tx + y * bx + z * nx, x * ty + y * by + z * ny,
                     x * tz + y * bz + z * nz)
    if out[0] == 0.0 and out[1] == 0.0 and out[2] == 0.0:
        return nx, ny, nz
    return out
