"""Ray casting and Whitted-style ray tracing (the integrators).

Both follow one ray tree per camera sample with an explicit stack (no recursion in
Numba); every node adds ``weight * local`` to the pixel, so the tree needs no return
values.

Local shading (both modes): Blinn-Phong (shading/shade.py, the rasterizer's model) at
the hit, each point / directional / area light scaled by its shadow-ray transmittance
(an area light is the point of its rectangle that render.py picked for this camera
sample, rays.light_sample; the whole ray tree of the sample uses that point):
``shadows`` off -> 1; an opaque occluder -> 0; transmissive occluders multiply the
transmittance by their ``transmission`` colour (no refraction of the shadow ray: a tinted
shadow, not a caustic).

Whitted recursion (mode "whitted") spawns at a hit on material (kr = reflectance,
kt = transmission, ior):

- a mirror ray r = d - 2 (d.n) n with weight ``kr + kt F``;
- a refracted ray by Snell's law with weight ``kt (1 - F)``;

F is the exact dielectric Fresnel reflectance (shading/fresnel.py); under total internal
reflection F = 1.  A ray entering a surface (d . n_geometric < 0) goes from air (n = 1)
into the material (n = ior), one leaving it goes back to air (no nested media).

Termination, each an explicit rule (counted per render in ``TERMINATION`` order):

0. MISS      the ray leaves the scene: it returns the background colour;
4. EMITTER   (counted last, listed first in the textbook) a camera, reflected or
             refracted ray reaches the emitting side of an area light's rectangle before
             any surface: it ends there with the light's radiance L = I / A (I the
             light's ``intensity``, A = |u x v| its area: a Lambertian rectangle of
             radiance L has the intensity L A cos theta that shading/lights.py gives it).
             A camera ray ending there gives the depth and normal AOVs the
             rectangle's (material AOV_EMITTER: albedo 0).
             Seen from behind, the rectangle is not geometry (the ray passes through),
             and shadow rays never count a light's rectangle as an occluder: the
             rectangle is the light, not something in front of it.  Surfaces whose
             material emits (ke > 0) are ordinary geometry: their ke is added to the
             local shading (L = ke + Blinn-Phong, shading/shade.py), children as usual.
1. DIFFUSE   it reaches a purely diffuse surface (kr = kt = 0): local shading only;
2. WEIGHT    a child's accumulated weight (max over RGB) falls below ``min_weight``;
3. DEPTH     a child would exceed ``max_depth`` (the primary ray has depth 0).

Cut-outs (materials with alpha_cutoff > 0, textures/surface.py is_cut): a triangle
point cut away is not a hit for any ray (camera, secondary, shadow); intersect_scene
re-queries the accel past it (from its t, the accel accepts t_min < t only).

Ray casting (mode "cast") is the same with no children: every primary ray stops at the
nearest surface.

Self-intersection: secondary and shadow rays start at p + eps n_g on the side they leave
towards (n_g the geometric normal, eps = SELF_INTERSECTION_REL * scene size), and
accept hits with t > eps.

Two-sided surfaces: at a hit the geometric and shading normals are flipped to the side
the ray came from, as the rasterizer does for back faces; the N AOV faces the viewer.

Textures (triangle hits on a textured material; textures/surface.py, shared with the
rasterizer): kd, ks (per point for glTF metallic-roughness materials) and the bump /
normal-mapped shading normal at the hit's uv; vertex colours, interpolated at the hit,
multiply kd on every triangle hit.  The
filter footprint is a ray cone: ``cone0 + spread * L`` wide, L the path length from the
camera (render.py: one sample, pixel / sqrt(spp), wide at unit distance, or a constant
for orthographic cameras), projected onto the surface (stretched by 1 / cos theta along
the ray).  Reflected and refracted rays keep growing the same cone over the total path
length, as if every surface were flat (no curvature term).  The albedo AOV is the
primary hit's kd as shaded (textured, times the vertex colour), as the rasterizer's.
"""
from __future__ import annotations

