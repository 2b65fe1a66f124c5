"""Which faces of a freshly read mesh the loader keeps: compiled passes over face ranges.

:func:`face_status` classifies every face by the first cleaning rule of
:func:`cgrender.geometry.mesh_io.load_mesh` that drops it (the module docstring there
states the rules); the loader then writes its warnings from the counts and removes the
flagged faces with numpy.  A clean mesh costs one sequential pass over the vertices and
one over the faces, which gathers each face's corners once (instead of a dozen numpy
temporaries of the mesh's size: 0.27 s for 1.3M faces); only a mesh with near-degenerate
faces pays a third, short one.  Each pass runs over ranges of faces (or vertices) on the
thread pool of :mod:`cgrender.core.parallel`; the status of a face does not depend on
the split (the only reductions, bounding boxes and counts, are min / max and sums of
integers).

Rule 3's threshold needs the bounding box of the vertices the surviving faces use,
which is known only after the face pass.  The face pass therefore compares each area
with an upper bound of the threshold, from the box of all finite vertices (a superset:
the box, its diagonal and the threshold can only be larger), and marks the faces below
it ZERO_AREA provisionally; when there are any, the exact box is made and those faces
alone are compared again (:func:`_recheck_range`).
"""
from __future__ import annotations

import numpy as np

from ..core.jit import band
from ..core.parallel import run_ranges, split
from ..core.prefetch import prefetch_row_write, prefetch_whole_row
from .normals import FACES_AHEAD, add_face, face_chunk, sums_shape, triangle_cross

#: face_status codes, in the order the rules are applied
KEEP, OUT_OF_RANGE, NON_FINITE, REPEATED, ZERO_AREA = 0, 1, 2, 3, 4


