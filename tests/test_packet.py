"""Ray packets (cgrender.accel.packet): four coherent rays walking the BVH together return
the very hits of brute force, ties and edges included, and incoherent stretches fall
back to one ray at a time (same hits again)."""
import numpy as np
import pytest
from test_bvh import assert_same_hits, ico, random_rays, soup, tied_soup

from cgrender.accel import build_accel, intersect_rays, new_scratch
from cgrender.accel.packet import PACKET, bvh_closest_packets, new_packet_scratch

INF = np.inf


def camera(pos, n=48, fov=0.45, eye_z=3.0):
    """n x n pinhole rays in scanline order from (0, 0, eye_z) towards -z: neighbours in
    the batch are neighbouring pixels, the coherent case packets are for."""
    c = np.linspace(-fov, fov, n)
    x, y = np.meshgrid(c, c)
    d = np.stack([x.ravel(), y.ravel(), -np.ones(n * n)], 1)
    o = np.zeros_like(d)
    o[:, 2] = eye_z
    return o, d


def packets(acc, o, d, start=0, end=None, t_min=0.0, t_max=INF):
    """bvh_closest_packets over rays start..end -> (tri, t, b1, b2) of those rays, and how
    many went in packets."""
    end = len(o) if end is None else end
    r = len(o)
    out = (np.full(r, -7, np.int64), np.full(r, np.nan), np.full(r, np.nan),
           np.full(r, np.nan))
    sc = new_scratch(acc)
    packed = bvh_closest_packets(acc.bvh_wide, acc.bvh_wide_i, acc.bvh_tris, o, d,
                                 float(t_min), float(t_max), start, end, *out,
                                 sc.stack_n, sc.stack_t, sc.te, sc.tb,
                                 new_packet_scratch(acc.stack_size))
    return tuple(a[start:end] for a in out), packed


def brute(pos, idx, o, d, t_min=0.0, t_max=INF):
    return intersect_rays(build_accel(pos, idx, "none"), pos, idx, o, d, t_min, t_max)


def assert_bit_identical(a, b):
    assert_same_hits(a, b)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("mesh", ["ico", "soup"])
def test_coherent_rays_go_in_packets_with_brute_force_hits(mesh):
    pos, idx = ico(3) if mesh == "ico" else soup(400, seed=3)
    o, d = camera(pos)
    acc = build_accel(pos, idx, "bvh")
    got, packed = packets(acc, o, d)
    assert packed == len(o)                      # 48 x 48 rays: whole packets, all coherent
    ref = brute(pos, idx, o, d)
    assert np.mean(ref[0] >= 0) > 0.3
    assert_bit_identical(got, ref)


def test_incoherent_rays_fall_back_to_one_ray_with_the_same_hits():
    pos, idx = soup(500, seed=4)
    o, d = random_rays(4000, seed=5)
    acc = build_accel(pos, idx, "bvh")
    got, packed = packets(acc, o, d)
    # the first packet of each run of packets tries; most rays then go one at a time
    assert packed < 0.5 * len(o)
    assert_bit_identical(got, brute(pos, idx, o, d))


def test_coherent_and_incoherent_stretches_and_ranges():
    """Alternating stretches switch between packets and single rays; a range that starts
    and ends off the packet grid (remainder rays one at a time) writes only its rays."""
    pos, idx = ico(3)
    oc, dc = camera(pos, n=32)
    orr, drr = random_rays(1024, seed=8)
    o = np.concatenate([oc[:512], orr[:512], oc[512:], orr[512:]])
    d = np.concatenate([dc[:512], drr[:512], dc[512:], drr[512:]])
    acc = build_accel(pos, idx, "bvh")
    ref = brute(pos, idx, o, d)
    got, packed = packets(acc, o, d)
    assert len(o) // 4 < packed < len(o)
    assert_bit_identical(got, ref)
    got, _ = packets(acc, o, d, start=3, end=1021)
    assert_bit_identical(got, tuple(a[3:1021] for a in ref))


def test_packets_of_rays_through_shared_edges_and_vertices_find_the_tied_triangle():
    """Four rays per packet, all aimed exactly at the same edge point or vertex of the
    closed icosphere from nearby origins: every ray hits (nothing slips between the
    triangles), at the aimed point, and on the triangle brute force picks."""
    pos, idx = ico(3)
    p = pos.astype(np.float64)
    rng = np.random.default_rng(6)
    n = 400
    f = idx[rng.integers(0, len(idx), n)]
    w = rng.choice([0.0, 0.5, 0.25], n)[:, None]          # 0: the vertex itself
    target = (1 - w) * p[f[:, 0]] + w * p[f[:, 1]]
    target = np.repeat(target, PACKET, axis=0)
    u = target / np.linalg.norm(target, axis=1, keepdims=True)
    u = u + rng.normal(size=u.shape) * 0.02               # a tight cone: coherent packets
    o = target + 3 * u
    d = target - o
    acc = build_accel(pos, idx, "bvh")
    got, packed = packets(acc, o, d)
    assert packed > 0.9 * len(o)
    assert np.all(got[0] >= 0)
    np.testing.assert_allclose(got[1], 1.0, rtol=1e-6)
    assert_bit_identical(got, brute(pos, idx, o, d))


def test_packets_with_t_range_and_negative_t_min():
    pos, idx = ico(3)
    o, d = camera(pos, n=40)
    acc = build_accel(pos, idx, "bvh")
    for t_min, t_max in ((0.0, 2.2), (2.1, INF), (-5.0, INF), (-INF, 2.5)):
        got, packed = packets(acc, o, d, t_min=t_min, t_max=t_max)
        assert packed == len(o)
        assert_bit_identical(got, brute(pos, idx, o, d, t_min, t_max))


def test_ties_within_a_packet_go_to_the_lowest_index():
    # the same triangle three times (indices 1, 2, 4): four parallel rays through it
    pos, idx = tied_soup()
    acc = build_accel(pos, idx, "bvh")
    o = np.array([[5.2, 5.3, 10.0], [5.25, 5.25, 10.0], [5.1, 5.1, 10.0], [5.3, 5.2, 10.0]])
    d = np.tile([0.0, 0.0, -1.0], (4, 1))
    got, packed = packets(acc, o, d)
    assert packed == 4
    np.testing.assert_array_equal(got[0], [1, 1, 1, 1])
    np.testing.assert_array_equal(got[1], [7.0] * 4)


def test_degenerate_rays_in_a_packet_miss_and_leave_the_others_alone():
    pos, idx = ico(2)
    o, d = camera(pos, n=8)
    d[[1, 6, 13]] = 0.0                                   # zero directions
    d[[20]] = np.nan
    acc = build_accel(pos, idx, "bvh")
    got, _ = packets(acc, o, d)
    assert np.all(got[0][[1, 6, 13, 20]] == -1)
    assert_bit_identical(got, brute(pos, idx, o, d))


def test_empty_bvh_misses():
    pos = np.zeros((0, 3), np.float32)
    idx = np.zeros((0, 3), np.int32)
    acc = build_accel(pos, idx, "bvh")
    o, d = camera(pos, n=4)
    got, packed = packets(acc, o, d)
    assert packed == 0
    assert np.all(got[0] == -1) and np.all(np.isinf(got[1]))