import math

import numpy as np

from ...accel import closest_hit_scratch
from ...accel.intersect import ray_sphere
from ...core.jit import fused, hot_callee
from ...core.vec import normalize3
from ...scene.arrays import LIGHT_AMBIENT, LIGHT_AREA, LIGHT_POINT
from ...shading.fresnel import fresnel_dielectric, reflect, refract
from ...shading.lights import light_incidence
from ...shading.shade import shade_point_lit
from ...textures.surface import (
    is_cut,
    may_cut,
    needs_uv,
    traced_triangle_surface,
    triangle_uv,
    vertex_color,
)
from .shapes import (
    SHAPE_IMPLICIT,
    SHAPE_NONE,
    SHAPE_POINT,
    shape_material,
    shape_surface,
    shapes_closest_hit,
)

MODE_CAST = 0
MODE_WHITTED = 1
MODES = {"cast": MODE_CAST, "whitted": MODE_WHITTED}

MISS = 0
DIFFUSE = 1
WEIGHT = 2
DEPTH = 3
EMITTER = 4
TERMINATION = ("miss", "diffuse", "weight", "depth", "emitter")
RAYS = 5                 # counts[RAYS]: rays intersected (camera, secondary and shadow)
N_COUNTS = 6

# trace_sample's material for a camera ray that ends on an area light (rule EMITTER): the
# depth and normal AOVs get the rectangle's, the albedo AOV 0 (it has no kd)
AOV_EMITTER = -2

HIT_NONE = 0
HIT_TRIANGLE = 1
HIT_SPHERE = 2
HIT_IMPLICIT = 3         # implicit surface (shapes.py, sphere tracing)
HIT_POINT = 4            # point-cloud point (shapes.py)

MAX_SHADOW_LAYERS = 32   # transmissive surfaces a shadow ray passes before giving up
MAX_CUT_LAYERS = 64      # cut-away points a ray passes before it counts as a miss


@hot_callee
def area_light_hit(lights, ox, oy, oz, dx, dy, dz, t_min, t_max):
    """Nearest area light whose emitting side the ray meets in (t_min, t_max):
    (light index or -1, t).  ``lights`` must hold the rectangle centres (the scene's
    Lights, not a sample's), or be None (no area light).  Rectangle: centre + s u + r v,
    |s|, |r| <= 1/2."""
    if lights is None:
        return -1, t_max
    best = -1
    bt = t_max
    kind = lights.kind
    for i in range(kind.shape[0]):
        if kind[i] != LIGHT_AREA:
            continue
        nx = lights.direction[i, 0]
        ny = lights.direction[i, 1]
        nz = lights.direction[i, 2]
        dn = dx * nx + dy * ny + dz * nz
        if dn >= 0.0:
            continue  # parallel, or seen from behind: not geometry
        cx = lights.position[i, 0] - ox
        cy = lights.position[i, 1] - oy
        cz = lights.position[i, 2] - oz
        t = (cx * nx + cy * ny + cz * nz) / dn
        if not (t > t_min and t < bt):
            continue
        qx = ox + t * dx - lights.position[i, 0]
        qy = oy + t * dy - lights.position[i, 1]
        qz = oz + t * dz - lights.position[i, 2]
        ux = lights.u[i, 0]
        uy = lights.u[i, 1]
        uz = lights.u[i, 2]
        vx = lights.v[i, 0]
        vy = lights.v[i, 1]
        vz = lights.v[i, 2]
        # coordinates in the (u, v) basis (not necessarily orthogonal): dual basis
        uu = ux * ux + uy * uy + uz * uz
        vv = vx * vx + vy * vy + vz * vz
        uv = ux * vx + uy * vy + uz * vz
        det = uu * vv - uv * uv
        if det <= 0.0:
            continue
        qu = qx * ux + qy * uy + qz * uz
        qv = qx * vx + qy * vy + qz * vz
        s = (vv * qu - uv * qv) / det
        r = (uu * qv - uv * qu) / det
        if abs(s) <= 0.5 and abs(r) <= 0.5:
            best = i
            bt = t
    return best, bt


