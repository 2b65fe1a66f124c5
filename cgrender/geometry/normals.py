"""Face and vertex normals of indexed triangle meshes (numpy; vertex normals in Numba).

Convention: a triangle (p0, p1, p2) is front-facing where its vertices run
counter-clockwise, so its geometric normal is::

    c = (p1 - p0) x (p2 - p0)        area = |c| / 2        n_f = c / |c|

Vertex normals are the area-weighted average of the adjacent face normals, which is the
plain sum of the unnormalised cross products (|c| = 2 area)::

    n_v = normalize( sum_{f adjacent to v} c_f )

When that sum cancels (``|sum| <= 1e-12 * sum |c_f|``, e.g. a vertex shared by two
opposite-facing triangles) the vertex takes the normal of its largest adjacent face; a
vertex with no non-degenerate adjacent face (unreferenced, or only zero-area faces) gets
(0, 0, 1).  Every returned vertex normal is therefore unit length.
"""
from __future__ import annotations

import numpy as np

from ..core.jit import band, jit_inline
from ..core.parallel import run_ranges, split
from ..core.prefetch import prefetch_row_write, prefetch_whole_row

#: The normal given to vertices with no non-degenerate adjacent face.
FALLBACK_NORMAL = (0.0, 0.0, 1.0)

#: |sum of cross products| <= CANCEL_REL * sum of |cross products| counts as cancelled.
CANCEL_REL = 1e-12

#: a mesh of fewer faces than this is summed in one range (a thread pool would not pay);
#: larger ones in 2 ranges, and in 4 from 16 * SPLIT_FACES faces (see :func:`face_chunk`)
SPLIT_FACES = 1 << 18

#: the per-face passes prefetch the vertex rows of the face this many faces ahead
#: (core/prefetch.py): 16-32 ran fastest on the 1.3M-face icosphere, whose faces' corners
#: are ~300k vertices apart
FACES_AHEAD = 32


