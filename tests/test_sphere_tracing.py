"""Sphere tracing: hits against closed forms, and implicit objects in the Whitted tracer
(shadows onto and from them, reflections) against their analytic twins."""
from __future__ import annotations

import math

import numpy as np
import pytest

from cgrender.accel.intersect import ray_sphere
from cgrender.backends.trace.render import render_trace
from cgrender.backends.trace.sphere_tracing import field_normal, sphere_trace
from cgrender.geometry import implicit as I
from cgrender.scene.build import build_arrays
from cgrender.scene.loader import load_scene

RNG = np.random.default_rng(3)


def _trace_all(prog, o, d, tol=1e-9, max_steps=4096):
    # program ranges as int64, as the renderer passes them: the field evaluators inside
    # the march are then the variants a render compiles, not a second, test-only set
    vs = np.empty(prog.depth)
    xs = np.empty((prog.xdepth, 3))
    ds = np.empty((prog.depth, 4))
    lo = np.where(np.isfinite(prog.lo), prog.lo, -1e3)
    hi = np.where(np.isfinite(prog.hi), prog.hi, 1e3)
    start, n = np.int64(0), np.int64(len(prog.op))
    out = []
    for (ox, oy, oz), (dx, dy, dz) in zip(o, d):
        out.append(sphere_trace(prog.op, prog.arg, prog.param, start, n, prog.lipschitz, lo, hi,
                                ox, oy, oz, dx, dy, dz, 0.0, math.inf, tol, max_steps,
                                vs, xs, ds, True))
    return out


def _rays(n, c, r):
    """Origins on a shell around the sphere, aimed at jittered points near it."""
    u = RNG.normal(size=(n, 3))
    o = c + 3.0 * r * u / np.linalg.norm(u, axis=1, keepdims=True)
    target = c + RNG.uniform(-1.3 * r, 1.3 * r, (n, 3))
    d = target - o
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return o, d


def _closest_approach(o, d, c):
    f = o - c
    return np.linalg.norm(f - (f * d).sum(1, keepdims=True) * d, axis=1)


@pytest.mark.parametrize("field", ["sdf", "expression", "grid"])
def test_sphere_tracing_matches_the_analytic_sphere(field):
    c = np.array([0.2, -0.1, 0.3])
    r = 0.7
    m = np.eye(4)
    m[:3, 3] = c
    if field == "sdf":
        tree, tol_t = I.Transformed(I.Sphere(r), m), 1e-4
    elif field == "expression":   # a quadric: not a distance, Lipschitz factor 2
        tree = I.Transformed(I.Expression(f"x^2 + y^2 + z^2 - {r}^2"), m)
        tol_t = 1e-4
    else:   # a sampled SDF: trilinear between samples, so only close to the sphere
        ax = np.linspace(-1, 1, 41)
        g = np.stack(np.meshgrid(ax, ax, ax, indexing="ij"), -1)
        tree = I.Transformed(I.Grid(np.linalg.norm(g, axis=-1) - r, (-1, -1, -1), (1, 1, 1)), m)
        tol_t = 1e-2     # trilinear error of |p| - r at spacing 0.05 (the hit itself is
        # checked against the interpolated field below)
    prog = I.compile_tree(tree)
    if field == "expression":
        prog = prog._replace(lo=c - 1.0, hi=c + 1.0)
    o, d = _rays(1500, c, r)
    hits = _trace_all(prog, o, d)
    near_tangent = np.abs(_closest_approach(o, d, c) - r) < (1e-6 if field != "grid" else 3e-3)
    t_all = np.array([t if h else np.nan for h, t in hits])
    ok = np.isfinite(t_all)
    f_hit = I.evaluate(prog, o[ok] + t_all[ok, None] * d[ok])
    assert np.abs(f_hit).max() < 1e-6       # converged on the field actually traced
    n_hit = 0
    for k, ((h, t), (ox, oy, oz), (dx, dy, dz)) in enumerate(zip(hits, o, d)):
        ah, at = ray_sphere(ox, oy, oz, dx, dy, dz, c[0], c[1], c[2], r, 0.0, math.inf)
        if near_tangent[k]:
            continue
        assert h == ah, (k, h, ah)
        if h:
            n_hit += 1
            assert abs(t - at) < tol_t, (k, t, at)
    assert n_hit > 400