def face_status(positions, faces, area_rel, chunk: int | None = None, sums=None,
                counts=None):
    """(status (m,) int8, finite (n,) bool, faces32 (m, 3) int32): why each face is
    dropped, which vertices have finite coordinates, and a contiguous copy of the faces
    (-1 in the rows of OUT_OF_RANGE faces, whose indices need not fit in int32).

    positions : (n, 3) float64; faces : (m, 3) of any integer type and strides (a view into
    a PLY file's records, say); area_rel : float, the relative area threshold
    (mesh_io.DEGENERATE_AREA_REL); chunk : faces / vertices per range of each pass
    (default: normals.face_chunk of each count); sums : None, or zeros of shape
    ``normals.sums_shape(m, n, chunk)`` into which the same pass adds each face's cross
    product and its length at its corners, as normals.vertex_normals does (every face
    that passes rules 1 and 2: the caller must check that the faces rules 3 and 4 drop
    added nothing, see mesh_io._clean); counts : None, or a (5,) int64 array that gets the
    number of faces of each status code (``np.bincount(status, minlength=5)``).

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
    # one type for every caller (each compiled _face_range anew: 0.8-3 s of compile per
    # variant, four in a test run), the one a binary PLY's records already have
    faces = kernel_faces(faces, n)
    status = np.empty(m, np.int8)
    finite = np.empty(n, np.bool_)
    out = np.empty((m, 3), np.int32)
    fchunk = face_chunk(m) if chunk is None else chunk
    vchunk = face_chunk(n) if chunk is None else chunk
    vranges = split(n, vchunk)
    franges = split(m, fchunk)
    if sums is None:
        sums = np.zeros((1, 0, 4))
    elif sums.shape != sums_shape(m, n, fchunk) or sums.dtype != np.float64:
        raise ValueError(f"sums must be float64 of shape {sums_shape(m, n, fchunk)}")
    boxes = _empty_boxes(len(vranges))
    run_ranges(_finite_range, vranges, (positions, finite, boxes, vchunk))
    # the finite vertices' box holds the used vertices' box: its threshold is an upper bound
    # (inf when its diagonal overflows, where the exact one may still be finite)
    upper = _threshold(boxes, area_rel, np.inf)
    tally = np.zeros((max(len(franges), 1), 5), np.int64)     # status counts per range
    run_ranges(_face_range, franges, (positions, faces, status, out, sums, fchunk, upper,
                                      tally))
    if tally[:, ZERO_AREA].sum():
        used = np.zeros(n, np.bool_)
        run_ranges(_used_range, franges, (status, out, used))
        boxes = _empty_boxes(len(vranges))
        run_ranges(_box_range, vranges, (positions, used, boxes, vchunk))
        threshold = _threshold(boxes, area_rel, 0.0)
        if threshold < upper:
            run_ranges(_recheck_range, franges, (positions, status, out, threshold, tally,
                                                 fchunk))
    if counts is not None:
        counts[:] = tally.sum(axis=0)
    return status, finite, out


def kernel_faces(faces, n: int) -> np.ndarray:
    """``faces`` as the one type the face pass is compiled for: a read-only int32 array of
    layout 'A' (strided), (max(m, 2), 3), whose first m rows are the m faces.

    A binary PLY's triangles (a strided int32 view into the file's records, as read by
    geometry/ply.py) and any other strided native int32 rows pass as they are.  Anything
    else is copied into the first 3 columns of an int32 (max(m, 2), 4) buffer (2 rows at
    least: a (1, 3) view would count as contiguous), with every index outside [0, n) as
    -1, which is outside too: OUT_OF_RANGE is unchanged, and the indices kept fit int32
    (the loader refuses n >= 2**31).  Copying the PLY records into int64 rows instead,
    for one type, cost 20-60 ms of CPU at 1.3M triangles (31 MB of new memory)."""
    f = np.asarray(faces)
    if f.ndim != 2:
        f = f.reshape(-1, 3)
    m = f.shape[0]
    if (f.dtype == np.int32 and m >= 2 and not f.flags.c_contiguous
            and not f.flags.f_contiguous):
        if f.flags.writeable:
            f = f.view()
            f.flags.writeable = False
        return f
    buf = np.empty((max(m, 2), 4), np.int32)
    out = buf[:, :3]
    out[m:] = -1                            # padding rows: never read
    if m:
        if f.dtype == np.int32:
            out[:m] = f
        else:
            if not np.issubdtype(f.dtype, np.integer):
                f = f.astype(np.int64)
            out[:m] = np.where((f >= 0) & (f < n), f, -1)
    out.flags.writeable = False
    return out


def contiguous_faces(faces) -> np.ndarray:
    """A new C-contiguous int32 copy of the (m, 3) int32 ``faces``.  A strided read-only
    view (a binary PLY's records, kernel_faces' type, as scene/build.py's file cache may
    keep them) is copied by a compiled pass over ranges on the thread pool: numpy's copy
    of 13-byte strided rows took 8.6 ms of CPU at 1.3M faces, a contiguous one 1.5 ms."""
    f = np.asarray(faces)
    m = f.shape[0]
    if (f.ndim != 2 or f.dtype != np.int32 or f.flags.writeable or m < 2
            or f.flags.c_contiguous or f.flags.f_contiguous):
        return np.array(f, np.int32, order="C")
    out = np.empty((m, 3), np.int32)
    run_ranges(_copy_range, split(m, face_chunk(m)), (f, out))
    return out


@band
def _copy_range(f0, f1, faces, out):
    """out[i] = faces[i] for the faces of the range."""
    for i in range(f0, f1):
        out[i, 0] = faces[i, 0]
        out[i, 1] = faces[i, 1]
        out[i, 2] = faces[i, 2]


def _empty_boxes(k: int) -> np.ndarray:
    """k rows of (lo xyz, hi xyz) that hold nothing yet: lo = +inf, hi = -inf."""
    boxes = np.empty((max(k, 1), 6))
    boxes[:, :3] = np.inf
    boxes[:, 3:] = -np.inf
    return boxes


def _threshold(boxes, area_rel: float, overflow: float) -> float:
    """area_rel * d**2 of the union of the boxes (d = 0 for an empty one), or
    ``overflow`` when d**2 is not finite."""
    lo = boxes[:, :3].min(axis=0)
    hi = boxes[:, 3:].max(axis=0)
    ok = hi >= lo
    with np.errstate(over="ignore", invalid="ignore"):     # huge coordinates: d**2 = inf
        diag2 = float(np.sum(np.where(ok, hi - lo, 0.0) ** 2))
    return area_rel * diag2 if np.isfinite(diag2) else overflow


@band
def _finite_range(v0, v1, positions, finite, boxes, chunk):
    """finite[v] for the range, and boxes[v0 // chunk] = (lo, hi) of its finite vertices.
    Kept in local variables, without a branch per vertex (a non-finite vertex widens
    the box by +inf / -inf from both sides, which min / max ignore): 3x faster than
    comparing with the boxes row in memory under a test of ``finite``."""
    lox = loy = loz = np.inf
    hix = hiy = hiz = -np.inf
    for v in range(v0, v1):
        x, y, z = positions[v, 0], positions[v, 1], positions[v, 2]
        ok = np.isfinite(x) & np.isfinite(y) & np.isfinite(z)
        finite[v] = ok
        lo_x, lo_y, lo_z = (x, y, z) if ok else (np.inf, np.inf, np.inf)
        hi_x, hi_y, hi_z = (x, y, z) if ok else (-np.inf, -np.inf, -np.inf)
        lox = lo_x if lo_x < lox else lox
        loy = lo_y if lo_y < loy else loy
        loz = lo_z if lo_z < loz else loz
        hix = hi_x if hi_x > hix else hix
        hiy = hi_y if hi_y > hiy else hiy
        hiz = hi_z if hi_z > hiz else hiz
    r = v0 // chunk
    boxes[r, 0] = min(boxes[r, 0], lox)
    boxes[r, 1] = min(boxes[r, 1], loy)
    boxes[r, 2] = min(boxes[r, 2], loz)
    boxes[r, 3] = max(boxes[r, 3], hix)
    boxes[r, 4] = max(boxes[r, 4], hiy)
    boxes[r, 5] = max(boxes[r, 5], hiz)


@band
def _face_range(f0, f1, positions, faces, status, out, sums, chunk, upper, tally):
    """Rules 1-3 with the upper bound ``upper`` of rule 3's threshold (faces under it are
    ZERO_AREA for now), the count of each status in tally[f0 // chunk], the int32 copy,
    and with sums of n rows the vertex-normal sums of the faces that pass rules 1 and 2
    (normals.add_face), gathering each corner once.
    A face is NON_FINITE when one of its 9 coordinates is, which is rule 2 (a vertex is
    finite when its 3 are).  The rows the face FACES_AHEAD further on reads are
    prefetched (core/prefetch.py; both cache lines of a position row that straddles
    two: 7 % of the pass, against one prefetch per row)."""
    n = positions.shape[0]
    r = f0 // chunk
    acc = sums[r]
    normals = acc.shape[0] == n
    n_out = n_nonfinite = n_repeated = n_small = 0
    for i in range(f0, f1):
        j = i + FACES_AHEAD
        if j < f1:
            for k in range(3):
                v = faces[j, k]
                prefetch_whole_row(positions, v)
                if normals:
                    prefetch_row_write(acc, v)
        a, b, c = faces[i, 0], faces[i, 1], faces[i, 2]
        if a < 0 or b < 0 or c < 0 or a >= n or b >= n or c >= n:
            status[i] = OUT_OF_RANGE
            n_out += 1
            out[i, 0] = -1
            out[i, 1] = -1
            out[i, 2] = -1
            continue
        out[i, 0] = a
        out[i, 1] = b
        out[i, 2] = c
        cx, cy, cz = triangle_cross(positions, a, b, c)
        c2 = cx * cx + cy * cy + cz * cz
        cl = np.sqrt(c2)
        # a NaN/inf coordinate makes |c|**2 NaN/inf (sums and products of a non-finite
        # value never give a finite one), so a finite one needs no check of the 9 (it is
        # finite where |c| is; testing it, not |c|, leaves the square root off the path
        # of the branch: 5 % of the pass)
        if not np.isfinite(c2) and not (
                np.isfinite(positions[a, 0]) and np.isfinite(positions[a, 1])
                and np.isfinite(positions[a, 2]) and np.isfinite(positions[b, 0])
                and np.isfinite(positions[b, 1]) and np.isfinite(positions[b, 2])
                and np.isfinite(positions[c, 0]) and np.isfinite(positions[c, 1])
                and np.isfinite(positions[c, 2])):
            status[i] = NON_FINITE
            n_nonfinite += 1
            continue
        if normals:
            add_face(acc, a, b, c, cx, cy, cz, cl)
        if a == b or b == c or c == a:
            status[i] = REPEATED
            n_repeated += 1
        else:
            area = 0.5 * cl
            if area < upper or area == 0.0:
                status[i] = ZERO_AREA
                n_small += 1
            else:
                status[i] = KEEP
    tally[r, OUT_OF_RANGE] = n_out
    tally[r, NON_FINITE] = n_nonfinite
    tally[r, REPEATED] = n_repeated
    tally[r, ZERO_AREA] = n_small
    tally[r, KEEP] = (f1 - f0) - n_out - n_nonfinite - n_repeated - n_small


@band
def _used_range(f0, f1, status, out, used):
    """used[v] = True for the corners v of the faces that passed rules 1 and 2 (only
    needed for the exact box).  Written True by several ranges at once, which is
    harmless: every write stores the same byte."""
    for i in range(f0, f1):
        s = status[i]
        if s != OUT_OF_RANGE and s != NON_FINITE:
            used[out[i, 0]] = True
            used[out[i, 1]] = True
            used[out[i, 2]] = True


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
def _recheck_range(f0, f1, positions, status, out, threshold, tally, chunk):
    """The provisional ZERO_AREA faces compared with the exact threshold: KEEP unless
    ``area < threshold or area == 0`` (the area made again as _face_range made it); the
    range's tally row follows."""
    r = f0 // chunk
    for i in range(f0, f1):
        if status[i] != ZERO_AREA:
            continue
        cx, cy, cz = triangle_cross(positions, out[i, 0], out[i, 1], out[i, 2])
        area = 0.5 * np.sqrt(cx * cx + cy * cy + cz * cz)
        if not (area < threshold or area == 0.0):
            status[i] = KEEP
            tally[r, ZERO_AREA] -= 1
            tally[r, KEEP] += 1
