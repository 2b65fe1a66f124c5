"""geometry/cleaning.face_status against the cleaning rules written out in numpy (and
core/prefetch.py, which its face pass uses)."""
import numpy as np
import pytest

from cgrender.geometry.cleaning import (
    KEEP,
    NON_FINITE,
    OUT_OF_RANGE,
    REPEATED,
    ZERO_AREA,
    face_status,
)


def reference_status(p, f, rel):
    """The rules of mesh_io's module docstring, one numpy step each."""
    n = len(p)
    status = np.zeros(len(f), np.int8)
    oor = np.any((f < 0) | (f >= n), axis=1)
    status[oor] = OUT_OF_RANGE
    finite = np.isfinite(p).all(axis=1)
    fc = np.clip(f, 0, n - 1)
    nonfin = ~oor & ~finite[fc].all(axis=1)
    status[nonfin] = NON_FINITE
    ok = status == KEEP
    used = np.zeros(n, bool)
    used[fc[ok].ravel()] = True
    diag2 = float(np.sum((p[used].max(0) - p[used].min(0)) ** 2)) if used.any() else 0.0
    rep = ok & ((f[:, 0] == f[:, 1]) | (f[:, 1] == f[:, 2]) | (f[:, 2] == f[:, 0]))
    status[rep] = REPEATED
    with np.errstate(invalid="ignore"):
        area = 0.5 * np.linalg.norm(np.cross(p[fc[:, 1]] - p[fc[:, 0]],
                                             p[fc[:, 2]] - p[fc[:, 0]]), axis=1)
    tiny = ok & ~rep & ((area < rel * diag2) | (area == 0.0))
    status[tiny] = ZERO_AREA
    return status, finite


@pytest.mark.parametrize("seed", range(4))
def test_face_status_matches_numpy_rules(seed):
    rng = np.random.default_rng(seed)
    p = rng.normal(size=(60, 3))
    p[rng.integers(0, 60, 3)] = [np.nan, np.inf, -np.inf][seed % 3]
    f = rng.integers(-2, 63, size=(400, 3))
    f[:20, 2] = f[:20, 0]                                # repeated
    p[50:53] = [[0, 0, 0], [1, 0, 0], [2, 1e-13, 0]]    # a sliver: tiny area
    f[20:25] = [50, 51, 52]
    f[25:30] = [40, 41, 41]
    status, finite, f32 = face_status(p, f, 1e-12)
    ref, ref_finite = reference_status(p, f, 1e-12)
    np.testing.assert_array_equal(finite, ref_finite)
    np.testing.assert_array_equal(status, ref)
    ok = status != OUT_OF_RANGE
    np.testing.assert_array_equal(f32[ok], f[ok])
    assert f32.dtype == np.int32 and (f32[~ok] == -1).all()
    # a strided view (PLY records) gives the same answer
    rec = np.zeros(len(f), [("n", "u1"), ("v", "<i4", (3,))])
    rec["v"] = f
    s2, _, f2 = face_status(p, rec["v"], 1e-12)
    np.testing.assert_array_equal(s2, status)
    np.testing.assert_array_equal(f2, f32)
    assert {OUT_OF_RANGE, NON_FINITE, REPEATED, ZERO_AREA} <= set(status.tolist())


def test_face_status_threshold_uses_the_used_vertices_only():
    # a far vertex used only by an out-of-range face does not enlarge the bounding box
    p = np.array([[0, 0, 0], [1, 0, 0], [0, 1e-6, 0], [1e6, 0, 0]], float)
    f = np.array([[0, 1, 2], [3, 0, 9]])
    status, _, _ = face_status(p, f, 1e-12)
    assert status.tolist() == [KEEP, OUT_OF_RANGE]
    f2 = np.array([[0, 1, 2], [3, 0, 1]])               # now it is used: d = 1e6
    status, _, _ = face_status(p, f2, 1e-12)
    assert status[0] == ZERO_AREA                       # 5e-7 < 1e-12 * 1e12


def test_face_status_in_ranges_equals_one_pass():
    # the passes run over ranges on the thread pool; the split changes nothing
    rng = np.random.default_rng(7)
    p = rng.normal(size=(300, 3))
    p[[5, 77]] = np.nan
    f = rng.integers(-3, 305, size=(2000, 3))
    f[:40, 1] = f[:40, 0]
    one = face_status(p, f, 1e-12, chunk=1 << 30)
    for chunk in (1, 37, 512):
        many = face_status(p, f, 1e-12, chunk=chunk)
        for a, b in zip(one, many):
            np.testing.assert_array_equal(a, b)


