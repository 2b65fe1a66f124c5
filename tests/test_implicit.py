"""Implicit surfaces: SDF values, CSG inside/outside, transforms, the expression parser,
level-set interpolation, marching cubes, and the scene keys."""
from __future__ import annotations

import math
import textwrap

import numba
import numpy as np
import pytest

from cgrender.errors import SceneError
from cgrender.geometry import implicit as I
from cgrender.scene.loader import load_scene

RNG = np.random.default_rng(7)
PTS = RNG.uniform(-2.0, 2.0, (2000, 3))


def _rot(axis, deg):
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    t = math.radians(deg)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    m = np.eye(4)
    m[:3, :3] = np.eye(3) + math.sin(t) * k + (1 - math.cos(t)) * k @ k
    return m


# ------------------------------------------------------------------ SDF values

def test_sphere_box_torus_cylinder_capsule_plane_match_closed_forms():
    p = PTS
    r = np.linalg.norm(p, axis=1)
    np.testing.assert_allclose(I.evaluate(I.Sphere(0.7), p), r - 0.7, atol=1e-12)
    # box: brute-force distance to a dense sampling of its surface is an upper bound and
    # close; inside, the distance to the nearest face
    half = np.array([0.5, 0.3, 0.8])
    q = np.abs(p) - half
    exact = np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(axis=1), 0)
    np.testing.assert_allclose(I.evaluate(I.Box(tuple(2 * half)), p), exact, atol=1e-12)
    inside = np.all(np.abs(p) < half, axis=1)
    face = np.min(half - np.abs(p[inside]), axis=1)
    np.testing.assert_allclose(I.evaluate(I.Box(tuple(2 * half)), p[inside]), -face, atol=1e-12)
    # torus in the xz plane
    tor = np.hypot(np.hypot(p[:, 0], p[:, 2]) - 1.0, p[:, 1]) - 0.25
    np.testing.assert_allclose(I.evaluate(I.Torus(1.0, 0.25), p), tor, atol=1e-12)
    # plane with an unnormalised normal
    n = np.array([1.0, 2.0, 2.0]) / 3.0
    np.testing.assert_allclose(I.evaluate(I.Plane((1, 2, 2), 0.5), p), p @ n - 0.5, atol=1e-12)
    # capsule: distance to the segment minus r (brute force over a fine segment sampling)
    a, b = np.array([0, -0.5, 0.2]), np.array([0.3, 0.6, -0.1])
    s = np.linspace(0, 1, 20001)[:, None] * (b - a) + a
    some = p[:200]
    brute = np.min(np.linalg.norm(some[:, None, :] - s[None], axis=2), axis=1) - 0.2
    np.testing.assert_allclose(I.evaluate(I.Capsule(tuple(a), tuple(b), 0.2), some), brute,
                               atol=1e-4)
    # capped cylinder: outside the radial band and above the cap -> corner distance
    cyl = I.evaluate(I.Cylinder(0.5, 1.0), np.array([[1.5, 2.5, 0.0], [0.0, 0.0, 0.0],
                                                     [0.2, 0.9, 0.0], [0.9, 0.1, 0.0]]))
    np.testing.assert_allclose(cyl, [math.hypot(1.0, 2.0), -0.5, 0.4, 0.4], atol=1e-12)


def test_rounded_box_is_the_box_offset_by_its_radius():
    p = PTS
    rb = I.evaluate(I.RoundBox((1.0, 0.8, 0.6), 0.1), p)
    inner = I.evaluate(I.Box((0.8, 0.6, 0.4)), p)
    np.testing.assert_allclose(rb, inner - 0.1, atol=1e-12)
    with pytest.raises(I.ImplicitError):
        I.compile_tree(I.RoundBox((1.0, 1.0, 0.2), 0.2))


def test_exact_sdfs_are_1_lipschitz_with_unit_gradient():
    for node in (I.Sphere(0.6), I.Box((1, 0.5, 0.7)), I.Torus(0.8, 0.2), I.Cylinder(0.4, 1.2),
                 I.Capsule((0, 0, 0), (0, 1, 0), 0.3)):
        g = I.gradient(node, PTS[:300], 1e-6)
        n = np.linalg.norm(g, axis=1)
        # |grad| = 1 away from the medial axis (where the gradient is undefined)
        assert np.median(np.abs(n - 1)) < 1e-6, node
        a, b = PTS[:500], PTS[500:1000]
        fa, fb = I.evaluate(node, a), I.evaluate(node, b)
        assert np.all(np.abs(fa - fb) <= np.linalg.norm(a - b, axis=1) + 1e-12)