def test_field_normals_are_the_sphere_normals():
    prog = I.compile_tree(I.Sphere(1.0))
    u = RNG.normal(size=(200, 3))
    p = u / np.linalg.norm(u, axis=1, keepdims=True)
    vs, xs, ds = np.empty(prog.depth), np.empty((prog.xdepth, 3)), np.empty((prog.depth, 4))
    start, end = np.int64(0), np.int64(len(prog.op))   # the renderer's types (_trace_all)
    for q in p:
        n = field_normal(prog.op, prog.arg, prog.param, start, end, *q, 1e-6, vs, xs, ds)
        np.testing.assert_allclose(n, q, atol=1e-8)


def test_csg_ray_through_the_hole_hits_the_inner_sphere_wall():
    """Box minus a bigger-than-half sphere: a face centre is a hole.  A ray entering
    through the hole at (0.5, 0, 0) towards P = 0.62 (1, 1, 1) / sqrt 3 runs inside the
    carved sphere and first meets solid at P, on the sphere wall, from inside."""
    tree = I.Difference((I.Box((1.0, 1.0, 1.0)), I.Sphere(0.62)))
    prog = I.compile_tree(tree)
    hole = np.array([0.5, 0.0, 0.0])
    p = 0.62 * np.ones(3) / math.sqrt(3.0)
    d = (p - hole) / np.linalg.norm(p - hole)
    o = hole - 2.0 * d
    (h, t), = _trace_all(prog, o[None], d[None])
    assert h and t == pytest.approx(2.0 + np.linalg.norm(p - hole), abs=1e-6)
    # straight down the x axis everything inside the box is carved: a miss
    (h, _t), = _trace_all(prog, np.array([[3.0, 0.0, 0.0]]), np.array([[-1.0, 0.0, 0.0]]))
    assert not h


_SCENE = """\
render: {{width: 64, height: 48, background: [0.3, 0.4, 0.6], spp: 1, mode: whitted,
         max_depth: 3}}
camera: {{position: [0, 1.6, 4.2], look_at: [0, 0.5, 0], fov: 45}}
lights:
  - {{type: ambient, intensity: [0.05, 0.05, 0.05]}}
  - {{type: point, position: [0.5, 5, 1], intensity: [30, 30, 30]}}
materials:
  floor: {{kd: [0.6, 0.6, 0.6], ka: [0.6, 0.6, 0.6]}}
  red: {{kd: [0.8, 0.2, 0.1], ka: [0.8, 0.2, 0.1], ks: [0.3, 0.3, 0.3], shininess: 30}}
  mirror: {{kd: [0.05, 0.05, 0.05], ks: [0.5, 0.5, 0.5], reflectance: [0.8, 0.8, 0.8]}}
objects:
  - {{primitive: plane, size: [8, 8], material: floor}}
  {box}
  - {{primitive: sphere, radius: 0.3, center: [-0.9, 1.2, 0], material: red}}
  {ball}
"""
_IMPLICIT = dict(
    box="- {implicit: {box: {size: [0.8, 0.8, 0.8]}}, transform: {translate: [-0.9, 0.4, 0]}, material: red}",
    ball="- {implicit: {sphere: {radius: 0.5}}, transform: {translate: [0.8, 0.5, 0.2]}, material: mirror}")
_TWINS = dict(
    box="- {primitive: box, size: [0.8, 0.8, 0.8], center: [-0.9, 0.4, 0], material: red}",
    ball="- {primitive: sphere, radius: 0.5, center: [0.8, 0.5, 0.2], material: mirror, segments: 8}")


def _render(tmp_path, name, parts):
    p = tmp_path / f"{name}.yaml"
    p.write_text(_SCENE.format(**parts))
    arrays = build_arrays(load_scene(p))
    return arrays, render_trace(arrays, mode="whitted", max_depth=3, aovs=("depth", "normal"))


