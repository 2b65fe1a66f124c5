"""Which faces of a freshly read mesh the loader keeps: one compiled pass per rule.

:func:`face_status` classifies every face by the first cleaning rule of
:func:`cgrender.geometry.mesh_io.load_mesh` that drops it (the module docstring there
states the rules); the loader then writes its warnings from the counts and removes the
flagged faces with numpy.  A clean million-triangle file costs one pass that gathers
each face's corners and two sequential ones (about 15 ms for 1.3M faces) instead of a
dozen numpy temporaries of the mesh's size (0.27 s).
"""
from __future__ import annotations

import numpy as np

from ..core.jit import jit
from .normals import triangle_cross

#: face_status codes, in the order the rules are applied
KEEP, OUT_OF_RANGE, NON_FINITE, REPEATED, ZERO_AREA = 0, 1, 2, 3, 4


@jit
def face_status(positions, faces, area_rel):
    """(status (m,) int8, finite (n,) bool, faces32 (m, 3) int32): why each face is
    dropped, which vertices have finite coordinates, and a contiguous copy of the faces
    (-1 in the rows of OUT_OF_RANGE faces, whose indices need not fit in int32).

    positions : (n, 3) float64; faces : (m, 3) int32 or int64, any strides (a view into
    a PLY file's records, say); area_rel : float, the relative area threshold
    (mesh_io.DEGENERATE_AREA_REL).

    status = OUT_OF_RANGE if an index is outside [0, n); else NON_FINITE if a vertex has a
    NaN/inf coordinate; else REPEATED if two indices are equal; else ZERO_AREA if
    ``area == 0`` or ``area < area_rel * d**2`` with::

        area = |(p1 - p0) x (p2 - p0)| / 2
        d    = diagonal of the bounding box of the vertices used by faces that passed
               the first two rules

    (a non-finite d**2, from overflow, gives a threshold of 0); else KEEP.
    """
    n = positions.shape[0]
    m = faces.shape[0]
    status = np.zeros(m, np.int8)
    finite = np.empty(n, np.bool_)
    for v in range(n):
        finite[v] = (np.isfinite(positions[v, 0]) and np.isfinite(positions[v, 1])
                     and np.isfinite(positions[v, 2]))
    # one pass over the faces gathers each corner once: rules 1 and 2, the copy, the
    # area, and which vertices the faces that pass rules 1 and 2 use (for the box)
    out = np.empty((m, 3), np.int32)
    area = np.empty(m)
    used = np.zeros(n, np.bool_)
    for i in range(m):
        a, b, c = faces[i, 0], faces[i, 1], faces[i, 2]
        if a < 0 or b < 0 or c < 0 or a >= n or b >= n or c >= n:
            status[i] = OUT_OF_RANGE
            out[i, 0] = -1
            out[i, 1] = -1
            out[i, 2] = -1
            continue
        out[i, 0] = a
        out[i, 1] = b
        out[i, 2] = c
        if not (finite[a] and finite[b] and finite[c]):
            status[i] = NON_FINITE
            continue
        used[a] = True
        used[b] = True
        used[c] = True
        cx, cy, cz = triangle_cross(positions, a, b, c)
        area[i] = 0.5 * np.sqrt(cx * cx + cy * cy + cz * cz)
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for v in range(n):
        if used[v]:
            for k in range(3):
                x = positions[v, k]
                if x < lo[k]:
                    lo[k] = x
                if x > hi[k]:
                    hi[k] = x
    diag2 = 0.0
    for k in range(3):
        if hi[k] >= lo[k]:
            diag2 += (hi[k] - lo[k]) ** 2
    threshold = area_rel * diag2 if np.isfinite(diag2) else 0.0
    for i in range(m):
        if status[i] != KEEP:
            continue
        a, b, c = out[i, 0], out[i, 1], out[i, 2]
        if a == b or b == c or c == a:
            status[i] = REPEATED
        elif area[i] < threshold or area[i] == 0.0:
            status[i] = ZERO_AREA
    return status, finite, out