# ------------------------------------------------------------------ CSG and transforms

def test_csg_inside_outside_matches_set_algebra():
    box = I.Box((1.0, 1.0, 1.0))
    ball = I.Sphere(0.65)
    big = I.Sphere(0.8)
    ib = np.all(np.abs(PTS) < 0.5, axis=1)
    r = np.linalg.norm(PTS, axis=1)
    ic, ig = r < 0.65, r < 0.8
    tree = I.Intersection((I.Difference((box, ball)), big))
    assert np.array_equal(I.inside(tree, PTS), ib & ~ic & ig)
    assert np.array_equal(I.inside(I.Union((box, ball)), PTS), ib | ic)
    assert np.array_equal(I.inside(I.Intersection((box, ball)), PTS), ib & ic)
    assert np.array_equal(I.inside(I.Difference((box, ball, big)), PTS), ib & ~ic & ~ig)
    # hand-picked points of the textbook object: the centre is carved away, a box corner
    # lies outside the big sphere, a point in the shell between them is solid
    q = np.array([[0, 0, 0], [0.49, 0.49, 0.49], [0.48, 0.0, 0.45], [0.0, 0.0, 0.72]])
    assert I.inside(tree, q).tolist() == [False, False, True, False]


def test_smooth_union_blends_by_at_most_k_over_4_and_keeps_far_field():
    a = I.Transformed(I.Sphere(0.5), np.array([[1, 0, 0, -0.6], [0, 1, 0, 0], [0, 0, 1, 0],
                                               [0, 0, 0, 1.0]]))
    b = I.Transformed(I.Sphere(0.5), np.array([[1, 0, 0, 0.6], [0, 1, 0, 0], [0, 0, 1, 0],
                                               [0, 0, 0, 1.0]]))
    k = 0.3
    u = I.evaluate(I.Union((a, b)), PTS)
    s = I.evaluate(I.SmoothUnion((a, b), k), PTS)
    assert np.all(s <= u + 1e-15) and np.all(s >= u - k / 4 - 1e-12)
    fa, fb = I.evaluate(a, PTS), I.evaluate(b, PTS)
    far = np.abs(fa - fb) >= k
    np.testing.assert_array_equal(s[far], u[far])
    # at the midpoint between the spheres (|a - b| = 0) the blend is exactly k/4
    mid = I.evaluate(I.SmoothUnion((a, b), k), np.zeros((1, 3)))
    assert mid[0] == pytest.approx(0.1 - k / 4, abs=1e-12)


def test_similarity_transforms_are_exact_and_nonuniform_scale_is_a_bound():
    m = _rot((1, 2, 0.5), 37.0) @ np.diag([1.7, 1.7, 1.7, 1.0])
    m[:3, 3] = (0.3, -0.2, 0.5)
    c = m[:3, 3]
    got = I.evaluate(I.Transformed(I.Sphere(0.4), m), PTS)
    np.testing.assert_allclose(got, np.linalg.norm(PTS - c, axis=1) - 0.68, atol=1e-12)
    # an ellipsoid from a non-uniform scale: same zero set, value never above the true
    # distance (checked against a dense sampling of the ellipsoid surface)
    s = np.diag([2.0, 0.5, 1.0, 1.0])
    f = I.evaluate(I.Transformed(I.Sphere(1.0), s), PTS[:300])
    u = RNG.normal(size=(40000, 3))
    surf = u / np.linalg.norm(u, axis=1, keepdims=True) * (2.0, 0.5, 1.0)
    d = np.min(np.linalg.norm(PTS[:300, None] - surf[None], axis=2), axis=1)
    outside = f > 0
    assert np.all(f[outside] <= d[outside] + 1e-9)
    inside = (PTS[:300] / (2.0, 0.5, 1.0)) ** 2
    assert np.array_equal(f < 0, inside.sum(axis=1) < 1)


def test_bounds_are_conservative():
    trees = [I.Transformed(I.Torus(0.6, 0.2), _rot((1, 1, 0), 50)),
             I.SmoothUnion((I.Sphere(0.3), I.Transformed(I.Box((0.4, 0.4, 0.4)),
                                                          np.array([[1, 0, 0, 0.5], [0, 1, 0, 0],
                                                                    [0, 0, 1, 0], [0, 0, 0, 1.]]))), 0.2),
             I.Intersection((I.Plane((0, 1, 0), 0.0), I.Sphere(0.5)))]
    for t in trees:
        lo, hi = map(np.asarray, I.bounds(t))
        inside = PTS[I.inside(t, PTS)]
        assert inside.size and np.all(inside >= lo - 1e-12) and np.all(inside <= hi + 1e-12)
    assert I.bounds(I.Plane()) is None and I.bounds(I.Expression("x")) is None