def test_implicit_objects_shadow_and_reflect_like_their_analytic_twins(tmp_path):
    """An implicit box under an analytic sphere (shadow onto the implicit), an implicit
    mirror sphere over the floor (shadow from it, reflections in it) against the same
    scene built from a triangle box and an analytic sphere."""
    arrays, imp = _render(tmp_path, "imp", _IMPLICIT)
    assert arrays.implicits.start.shape[0] == 2
    _, ref = _render(tmp_path, "ref", _TWINS)
    z_i, z_r = imp.aovs["Z"], ref.aovs["Z"]
    both = np.isfinite(z_i) & np.isfinite(z_r)
    assert np.array_equal(np.isfinite(z_i), np.isfinite(z_r))
    with np.errstate(invalid="ignore"):     # inf - inf on background pixels
        close = np.abs(z_i - z_r) < 1e-4
    # silhouette pixels may differ by the edge rule; everywhere else depths agree
    assert close[both].mean() > 0.97
    rgb_diff = np.abs(imp.rgb - ref.rgb).max(axis=2)
    assert np.mean(rgb_diff < 2e-3) > 0.95
    # shadows, checked against closed forms: every visible floor / box-top point is
    # classified by whether its segment to the light passes through the implicit ball
    # (shadow FROM an implicit) or the analytic red sphere (shadow ONTO the implicit
    # box); shadowed points must be dark compared with a render without shadows, clear
    # points unchanged.
    _, off = _render_off(tmp_path, arrays)
    cam = arrays.camera
    light = np.array([0.5, 5.0, 1.0])
    pts = _world_points(imp, cam)
    n = imp.aovs["N"]
    lum_on = imp.rgb.sum(axis=2)
    lum_off = off.rgb.sum(axis=2)

    def blocked(p, c, r, margin):
        with np.errstate(invalid="ignore"):     # NaN points of background pixels
            return _blocked(p, c, r, margin)

    def _blocked(p, c, r, margin):
        d = light - p
        L = np.linalg.norm(d, axis=-1, keepdims=True)
        d = d / L
        s_ = np.clip(((c - p) * d).sum(-1), 0, L[..., 0])
        dist = np.linalg.norm(p + s_[..., None] * d - c, axis=-1)
        return dist < r - margin, dist > r + margin

    floor = np.isfinite(pts[..., 1]) & (np.abs(pts[..., 1]) < 1e-4) & (n[..., 1] > 0.99)
    top = (np.abs(pts[..., 1] - 0.8) < 1e-4) & (np.abs(pts[..., 0] + 0.9) < 0.38) \
        & (np.abs(pts[..., 2]) < 0.38) & (n[..., 1] > 0.99)
    ball_in, ball_out = blocked(pts, np.array([0.8, 0.5, 0.2]), 0.5, 0.02)
    red_in, red_out = blocked(pts, np.array([-0.9, 1.2, 0.0]), 0.3, 0.02)
    for region, shadow_in, _others_out, name in ((floor, ball_in, red_out, "floor"),
                                                 (top, red_in, ball_out, "box top")):
        dark = region & shadow_in
        assert dark.sum() >= 3, name
        assert np.all(lum_on[dark] < 0.4 * lum_off[dark]), name
    clear = floor & ball_out & red_out & (pts[..., 0] > 0.2)   # right of the box's shadow
    assert clear.sum() > 50
    np.testing.assert_allclose(lum_on[clear], lum_off[clear], rtol=1e-5)


def _render_off(tmp_path, arrays):
    return arrays, render_trace(arrays, mode="whitted", max_depth=3, shadows=False,
                                aovs=("depth", "normal"))


def _world_points(film, cam):
    """World position of each pixel's primary hit from the Z AOV (pixel-centre rays)."""
    h, w = film.aovs["Z"].shape
    ys, xs = np.mgrid[0:h, 0:w] + 0.5
    sx = 2 * xs / w - 1
    sy = 1 - 2 * ys / h
    th = math.tan(cam.fov_y / 2)
    d = (cam.forward + (sx * th * w / h)[..., None] * cam.right
         + (sy * th)[..., None] * cam.up)
    z = film.aovs["Z"].astype(np.float64)
    with np.errstate(invalid="ignore"):
        return cam.position + d * z[..., None]     # d . forward = 1


