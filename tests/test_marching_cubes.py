"""Marching cubes (cgrender.geometry.marching_cubes): the derived case table against the
classic one's counts, closed and consistently oriented meshes (Euler characteristic of a
sphere and a torus), area and volume against the analytic values, exact vertices of a
linear field, and watertightness on random fields."""
import numpy as np
import pytest

from cgrender.geometry.marching_cubes import COUNT, TRIS, marching_cubes


def _edges(f):
    return np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])


def _closed_oriented(f):
    """Every edge in exactly two triangles, once in each direction."""
    und, cu = np.unique(np.sort(_edges(f), axis=1), axis=0, return_counts=True)
    _, cd = np.unique(_edges(f), axis=0, return_counts=True)
    return bool((cu == 2).all() and (cd == 1).all()), len(und)


def _area_volume(v, f):
    cr = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    return 0.5 * np.linalg.norm(cr, axis=1).sum(), np.einsum("ij,ij->i", v[f[:, 0]], cr).sum() / 6


def test_table_has_the_classic_triangle_counts():
    # Lorensen and Cline's 256 cases: 2 empty, 16 with one triangle (a corner cut off),
    # and at most 5 triangles in a cell; complementary cases cut the same edges
    assert np.bincount(COUNT).tolist() == [2, 16, 50, 80, 76, 32]
    for case in range(256):
        used = np.unique(TRIS[case][TRIS[case] >= 0])
        comp = np.unique(TRIS[255 - case][TRIS[255 - case] >= 0])
        np.testing.assert_array_equal(used, comp)


def _grid(n=64, r=1.3):
    ax = np.linspace(-r, r, n)
    return ax, np.meshgrid(ax, ax, ax, indexing="ij")


@pytest.mark.parametrize("shape", ["sphere", "torus"])
def test_closed_surfaces_with_the_right_topology_area_and_volume(shape):
    ax, (x, y, z) = _grid()
    step = ax[1] - ax[0]
    if shape == "sphere":
        f = np.sqrt(x * x + y * y + z * z) - 1.0
        area, volume, chi = 4 * np.pi, 4 / 3 * np.pi, 2
    else:
        f = (np.sqrt(x * x + y * y) - 0.8) ** 2 + z * z - 0.3 ** 2
        area, volume, chi = 4 * np.pi ** 2 * 0.8 * 0.3, 2 * np.pi ** 2 * 0.8 * 0.09, 0
    v, faces = marching_cubes(f, 0.0, step, (ax[0],) * 3)
    ok, n_edges = _closed_oriented(faces)
    assert ok
    assert len(v) - n_edges + len(faces) == chi
    a, vol = _area_volume(v, faces)
    # inscribed polyhedra: a little less than the surface, within a percent at 64^3
    assert 0.99 * area < a < area and 0.99 * volume < vol < volume
    # CCW seen from outside: every face normal points away from the inside
    if shape == "sphere":
        c = v[faces].mean(axis=1)
        cr = np.cross(v[faces[:, 1]] - v[faces[:, 0]], v[faces[:, 2]] - v[faces[:, 0]])
        assert (np.einsum("ij,ij->i", cr, c) > 0).all()


def test_vertices_of_a_linear_field_lie_exactly_on_its_plane():
    ax = np.arange(6.0)
    x, y, z = np.meshgrid(ax, ax, ax, indexing="ij")
    f = 0.3 * x + 0.5 * y - 0.2 * z - 1.137
    v, faces = marching_cubes(f, 0.0, 0.5, (1.0, 2.0, 3.0))
    p = (v - [1.0, 2.0, 3.0]) / 0.5
    np.testing.assert_allclose(0.3 * p[:, 0] + 0.5 * p[:, 1] - 0.2 * p[:, 2] - 1.137, 0, atol=1e-12)
    # one vertex per crossed grid edge
    crossed = sum(int(((f <= 0)[tuple(slice(0, -1) if a == b else slice(None) for b in range(3))]
                       != (f <= 0)[tuple(slice(1, None) if a == b else slice(None)
                                        for b in range(3))]).sum()) for a in range(3))
    assert len(v) == crossed
    n = np.cross(v[faces[:, 1]] - v[faces[:, 0]], v[faces[:, 2]] - v[faces[:, 0]])
    assert (n @ np.array([0.3, 0.5, -0.2]) > 0).all()      # outward: up the gradient


@pytest.mark.parametrize("seed", range(4))
def test_random_fields_give_watertight_meshes(seed):
    """Ambiguous faces and cells everywhere: open edges only on the grid's boundary, no
    edge in more than two triangles, each interior edge used once in each direction."""
    f = np.random.default_rng(seed).normal(size=(9, 10, 11))
    v, faces = marching_cubes(f)
    d = _edges(faces)
    und, cu = np.unique(np.sort(d, axis=1), axis=0, return_counts=True)
    assert cu.max() == 2
    ends = v[und[cu == 1]]                              # (k, 2, 3)
    on_face = (np.isclose(ends, 0) | np.isclose(ends, [8, 9, 10])).all(axis=1).any(axis=1)
    assert on_face.all()
    interior = {tuple(e) for e in und[cu == 2]}
    directed = {tuple(e) for e in d}
    assert all((a, b) in directed and (b, a) in directed for a, b in interior)
    assert len(directed) == len(d)


def test_level_and_errors():
    ax, (x, y, z) = _grid(24)
    r = np.sqrt(x * x + y * y + z * z)
    v, _ = marching_cubes(r, 0.5, ax[1] - ax[0], (ax[0],) * 3)
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 0.5, atol=0.01)
    with pytest.raises(ValueError):
        marching_cubes(np.zeros((1, 4, 4)))


def test_samples_exactly_at_the_level_count_as_inside():
    """A box face on a sample plane (f = 0 there): the surface runs through those
    samples, and a one-sample sheet of zeros between positive samples is kept."""
    f = np.ones((5, 5, 5))
    f[1:4, 1:4, 2] = 0.0
    v, faces = marching_cubes(f)
    assert len(faces) and np.allclose(v[:, 2], 2.0)
    ok, _ = _closed_oriented(faces)
    assert ok