# ------------------------------------------------------------------ expressions

@pytest.mark.parametrize("text, value", [
    ("1 + 2 * 3", 7.0), ("(1 + 2) * 3", 9.0), ("2 ^ 3 ^ 2", 512.0), ("-2 ^ 2", -4.0),
    ("2 ^ -1", 0.5), ("8 / 2 / 2", 2.0), ("10 - 3 - 2", 5.0), ("-(-3)", 3.0),
    ("+4", 4.0), ("min(3, max(1, 2))", 2.0), ("sqrt(16) + abs(-2)", 6.0),
    ("2 * pi", 2 * math.pi), ("e", math.e), ("1.5e1 + .5", 15.5), ("cos(0) - sin(0)", 1.0),
    ("exp(log(3))", 3.0), ("tan(0)", 0.0),
])
def test_expression_precedence_and_functions(text, value):
    ast = I.parse_expression(text)
    assert float(I.eval_ast(ast, 0.0, 0.0, 0.0)) == pytest.approx(value, rel=1e-12)
    # the compiled (dual-number) interpreter: g - value + x has gradient (1, 0, 0), so
    # the node's estimate g / |grad g| is exactly g at x = 0
    got = I.evaluate(I.Expression(f"({text}) - ({value!r}) + x + 1"), np.zeros((1, 3)))
    assert got[0] == pytest.approx(1.0, abs=1e-9)


@pytest.mark.parametrize("text, column, words", [
    ("x^2 + ", 7, "end of the expression"),
    ("x + * y", 5, "'*'"),
    ("sin(x", 6, "expected ')'"),
    ("foo(x)", 1, "unknown name 'foo'"),
    ("x $ y", 3, "unexpected character '$'"),
    ("min(x)", 1, "takes 2 arguments"),
    ("(x + y))", 8, "after a complete expression"),
    ("", 1, "empty expression"),
    ("__import__(x)", 1, "unknown name"),
    ("x + 'os'", 5, "unexpected character"),
])
def test_expression_errors_name_the_column(text, column, words):
    with pytest.raises(I.ImplicitError) as e:
        I.parse_expression(text)
    assert e.value.column == column
    assert words in str(e.value) and f"column {column}" in str(e.value)


def test_expression_field_is_the_first_order_distance_estimate():
    text = "x^2 + y^2 + z^2 - 1 + 0.3 * sin(3 * x) * y"
    ast = I.parse_expression(text)
    p = PTS[np.linalg.norm(PTS, axis=1) > 0.3]
    g = I.eval_ast(ast, p[:, 0], p[:, 1], p[:, 2])
    # numeric gradient of the AST
    h = 1e-6
    grad = np.stack([(I.eval_ast(ast, *(p + h * e).T) - I.eval_ast(ast, *(p - h * e).T)) / (2 * h)
                     for e in np.eye(3)], axis=1)
    want = g / np.linalg.norm(grad, axis=1)
    np.testing.assert_allclose(I.evaluate(I.Expression(text), p), want, rtol=1e-6, atol=1e-8)
    # the unit-sphere quadric: estimate (r^2 - 1) / 2r, zero exactly on the sphere
    r = np.linalg.norm(p, axis=1)
    np.testing.assert_allclose(I.evaluate(I.Expression("x^2+y^2+z^2-1"), p), (r * r - 1) / (2 * r),
                               rtol=1e-12)


def test_expression_language_cannot_reach_python(monkeypatch):
    import builtins
    monkeypatch.setattr(builtins, "eval", lambda *a: pytest.fail("eval called"))
    I.evaluate(I.Expression("x*y - z"), PTS[:4])
    with pytest.raises(I.ImplicitError):
        I.parse_expression("x.__class__")


# ------------------------------------------------------------------ level sets