def face_chunk(m: int) -> int:
    """Faces per range for a pass over m faces on the thread pool: one range below
    SPLIT_FACES, 2 equal ranges up to 16 * SPLIT_FACES (4M), then 4 (a function of m
    only, so a result that depends on the split never depends on the number of threads;
    each range of the vertex-normal sums has its own (n, 4) buffer, so few ranges)."""
    ranges = 1 if m < SPLIT_FACES else 2 if m < 16 * SPLIT_FACES else 4
    return max(-(-m // ranges), 1)


def _cross_rows(positions, faces) -> tuple[np.ndarray, np.ndarray]:
    """(c as (3, m) float64 rows cx, cy, cz; faces as (3, m) intp rows).

    Component rows keep every gather, product and bincount on contiguous memory, which
    is about 25 % faster than (m, 3) columns at a million faces.
    """
    pT = np.ascontiguousarray(np.asarray(positions, dtype=np.float64).T)
    fT = np.ascontiguousarray(np.asarray(faces, dtype=np.intp).reshape(-1, 3).T)
    q0 = pT[:, fT[0]]
    e1 = pT[:, fT[1]] - q0
    e2 = pT[:, fT[2]] - q0
    c = np.empty_like(e1)
    c[0] = e1[1] * e2[2] - e1[2] * e2[1]
    c[1] = e1[2] * e2[0] - e1[0] * e2[2]
    c[2] = e1[0] * e2[1] - e1[1] * e2[0]
    return c, fT


def face_cross(positions, faces) -> np.ndarray:
    """Unnormalised face normals c = (p1 - p0) x (p2 - p0): (m, 3) float64, |c| = 2 * area."""
    return np.ascontiguousarray(_cross_rows(positions, faces)[0].T)


def face_normals(positions, faces) -> tuple[np.ndarray, np.ndarray]:
    """Unit face normals and face areas.

    Parameters
    ----------
    positions : (n, 3) float
    faces : (m, 3) int, counter-clockwise seen from the front

    Returns
    -------
    normals : (m, 3) float64, c / |c| with c = (p1 - p0) x (p2 - p0); (0, 0, 0) for
        zero-area faces
    areas : (m,) float64, |c| / 2
    """
    c = face_cross(positions, faces)
    length = np.sqrt(np.einsum("ij,ij->i", c, c))
    safe = np.where(length > 0.0, length, 1.0)
    return c / safe[:, None], 0.5 * length


def vertex_normals(positions, faces) -> np.ndarray:
    """Area-weighted unit vertex normals, (n, 3) float64 with n = len(positions).

    n_v = normalize(sum of c_f over faces f using v), c_f = (p1 - p0) x (p2 - p0).
    Fallbacks (see the module docstring): largest adjacent face's normal when the sum
    cancels, (0, 0, 1) when there is no non-degenerate adjacent face.

    Cost: one pass of a compiled kernel over the faces (:func:`_vertex_normal_sums`, in
    ranges on the thread pool for a large mesh), against 0.21 s at 1.3M faces for the 12
    ``np.bincount`` passes it replaced; the numpy fallback search runs only when some
    vertex needs it.  A mesh file without normals gets them from its cleaning pass
    instead (mesh_io.MeshData.area_normals).
    """
    n = len(positions)
    if len(faces) == 0:
        return np.full((n, 3), FALLBACK_NORMAL)

    p = np.ascontiguousarray(positions, dtype=np.float64)
    f = np.asarray(faces).reshape(-1, 3)
    return _fix_cancelled(*_vertex_normal_sums(p, f), p, f)


def sums_shape(m: int, n: int, chunk: int | None = None) -> tuple[int, int, int]:
    """Shape of the per-range vertex-normal sums of m faces over n vertices in ranges of
    ``chunk`` faces (default :func:`face_chunk`): (ranges, n, 4)."""
    chunk = face_chunk(m) if chunk is None else chunk
    return (max(-(-m // max(chunk, 1)), 1), n, 4)


def normals_from_sums(sums, positions, faces, out32=None) -> np.ndarray:
    """The unit vertex normals of :func:`vertex_normals` from per-range sums already
    made (the cleaning pass makes them, geometry/cleaning.face_status): the ranges added
    in order, normalised, and the cancelled vertices fixed from ``faces``.

    out32: None, or an (n, 3) float32 C-contiguous array that gets the same normals
    rounded to float32 (``result.astype(np.float32)`` bit for bit) in the same pass, for
    a caller that needs both (scene/build.py: the float32 copy goes to the kernels)."""
    n = sums.shape[1]
    out = np.empty((n, 3))
    good = np.empty(n, np.bool_)
    if out32 is not None and (out32.shape != (n, 3) or out32.dtype != np.float32
                              or not out32.flags.c_contiguous):
        raise ValueError(f"out32 must be C-contiguous float32 of shape {(n, 3)}")
    run_ranges(_normalise_range, split(n, face_chunk(n)),
               (sums, out, good, _NO_OUT32 if out32 is None else out32))
    out = _fix_cancelled(out, good, positions, faces)
    if out32 is not None and not good.all():
        bad = ~good
        out32[bad] = out[bad]
    return out


#: the float32 output _normalise_range writes nothing to (0 rows: the same type as a real one)
_NO_OUT32 = np.zeros((0, 3), np.float32)


def _fix_cancelled(out, good, positions, faces):
    """out with the vertices that are not ``good`` given the normal of their largest
    adjacent face, or FALLBACK_NORMAL (the module docstring's rule)."""
    if good.all():
        return out
    n = len(positions)
    cT, fT = _cross_rows(positions, faces)
    clen = np.sqrt(cT[0] ** 2 + cT[1] ** 2 + cT[2] ** 2)
    bad = np.flatnonzero(~good)
    if len(bad):
        out[bad] = FALLBACK_NORMAL
        # largest adjacent face of each bad vertex: sort its corners by face area and
        # keep the last one per vertex
        is_bad = np.zeros(n, dtype=bool)
        is_bad[bad] = True
        idx = fT.T.ravel()                  # corner k of face i is idx[3 i + k]
        corners = np.flatnonzero(is_bad[idx] & (np.repeat(clen, 3) > 0.0))
        if len(corners):
            verts = idx[corners]
            faces_of = corners // 3
            order = np.lexsort((clen[faces_of], verts))
            verts, faces_of = verts[order], faces_of[order]
            last = np.r_[verts[1:] != verts[:-1], True]
            v, fi = verts[last], faces_of[last]
            out[v] = (cT[:, fi] / clen[fi]).T
    return out


@jit_inline
def triangle_cross(positions, a, b, c):
    """c = (p_b - p_a) x (p_c - p_a) of the triangle (a, b, c) of ``positions`` (n, 3), in
    the positions' dtype: |c| is twice the area, c points along the counter-clockwise
    normal.  Inlined into the per-face loops that need it (cleaning, vertex normals)."""
    ax, ay, az = positions[a, 0], positions[a, 1], positions[a, 2]
    e1x = positions[b, 0] - ax
    e1y = positions[b, 1] - ay
    e1z = positions[b, 2] - az
    e2x = positions[c, 0] - ax
    e2y = positions[c, 1] - ay
    e2z = positions[c, 2] - az
    return e1y * e2z - e1z * e2y, e1z * e2x - e1x * e2z, e1x * e2y - e1y * e2x


def _vertex_normal_sums(positions, faces, chunk: int | None = None):
    """(normals (n, 3) float64, good (n,) bool): n_v = sum c_f / |sum c_f| where the sum
    does not cancel (``|sum| > CANCEL_REL * sum |c_f|`` and ``|sum| > 0``, good), else
    FALLBACK_NORMAL (the caller fixes those).  Faces with an index outside [0, n) are
    skipped (load_mesh never returns one).

    The faces are summed in ranges of ``chunk`` on the thread pool, each range into its
    own (n, 4) rows (sum of c, sum of |c|), which are then added in range order: the
    result depends on ``chunk`` (default :func:`face_chunk`: the order of the
    additions), never on the threads."""
    n = positions.shape[0]
    # one type for every caller (int32 and int64 faces each compiled _sum_range anew)
    faces = np.require(faces, np.int64, ("C", "A", "W"))
    chunk = face_chunk(faces.shape[0]) if chunk is None else chunk
    sums = np.zeros(sums_shape(faces.shape[0], n, chunk))
    run_ranges(_sum_range, split(faces.shape[0], chunk), (positions, faces, sums, chunk))
    out = np.empty((n, 3))
    good = np.empty(n, np.bool_)
    run_ranges(_normalise_range, split(n, face_chunk(n)), (sums, out, good, _NO_OUT32))
    return out, good


@band
def _sum_range(f0, f1, positions, faces, sums, chunk):
    """sums[f0 // chunk, v] += (c_f, |c_f|) for the faces f of the range."""
    n = positions.shape[0]
    acc = sums[f0 // chunk]
    for i in range(f0, f1):
        j = i + FACES_AHEAD
        if j < f1:
            for k in range(3):
                prefetch_whole_row(positions, faces[j, k])
                prefetch_row_write(acc, faces[j, k])
        a, b, c = faces[i, 0], faces[i, 1], faces[i, 2]
        if a < 0 or b < 0 or c < 0 or a >= n or b >= n or c >= n:
            continue
        cx, cy, cz = triangle_cross(positions, a, b, c)
        add_face(acc, a, b, c, cx, cy, cz, np.sqrt(cx * cx + cy * cy + cz * cz))


@jit_inline
def add_face(acc, a, b, c, cx, cy, cz, cl):
    """acc[v] += (cx, cy, cz, cl) at the corners v = a, b, c of one face (acc (n, 4)):
    the vertex-normal sums, inlined into the per-face loops that make them (here and in
    the cleaning pass)."""
    # written out per corner: a loop over (a, b, c) ran 15 % slower
    acc[a, 0] += cx
    acc[a, 1] += cy
    acc[a, 2] += cz
    acc[a, 3] += cl
    acc[b, 0] += cx
    acc[b, 1] += cy
    acc[b, 2] += cz
    acc[b, 3] += cl
    acc[c, 0] += cx
    acc[c, 1] += cy
    acc[c, 2] += cz
    acc[c, 3] += cl


@band
def _normalise_range(v0, v1, sums, out, good, out32):
    """The ranges' sums added in order, then normalised (or FALLBACK_NORMAL, not good),
    into out and, when it has rows, rounded to float32 into out32."""
    also32 = out32.shape[0] == out.shape[0]
    for v in range(v0, v1):
        sx, sy, sz, total = sums[0, v, 0], sums[0, v, 1], sums[0, v, 2], sums[0, v, 3]
        for r in range(1, sums.shape[0]):
            sx += sums[r, v, 0]
            sy += sums[r, v, 1]
            sz += sums[r, v, 2]
            total += sums[r, v, 3]
        length = np.sqrt(sx * sx + sy * sy + sz * sz)
        ok = length > CANCEL_REL * total and length > 0.0
        good[v] = ok
        if ok:
            nx, ny, nz = sx / length, sy / length, sz / length
        else:
            nx, ny, nz = FALLBACK_NORMAL
        out[v, 0] = nx
        out[v, 1] = ny
        out[v, 2] = nz
        if also32:
            out32[v, 0] = nx
            out32[v, 1] = ny
            out32[v, 2] = nz
