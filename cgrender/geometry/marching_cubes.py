"""Marching cubes (Lorensen and Cline 1987): the zero set of a sampled field as a
watertight indexed triangle mesh.

Grid and sign convention
------------------------
``vol[i, j, k]`` is the field at ``origin + step * (i, j, k)`` (samples at the cell
corners).  A corner is *inside* when its value is ``<= level`` (the solid is the closed
set, as scikit-image's marching cubes has it: a sheet of samples exactly at the level
between outside ones is kept, as a surface of zero thickness); the surface separates
inside from outside corners.  On every grid edge whose two corners differ, one vertex
is placed where the linear interpolation of the two values crosses the level,
``p = p0 + t (p1 - p0)``, ``t = (level - f0) / (f1 - f0)``.  A vertex belongs to its
grid edge, so the cells sharing the edge share it: the mesh is indexed and has no cracks.

The case table
--------------
A cell's 8 corners give one of 256 cases, ``case = sum(inside(c) << c)`` with corner
``c = x + 2 y + 4 z`` at offset (x, y, z).  The table is derived here rather than typed
in: on each of the cell's 6 faces the crossing edges are joined into segments (two
crossings: one segment; four, the ambiguous face whose diagonal corners agree: each
inside corner is cut off by its own segment, so inside corners never connect across a
face).  The rule reads only the face's corner signs, so the two cells sharing a face cut
it alike, which is what makes the surface closed.  Every crossing edge lies on two faces,
so the segments form closed loops; each loop is oriented so that its normal points from
the inside corners to the outside ones, then fanned into triangles.

Output: faces counter-clockwise seen from outside (the side where the field is
``> level``), so ``(p1 - p0) x (p2 - p0)`` points outward.
"""
from __future__ import annotations

import numpy as np

_CORNERS = np.array([[c & 1, (c >> 1) & 1, (c >> 2) & 1] for c in range(8)], np.int64)
_CORNER_LIST = _CORNERS.tolist()
#: the 12 cell edges as (corner a, corner b), b = a + one axis bit; edge axis = that bit
_EDGES = [(a, a | bit) for bit in (1, 2, 4) for a in range(8) if not a & bit]
_EDGE_AXIS = np.array([(b - a).bit_length() - 1 for a, b in _EDGES], np.int64)
_EDGE_START = np.array([_CORNERS[a] for a, _ in _EDGES], np.int64)   # (12, 3) offsets


def _faces():
    """The 6 cell faces as their 4 corners in cyclic order."""
    out = []
    for axis in range(3):
        u, v = [a for a in range(3) if a != axis]
        for side in (0, 1):
            cyc = []
            for du, dv in ((0, 0), (1, 0), (1, 1), (0, 1)):
                off = [0, 0, 0]
                off[axis], off[u], off[v] = side, du, dv
                cyc.append(off[0] + 2 * off[1] + 4 * off[2])
            out.append(cyc)
    return out


def _edge_id(a, b):
    return _EDGES.index((min(a, b), max(a, b)))


def _loops(case: int) -> list[list[int]]:
    """The case's iso-polygons as loops of cell edge ids (module docstring)."""
    inside = [(case >> c) & 1 for c in range(8)]
    link: dict[int, list[int]] = {}
    for cyc in _faces():
        sides = [(cyc[i], cyc[(i + 1) % 4]) for i in range(4)]
        crossing = [i for i, (a, b) in enumerate(sides) if inside[a] != inside[b]]
        if len(crossing) == 2:
            pairs = [crossing]
        elif len(crossing) == 4:     # ambiguous face: cut each inside corner off
            pairs = [((i - 1) % 4, i) for i in range(4) if inside[cyc[i]]]
        else:
            pairs = []
        for i, j in pairs:
            e, f = _edge_id(*sides[i]), _edge_id(*sides[j])
            link.setdefault(e, []).append(f)
            link.setdefault(f, []).append(e)
    loops, seen = [], set()
    for start in sorted(link):
        if start in seen:
            continue
        loop, prev, cur = [start], None, start
        seen.add(start)
        while True:
            nxt = [e for e in link[cur] if e != prev]
            nxt = nxt[0] if nxt else link[cur][0]
            if nxt == start:
                break
            loop.append(nxt)
            seen.add(nxt)
            prev, cur = cur, nxt
        loops.append(_oriented(loop, inside))
    return loops