@hot_callee
def area_light_radiance(lights, i):
    """Radiance of area light i seen from its emitting side: I / |u x v| (0 when
    ``lights`` is None)."""
    if lights is None:
        return 0.0, 0.0, 0.0
    ux = lights.u[i, 0]
    uy = lights.u[i, 1]
    uz = lights.u[i, 2]
    vx = lights.v[i, 0]
    vy = lights.v[i, 1]
    vz = lights.v[i, 2]
    ax = uy * vz - uz * vy
    ay = uz * vx - ux * vz
    az = ux * vy - uy * vx
    area = math.sqrt(ax * ax + ay * ay + az * az)
    if area <= 0.0:
        return 0.0, 0.0, 0.0
    return (lights.intensity[i, 0] / area, lights.intensity[i, 1] / area,
            lights.intensity[i, 2] / area)


@hot_callee
def intersect_scene(scene, work, ox, oy, oz, dx, dy, dz, t_min, t_max):
    """Nearest hit in (t_min, t_max) of the scene's triangles (through its acceleration
    structure), analytic spheres and shapes (implicits, points: shapes.py):
    (kind HIT_*, index, t, b1, b2)."""
    mesh = scene.mesh
    mats = scene.materials
    tex = scene.textures
    lo = t_min
    tri = -1
    t = t_max
    b1 = 0.0
    b2 = 0.0
    for _ in range(MAX_CUT_LAYERS):
        tri, t, b1, b2 = closest_hit_scratch(scene.accel, mesh.positions, mesh.indices,
                                             ox, oy, oz, dx, dy, dz, lo, t_max,
                                             work.scratch)
        if tri < 0:
            break
        m = mesh.material_id[tri]
        if not may_cut(mats.alpha_cutoff, m):
            break
        # tri as int32, as the rasterizer's cut-out test passes it: one compiled variant
        u, v = triangle_uv(mesh.uvs, mesh.indices, np.int32(tri), 1.0 - b1 - b2, b1, b2)
        if not is_cut(tex, mats.alpha, mats.alpha_cutoff, m, u, v):
            break
        lo = t      # cut away: continue the ray past this point
        tri = -1
    kind = HIT_NONE
    index = -1
    best = t_max
    if tri >= 0:
        kind = HIT_TRIANGLE
        index = tri
        best = t
    sph_center = scene.spheres.center
    sph_radius = scene.spheres.radius
    for s in range(sph_radius.shape[0]):
        hit, ts = ray_sphere(ox, oy, oz, dx, dy, dz, sph_center[s, 0], sph_center[s, 1],
                             sph_center[s, 2], sph_radius[s], t_min, best)
        if hit and ts < best:
            kind = HIT_SPHERE
            index = s
            best = ts
            b1 = 0.0
            b2 = 0.0
    xk, xi, xt = shapes_closest_hit(scene.shapes, work.shape_scratch, ox, oy, oz, dx, dy, dz,
                                    t_min, best)
    if xk != SHAPE_NONE:
        kind = HIT_IMPLICIT if xk == SHAPE_IMPLICIT else HIT_POINT
        index = xi
        best = xt
        b1 = 0.0
        b2 = 0.0
    return kind, index, best, b1, b2


@hot_callee
def hit_material(scene, kind, index):
    """Material index of hit (kind, index)."""
    if kind == HIT_SPHERE:
        return scene.spheres.material_id[index]
    if kind == HIT_TRIANGLE:
        return scene.mesh.material_id[index]
    return shape_material(scene.shapes, SHAPE_IMPLICIT if kind == HIT_IMPLICIT else SHAPE_POINT,
                          index)