def test_face_status_adds_the_vertex_normal_sums_of_the_faces_it_keeps():
    from cgrender.geometry.normals import normals_from_sums, sums_shape, vertex_normals
    from cgrender.geometry.primitives import icosphere

    m = icosphere(3)
    p, f = m.positions, m.faces
    for chunk in (None, 100):
        sums = np.zeros(sums_shape(len(f), len(p), chunk))
        status, _, f32 = face_status(p, f, 1e-12, chunk=chunk, sums=sums)
        assert (status == KEEP).all()
        got = normals_from_sums(sums, p, f32)
        np.testing.assert_allclose(got, vertex_normals(p, f), rtol=0, atol=1e-14)
    with pytest.raises(ValueError, match="shape"):
        face_status(p, f, 1e-12, sums=np.zeros((1, len(p) - 1, 4)))


def test_face_status_counts_are_the_bincount_of_its_status():
    rng = np.random.default_rng(3)
    p = rng.normal(size=(80, 3))
    p[4] = np.nan
    p[70:73] = [[0, 0, 0], [1, 0, 0], [2, 1e-13, 0]]    # a sliver
    f = rng.integers(-1, 81, size=(500, 3))
    f[:30, 2] = f[:30, 1]
    f[30:34] = [70, 71, 72]
    for chunk in (None, 1, 33):
        counts = np.zeros(5, np.int64)
        status, _, _ = face_status(p, f, 1e-12, chunk=chunk, counts=counts)
        np.testing.assert_array_equal(counts, np.bincount(status, minlength=5))
        assert (counts > 0).all()                        # every code seen


def test_face_status_rechecks_faces_under_the_bound_with_the_used_box():
    # the finite vertices' box (the bound the face pass uses) is much larger than the
    # used vertices' box: a face under the bound but over the exact threshold is kept,
    # one under both is dropped, whatever the split into ranges
    p = np.array([[0, 0, 0], [1, 0, 0], [0, 1e-6, 0], [0, 1e-13, 0], [1e6, 1e6, 1e6]], float)
    f = np.array([[0, 1, 2], [0, 1, 3]])
    for chunk in (None, 1):
        counts = np.zeros(5, np.int64)
        status, _, _ = face_status(p, f, 1e-12, chunk=chunk, counts=counts)
        assert status.tolist() == [KEEP, ZERO_AREA]
        assert counts.tolist() == [1, 0, 0, 0, 1]
    # coordinates whose box diagonal overflows: the bound is infinite, every face is
    # checked again with the used box (d**2 = 101: threshold 1.01e-10 > 5e-13)
    p2 = np.array([[0, 0, 0], [1, 0, 0], [0, 1e-12, 0], [0, 10, 0], [1e300, 0, 0]], float)
    status, _, _ = face_status(p2, np.array([[0, 1, 2], [0, 1, 3]]), 1e-12)
    assert status.tolist() == [ZERO_AREA, KEEP]
    # the same when the used box itself overflows: the threshold is 0, only area 0 drops
    p3 = p2.copy()
    p3[3] = [-1e300, 0, 0]
    status, _, _ = face_status(p3, np.array([[0, 1, 2], [0, 4, 3], [0, 1, 1]]), 1e-12)
    assert status.tolist() == [KEEP, ZERO_AREA, REPEATED]


def test_cleaning_sums_are_those_of_vertex_normals_bit_for_bit():
    # the same additions in the same order (face_chunk ranges): the same bits
    from cgrender.geometry.normals import normals_from_sums, sums_shape, vertex_normals
    from cgrender.geometry.primitives import icosphere

    m = icosphere(4)
    p, f = m.positions * np.array([1.0, 0.7, 1.3]), m.faces
    sums = np.zeros(sums_shape(len(f), len(p)))
    face_status(p, f, 1e-12, sums=sums)
    np.testing.assert_array_equal(normals_from_sums(sums, p, f), vertex_normals(p, f))