def _oriented(loop: list[int], inside: list[int]) -> list[int]:
    """``loop`` or its reverse, whichever has its (Newell) normal along the edges'
    inside-to-outside directions, with vertices at the edge midpoints (plain Python:
    this runs 256 times at import, where small numpy calls cost more than the maths)."""
    corner = _CORNER_LIST
    mid = [[(corner[a][k] + corner[b][k]) / 2.0 for k in range(3)]
           for a, b in (_EDGES[e] for e in loop)]
    nx = ny = nz = 0.0
    for i in range(len(mid)):
        p, q = mid[i], mid[(i + 1) % len(mid)]
        nx += p[1] * q[2] - p[2] * q[1]
        ny += p[2] * q[0] - p[0] * q[2]
        nz += p[0] * q[1] - p[1] * q[0]
    dot = 0.0
    for e in loop:
        a, b = _EDGES[e]
        s = 1 if inside[a] else -1
        dot += s * (nx * (corner[b][0] - corner[a][0]) + ny * (corner[b][1] - corner[a][1])
                    + nz * (corner[b][2] - corner[a][2]))
    return loop if dot > 0 else loop[::-1]


def _table():
    """TRIS (256, T, 3) int8 cell edge ids (-1 padded) and COUNT (256,) triangles per case."""
    cases = []
    for case in range(256):
        tris = []
        for loop in _loops(case):
            tris += [(loop[0], loop[i], loop[i + 1]) for i in range(1, len(loop) - 1)]
        cases.append(tris)
    most = max(len(t) for t in cases)
    tris = np.full((256, most, 3), -1, np.int8)
    count = np.zeros(256, np.int64)
    for case, t in enumerate(cases):
        count[case] = len(t)
        if t:
            tris[case, : len(t)] = t
    return tris, count


TRIS, COUNT = _table()


def marching_cubes(vol: np.ndarray, level: float = 0.0, step: float = 1.0,
                   origin=(0.0, 0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (n, 3) float64, faces (m, 3) int32) of the ``level`` set of ``vol``
    (nx, ny, nz), sampled at ``origin + step * (i, j, k)`` (module docstring).  Values
    must be finite."""
    f = np.asarray(vol, np.float64) - float(level)
    if f.ndim != 3 or min(f.shape) < 2:
        raise ValueError("marching cubes needs a 3-d grid with at least 2 samples per axis")
    inside = f <= 0.0
    shape = np.array(f.shape)
    # one vertex per crossed grid edge, numbered axis by axis; vid[a * N + sample]
    # is the vertex of the edge along axis a that starts at that sample (-1: not crossed)
    total = int(np.prod(shape))
    vid = np.full(3 * total, -1, np.int64)
    verts, base = [], 0
    for a in range(3):
        lo = [slice(None)] * 3
        hi = [slice(None)] * 3
        lo[a], hi[a] = slice(0, -1), slice(1, None)
        idx = np.nonzero(inside[tuple(lo)] != inside[tuple(hi)])
        f0 = f[tuple(lo)][idx]
        f1 = f[tuple(hi)][idx]
        p = np.stack(idx, axis=1).astype(np.float64)
        p[:, a] += f0 / (f0 - f1)
        verts.append(p)
        vid[a * total + np.ravel_multi_index(idx, f.shape)] = base + np.arange(len(f0))
        base += len(f0)
    # each cell's case from its 8 corners
    n = shape - 1
    case = np.zeros(tuple(n), np.uint8)
    for c, (x, y, z) in enumerate(_CORNERS):
        case |= inside[x: x + n[0], y: y + n[1], z: z + n[2]].astype(np.uint8) << c
    cells = np.nonzero(COUNT[case] > 0)
    cc = case[cells]
    per = COUNT[cc]
    cell = np.repeat(np.stack(cells, axis=1), per, axis=0)           # (m, 3)
    k = np.arange(per.sum()) - np.repeat(np.cumsum(per) - per, per)   # triangle in its cell
    local = TRIS[np.repeat(cc, per), k].astype(np.int64)               # (m, 3) cell edges
    start = cell[:, None, :] + _EDGE_START[local]                     # (m, 3, 3)
    flat = np.ravel_multi_index((start[..., 0], start[..., 1], start[..., 2]), f.shape)
    faces = vid[_EDGE_AXIS[local] * total + flat]
    v = np.concatenate(verts) * float(step) + np.asarray(origin, np.float64)
    return v, np.ascontiguousarray(faces, np.int32)