def test_trilinear_grid_reproduces_a_linear_field_exactly():
    lo, hi = np.array([-1.0, -0.5, 0.0]), np.array([1.0, 1.5, 3.0])
    shape = (5, 7, 4)
    axes = [np.linspace(lo[c], hi[c], shape[c]) for c in range(3)]
    gx, gy, gz = np.meshgrid(*axes, indexing="ij")
    a = np.array([0.3, -1.2, 0.7])
    vals = a[0] * gx + a[1] * gy + a[2] * gz + 0.25       # sample-at-corners
    grid = I.Grid(vals, tuple(lo), tuple(hi))
    q = RNG.uniform(lo, hi, (500, 3))
    np.testing.assert_allclose(I.evaluate(grid, q), q @ a + 0.25, atol=1e-12)
    # at the samples themselves (including the faces of the box)
    corners = np.stack([gx.ravel(), gy.ravel(), gz.ravel()], 1)
    np.testing.assert_allclose(I.evaluate(grid, corners), vals.ravel(), atol=1e-12)
    # its Lipschitz bound is the gradient norm of the linear field
    assert I.grid_lipschitz(vals, lo, hi) == pytest.approx(
        math.sqrt(np.sum(a ** 2)), rel=1e-12)
    # outside: clamped value plus L times the distance to the box
    out = np.array([[2.0, 0.0, 1.0]])
    clamped = np.array([[1.0, 0.0, 1.0]])
    assert I.evaluate(grid, out)[0] == pytest.approx(
        (clamped @ a)[0] + 0.25 + math.sqrt(np.sum(a ** 2)), rel=1e-12)


def test_trilinear_grid_is_multilinear_within_a_cell():
    vals = RNG.normal(size=(2, 2, 2))
    g = I.Grid(vals, (0, 0, 0), (1, 1, 1))
    q = RNG.uniform(0, 1, (100, 3))
    x, y, z = q.T
    want = sum(vals[i, j, k] * (x if i else 1 - x) * (y if j else 1 - y) * (z if k else 1 - z)
               for i in (0, 1) for j in (0, 1) for k in (0, 1))
    np.testing.assert_allclose(I.evaluate(g, q), want, atol=1e-12)


def test_grid_validation():
    with pytest.raises(I.ImplicitError):
        I.Grid(np.zeros((1, 3, 3)), (0, 0, 0), (1, 1, 1))
    with pytest.raises(I.ImplicitError):
        I.Grid(np.full((2, 2, 2), np.nan), (0, 0, 0), (1, 1, 1))
    with pytest.raises(I.ImplicitError):
        I.Grid(np.zeros((2, 2, 2)), (0, 0, 0), (1, 0, 1))


# ------------------------------------------------------------------ marching cubes

def _volume(v, f):
    return np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])).sum() / 6.0


def test_marching_cubes_sphere_volume_within_one_percent():
    r = 0.8
    v, f, n = I.polygonize(I.Sphere(r), (-r, -r, -r), (r, r, r), 96)
    vol = _volume(v, f)
    assert vol > 0        # counter-clockwise seen from outside
    assert abs(vol - 4 / 3 * math.pi * r ** 3) < 0.01 * 4 / 3 * math.pi * r ** 3
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), r, atol=2 * r / 95)
    # normals from the gradient point outwards, radially
    np.testing.assert_allclose(n, v / np.linalg.norm(v, axis=1, keepdims=True), atol=1e-3)


def test_marching_cubes_of_the_csg_object_is_closed():
    tree = I.Intersection((I.Difference((I.Box((1, 1, 1)), I.Sphere(0.62))), I.Sphere(0.7)))
    v, f, _ = I.polygonize(tree, *I.bounds(tree), 48)
    edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert np.all(counts == 2)
    # its volume: Monte Carlo estimate of the set algebra
    q = RNG.uniform(-0.5, 0.5, (400000, 3))
    r = np.linalg.norm(q, axis=1)
    mc = np.mean((r >= 0.62) & (r < 0.7)) * 1.0
    assert _volume(v, f) == pytest.approx(mc, rel=0.05)


# ------------------------------------------------------------------ scene keys

def _scene(tmp_path, body: str):
    p = tmp_path / "s.yaml"
    p.write_text(textwrap.dedent("""\
        camera: {position: [0, 0, 4]}
        objects:
        """) + textwrap.indent(textwrap.dedent(body), "  "))
    return p


def test_scene_implicit_tree_loads_into_the_expected_nodes(tmp_path):
    np.save(tmp_path / "g.npy", np.linspace(-1, 1, 27).reshape(3, 3, 3))
    sc = load_scene(_scene(tmp_path, """\
        - implicit:
            difference:
              - rounded_box: {size: [1, 1, 1], radius: 0.1}
              - sphere: {radius: 0.6}
                transform: {translate: [0, 0.2, 0]}
              - grid: g.npy
                bounds: [[-1, -1, -1], [1, 1, 1]]
          resolution: 32
        - implicit: "x^2 + y^2 + z^2 - 1"
          bounds: [[-1, -1, -1], [1, 1, 1]]
        """))
    a, b = sc.objects
    assert a.resolution == 32 and a.bounds is None
    assert isinstance(a.tree, I.Difference) and isinstance(a.tree.children[1], I.Transformed)
    assert isinstance(a.tree.children[2], I.Grid)
    np.testing.assert_allclose(a.tree.children[1].matrix[:3, 3], (0, 0.2, 0))
    assert isinstance(b.tree, I.Expression) and b.bounds == ((-1, -1, -1), (1, 1, 1))


