"""Tests for cgrender.backends.raster.rasterize: edge functions, the top-left fill rule
(a mesh tiling the screen covers every sample exactly once), barycentrics and
perspective-correct interpolation against analytic ray-plane answers."""
from __future__ import annotations

import math

import numpy as np
import pytest
import raster_helpers as H

from cgrender.backends.raster.contract import no_cutout
from cgrender.backends.raster.pipeline import render_raster
from cgrender.backends.raster.rasterize import (
    CSLOT_EMPTY,
    bin_triangles,
    edge_function,
    first_sample,
    is_top_left,
    last_sample,
    perspective_weights,
    raster_tiles,
    setup_triangles,
    snap,
)
from cgrender.core.constants import SUBPIXEL_SCALE
from cgrender.scene.arrays import no_textures

S = SUBPIXEL_SCALE


# ------------------------------------------------------------------ edge functions

def test_edge_function_hand_values():
    # a -> b along +x; y grows downwards
    assert edge_function(0, 0, 4, 0, 1, 2) == 8
    assert edge_function(0, 0, 4, 0, 1, -2) == -8
    assert edge_function(0, 0, 4, 0, 7, 0) == 0          # on the line, beyond b
    # (b - a) = (2, 4), (p - a) = (3, 1): 2*1 - 4*3
    assert edge_function(1, 1, 3, 5, 4, 2) == -10
    assert edge_function(3, 5, 1, 1, 4, 2) == 10         # reversing the edge flips the sign
    # twice the signed area: E_01(V2) of (0,0) (4,0) (0,4)
    assert edge_function(0, 0, 4, 0, 0, 4) == 16
    # exact for large fixed-point coordinates (no float rounding)
    big = 1 << 28
    assert edge_function(0, 0, big, 1, big - 1, 0) == -(big - 1)


def test_edge_functions_sum_to_the_area():
    x = np.array([3, 50, 11]) * S
    y = np.array([2, 9, 40]) * S
    area = edge_function(x[0], y[0], x[1], y[1], x[2], y[2])
    for px, py in [(10 * S, 10 * S), (-5 * S, 77 * S), (123, 4567)]:
        e = (edge_function(x[1], y[1], x[2], y[2], px, py)
             + edge_function(x[2], y[2], x[0], y[0], px, py)
             + edge_function(x[0], y[0], x[1], y[1], px, py))
        assert e == area


def test_is_top_left_four_cases():
    # triangle (0,0) (4,0) (0,4) has positive area (y down): 0->1 is its top edge,
    # 2->0 its left edge, 1->2 a right edge
    assert edge_function(0, 0, 4, 0, 0, 4) > 0
    assert is_top_left(0, 0, 4, 0)            # top: horizontal, dx > 0
    assert is_top_left(0, 4, 0, 0)            # left: dy < 0
    assert not is_top_left(4, 0, 0, 4)        # right: dy > 0
    # triangle (0,0) (4,4) (0,4): 1->2 is its bottom edge (horizontal, dx < 0)
    assert edge_function(0, 0, 4, 4, 0, 4) > 0
    assert not is_top_left(4, 4, 0, 4)        # bottom
    assert not is_top_left(0, 0, 4, 4)        # right (dy > 0)
    assert is_top_left(0, 4, 0, 0)            # left