def test_prefetch_changes_nothing_and_takes_any_index():
    from cgrender.core.jit import jit
    from cgrender.core.prefetch import prefetch_row, prefetch_row_write

    @jit
    def add_ahead(a, idx, out):
        for i in range(idx.shape[0]):
            prefetch_row(a, idx[i] + 1000)           # far outside the array: only a hint
            prefetch_row_write(out, idx[i] - 7)
            out[i] = a[idx[i], 0] + a[idx[i], 1]

    a = np.arange(20.0).reshape(10, 2)
    idx = np.array([3, 0, 9, 3], np.int64)
    out = np.zeros(4)
    add_ahead(a, idx, out)
    np.testing.assert_array_equal(out, a[idx].sum(axis=1))


def test_a_cross_product_that_overflows_is_not_a_non_finite_face():
    # the face pass checks the 9 coordinates only when |c| is not finite: finite
    # coordinates whose cross product overflows (|c| = inf) must still pass rule 2, and
    # a NaN or inf coordinate anywhere in a face must fail it
    big = 1e200
    p = np.array([[0, 0, 0], [big, 0, 0], [0, big, 0], [np.inf, 0, 0], [0, np.nan, 0],
                  [1, 0, 0], [0, 1, 0], [0, 0, 0]], float)
    f = np.array([[0, 1, 2],            # |c| = 1e400: inf, finite coordinates
                  [0, 5, 3], [3, 5, 6], [5, 6, 3],      # inf at each corner
                  [4, 5, 6], [5, 4, 6], [5, 6, 4],      # NaN at each corner
                  [7, 5, 6]])
    # (the used box's d**2 overflows too, so rule 3's threshold is 0: see the test above)
    status, finite, _ = face_status(p, f, 1e-12)
    np.testing.assert_array_equal(finite, np.isfinite(p).all(axis=1))
    assert status.tolist() == [KEEP] + [NON_FINITE] * 6 + [KEEP]


def test_every_face_source_reaches_the_face_pass_as_one_type():
    # a binary PLY's strided records pass as they are (no copy); int64 rows (OBJ), int32
    # arrays and a single face are copied into the same type, an index outside [0, n)
    # (even one beyond int32) as -1, so the statuses are those of the faces given
    import numba

    from cgrender.geometry.cleaning import kernel_faces
    f = np.array([[0, 1, 2], [2, 1, 3], [0, 2**33, 1], [-1, 0, 1]])
    rec = np.zeros(len(f), [("n", "u1"), ("v", "<i4", (3,))])
    rec["v"] = np.clip(f, -1, 3)
    view = np.frombuffer(rec.tobytes(), rec.dtype)["v"]
    kinds = [kernel_faces(view, 4), kernel_faces(f, 4), kernel_faces(f.astype(np.int32), 4),
             kernel_faces(f[:1], 4)]
    assert np.shares_memory(kinds[0], view)
    assert len({numba.typeof(k) for k in kinds}) == 1
    assert kinds[1][:4].tolist() == [[0, 1, 2], [2, 1, 3], [0, -1, 1], [-1, 0, 1]]
    assert kinds[3].shape == (2, 3) and kinds[3][0].tolist() == [0, 1, 2]
    p = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], float)
    status, _, out = face_status(p, f, 1e-12)
    assert status.tolist() == [KEEP, KEEP, OUT_OF_RANGE, OUT_OF_RANGE]
    assert out.tolist() == [[0, 1, 2], [2, 1, 3], [-1, -1, -1], [-1, -1, -1]]


def test_contiguous_faces_copies_any_face_array():
    # a PLY's strided read-only records (the compiled copy) and plain arrays (numpy)
    # give the same new C-contiguous int32 rows, sharing no memory with the source
    from cgrender.geometry.cleaning import contiguous_faces
    f = np.random.default_rng(1).integers(0, 1000, size=(4099, 3))
    rec = np.zeros(len(f), [("n", "u1"), ("v", "<i4", (3,))])
    rec["v"] = f
    view = np.frombuffer(rec.tobytes(), rec.dtype)["v"]
    for src in (view, f, f.astype(np.int32), view[:1]):
        out = contiguous_faces(src)
        assert out.dtype == np.int32 and out.flags.c_contiguous and out.flags.writeable
        assert not np.shares_memory(out, src)
        np.testing.assert_array_equal(out, src)