@hot_callee
def surface(scene, work, flat, kind, index, t, b1, b2, ox, oy, oz, dx, dy, dz):
    """Hit point, geometric and shading normals (unit, not yet flipped), material."""
    px = ox + t * dx
    py = oy + t * dy
    pz = oz + t * dz
    if kind == HIT_IMPLICIT or kind == HIT_POINT:
        gx, gy, gz, nx, ny, nz, m = shape_surface(
            scene.shapes, work.shape_scratch,
            SHAPE_IMPLICIT if kind == HIT_IMPLICIT else SHAPE_POINT, index, px, py, pz)
        return px, py, pz, gx, gy, gz, nx, ny, nz, m
    if kind == HIT_SPHERE:
        sph = scene.spheres
        inv = 1.0 / sph.radius[index]
        gx = (px - sph.center[index, 0]) * inv
        gy = (py - sph.center[index, 1]) * inv
        gz = (pz - sph.center[index, 2]) * inv
        gx, gy, gz = normalize3(gx, gy, gz)
        return px, py, pz, gx, gy, gz, gx, gy, gz, sph.material_id[index]
    mesh = scene.mesh
    positions = mesh.positions
    normals = mesh.normals
    indices = mesh.indices
    i0 = indices[index, 0]
    i1 = indices[index, 1]
    i2 = indices[index, 2]
    e1x = float(positions[i1, 0]) - positions[i0, 0]
    e1y = float(positions[i1, 1]) - positions[i0, 1]
    e1z = float(positions[i1, 2]) - positions[i0, 2]
    e2x = float(positions[i2, 0]) - positions[i0, 0]
    e2y = float(positions[i2, 1]) - positions[i0, 1]
    e2z = float(positions[i2, 2]) - positions[i0, 2]
    gx, gy, gz = normalize3(e1y * e2z - e1z * e2y, e1z * e2x - e1x * e2z,
                            e1x * e2y - e1y * e2x)
    m = mesh.material_id[index]
    if flat:
        return px, py, pz, gx, gy, gz, gx, gy, gz, m
    b0 = 1.0 - b1 - b2
    nx, ny, nz = normalize3(b0 * normals[i0, 0] + b1 * normals[i1, 0] + b2 * normals[i2, 0],
                            b0 * normals[i0, 1] + b1 * normals[i1, 1] + b2 * normals[i2, 1],
                            b0 * normals[i0, 2] + b1 * normals[i1, 2] + b2 * normals[i2, 2])
    if nx == 0.0 and ny == 0.0 and nz == 0.0:
        nx, ny, nz = gx, gy, gz
    return px, py, pz, gx, gy, gz, nx, ny, nz, m


@hot_callee
def shadow_transmittance(scene, work, ox, oy, oz, lx, ly, lz, dist, eps):
    """RGB transmittance from p (already offset) towards a light at distance ``dist``:
    1 when nothing is in between, 0 behind an opaque surface, the product of the
    ``transmission`` colours of the transmissive surfaces crossed otherwise."""
    transmission = scene.materials.transmission
    tr = 1.0
    tg = 1.0
    tb = 1.0
    t0 = eps
    for _ in range(MAX_SHADOW_LAYERS):
        kind, index, t, _b1, _b2 = intersect_scene(scene, work, ox, oy, oz, lx, ly, lz,
                                                   t0, dist)
        if kind == HIT_NONE:
            return tr, tg, tb
        m = hit_material(scene, kind, index)
        tr *= transmission[m, 0]
        tg *= transmission[m, 1]
        tb *= transmission[m, 2]
        if tr <= 0.0 and tg <= 0.0 and tb <= 0.0:
            return 0.0, 0.0, 0.0
        t0 = t + eps
    return 0.0, 0.0, 0.0