def test_snap_and_sample_bounds():
    assert snap(0.5) == S // 2
    assert snap(1.0 / 512) == 1                 # rounds half up
    assert snap(-0.25) == -S // 4
    # sample s has its centre at S s + S/2
    assert first_sample(S // 2) == 0 and first_sample(S // 2 + 1) == 1
    assert last_sample(S // 2) == 0 and last_sample(S // 2 - 1) == -1
    assert first_sample(-10 * S) == -10 and last_sample(3 * S) == 2


# ------------------------------------------------------------------ fill rule

WS, HS = 37, 29          # sample grid (not a multiple of the tile size)
TILE = 8


def tiling_mesh(seed=3):
    """A jittered grid of vertices covering [-4, WS + 4] x [-4, HS + 4] samples, each cell
    split along a random diagonal.  Unjittered vertices lie exactly on sample centres,
    so their horizontal, vertical and 45-degree edges pass exactly through sample
    centres; column 3 is jittered in y only (vertical edges through centres), row 2 in x
    only (horizontal edges through centres); the rest get random sub-sample offsets."""
    rng = np.random.default_rng(seed)
    xs = np.arange(-4, WS + 5, 4) + 0.5
    ys = np.arange(-4, HS + 5, 4) + 0.5
    nx, ny = len(xs), len(ys)
    gx, gy = np.meshgrid(xs, ys)                    # (ny, nx)
    jitter = rng.random((ny, nx)) < 0.6
    dx = np.where(jitter, rng.uniform(-1.5, 1.5, (ny, nx)), 0.0)
    dy = np.where(jitter, rng.uniform(-1.5, 1.5, (ny, nx)), 0.0)
    # some jittered vertices on exact 1/256 positions, some on exact sample centres
    dx[::2] = np.round(dx[::2] * S) / S
    dy[1::3] = np.round(dy[1::3])
    dx[:, 3] = 0.0
    dy[2, :] = 0.0
    vx = (gx + dx).ravel()
    vy = (gy + dy).ravel()
    faces = []
    for j in range(ny - 1):
        for i in range(nx - 1):
            a, b = j * nx + i, j * nx + i + 1
            c, d = (j + 1) * nx + i + 1, (j + 1) * nx + i
            if rng.random() < 0.5:
                faces += [(a, b, c), (a, c, d)]
            else:
                faces += [(a, b, d), (b, c, d)]
    return vx, vy, np.array(faces, np.int32)


def setup_sample_space(vx, vy, faces, ws=WS, hs=HS):
    """Feed sample-space vertices to setup_triangles as clip coordinates with w = 1."""
    clip = np.zeros((vx.size, 4))
    clip[:, 0] = 2.0 * vx / ws - 1.0
    clip[:, 1] = 1.0 - 2.0 * vy / hs
    clip[:, 3] = 1.0
    pos = np.zeros((vx.size, 3), np.float32)
    pos[:, 0] = vx
    pos[:, 1] = -vy
    return setup_triangles(clip, pos, faces, np.array([0.0, 0.0, 1.0]),
                           np.array([0.0, 0.0, -1.0]), True, False, ws, hs,
                           H.guard_for(ws, hs), 0.0, 1.0)


def raster(order, st, painter, ws=WS, hs=HS, tile=TILE, zbuf=None, ids=None):
    """raster_tiles over every tile, into new buffers or the given ones."""
    fx, fy, q, dep, bbox = st[:5]
    ntx = (ws + tile - 1) // tile
    nty = (hs + tile - 1) // tile
    start, lst = bin_triangles(np.asarray(order, np.int32), bbox, tile, ntx, nty, 3)
    if zbuf is None:
        zbuf = np.full((hs, ws), np.inf, np.float32)
        ids = np.full((hs, ws), -1, np.int32)
    raster_tiles(0, ntx * nty, tile, ntx, start, lst, fx, fy, q, dep, bbox, zbuf, ids,
                 np.zeros((0, 0), np.int32), painter, no_cutout(1, fx.shape[0]), no_textures(1))
    return zbuf, ids


@pytest.fixture(scope="module", params=[3, 11])
def tiled(request):
    vx, vy, faces = tiling_mesh(request.param)
    st = setup_sample_space(vx, vy, faces)
    return vx, vy, faces, st


def test_tiling_mesh_has_the_intended_special_cases(tiled):
    vx, vy, faces, st = tiled
    live = st[7] != CSLOT_EMPTY                       # slots of triangles on screen
    fx, fy = st[0][live], st[1][live]
    on_centre = (fx % S == S // 2) & (fy % S == S // 2)
    assert on_centre.sum() > 20                       # vertices exactly on sample centres
    # the fixed-point vertices are the input vertices snapped to 1/256 sample
    src = st[6][live]
    want_x = np.floor(vx[faces[src]] * S + 0.5)
    want_y = np.floor(vy[faces[src]] * S + 0.5)
    np.testing.assert_array_equal(np.sort(fx, axis=1), np.sort(want_x, axis=1))
    np.testing.assert_array_equal(np.sort(fy, axis=1), np.sort(want_y, axis=1))
    # every source triangle that touches the screen is kept, unclipped
    assert np.all(st[7][live] < 0)                    # cslot: identity or swapped
    assert live.sum() > 100
    # dead slots (triangles wholly off screen) are degenerate and have empty boxes
    assert np.all(st[0][~live] == 0) and np.all(st[4][~live, 0] > st[4][~live, 2])
    assert (~live).sum() > 0


def test_independent_counter_sees_each_sample_exactly_once(tiled):
    vx, vy, faces, st = tiled
    count, owner = H.coverage_count(st[0], st[1], WS, HS)
    assert count.min() == 1 and count.max() == 1


def test_each_triangle_rasterized_alone_sums_to_one_per_sample(tiled):
    vx, vy, faces, st = tiled
    total = np.zeros((HS, WS), np.int32)
    _, owner = H.coverage_count(st[0], st[1], WS, HS)
    for t in range(st[0].shape[0]):
        _, ids = raster([t], st, painter=True)
        mine = ids == t
        assert np.all(ids[~mine] == -1)
        # the traversal (bbox, tiles, incremental edge steps) agrees with the direct test
        np.testing.assert_array_equal(mine, owner == t)
        total += mine
    assert total.min() == 1 and total.max() == 1


@pytest.mark.parametrize("painter", [True, False])
def test_whole_mesh_through_tiles_covers_every_sample_once(tiled, painter):
    vx, vy, faces, st = tiled
    _, owner = H.coverage_count(st[0], st[1], WS, HS)
    n = st[0].shape[0]
    for order in (np.arange(n), np.arange(n)[::-1]):
        zbuf, ids = raster(order, st, painter=painter)
        assert np.all(ids >= 0)                   # no holes
        # each sample is owned by one triangle, so whichever wrote last is that one
        np.testing.assert_array_equal(ids, owner)
        np.testing.assert_allclose(zbuf, 1.0, rtol=1e-6)   # depth = w = 1 everywhere


@pytest.mark.parametrize("painter", [True, False])
def test_tiles_are_cleared_before_they_are_drawn(tiled, painter):
    # buffers left over from another frame (pipeline.frame_buffers): raster_tiles clears
    # each tile itself, edge tiles (the grid is no multiple of the tile) included
    vx, vy, faces, st = tiled
    half = np.arange(st[0].shape[0] // 2)
    want_z, want_ids = raster(half, st, painter=painter)
    assert np.any(want_ids == -1)                 # some background left to clear
    rng = np.random.default_rng(5)
    zbuf = rng.uniform(-1.0, 0.5, (HS, WS)).astype(np.float32)    # in front of all
    ids = rng.integers(0, 99, (HS, WS)).astype(np.int32)
    raster(half, st, painter, zbuf=zbuf, ids=ids)
    np.testing.assert_array_equal(ids, want_ids)
    np.testing.assert_array_equal(zbuf, want_z)


def test_nearer_fragment_wins_in_either_drawing_order():
    # two squares over the same samples at depths 2 and 3 (w = depth): the depth test
    # keeps the nearer one whichever is drawn first, and its depth
    vx = np.array([0.0, 9.0, 9.0, 0.0] * 2)
    vy = np.array([0.0, 0.0, 9.0, 9.0] * 2)
    w = np.array([2.0] * 4 + [3.0] * 4)
    faces = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]], np.int32)
    clip = np.zeros((8, 4))
    clip[:, 0] = (2.0 * vx / 9 - 1.0) * w
    clip[:, 1] = (1.0 - 2.0 * vy / 9) * w
    clip[:, 3] = w
    pos = np.zeros((8, 3), np.float32)
    st = setup_triangles(clip, pos, faces, np.array([0.0, 0.0, 1.0]),
                         np.array([0.0, 0.0, -1.0]), False, False, 9, 9,
                         H.guard_for(9, 9), 0.0, 1.0)
    for order in ([0, 1, 2, 3], [2, 3, 0, 1]):
        zbuf, ids = raster(order, st, False, 9, 9, 4)
        assert np.all((ids == 0) | (ids == 1))
        np.testing.assert_allclose(zbuf, 2.0, rtol=1e-6)


def test_shared_edge_through_sample_centres_goes_to_one_side():
    # a vertical edge x = 4.5 and a horizontal edge y = 3.5, both through sample centres
    vx = np.array([0.5, 4.5, 8.5, 0.5, 4.5, 8.5, 0.5, 4.5, 8.5])
    vy = np.array([0.5, 0.5, 0.5, 3.5, 3.5, 3.5, 6.5, 6.5, 6.5])
    faces = np.array([[0, 1, 4], [0, 4, 3], [1, 2, 5], [1, 5, 4],
                      [3, 4, 7], [3, 7, 6], [4, 5, 8], [4, 8, 7]], np.int32)
    st = setup_sample_space(vx, vy, faces, 9, 7)
    count, owner = H.coverage_count(st[0], st[1], 9, 7)
    _, ids = raster(np.arange(8), st, True, 9, 7, 4)
    np.testing.assert_array_equal(ids, owner)
    inside = count[0:7, 0:9]
    # samples with centres inside [0.5, 8.5] x [0.5, 6.5]: the rule includes the left and
    # top boundary (x = 0.5, y = 0.5) and excludes the right and bottom ones
    expect = np.zeros((7, 9), np.int32)
    expect[0:6, 0:8] = 1
    np.testing.assert_array_equal(inside, expect)
    # the sample (4, 3) sits on the vertex shared by all four cells: the lower-right one
    # (faces 6 and 7 are the cell right of the vertical edge and below the horizontal one)
    assert ids[3, 4] in (6, 7)
    assert ids[0, 4] in (2, 3)                     # on the vertical edge: the right cell
    assert ids[3, 0] in (4, 5)                     # on the horizontal edge: the cell below


# ------------------------------------------------------------------ barycentrics

def test_perspective_weights_at_vertices_and_centroid():
    fx = np.array([[3 * S, 40 * S, 11 * S]], np.int32)       # sums divisible by 3
    fy = np.array([[2 * S, 9 * S, 31 * S]], np.int32)
    assert edge_function(fx[0, 0], fy[0, 0], fx[0, 1], fy[0, 1], fx[0, 2], fy[0, 2]) > 0
    q1 = np.ones((1, 3), np.float32)
    for k in range(3):
        w = perspective_weights(0, fx, fy, q1, np.int64(fx[0, k]), np.int64(fy[0, k]))
        np.testing.assert_allclose(w, np.eye(3)[k], atol=1e-12)
    cx, cy = int(fx.sum()) // 3, int(fy.sum()) // 3
    np.testing.assert_allclose(perspective_weights(0, fx, fy, q1, cx, cy), [1 / 3] * 3,
                               rtol=1e-12)
    # midpoint of edge 0-1
    mx, my = (int(fx[0, 0]) + int(fx[0, 1])) // 2, (int(fy[0, 0]) + int(fy[0, 1])) // 2
    np.testing.assert_allclose(perspective_weights(0, fx, fy, q1, mx, my), [0.5, 0.5, 0.0],
                               atol=1e-12)
    # with 1/w weights: mu_k = (lambda_k q_k) / sum_j lambda_j q_j
    q = np.array([[1.0, 0.5, 0.25]], np.float32)
    np.testing.assert_allclose(perspective_weights(0, fx, fy, q, cx, cy),
                               np.array([1.0, 0.5, 0.25]) / 1.75, rtol=1e-7)
    np.testing.assert_allclose(perspective_weights(0, fx, fy, q, mx, my),
                               [1 / 1.5, 0.5 / 1.5, 0.0], rtol=1e-7, atol=1e-12)
    # vertices stay vertices
    np.testing.assert_allclose(
        perspective_weights(0, fx, fy, q, np.int64(fx[0, 2]), np.int64(fy[0, 2])),
        [0, 0, 1], atol=1e-12)


# ------------------------------------------------------------------ perspective correctness

W, HGT = 48, 40
FOV = 50.0
A_X, B_Y, D0 = 0.3, 1.0, 4.0      # plane: z = -D0 - B_Y y - A_X x in camera = world space


def tilted_plane(normals=None):
    """A quad on the plane -z = D0 + A_X x + B_Y y (camera at the origin looking down -z),
    its corners on rays with slopes (+-0.7, +-0.6): it covers the whole view, every vertex
    in front of the camera (depths 2.6 ... 21)."""
    corners = [(-0.7, -0.6), (0.7, -0.6), (0.7, 0.6), (-0.7, 0.6)]
    p = []
    for tx, ty in corners:
        d = D0 / (1.0 - A_X * tx - B_Y * ty)
        p.append((d * tx, d * ty, -d))
    pos, idx = H.quad(*p)
    cam = H.camera(W, HGT, position=(0, 0, 0), look_at=(0, 0, -1), fov=FOV, near=0.1,
                   far=100.0)
    mats = H.materials({"kd": (0.5, 0.5, 0.5)})
    return H.scene(H.mesh(pos, idx, normals), cam, mats), pos, idx


def analytic_depth(cam):
    t = math.tan(cam.fov_y / 2.0)
    tx = ((np.arange(W) + 0.5) / W * 2 - 1) * t * W / HGT
    ty = (1 - (np.arange(HGT) + 0.5) / HGT * 2) * t
    TX, TY = np.meshgrid(tx, ty)
    return D0 / (1.0 - A_X * TX - B_Y * TY)


def screen_linear(pos, idx, cam, values):
    """Interpolate per-vertex ``values`` linearly in *screen* space at pixel centres
    (what a rasterizer without perspective correction would do)."""
    m = cam.proj @ cam.view
    c = (m @ np.c_[pos, np.ones(len(pos))].T).T
    sx = (c[:, 0] / c[:, 3] + 1) * 0.5 * W
    sy = (1 - c[:, 1] / c[:, 3]) * 0.5 * HGT
    px, py = np.meshgrid(np.arange(W) + 0.5, np.arange(HGT) + 0.5)
    out = np.full((HGT, W) + values.shape[1:], np.nan)
    for f in idx:
        x, y = sx[f], sy[f]
        den = (x[1] - x[0]) * (y[2] - y[0]) - (y[1] - y[0]) * (x[2] - x[0])
        l1 = ((px - x[0]) * (y[2] - y[0]) - (py - y[0]) * (x[2] - x[0])) / den
        l2 = ((x[1] - x[0]) * (py - y[0]) - (y[1] - y[0]) * (px - x[0])) / den
        l0 = 1 - l1 - l2
        inside = (l0 >= 0) & (l1 >= 0) & (l2 >= 0)
        v = np.asarray(values)[f]
        interp = np.tensordot(np.stack([l0, l1, l2], -1), v, axes=(-1, 0))
        out[inside] = interp[inside]
    return out


def test_depth_is_perspective_correct_on_a_tilted_plane():
    arrays, pos, idx = tilted_plane()
    film = render_raster(arrays, aovs=("depth",))
    z = film.aovs["Z"]
    want = analytic_depth(arrays.camera)
    assert np.all(np.isfinite(z))
    assert want.min() < 3.0 and want.max() > 8.0         # strongly tilted
    np.testing.assert_allclose(z, want, rtol=1e-4)
    # the same against brute-force ray casting of the actual quad
    o, d = H.pixel_rays(arrays.camera)
    t, _ = H.ray_triangles(o, d, pos, idx)
    np.testing.assert_allclose(z, t.min(axis=-1), rtol=1e-4)
    # screen-linear interpolation of depth would be far off: the test can tell
    lin = screen_linear(pos, idx, arrays.camera, -pos[:, 2])
    assert np.nanmax(np.abs(lin - want) / want) > 0.05


def test_normals_interpolate_linearly_in_world_space():
    rng = np.random.default_rng(5)
    n = rng.normal(size=(4, 3))
    n[:, 2] = np.abs(n[:, 2]) + 0.5                  # roughly towards the camera
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    arrays, pos, idx = tilted_plane(normals=n)
    film = render_raster(arrays, aovs=("normal", "depth"))
    got = film.aovs["N"]
    o, d = H.pixel_rays(arrays.camera)
    t, bary = H.ray_triangles(o, d, pos, idx)
    k = np.argmin(t, axis=-1)                          # which of the two triangles
    b = np.take_along_axis(bary, k[..., None, None], axis=-2)[..., 0, :]
    tri_n = n.astype(np.float32).astype(np.float64)[idx[k]]          # (H, W, 3, 3)
    want = np.einsum("hwk,hwkc->hwc", b, tri_n)
    want /= np.linalg.norm(want, axis=-1, keepdims=True)
    assert np.all(np.isfinite(t.min(axis=-1)))
    err = np.abs(got - want).max()
    assert err < 1e-4, err
    # screen-linear interpolation differs by much more than the tolerance
    lin = screen_linear(pos, idx, arrays.camera, n)
    lin /= np.linalg.norm(lin, axis=-1, keepdims=True)
    assert np.nanmax(np.abs(lin - want)) > 100 * 1e-4


def test_phong_colour_uses_the_world_space_interpolated_position():
    # a point light close to the plane: the radiance depends strongly on the position
    # interpolated at each pixel, through 1/r^2 and n.l
    arrays, pos, idx = tilted_plane()
    light_pos = (0.4, -0.3, -3.0)
    arrays = arrays._replace(lights=H.lights({"type": "point", "position": light_pos,
                                              "intensity": (4.0, 4.0, 4.0)}))
    film = render_raster(arrays, shading="phong")
    o, d = H.pixel_rays(arrays.camera)
    t, _ = H.ray_triangles(o, d, pos, idx)
    p = o + t.min(axis=-1)[..., None] * d
    nrm = H.face_normals(pos, idx)[0]
    to_l = np.asarray(light_pos) - p
    r2 = np.einsum("hwc,hwc->hw", to_l, to_l)
    ndl = np.einsum("hwc,c->hw", to_l, nrm) / np.sqrt(r2)
    want = 0.5 * 4.0 * np.maximum(ndl, 0.0) / r2
    assert want.max() > 5 * want.min() > 0
    np.testing.assert_allclose(film.rgb[..., 0], want, rtol=1e-3)


def test_binning_lists_each_box_in_every_tile_it_touches():
    # brute force: a triangle is in tile (tx, ty) exactly when its box overlaps it
    rng = np.random.default_rng(5)
    t = 300
    x0 = rng.integers(0, 60, t)
    y0 = rng.integers(0, 40, t)
    bbox = np.stack([x0, y0, x0 + rng.integers(-2, 20, t), y0 + rng.integers(0, 20, t)],
                    axis=1).astype(np.int32)
    for tile in (4, 8, 16):
        ntx, nty = -(-80 // tile), -(-60 // tile)
        start, lst = bin_triangles(np.arange(t, dtype=np.int32), bbox, tile, ntx, nty, 3)
        for k in range(ntx * nty):
            tx, ty = k % ntx, k // ntx
            want = np.flatnonzero((bbox[:, 0] <= bbox[:, 2]) & (bbox[:, 0] // tile <= tx)
                                  & (bbox[:, 2] // tile >= tx) & (bbox[:, 1] // tile <= ty)
                                  & (bbox[:, 3] // tile >= ty))
            np.testing.assert_array_equal(lst[start[k]:start[k + 1]], want)
    with pytest.raises(ValueError, match="power of two"):
        bin_triangles(np.arange(t, dtype=np.int32), bbox, 12, 7, 5, 3)