def _csg_tree():
    return I.Intersection((I.Difference((I.Box((1.6, 1.6, 1.6)), I.Sphere(1.0))),
                           I.Sphere(1.12)))


def _torus_tree():
    return I.Transformed(I.Torus(1.0, 0.35), np.array(
        [[1, 0, 0, 0], [0, 0.6, -0.8, 0], [0, 0.8, 0.6, 0], [0, 0, 0, 1.0]]))


@pytest.mark.parametrize("tree", [_csg_tree, _torus_tree])
def test_enhanced_steps_agree_with_hart_and_with_the_marching_cubes_mesh(tree):
    """The enhanced march (over-relaxed, secant and regula falsi steps) finds the surface
    Hart's conservative march finds, and both match the marching-cubes mesh of the same
    field through the BVH (up to the tessellation: silhouette rays may differ)."""
    from cgrender.accel import build_accel, intersect_rays
    from cgrender.backends.trace.sphere_tracing import (
        IMPLICIT_HIT_REL,
        IMPLICIT_MAX_STEPS,
        intersect_program_rays,
    )
    prog = I.compile_tree(tree())
    lo, hi = prog.lo, prog.hi
    size = float(np.linalg.norm(hi - lo))
    n = 64
    eye = np.array([0.3, 0.5, 4.0])
    xs = ((np.arange(n) + 0.5) / n - 0.5) * float(np.max(hi - lo)) * 1.05
    gx, gy = np.meshgrid(xs, -xs)
    ctr = 0.5 * (lo + hi)
    d = np.stack([ctr[0] + gx.ravel(), ctr[1] + gy.ravel(), np.full(n * n, ctr[2])], 1) - eye
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    o = np.ascontiguousarray(np.broadcast_to(eye, d.shape))
    tol = IMPLICIT_HIT_REL * size
    args = (prog.op, prog.arg, prog.param, prog.lipschitz, lo, hi, prog.depth, prog.xdepth,
            o, d, 0.0, math.inf, tol, IMPLICIT_MAX_STEPS)
    t_new = intersect_program_rays(*args, True)
    t_hart = intersect_program_rays(*args, False)
    h_new, h_hart = np.isfinite(t_new), np.isfinite(t_hart)
    assert 0.3 < h_new.mean() < 0.9
    assert np.mean(h_new == h_hart) > 0.999
    both = h_new & h_hart
    assert np.percentile(np.abs(t_new[both] - t_hart[both]), 99) < 1e-5 * size
    v, f, _n = I.polygonize(tree(), lo, hi, 96)
    pos = v.astype(np.float32)
    tri, t_mesh, _b1, _b2 = intersect_rays(build_accel(pos, f, "bvh"), pos, f, o, d, 0.0,
                                           math.inf)
    h_mesh = tri >= 0
    assert np.mean(h_new == h_mesh) > 0.97
    both = h_new & h_mesh
    assert np.median(np.abs(t_new[both] - t_mesh[both])) < 2e-3 * size


def _bound_trees():
    rot = np.array([[0.6, -0.8, 0, 0.3], [0.8, 0.6, 0, -0.2], [0, 0, 2.0, 0.1], [0, 0, 0, 1.0]])
    return {
        "csg": I.Intersection((I.Difference((I.Box((1.6, 1.6, 1.6)), I.Sphere(1.0))),
                               I.Sphere(1.12))),
        "union": I.Union((I.Transformed(I.Torus(1.0, 0.3), rot), I.Capsule((0, 0, 0),
                          (1.5, 0.5, 0), 0.2), I.Cylinder(0.4, 2.0))),
        "smooth": I.SmoothUnion((I.Sphere(0.5), I.RoundBox((1.0, 0.6, 0.8), 0.1)), 0.3),
    }


@pytest.mark.parametrize("name", ["csg", "union", "smooth"])
def test_bounding_sphere_holds_the_solid(name):
    tree = _bound_trees()[name]
    c, r = I.bounding_sphere(tree)
    p = np.random.default_rng(5).uniform(-3, 3, (200_000, 3))
    solid = p[I.evaluate(tree, p) <= 0.0]
    assert len(solid) > 100
    assert np.linalg.norm(solid - c, axis=1).max() <= r
    prog = I.compile_tree(tree)
    assert prog.op[0] == I.OP_BOUND_SPHERE


