"""Which faces of a freshly read mesh the loader keeps: compiled passes over face ranges.

:func:`face_status` classifies every face by the first cleaning rule of
:func:`cgrender.geometry.mesh_io.load_mesh` that drops it (the module docstring there
states the rules); the loader then writes its warnings from the counts and removes the
flagged faces with numpy.  A clean million-triangle file costs one pass that gathers
each face's corners and two sequential ones instead of a dozen numpy temporaries of the
mesh's size (0.27 s for 1.3M faces).  Each pass runs over ranges of faces (or vertices)
on the thread pool of :mod:`cgrender.core.parallel`; the status of a face does not
depend on the split (the only reduction, the bounding box, is a min / max).
"""
from __future__ import annotations

import numpy as np

from ..core.jit import band
from ..core.parallel import run_ranges, split
from .normals import add_face, face_chunk, sums_shape, triangle_cross

#: face_status codes, in the order the rules are applied
KEEP, OUT_OF_RANGE, NON_FINITE, REPEATED, ZERO_AREA = 0, 1, 2, 3, 4

def face_status(positions, faces, area_rel, chunk: int | None = None, sums=None):
    """(status (m,) int8, finite (n,) bool, faces32 (m, 3) int32): why each face is
    dropped, which vertices have finite coordinates, and a contiguous copy of the faces
    (-1 in the rows of OUT_OF_RANGE faces, whose indices need not fit in int32).

    positions : (n, 3) float64; faces : (m, 3) int32 or int64, any strides (a view into
    a PLY file's records, say); area_rel : float, the relative area threshold
    (mesh_io.DEGENERATE_AREA_REL); chunk : faces / vertices per range of each pass
    (default: normals.face_chunk of each count); sums : None, or zeros of shape
    ``normals.sums_shape(m, n, chunk)`` into which the same pass adds each face's cross
    product and its length at its corners, as normals.vertex_normals does (every face
    that passes rules 1 and 2: the caller must check that the faces rules 3 and 4 drop
    added nothing, see mesh_io._clean).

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
    status = np.empty(m, np.int8)
    finite = np.empty(n, np.bool_)
    out = np.empty((m, 3), np.int32)
    area = np.empty(m)
    used = np.zeros(n, np.bool_)
    fchunk = face_chunk(m) if chunk is None else chunk
    vchunk = face_chunk(n) if chunk is None else chunk
    vranges = split(n, vchunk)
    franges = split(m, fchunk)
    if sums is None:
        sums = np.zeros((1, 0, 4))
    elif sums.shape != sums_shape(m, n, fchunk) or sums.dtype != np.float64:
        raise ValueError(f"sums must be float64 of shape {sums_shape(m, n, fchunk)}")
    run_ranges(_finite_range, vranges, (positions, finite))
    run_ranges(_corner_range, franges, (positions, faces, finite, status, out, area, used,
                                        sums, fchunk))
    boxes = np.empty((max(len(vranges), 1), 6))
    boxes[:, :3] = np.inf
    boxes[:, 3:] = -np.inf
    run_ranges(_box_range, vranges, (positions, used, boxes, vchunk))
    lo = boxes[:, :3].min(axis=0)
    hi = boxes[:, 3:].max(axis=0)
    ok = hi >= lo
    with np.errstate(over="ignore", invalid="ignore"):     # huge coordinates: d**2 = inf
        diag2 = float(np.sum(np.where(ok, hi - lo, 0.0) ** 2))
    threshold = area_rel * diag2 if np.isfinite(diag2) else 0.0
    run_ranges(_degenerate_range, franges, (status, out, area, threshold))
    return status, finite, out


@band
def _finite_range(v0, v1, positions, finite):
    for v in range(v0, v1):
        finite[v] = (np.isfinite(positions[v, 0]) and np.isfinite(positions[v, 1])
                     and np.isfinite(positions[v, 2]))


@band
def _corner_range(f0, f1, positions, faces, finite, status, out, area, used, sums, chunk):
    """Rules 1 and 2, the int32 copy, the area and which vertices the faces that pass
    rules 1 and 2 use (for the box), gathering each corner once; with sums of n rows,
    the vertex-normal sums of those faces (normals.add_face).  ``used`` is written
    True by several ranges at once, which is harmless: every write stores the same byte."""
    n = positions.shape[0]
    acc = sums[f0 // chunk]
    normals = acc.shape[0] == n
    for i in range(f0, f1):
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
        status[i] = KEEP
        used[a] = True
        used[b] = True
        used[c] = True
        cx, cy, cz = triangle_cross(positions, a, b, c)
        cl = np.sqrt(cx * cx + cy * cy + cz * cz)
        area[i] = 0.5 * cl
        if normals:
            add_face(acc, a, b, c, cx, cy, cz, cl)


@band
def _box_range(v0, v1, positions, used, boxes, chunk):
    """boxes[v0 // chunk] = (lo, hi) of the used vertices of the range."""
    r = v0 // chunk
    for v in range(v0, v1):
        if used[v]:
            for k in range(3):
                x = positions[v, k]
                if x < boxes[r, k]:
                    boxes[r, k] = x
                if x > boxes[r, 3 + k]:
                    boxes[r, 3 + k] = x


@band
def _degenerate_range(f0, f1, status, out, area, threshold):
    for i in range(f0, f1):
        if status[i] != KEEP:
            continue
        a, b, c = out[i, 0], out[i, 1], out[i, 2]
        if a == b or b == c or c == a:
            status[i] = REPEATED
        elif area[i] < threshold or area[i] == 0.0:
            status[i] = ZERO_AREA
