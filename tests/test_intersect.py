"""Ray-primitive kernels: Möller–Trumbore, slab test, sphere, plane (closed-form cases)."""
import math

import numpy as np
import pytest

from cgrender.accel.intersect import (
    inv_dir,
    ray_aabb,
    ray_plane,
    ray_sphere,
    ray_triangle,
    slab_inv,
)
from cgrender.core.constants import TRI_BARY_EPS

INF = math.inf


def tri(o, d, p0, p1, p2, t_min=0.0, t_max=INF):
    return ray_triangle(*map(float, o), *map(float, d), *map(float, p0), *map(float, p1),
                        *map(float, p2), t_min, t_max)


def slab(o, d, lo, hi, t_min=0.0, t_max=INF):
    inv = [inv_dir(float(x)) for x in d]
    return slab_inv(*map(float, o), *inv, *map(float, lo), *map(float, hi), t_min, t_max)


def sphere(*args):
    # every argument a float, as the tracer passes them: int arguments (0, 5, -1) would
    # each compile ray_sphere for another signature
    return ray_sphere(*map(float, args))


def ref_box(o, d, lo, hi, t_min=0.0, t_max=INF):
    return ray_aabb(*map(float, o), *map(float, d), *map(float, lo), *map(float, hi), t_min, t_max)


# --------------------------------------------------------------------------- triangle

def test_moller_trumbore_hand_computed():
    # P0 (1,1,1), P1 (3,1,1), P2 (1,5,1): E1 = (2,0,0), E2 = (0,4,0).  O (2,2,4), D (0,0,-2).
    # S = O - P0 = (1,1,3); S1 = D x E2 = (8,0,0); S2 = S x E1 = (0,6,-2).
    # S1.E1 = 16 -> t = S2.E2/16 = 24/16 = 1.5, b1 = S1.S/16 = 0.5, b2 = S2.D/16 = 0.25.
    hit, t, b1, b2 = tri((2, 2, 4), (0, 0, -2), (1, 1, 1), (3, 1, 1), (1, 5, 1))
    assert hit
    assert (t, b1, b2) == (1.5, 0.5, 0.25)
    # hit point = (1 - b1 - b2) P0 + b1 P1 + b2 P2 = O + t D = (2, 2, 1)
    p = 0.25 * np.array([1, 1, 1]) + 0.5 * np.array([3, 1, 1]) + 0.25 * np.array([1, 5, 1])
    np.testing.assert_array_equal(p, [2, 2, 1])


def test_moller_trumbore_back_face_and_non_unit_direction():
    # seen from below (back face) the hit is the same; t scales with 1/|D|
    hit, t, b1, b2 = tri((0.2, 0.3, -1), (0, 0, 4), (0, 0, 0), (1, 0, 0), (0, 1, 0))
    assert hit and t == pytest.approx(0.25) and (b1, b2) == pytest.approx((0.2, 0.3))


@pytest.mark.parametrize("o, d, why", [
    ((0.8, 0.8, 1), (0, 0, -1), "b1 + b2 > 1"),
    ((-0.1, 0.5, 1), (0, 0, -1), "b1 < 0"),
    ((0.5, -0.1, 1), (0, 0, -1), "b2 < 0"),
    ((0.2, 0.2, 1), (1, 0, 0), "parallel to the plane"),
    ((0.2, 0.2, 1), (0, 0, 1), "triangle behind the origin"),
    ((0.2, 0.2, 1), (0, 0, 0), "zero direction"),
])
def test_moller_trumbore_misses(o, d, why):
    assert not tri(o, d, (0, 0, 0), (1, 0, 0), (0, 1, 0))[0], why


def test_moller_trumbore_t_range_is_open():
    args = ((0.2, 0.2, 1), (0, 0, -1), (0, 0, 0), (1, 0, 0), (0, 1, 0))
    assert tri(*args, t_min=0.0, t_max=1.5)[0]
    assert not tri(*args, t_min=1.0, t_max=2.0)[0]        # t = 1 is not > t_min
    assert not tri(*args, t_min=0.0, t_max=1.0)[0]        # nor < t_max
    assert not tri(*args, t_min=0.0, t_max=0.5)[0]