@pytest.mark.parametrize("name", ["csg", "union", "smooth"])
def test_bounding_sphere_clip_keeps_the_hits(name):
    # the same rays with the bound op (start 0) and without it (start 1): same hits
    prog = I.compile_tree(_bound_trees()[name])
    o, d = _rays(400, np.zeros(3), 1.5)
    vs, xs, ds = np.empty(prog.depth), np.empty((prog.xdepth, 3)), np.empty((prog.depth, 4))
    n = np.int64(len(prog.op))          # int64 ranges: the variant of _trace_all
    hits = 0
    for (ox, oy, oz), (dx, dy, dz) in zip(o, d):
        res = [sphere_trace(prog.op, prog.arg, prog.param, np.int64(s), n, prog.lipschitz,
                            prog.lo, prog.hi, ox, oy, oz, dx, dy, dz, 0.0, math.inf, 1e-9,
                            4096, vs, xs, ds, True) for s in (0, 1)]
        assert res[0][0] == res[1][0]
        if res[0][0]:
            hits += 1
            assert abs(res[0][1] - res[1][1]) < 1e-6
    assert hits > 15


def _grid_tree():
    """A sampled SDF (not lean: the batch query marches it one ray at a time)."""
    ax = np.linspace(-1, 1, 21)
    g = np.stack(np.meshgrid(ax, ax, ax, indexing="ij"), -1)
    return I.Grid(np.linalg.norm(g, axis=-1) - 0.6, (-1, -1, -1), (1, 1, 1))


@pytest.mark.parametrize("name", ["csg", "union", "smooth", "torus", "grid"])
@pytest.mark.parametrize("relax", [True, False])
def test_batch_of_lanes_gives_each_ray_the_single_ray_march_bit_for_bit(name, relax):
    """intersect_program_rays marches LANES rays side by side and refills a lane when its
    ray ends; each ray's t must be the one sphere_trace finds alone, bit for bit: rays
    from outside, from inside the solid (the march starts on the far side of a surface),
    limited by t_min / t_max, and batches shorter than the lanes.  A program with a grid
    takes the batch's per-ray loop, which must give the same t's too."""
    from cgrender.backends.trace.sphere_tracing import intersect_program_rays
    from cgrender.geometry.implicit import LANES

    trees = {"torus": _torus_tree, "grid": _grid_tree}
    tree = trees[name]() if name in trees else _bound_trees()[name]
    prog = I.compile_tree(tree)
    assert (I.OP_GRID in prog.op) == (name == "grid")     # the per-ray loop, or lanes
    o, d = _rays(300, np.zeros(3), 1.2)
    inner = RNG.uniform(-0.6, 0.6, (60, 3))
    o = np.ascontiguousarray(np.concatenate([o, inner]))
    d = np.ascontiguousarray(np.concatenate([d, -d[:60]]))
    vs, xs, ds = np.empty(prog.depth), np.empty((prog.xdepth, 3)), np.empty((prog.depth, 4))
    n = np.int64(len(prog.op))
    for t_min, t_max in ((0.0, math.inf), (0.5, 3.2)):
        want = []
        for (ox, oy, oz), (dx, dy, dz) in zip(o, d):
            hit, t = sphere_trace(prog.op, prog.arg, prog.param, np.int64(0), n,
                                  prog.lipschitz, prog.lo, prog.hi, ox, oy, oz, dx, dy, dz,
                                  t_min, t_max, 1e-9, 4096, vs, xs, ds, relax)
            want.append(t if hit else math.inf)
        want = np.array(want)
        assert 0.05 < np.isfinite(want).mean() < 0.95
        for k in (len(o), LANES - 3, 1):
            got = intersect_program_rays(prog.op, prog.arg, prog.param, prog.lipschitz,
                                         prog.lo, prog.hi, prog.depth, prog.xdepth, o[:k],
                                         d[:k], t_min, t_max, 1e-9, 4096, relax)
            np.testing.assert_array_equal(got, want[:k])