@pytest.mark.parametrize("body, where, words", [
    ("- implicit: {expression: \"x^2 + * y\"}\n  bounds: [[-1,-1,-1],[1,1,1]]\n",
     "s.yaml:3:35", "invalid expression: column 7"),
    ("- implicit: {sphere: {radius: -1}}\n", "objects[0].implicit.sphere.radius", "> 0"),
    ("- implicit: {sphere: {radius: 1}, box: {}}\n", "objects[0].implicit", "exactly one kind"),
    ("- implicit: {spere: {radius: 1}}\n", "objects[0].implicit", "exactly one kind"),
    ("- implicit: {difference: [{sphere: }]}\n", "objects[0].implicit.difference",
     "2 or more"),
    ("- implicit: {plane: {normal: [0, 1, 0]}}\n", "objects[0].bounds", "unbounded"),
    ("- implicit: {torus: {major: 1, minr: 0.2}}\n", "objects[0].implicit.torus.minr",
     "did you mean 'minor'"),
    ("- implicit: {sphere: }\n  resolution: 2\n", "objects[0].resolution", "[4, 1024]"),
    ("- implicit: {grid: missing.npy, bounds: [[0,0,0],[1,1,1]]}\n",
     "objects[0].implicit.grid", "not found"),
    ("- implicit: {smooth_union: [{sphere: }], k: 0}\n", "objects[0].implicit.k", "> 0"),
])
def test_scene_implicit_errors_are_located(tmp_path, body, where, words):
    with pytest.raises(SceneError) as e:
        load_scene(_scene(tmp_path, body))
    msg = str(e.value)
    assert where in msg and words in msg, msg


def test_lanes_interpreter_is_the_single_point_one_bit_for_bit():
    """eval_program_lanes (the batch sphere tracer's LANES points per pass) gives each
    point the value of the one-point interpreter: every primitive, CSG op and transform."""
    rot = np.array([[0.6, -0.8, 0, 0.3], [0.8, 0.6, 0, -0.2], [0, 0, 2.0, 0.1],
                    [0, 0, 0, 1.0]])
    tree = I.Union((
        I.Transformed(I.SmoothUnion((I.Torus(1.0, 0.3), I.Cylinder(0.4, 2.0),
                                     I.Capsule((0, 0, 0), (1.5, 0.5, 0), 0.2)), 0.3), rot),
        I.Difference((I.RoundBox((1.0, 0.6, 0.8), 0.1), I.Sphere(0.5))),
        I.Intersection((I.Box((1.6, 1.6, 1.6)), I.Plane((0.0, 1.0, 1.0), 0.2)))))
    prog = I.compile_tree(tree)
    assert {I.OP_PUSH_XFORM, I.OP_SMOOTH_UNION, I.OP_UNION, I.OP_DIFFERENCE,
            I.OP_INTERSECT, I.OP_PLANE, I.OP_CAPSULE}.issubset(set(prog.op.tolist()))
    p = np.random.default_rng(9).uniform(-2, 2, (I.LANES * 7, 3))
    want = I.evaluate(prog, p)
    vs, xs = np.empty((prog.depth, I.LANES)), np.empty((prog.xdepth, 3, I.LANES))
    out = np.empty(I.LANES)
    got = []
    for g in p.reshape(-1, I.LANES, 3):
        x, y, z = (np.ascontiguousarray(g[:, c]) for c in range(3))
        _lanes(prog.op, prog.arg, prog.param, np.int64(0), np.int64(len(prog.op)), x, y, z,
               vs, xs, out)
        got.extend(out)
    np.testing.assert_array_equal(np.array(got), want)


@numba.njit
def _lanes(op, arg, param, start, end, x, y, z, vs, xs, out):
    # eval_program_lanes as the batch sphere tracer calls it (from a kernel, argument types
    # and all): the variant the tracer compiled comes from the cache, where a call from
    # Python would compile an uncached twin of it (core/jit.py, 2.7 s)
    I.eval_program_lanes(op, arg, param, start, end, x, y, z, vs, xs, out)