def test_moller_trumbore_edges_and_vertices_are_inclusive():
    p = ((0, 0, 0), (1, 0, 0), (0, 1, 0))
    for x, y in [(0.5, 0.0), (0.0, 0.5), (0.5, 0.5), (0, 0), (1, 0), (0, 1)]:
        hit, t, b1, b2 = tri((x, y, 1), (0, 0, -1), *p)
        assert hit and t == 1.0
        assert b1 >= -TRI_BARY_EPS and b2 >= -TRI_BARY_EPS and b1 + b2 <= 1 + TRI_BARY_EPS


def test_moller_trumbore_random_against_numpy():
    rng = np.random.default_rng(3)
    for _ in range(300):
        p0, p1, p2 = rng.normal(size=(3, 3)).astype(np.float32).astype(float)
        b = rng.dirichlet([1, 1, 1])
        target = b[0] * p0 + b[1] * p1 + b[2] * p2
        o = rng.normal(size=3) * 3
        d = target - o
        hit, t, b1, b2 = tri(o, d, p0, p1, p2)
        assert hit
        assert t == pytest.approx(1.0, rel=1e-9)
        assert (b1, b2) == pytest.approx((b[1], b[2]), abs=1e-8)


# --------------------------------------------------------------------------- slab

LO = (0.0, 0.0, 0.0)
HI = (1.0, 2.0, 3.0)


def test_slab_basic_entry_and_exit():
    hit, te, tx = slab((-1, 1, 1), (1, 0, 0), LO, HI)
    assert hit and (te, tx) == (1.0, 2.0)
    assert ref_box((-1, 1, 1), (1, 0, 0), LO, HI) == (True, 1.0, 2.0)
    assert not slab((-1, 1, 1), (-1, 0, 0), LO, HI)[0]        # box behind the ray
    assert not slab((-1, 5, 1), (1, 0, 0), LO, HI)[0]         # passes beside it


def test_slab_origin_inside_box():
    for d in [(1, 0, 0), (-1, 0.5, 0.2), (0.3, -0.2, -0.9)]:
        hit, te, tx = slab((0.5, 1, 1), d, LO, HI)
        assert hit and te == 0.0 and tx > 0
        assert ref_box((0.5, 1, 1), d, LO, HI)[0]


@pytest.mark.parametrize("zero", [0.0, -0.0])
def test_slab_zero_direction_components(zero):
    # y and z components are exactly 0: only the x slab constrains t
    assert slab((-1, 1, 1), (1, zero, zero), LO, HI)[:2] == (True, 1.0)
    # origin outside the y slab with d_y = 0: never inside it
    assert not slab((-1, 2.5, 1), (1, zero, zero), LO, HI)[0]
    assert not slab((-1, -0.5, 1), (1, zero, zero), LO, HI)[0]
    assert not ref_box((-1, 2.5, 1), (1, zero, zero), LO, HI)[0]


@pytest.mark.parametrize("zero", [0.0, -0.0])
@pytest.mark.parametrize("y", [0.0, 2.0])
def test_slab_origin_on_a_slab_plane_with_zero_direction(zero, y):
    # (lo - o) * inf = 0 * inf = NaN: the ray runs in the box's face, which counts as a hit
    o = (-1.0, y, 1.0)
    d = (1.0, zero, 0.0)
    hit, te, tx = slab(o, d, LO, HI)
    assert hit and (te, tx) == (1.0, 2.0)
    assert ref_box(o, d, LO, HI) == (True, 1.0, 2.0)


def test_slab_flat_box_is_hit():
    lo, hi = (0.0, 0.0, 1.0), (1.0, 1.0, 1.0)                 # zero thickness in z
    hit, te, tx = slab((0.5, 0.5, 3), (0, 0, -1), lo, hi)
    assert hit and te == tx == 2.0
    assert ref_box((0.5, 0.5, 3), (0, 0, -1), lo, hi)[0]
    hit, te, tx = slab((0.2, 0.3, 0), (0.1, 0.2, 1), lo, hi)   # oblique
    assert hit and te == tx == 1.0
    assert slab((-1, 0.5, 1), (1, 0, 0), lo, hi)[0]           # in the plane of the box
    assert not slab((-1, 0.5, 1.5), (1, 0, 0), lo, hi)[0]     # parallel, above it


def test_slab_t_range():
    assert not slab((-1, 1, 1), (1, 0, 0), LO, HI, t_max=0.5)[0]
    assert not slab((-1, 1, 1), (1, 0, 0), LO, HI, t_min=2.5)[0]
    assert slab((-1, 1, 1), (1, 0, 0), LO, HI, t_min=1.5)[:2] == (True, 1.5)


