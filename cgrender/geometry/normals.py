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

from ..core.jit import jit, jit_inline

#: The normal given to vertices with no non-degenerate adjacent face.
FALLBACK_NORMAL = (0.0, 0.0, 1.0)

#: |sum of cross products| <= CANCEL_REL * sum of |cross products| counts as cancelled.
CANCEL_REL = 1e-12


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

    Cost: one pass of a compiled kernel over the faces (:func:`_vertex_normal_sums`),
    about 15 ms for 1.3M faces here, against 0.21 s for the 12 ``np.bincount`` passes it
    replaced; the numpy fallback search runs only when some vertex needs it.
    """
    n = len(positions)
    if len(faces) == 0:
        return np.full((n, 3), FALLBACK_NORMAL)

    p = np.ascontiguousarray(positions, dtype=np.float64)
    f = np.asarray(faces)
    if f.dtype not in (np.int32, np.int64):
        f = f.astype(np.int64)
    f = np.ascontiguousarray(f.reshape(-1, 3))
    out, good = _vertex_normal_sums(p, f)
    if good.all():
        return out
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


@jit
def _vertex_normal_sums(positions, faces):
    """(normals (n, 3) float64, good (n,) bool): n_v = sum c_f / |sum c_f| where the sum
    does not cancel (``|sum| > CANCEL_REL * sum |c_f|`` and ``|sum| > 0``, good), else
    FALLBACK_NORMAL (the caller fixes those).  Faces with an index outside [0, n) are
    skipped (load_mesh never returns one)."""
    n = positions.shape[0]
    out = np.zeros((n, 3))              # sum of c, normalised in place at the end
    total = np.zeros(n)                 # sum of |c|, the cancellation scale
    for i in range(faces.shape[0]):
        a, b, c = faces[i, 0], faces[i, 1], faces[i, 2]
        if a < 0 or b < 0 or c < 0 or a >= n or b >= n or c >= n:
            continue
        cx, cy, cz = triangle_cross(positions, a, b, c)
        cl = np.sqrt(cx * cx + cy * cy + cz * cz)
        # written out per corner: a loop over (a, b, c) ran 15 % slower
        out[a, 0] += cx
        out[a, 1] += cy
        out[a, 2] += cz
        total[a] += cl
        out[b, 0] += cx
        out[b, 1] += cy
        out[b, 2] += cz
        total[b] += cl
        out[c, 0] += cx
        out[c, 1] += cy
        out[c, 2] += cz
        total[c] += cl
    good = np.empty(n, np.bool_)
    for v in range(n):
        sx, sy, sz = out[v, 0], out[v, 1], out[v, 2]
        length = np.sqrt(sx * sx + sy * sy + sz * sz)
        ok = length > CANCEL_REL * total[v] and length > 0.0
        good[v] = ok
        if ok:
            out[v, 0] = sx / length
            out[v, 1] = sy / length
            out[v, 2] = sz / length
        else:
            out[v, 0] = FALLBACK_NORMAL[0]
            out[v, 1] = FALLBACK_NORMAL[1]
            out[v, 2] = FALLBACK_NORMAL[2]
    return out, good