@hot_callee
def _spawn(stack, sp, counts, depth, max_depth, min_weight, ox, oy, oz, dx, dy, dz,
           wr, wg, wb, plen):
    """Push a child ray unless a termination rule stops it (counted); returns the new
    stack size.  Rule WEIGHT: max(weight) < min_weight; rule DEPTH: depth + 1 > max_depth."""
    if max(wr, max(wg, wb)) < min_weight:
        counts[WEIGHT] += 1
        return sp
    if depth + 1 > max_depth:
        counts[DEPTH] += 1
        return sp
    stack[sp, 0] = ox
    stack[sp, 1] = oy
    stack[sp, 2] = oz
    stack[sp, 3] = dx
    stack[sp, 4] = dy
    stack[sp, 5] = dz
    stack[sp, 6] = wr
    stack[sp, 7] = wg
    stack[sp, 8] = wb
    stack[sp, 9] = depth + 1
    stack[sp, 10] = plen
    return sp + 1


@fused
def whitted_children(optics, stack, sp, counts, settings, m, entering, depth, plen,
                     px, py, pz, sx, sy, sz, gx, gy, gz, nx, ny, nz, dx, dy, dz, wr, wg, wb):
    """Push the Whitted children of a hit on material m (module docstring) onto ``stack``
    (``sp`` entries) and return the new size: the refracted ray from p - eps n_g and the
    mirror ray from s = p + eps n_g, ``plen`` the path length from the camera to their
    origin (the texture ray cone); rule DIFFUSE is counted when the material neither
    reflects nor transmits.  ``optics``: the scene's Optics (contract.py), or None when
    no material reflects or transmits: every hit is then DIFFUSE, and none of the code
    below is compiled."""
    if optics is None:
        counts[DIFFUSE] += 1
        return sp
    reflectance = optics.reflectance
    transmission = optics.transmission
    ior = optics.ior
    eps = settings.eps
    max_depth = settings.max_depth
    min_weight = settings.min_weight
    krr = reflectance[m, 0]
    krg = reflectance[m, 1]
    krb = reflectance[m, 2]
    ktr = transmission[m, 0]
    ktg = transmission[m, 1]
    ktb = transmission[m, 2]
    has_t = ktr > 0.0 or ktg > 0.0 or ktb > 0.0
    if not has_t and krr <= 0.0 and krg <= 0.0 and krb <= 0.0:
        counts[DIFFUSE] += 1
        return sp
    n1 = 1.0
    n2 = float(ior[m])
    if not entering:
        n1, n2 = n2, n1
    cos_i = -(dx * nx + dy * ny + dz * nz)
    fres = 0.0
    ok = False
    tx = 0.0
    ty = 0.0
    tz = 0.0
    if has_t:
        ok, tx, ty, tz = refract(dx, dy, dz, nx, ny, nz, n1 / n2)
        if ok and tx * gx + ty * gy + tz * gz >= 0.0:
            ok = False  # bent to the wrong side by the shading normal: treat as TIR
        fres = fresnel_dielectric(cos_i, n1, n2) if ok else 1.0
    # refracted child
    if ok:
        cr = wr * ktr * (1.0 - fres)
        cg = wg * ktg * (1.0 - fres)
        cb = wb * ktb * (1.0 - fres)
        tx, ty, tz = normalize3(tx, ty, tz)
        sp = _spawn(stack, sp, counts, depth, max_depth, min_weight,
                    px - eps * gx, py - eps * gy, pz - eps * gz, tx, ty, tz, cr, cg, cb,
                    plen)
    # mirror child
    cr = wr * (krr + ktr * fres)
    cg = wg * (krg + ktg * fres)
    cb = wb * (krb + ktb * fres)
    if cr > 0.0 or cg > 0.0 or cb > 0.0:
        rx, ry, rz = reflect(dx, dy, dz, nx, ny, nz)
        if rx * gx + ry * gy + rz * gz <= 0.0:
            # the shading normal sent it below the surface: mirror by n_g
            rx, ry, rz = reflect(dx, dy, dz, gx, gy, gz)
        rx, ry, rz = normalize3(rx, ry, rz)
        sp = _spawn(stack, sp, counts, depth, max_depth, min_weight,
                    sx, sy, sz, rx, ry, rz, cr, cg, cb, plen)
    return sp