def test_slab_random_agrees_with_reference():
    rng = np.random.default_rng(5)
    for _ in range(2000):
        lo = rng.normal(size=3)
        hi = lo + rng.random(3) * rng.integers(0, 2, 3)          # some flat boxes
        o = rng.normal(size=3) * 2
        d = rng.normal(size=3) * (rng.random(3) > 0.2)           # some zero components
        if rng.random() < 0.2:                                    # origins on slab planes
            k = rng.integers(3)
            o[k] = lo[k] if rng.random() < 0.5 else hi[k]
        a = slab(o, d, lo, hi)
        b = ref_box(o, d, lo, hi)
        assert a[0] == b[0], (o, d, lo, hi)
        if a[0]:
            assert a[1] == pytest.approx(b[1], rel=1e-12, abs=1e-12)


# --------------------------------------------------------------------------- sphere

def test_sphere_from_outside_inside_and_tangent():
    assert sphere(0, 0, 5, 0, 0, -1, 0, 0, 0, 2.0, 0.0, INF) == (True, 3.0)
    assert sphere(0, 0, 5, 0, 0, -2, 0, 0, 0, 2.0, 0.0, INF) == (True, 1.5)
    assert sphere(0, 0, 0, 0, 0, -1, 0, 0, 0, 2.0, 0.0, INF) == (True, 2.0)   # inside
    hit, t = sphere(2, 0, 5, 0, 0, -1, 0, 0, 0, 2.0, 0.0, INF)                 # tangent
    assert hit and t == pytest.approx(5.0)
    assert sphere(0, 0, 5, 0, 0, 1, 0, 0, 0, 2.0, 0.0, INF)[0] is False        # behind
    assert sphere(3, 0, 5, 0, 0, -1, 0, 0, 0, 2.0, 0.0, INF)[0] is False       # beside
    assert sphere(0, 0, 5, 0, 0, -1, 0, 0, 0, 2.0, 0.0, 2.0)[0] is False       # t_max
    assert sphere(0, 0, 5, 0, 0, -1, 0, 0, 0, 2.0, 3.5, INF) == (True, 7.0)    # far root


def test_sphere_stable_far_from_the_origin():
    # a unit sphere seen from 1e7 away: the naive (-b - sqrt(b^2 - ac)) / a loses ~7
    # digits to cancellation; the stable form keeps t exact to rounding
    hit, t = sphere(0, 0, 1e7, 0, 0, -1, 0, 0, 0, 1.0, 0.0, INF)
    assert hit and t == pytest.approx(1e7 - 1.0, rel=1e-15)
    hit, t = sphere(0.6, 0, 1e7, 0, 0, -1, 0, 0, 0, 1.0, 0.0, INF)
    assert hit and t == pytest.approx(1e7 - 0.8, rel=1e-15)
    # a tiny sphere far off-axis from the ray origin, direction not unit
    c = np.array([3e3, -2e3, 1e3])
    o = np.zeros(3)
    d = (c - o) * 7.0
    hit, t = sphere(*o, *d, *c, 1e-3, 0.0, INF)
    dist = float(np.linalg.norm(c - o))
    assert hit and t * float(np.linalg.norm(d)) == pytest.approx(dist - 1e-3, rel=1e-12)


# --------------------------------------------------------------------------- plane

def test_plane():
    assert ray_plane(0, 5, 0, 0, -1, 0, 0, 1, 0, 0, 1, 0, 0.0, INF) == (True, 4.0)
    assert ray_plane(0, -3, 0, 0, 2, 0, 0, 1, 0, 0, 1, 0, 0.0, INF) == (True, 2.0)  # back
    assert ray_plane(0, 5, 0, 0, 1, 0, 0, 1, 0, 0, 1, 0, 0.0, INF)[0] is False      # away
    assert ray_plane(0, 5, 0, 1, 0, 0, 0, 1, 0, 0, 1, 0, 0.0, INF)[0] is False      # parallel
    assert ray_plane(0, 5, 0, 0, -1, 0, 0, 1, 0, 0, 1, 0, 0.0, 4.0)[0] is False     # t_max
    # oblique plane x + y + z = 3 through (1, 1, 1), normal not unit
    hit, t = ray_plane(0, 0, 0, 1, 1, 1, 1, 1, 1, 2, 2, 2, 0.0, INF)
    assert hit and t == pytest.approx(1.0)
