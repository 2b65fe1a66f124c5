"""Face and vertex normals of indexed triangle meshes (vectorised numpy).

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

    Cost: one cross product per face and 12 ``np.bincount`` passes over the faces; about
    0.35 s of CPU for 1M faces here (random vertex order; the gathers dominate).
    """
    n = len(positions)
    if len(faces) == 0:
        return np.full((n, 3), FALLBACK_NORMAL)

    cT, fT = _cross_rows(positions, faces)
    clen = np.sqrt(cT[0] ** 2 + cT[1] ** 2 + cT[2] ** 2)
    sumT = np.zeros((3, n))
    total = np.zeros(n)                     # sum of |c| per vertex, the cancellation scale
    for k in range(3):
        for a in range(3):
            sumT[a] += np.bincount(fT[k], weights=cT[a], minlength=n)
        total += np.bincount(fT[k], weights=clen, minlength=n)

    length = np.sqrt(sumT[0] ** 2 + sumT[1] ** 2 + sumT[2] ** 2)
    good = (length > CANCEL_REL * total) & (length > 0.0)
    out = np.ascontiguousarray((sumT / np.where(good, length, 1.0)).T)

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