@hot_callee
def trace_sample(ox, oy, oz, dx, dy, dz, t_min, t_max, settings, scene, work):
    """Radiance of one camera ray plus its primary-hit AOVs.

    Returns (r, g, b, depth_t, nx, ny, nz, material, albedo r, g, b); depth_t = +inf
    and material = -1 on a miss, material = AOV_EMITTER (depth_t and n those of the
    rectangle, n facing the eye) when the camera ray ends on an area light.  The albedo
    is the primary hit's kd as shaded: textured, times the vertex colour (the
    rasterizer's albedo AOV); 0 on a miss or an area light.  ``settings`` TraceSettings,
    ``scene`` TraceScene, ``work`` TraceWork (contract.py): ``work.lights`` holds the
    light positions of this camera sample, ``work.counts`` the termination counters and
    the ray count (incremented).
    """
    mats = scene.materials
    kd = mats.kd
    ks = mats.ks
    ke = mats.ke
    lights = work.lights
    lkind = lights.kind
    vis = work.vis
    stack = work.stack
    counts = work.counts
    tex = scene.textures
    mesh = scene.mesh
    background = scene.background
    mode = settings.mode
    shadows = settings.shadows
    eps = settings.eps
    cone0 = settings.cone0
    spread = settings.spread
    r = 0.0
    g = 0.0
    b = 0.0
    aov_t = math.inf
    anx = 0.0
    any_ = 0.0
    anz = 0.0
    amat = -1
    akr = 0.0
    akg = 0.0
    akb = 0.0
    # stack rows: o(3), d(3), weight(3), depth
    sp = 0
    stack[0, 0] = ox
    stack[0, 1] = oy
    stack[0, 2] = oz
    stack[0, 3] = dx
    stack[0, 4] = dy
    stack[0, 5] = dz
    stack[0, 6] = 1.0
    stack[0, 7] = 1.0
    stack[0, 8] = 1.0
    stack[0, 9] = 0.0
    stack[0, 10] = 0.0
    sp = 1
    while sp > 0:
        sp -= 1
        ox = stack[sp, 0]
        oy = stack[sp, 1]
        oz = stack[sp, 2]
        dx = stack[sp, 3]
        dy = stack[sp, 4]
        dz = stack[sp, 5]
        wr = stack[sp, 6]
        wg = stack[sp, 7]
        wb = stack[sp, 8]
        depth = int(stack[sp, 9])
        plen = stack[sp, 10]    # path length from the camera to this ray's origin
        lo = t_min if depth == 0 else eps
        hi = t_max if depth == 0 else math.inf
        kind, index, t, b1, b2 = intersect_scene(scene, work, ox, oy, oz, dx, dy, dz, lo, hi)
        counts[RAYS] += 1
        li, lt = area_light_hit(scene.area_lights, ox, oy, oz, dx, dy, dz, lo,
                                 t if kind != HIT_NONE else hi)
        if li >= 0:   # rule EMITTER: the ray ends on the light with its radiance
            counts[EMITTER] += 1
            if depth == 0:  # the AOVs see the rectangle: its depth and emitting normal
                aov_t = lt
                anx = float(scene.lights.direction[li, 0])
                any_ = float(scene.lights.direction[li, 1])
                anz = float(scene.lights.direction[li, 2])
                amat = AOV_EMITTER
            er, eg, eb = area_light_radiance(scene.area_lights, li)
            r += wr * er
            g += wg * eg
            b += wb * eb
            continue
        if kind == HIT_NONE:
            counts[MISS] += 1
            r += wr * background[0]
            g += wg * background[1]
            b += wb * background[2]
            continue
        px, py, pz, gx, gy, gz, nx, ny, nz, m = surface(
            scene, work, settings.flat, kind, index, t, b1, b2, ox, oy, oz, dx, dy, dz)
        # ---- textures (textures/surface.py): footprint of a ray cone cone0 + spread *
        # path length wide, grown along reflected and refracted paths as if every surface
        # were flat (no curvature term)
        kdr = float(kd[m, 0])
        kdg = float(kd[m, 1])
        kdb = float(kd[m, 2])
        ksr = float(ks[m, 0])
        ksg = float(ks[m, 1])
        ksb = float(ks[m, 2])
        ker = float(ke[m, 0])
        keg = float(ke[m, 1])
        keb = float(ke[m, 2])
        shin = float(mats.shininess[m])
        if kind == HIT_TRIANGLE:    # vertex colours multiply kd (white without any)
            cr, cg, cb = vertex_color(mesh.colors, mesh.indices[index, 0],
                                      mesh.indices[index, 1], mesh.indices[index, 2],
                                      1.0 - b1 - b2, b1, b2)
            if needs_uv(tex, m):
                # m as int64, the fragment stage's material type: the texture callees
                # both backends share (surface_normal, frame_normal) compile once
                (kdr, kdg, kdb, ksr, ksg, ksb, ker, keg, keb, nx, ny, nz,
                 shin) = traced_triangle_surface(
                    tex, scene.frame_textures, mesh.uvs, mesh.positions, mesh.indices, index,
                    b1, b2, np.int64(m), kd, ks, ke, shin, cr, cg, cb, dx, dy, dz,
                    gx, gy, gz, nx, ny, nz, cone0 + spread * (plen + t))
            else:
                kdr *= cr
                kdg *= cg
                kdb *= cb
        entering = dx * gx + dy * gy + dz * gz < 0.0
        if not entering:  # two-sided: face the side the ray came from
            gx, gy, gz = -gx, -gy, -gz
            nx, ny, nz = -nx, -ny, -nz
        if depth == 0:
            aov_t = t
            anx = nx
            any_ = ny
            anz = nz
            amat = m
            akr = kdr
            akg = kdg
            akb = kdb
        # ---- local Blinn-Phong with shadow rays
        sx = px + eps * gx
        sy = py + eps * gy
        sz = pz + eps * gz
        for i in range(lkind.shape[0]):
            vis[i, 0] = 1.0
            vis[i, 1] = 1.0
            vis[i, 2] = 1.0
            if not shadows or lkind[i] == LIGHT_AMBIENT:
                continue
            lx, ly, lz, dist, _er, _eg, _eb = light_incidence(lights, i, px, py, pz)
            if lx * gx + ly * gy + lz * gz <= 0.0:
                continue  # the light is behind the surface: Blinn-Phong gives 0 anyway
            if lkind[i] == LIGHT_POINT or lkind[i] == LIGHT_AREA:
                dist = dist - eps
            counts[RAYS] += 1
            tr, tg, tb = shadow_transmittance(scene, work, sx, sy, sz, lx, ly, lz, dist, eps)
            vis[i, 0] = tr
            vis[i, 1] = tg
            vis[i, 2] = tb
        lr, lg, lb = shade_point_lit(mats, m, kdr, kdg, kdb, ksr, ksg, ksb, shin,
                                     ker, keg, keb, lights, vis,
                                     px, py, pz, nx, ny, nz, -dx, -dy, -dz)
        r += wr * lr
        g += wg * lg
        b += wb * lb
        if mode == MODE_CAST:
            continue
        sp = whitted_children(scene.optics, stack, sp, counts, settings, m, entering, depth,
                              plen + t, px, py, pz, sx, sy, sz, gx, gy, gz, nx, ny, nz,
                              dx, dy, dz, wr, wg, wb)
    return r, g, b, aov_t, anx, any_, anz, amat, akr, akg, akb
