"""Tensor-product Bezier patches: evaluation, derivatives, normals, tessellation, patch files.

A patch of degree (n, m) has a control grid ``P`` of shape (n+1, m+1, 3); ``u`` runs along
the first grid axis and ``v`` along the second::

    S(u, v) = sum_{i=0}^{n} sum_{j=0}^{m} B_i^n(u) B_j^m(v) P_ij
    S_u     = n sum_i sum_j B_i^{n-1}(u) B_j^m(v) (P_{i+1,j} - P_ij)      (S_v likewise)
    N(u, v) = normalize(S_u x S_v)

so the front of a patch is the side S_u x S_v points to, and :func:`tessellate` winds
its triangles counter-clockwise seen from there.  Parameters ``u, v`` are scalars or (k,)
arrays (broadcast against each other) and results are (k, 3) float64.

Degenerate points.  Where a boundary row of the grid collapses to a point (the Utah
teapot's lid knob and bottom centre: P_0j equal for all j) S_v = 0 along that edge and
S_u x S_v = 0: the normal there is the *limit* of N approached from the patch interior.
With (du, dv) the direction from (u, v) towards the patch centre (1/2, 1/2), the first
order Taylor term of the cross product is::

    d(S_u x S_v) = du (S_uu x S_v + S_u x S_uv) + dv (S_uv x S_v + S_u x S_vv)

which on a collapsed edge u = 0 is du (S_u x S_uv): the limit direction.  If that
vanishes too (a point where both S_u and S_v vanish to higher order) the normal is
S_u x S_v at the point moved towards the centre by h = 1e-6, 1e-4, 1e-2 in turn;
a patch that is degenerate everywhere (all control points in a line) gets (0, 0, 1).
A sample is degenerate when |S_u x S_v| <= 1e-10 L^2 (L = the control grid's largest
extent).  So :func:`normals` never returns NaN.

Patch files (:func:`read_patches`): Newell's teapot format (a patch count, 16 1-based
comma-separated control-point indices per bicubic patch, a vertex count, one x,y,z per
line) and the "BPT" format of any degree (a patch count, then per patch a line "n m" and
(n+1)(m+1) lines "x y z", row by row along u).  Format errors raise MeshError at the
file's line and column.
"""
from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from ..errors import Location, MeshError
from .bezier import bernstein_basis

__all__ = ["evaluate", "derivatives", "partials", "normals", "evaluate_grid", "tessellate",
           "tessellate_patches", "weld", "read_patches", "DEGENERATE_REL"]

#: |S_u x S_v| <= DEGENERATE_REL * L^2 marks a degenerate sample (see the module docstring).
DEGENERATE_REL = 1e-10

#: Vertices of a multi-patch tessellation closer than WELD_REL * L (L = the largest
#: extent of all control points) are one vertex.
WELD_REL = 1e-7


def _grid(grid) -> np.ndarray:
    g = np.asarray(grid, dtype=np.float64)
    if g.ndim != 3 or g.shape[0] < 2 or g.shape[1] < 2 or g.shape[2] != 3:
        raise ValueError("a control grid must be (n+1, m+1, 3) with n, m >= 1, "
                         f"got shape {g.shape}")
    return g


def _uv(u, v) -> tuple[np.ndarray, np.ndarray]:
    u = np.asarray(u, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    if u.ndim > 1 or v.ndim > 1:
        raise ValueError("u and v must be scalars or (k,) arrays")
    u, v = np.broadcast_arrays(u.reshape(-1), v.reshape(-1))
    return u, v


def _extent(g: np.ndarray) -> float:
    pts = g.reshape(-1, 3)
    e = float((pts.max(axis=0) - pts.min(axis=0)).max())
    return e if e > 0.0 else 1.0


def _diff_grid(g: np.ndarray, a: int, b: int) -> np.ndarray:
    """Control grid of d^(a+b) S / du^a dv^b (degree (n - a, m - b)); zeros past the degree."""
    for axis, times in ((0, a), (1, b)):
        for _ in range(times):
            n = g.shape[axis] - 1
            if n == 0:
                shape = list(g.shape)
                shape[axis] = 1
                return np.zeros(shape)
            g = n * np.diff(g, axis=axis)
    return g


def _eval(g: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Tensor-product de Casteljau: reduce along u (first axis), then along v."""
    tu = u[:, None, None, None]
    level = np.broadcast_to(g, (u.shape[0],) + g.shape)
    for _ in range(g.shape[0] - 1):
        level = (1.0 - tu) * level[:, :-1] + tu * level[:, 1:]
    level = level[:, 0]                                   # (k, m+1, 3)
    tv = v[:, None, None]
    for _ in range(g.shape[1] - 1):
        level = (1.0 - tv) * level[:, :-1] + tv * level[:, 1:]
    return np.ascontiguousarray(level[:, 0])


def evaluate(grid, u, v) -> np.ndarray:
    """S(u, v) by tensor-product de Casteljau: (k, 3) float64."""
    g = _grid(grid)
    u, v = _uv(u, v)
    return _eval(g, u, v)


def derivatives(grid, u, v, du: int = 1, dv: int = 0) -> np.ndarray:
    """The partial derivative d^(du+dv) S / du^du dv^dv at (u, v): (k, 3) float64."""
    if du < 0 or dv < 0:
        raise ValueError("derivative orders must be >= 0")
    g = _grid(grid)
    u, v = _uv(u, v)
    return _eval(_diff_grid(g, du, dv), u, v)


def partials(grid, u, v) -> tuple[np.ndarray, np.ndarray]:
    """(S_u, S_v) at (u, v), each (k, 3) float64."""
    g = _grid(grid)
    u, v = _uv(u, v)
    return _eval(_diff_grid(g, 1, 0), u, v), _eval(_diff_grid(g, 0, 1), u, v)


def _unit_or_none(c: np.ndarray, floor: float) -> tuple[np.ndarray, np.ndarray]:
    n = np.linalg.norm(c, axis=1)
    ok = n > floor
    out = c / np.where(ok, n, 1.0)[:, None]
    return out, ok


def normals(grid, u, v) -> np.ndarray:
    """Unit normals normalize(S_u x S_v), (k, 3) float64, with the degenerate-point rule
    of the module docstring (never NaN)."""
    g = _grid(grid)
    u, v = _uv(u, v)
    floor = DEGENERATE_REL * _extent(g) ** 2
    su, sv = _eval(_diff_grid(g, 1, 0), u, v), _eval(_diff_grid(g, 0, 1), u, v)
    out, ok = _unit_or_none(np.cross(su, sv), floor)
    if ok.all():
        return out
    bad = np.flatnonzero(~ok)
    ub, vb = u[bad], v[bad]
    dir_u, dir_v = 0.5 - ub, 0.5 - vb
    # first-order limit towards the patch centre
    suu = _eval(_diff_grid(g, 2, 0), ub, vb)
    svv = _eval(_diff_grid(g, 0, 2), ub, vb)
    suv = _eval(_diff_grid(g, 1, 1), ub, vb)
    sub, svb = su[bad], sv[bad]
    c1 = (dir_u[:, None] * (np.cross(suu, svb) + np.cross(sub, suv))
          + dir_v[:, None] * (np.cross(suv, svb) + np.cross(sub, svv)))
    n1, ok1 = _unit_or_none(c1, floor * 1e-6)
    out[bad[ok1]] = n1[ok1]
    rest = bad[~ok1]
    for h in (1e-6, 1e-4, 1e-2):
        if rest.size == 0:
            break
        uh = u[rest] + h * (0.5 - u[rest])
        vh = v[rest] + h * (0.5 - v[rest])
        c = np.cross(_eval(_diff_grid(g, 1, 0), uh, vh), _eval(_diff_grid(g, 0, 1), uh, vh))
        nh, okh = _unit_or_none(c, floor * h * h)
        out[rest[okh]] = nh[okh]
        rest = rest[~okh]
    out[rest] = (0.0, 0.0, 1.0)
    return out


def evaluate_grid(grid, us, vs) -> np.ndarray:
    """S on the parameter lattice us x vs: (len(us), len(vs), 3), from Bernstein basis
    matrices (one matrix product per coordinate, for tessellation)."""
    g = _grid(grid)
    bu = bernstein_basis(g.shape[0] - 1, us)
    bv = bernstein_basis(g.shape[1] - 1, vs)
    return np.einsum("ai,ijd,bj->abd", bu, g, bv)


def _resolution(resolution) -> tuple[int, int]:
    r = np.atleast_1d(np.asarray(resolution))
    if r.shape not in ((1,), (2,)) or not np.issubdtype(r.dtype, np.integer) or (r < 1).any():
        raise ValueError(f"resolution must be an int >= 1 or two of them, got {resolution!r}")
    return (int(r[0]), int(r[-1]))


def _lattice(ru: int, rv: int):
    us = np.linspace(0.0, 1.0, ru + 1)
    vs = np.linspace(0.0, 1.0, rv + 1)
    uu, vv = np.meshgrid(us, vs, indexing="ij")
    return us, vs, uu.reshape(-1), vv.reshape(-1)


def _lattice_faces(ru: int, rv: int) -> np.ndarray:
    """Two triangles per lattice cell, vertex (i, j) = i (rv + 1) + j, CCW about S_u x S_v."""
    i, j = np.meshgrid(np.arange(ru), np.arange(rv), indexing="ij")
    a = i * (rv + 1) + j              # (u_i, v_j)
    b = a + (rv + 1)                  # (u_i+1, v_j)
    c = b + 1                         # (u_i+1, v_j+1)
    d = a + 1                         # (u_i, v_j+1)
    return np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3),
                           np.stack([a, c, d], -1).reshape(-1, 3)]).astype(np.int32)


def _drop_degenerate(vertices: np.ndarray, faces: np.ndarray, tol: float) -> np.ndarray:
    """Faces without a pair of corners closer than tol (the slivers of a collapsed edge)."""
    p = vertices[faces]
    d01 = np.linalg.norm(p[:, 0] - p[:, 1], axis=1)
    d12 = np.linalg.norm(p[:, 1] - p[:, 2], axis=1)
    d20 = np.linalg.norm(p[:, 2] - p[:, 0], axis=1)
    keep = (d01 > tol) & (d12 > tol) & (d20 > tol)
    return np.ascontiguousarray(faces[keep])


def tessellate(grid, resolution=16) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Triangulate one patch on a regular (u, v) lattice.

    resolution : int or (ru, rv), cells along u and v.
    Returns vertices ((ru+1)(rv+1), 3) float64 with vertex i (rv+1) + j = S(i/ru, j/rv),
    faces (F, 3) int32 counter-clockwise about S_u x S_v (each cell (a, b, c), (a, c, d)
    with a = (i, j), b = (i+1, j), c = (i+1, j+1), d = (i, j+1)), and uvs (V, 2) = (u, v).
    Triangles with two corners at one point (within WELD_REL L, on a collapsed edge)
    are left out; the lattice itself is kept whole, so uvs stay regular.
    """
    g = _grid(grid)
    ru, rv = _resolution(resolution)
    us, vs, uu, vv = _lattice(ru, rv)
    verts = evaluate_grid(g, us, vs).reshape(-1, 3)
    faces = _drop_degenerate(verts, _lattice_faces(ru, rv), WELD_REL * _extent(g))
    return verts, faces, np.stack([uu, vv], -1)


# ---------------------------------------------------------------- multi-patch objects

def weld(vertices, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """(representatives (w,) int, inverse (V,) int): vertices snapped to a lattice of
    spacing ``tol`` and merged per lattice cell (the first vertex of a cell represents
    it).  Points a rounding error apart share a cell unless they straddle a cell face,
    which for errors of ~1e-16 L and tol = 1e-7 L happens with probability ~1e-9."""
    key = np.round(np.asarray(vertices, np.float64) / tol).astype(np.int64)
    n = key.shape[0]
    if n == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    # lexsort (stable) + run starts: the rows of one cell are consecutive, lowest index first
    order = np.lexsort((np.arange(n), key[:, 2], key[:, 1], key[:, 0]))
    k = key[order]
    start = np.ones(n, bool)
    start[1:] = (k[1:] != k[:-1]).any(axis=1)
    cell = np.cumsum(start) - 1
    first = order[start]
    inverse = np.empty(n, np.int64)
    inverse[order] = cell
    by_first = np.argsort(first)          # number the cells in order of first appearance
    rank = np.empty_like(by_first)
    rank[by_first] = np.arange(by_first.size)
    return first[by_first], rank[inverse]


def _orient(faces_per_patch, n_vertices: int) -> np.ndarray:
    """Flip flags (P,) bool making the winding consistent across shared edges.

    Two patches sharing an edge agree when they traverse it in opposite directions.
    Patches are visited breadth first from the lowest index of each connected group
    (patches linked by shared edges), and every neighbour is flipped as needed.  A group
    that cannot be made consistent (a Moebius-like band) keeps the first assignment met.
    Returns (flip (P,) bool, group (P,) int: the lowest patch index of each group).
    """
    edges, pid = [], []
    for p, f in enumerate(faces_per_patch):
        e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]).astype(np.int64)
        edges.append(e)
        pid.append(np.full(e.shape[0], p, np.int64))
    adjacency = [[] for _ in faces_per_patch]
    if edges:
        e = np.concatenate(edges)
        pid = np.concatenate(pid)
        lo, hi = e.min(axis=1), e.max(axis=1)
        forward = e[:, 0] < e[:, 1]
        order = np.lexsort((pid, hi, lo))
        lo, hi, forward, pid = lo[order], hi[order], forward[order], pid[order]
        # consecutive entries for one undirected edge from two different patches
        pair = (lo[1:] == lo[:-1]) & (hi[1:] == hi[:-1]) & (pid[1:] != pid[:-1])
        k = np.flatnonzero(pair)
        links = np.unique(np.stack([pid[k], pid[k + 1],
                                    (forward[k] == forward[k + 1]).astype(np.int64)], -1), axis=0)
        for p, q, conflict in links.tolist():
            adjacency[p].append((q, bool(conflict)))
            adjacency[q].append((p, bool(conflict)))
    flip = np.zeros(len(faces_per_patch), bool)
    group = np.full(len(faces_per_patch), -1)
    for start in range(len(faces_per_patch)):
        if group[start] >= 0:
            continue
        group[start] = start
        queue = [start]
        while queue:
            p = queue.pop(0)
            for q, conflict in adjacency[p]:
                if group[q] < 0:
                    group[q] = start
                    flip[q] = flip[p] ^ conflict
                    queue.append(q)
    return flip, group


def _outward(vertices, faces_per_patch, flip, group) -> np.ndarray:
    """Flip whole groups so that their capped signed volume is positive.

    For a group of consistently wound patches the signed volume is
    V = 1/6 sum_f (p0 - c) . ((p1 - c) x (p2 - c)) with c the mean of the group's boundary
    vertices (its vertex mean when it is closed): that is the volume of the surface
    closed by triangle fans from c over its open boundary loops (the fans contribute
    zero), so an outward-facing group has V > 0 whether or not it is closed.
    """
    flip = flip.copy()
    for g in np.unique(group):
        members = np.flatnonzero(group == g)
        faces = np.concatenate([faces_per_patch[k][:, ::-1] if flip[k] else faces_per_patch[k]
                                for k in members])
        if faces.size == 0:
            continue
        e = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
        code = e[:, 0].astype(np.int64) * (int(e.max()) + 1) + e[:, 1]
        uniq, count = np.unique(code, return_counts=True)
        once = uniq[count == 1]
        base = int(e.max()) + 1
        boundary = np.unique(np.concatenate([once // base, once % base]))
        c = (vertices[boundary].mean(axis=0) if boundary.size
             else vertices[np.unique(faces)].mean(axis=0))
        p = vertices[faces] - c
        volume = np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum() / 6.0
        if volume < 0.0:
            flip[members] = ~flip[members]
    return flip


def tessellate_patches(patches, resolution=16, orient: bool = True, crease_angle: float = 60.0):
    """Tessellate several patches into one welded mesh.

    patches : sequence of (n_k+1, m_k+1, 3) control grids (degrees may differ).
    Returns (vertices (V, 3), faces (F, 3) int32, normals (V, 3) unit, uvs (V, 2),
    patch_of_face (F,) int32).

    Vertices closer than WELD_REL L are merged (:func:`weld`), so patches that share
    boundary control points share boundary vertices and the mesh has no cracks there;
    triangles that collapse are dropped.  A welded vertex's normal is the normalised sum
    of the analytic unit normals (:func:`normals`) every patch gives it, so shading is
    smooth across seams (and the same on both sides); its uv is that of the first patch
    that emitted it.  Samples at one position whose normals differ by more than
    ``crease_angle`` degrees stay separate vertices (a crease, or two surfaces that only
    touch), each with its own normal.

    With ``orient`` (default) a patch whose winding disagrees with a neighbour's across a
    shared edge is flipped (faces reversed, normals negated; see :func:`_orient`), and
    then every group of edge-connected patches is turned to face outwards
    (:func:`_outward`), before the normals are summed.  The Newell teapot's
    patches are consistently wound but face inwards (S_u x S_v points into the pot), so
    all 32 are flipped; ``orient=False`` keeps the file's winding.
    """
    grids = [_grid(g) for g in patches]
    if not grids:
        raise ValueError("no patches")
    ru, rv = _resolution(resolution)
    L = max(_extent(g) for g in grids)
    tol = WELD_REL * L
    us, vs, uu, vv = _lattice(ru, rv)
    lattice = _lattice_faces(ru, rv)
    V, N, U, F, offsets = [], [], [], [], []
    off = 0
    for g in grids:
        verts = evaluate_grid(g, us, vs).reshape(-1, 3)
        V.append(verts)
        N.append(normals(g, uu, vv))
        U.append(np.stack([uu, vv], -1))
        F.append(lattice + off)
        offsets.append(off)
        off += verts.shape[0]
    verts = np.concatenate(V)
    reps, inverse = weld(verts, tol)
    faces_pp = []
    for f in F:
        f = inverse[f]
        keep = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 2] != f[:, 0])
        faces_pp.append(f[keep])
    if orient:
        flip, group = _orient(faces_pp, reps.size)
        flip = _outward(verts[reps], faces_pp, flip, group)
    else:
        flip = np.zeros(len(grids), bool)
    sign = np.concatenate([np.full(n.shape[0], -1.0 if flip[k] else 1.0) for k, n in enumerate(N)])
    all_n = np.concatenate(N) * sign[:, None]
    # second pass: one vertex per position *and* normal direction, so that surfaces that
    # merely touch (the teapot's handle ends meet the body at a body vertex) keep their
    # own normals instead of averaging across the contact
    ids, first = _weld_normals(verts, all_n, tol, math.cos(math.radians(crease_angle)))
    faces, patch_of_face = [], []
    for k, f in enumerate(F):
        f = ids[f]
        f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 2] != f[:, 0])]
        faces.append(f[:, ::-1] if flip[k] else f)
        patch_of_face.append(np.full(f.shape[0], k, np.int32))
    nsum = np.zeros((first.size, 3))
    np.add.at(nsum, ids, all_n)
    length = np.linalg.norm(nsum, axis=1)
    ok = length > 1e-12
    out_n = np.where(ok[:, None], nsum / np.where(ok, length, 1.0)[:, None], all_n[first])
    return (verts[first], np.ascontiguousarray(np.concatenate(faces), dtype=np.int32), out_n,
            np.concatenate(U)[first], np.concatenate(patch_of_face))


def _weld_normals(positions, normals, tol: float, cos_max: float):
    """(ids (V,), first (w,)): :func:`weld` by position, then split each weld group so that
    every member's normal is within acos(cos_max) of its group representative's.

    Greedy: members that disagree with their representative are welded again among
    themselves (with new representatives) until none is left; ``first[id]`` is the
    representative vertex of each output vertex.
    """
    ids = np.full(positions.shape[0], -1, np.int64)
    firsts = []
    remaining = np.arange(positions.shape[0])
    count = 0
    while remaining.size:
        reps, inv = weld(positions[remaining], tol)
        rep_n = normals[remaining[reps]][inv]
        agree = np.einsum("ij,ij->i", normals[remaining], rep_n) >= cos_max
        agree[reps] = True
        ids[remaining[agree]] = count + inv[agree]
        firsts.append(remaining[reps])
        count += reps.size
        remaining = remaining[~agree]
    return ids, np.concatenate(firsts)


# ---------------------------------------------------------------- patch files

def _fail(path: str, line: int, col: int, msg: str):
    raise MeshError(msg, location=Location(path, line, col))


def _tokens(text: str, sep: str | None):
    """(line number, [(column, token)]) for every non-blank line; '#' starts a comment."""
    for ln, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0]
        if not line.strip():
            continue
        toks, _col = [], 0
        parts = line.split(sep) if sep else line.split()
        pos = 0
        for part in parts:
            idx = line.find(part.strip(), pos) if part.strip() else pos
            pos = idx + len(part.strip())
            toks.append((idx + 1, part.strip()))
        yield ln, toks


def _number(path, ln, col, tok, integer=False):
    try:
        x = int(tok) if integer else float(tok)
    except ValueError:
        _fail(path, ln, col, f"expected {'an integer' if integer else 'a number'}, got {tok!r}")
    if not integer and not math.isfinite(x):
        _fail(path, ln, col, f"expected a finite number, got {tok!r}")
    return x


def read_patches(path) -> list[np.ndarray]:
    """Control grids from a patch file (format detected: commas mean Newell's format).

    Returns a list of (n+1, m+1, 3) float64 arrays in the file's coordinates (the
    teapot's are z-up).  Newell format: 16 indices per patch give the 4 x 4 grid row by
    row, the first grid axis (u) being the row.
    """
    shown = os.fspath(path)
    try:
        text = Path(path).read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise MeshError(f"patch file not found: {shown}") from None
    except (OSError, UnicodeDecodeError) as e:
        why = getattr(e, "strerror", None) or e
        raise MeshError(f"cannot read patch file {shown}: {why}") from None
    sep = "," if "," in text else None
    lines = list(_tokens(text, sep))
    if not lines:
        _fail(shown, 1, 1, "the patch file is empty")
    return _read_newell(shown, lines) if sep else _read_bpt(shown, lines)


def _count(shown, lines, i, what):
    if i >= len(lines):
        last = lines[-1][0] if lines else 1
        _fail(shown, last + 1, 1, f"unexpected end of file: expected {what}")
    ln, toks = lines[i]
    if len(toks) != 1:
        _fail(shown, ln, toks[0][0], f"expected {what} alone on the line, got {len(toks)} values")
    n = _number(shown, ln, toks[0][0], toks[0][1], integer=True)
    if n < 1:
        _fail(shown, ln, toks[0][0], f"expected {what} >= 1, got {n}")
    return n


def _read_newell(shown, lines):
    n_patches = _count(shown, lines, 0, "the number of patches")
    if len(lines) < n_patches + 2:
        _fail(shown, lines[-1][0] + 1, 1,
              f"unexpected end of file: expected {n_patches} patch line(s) and a vertex count")
    index = np.empty((n_patches, 16), np.int64)
    where = []
    for k in range(n_patches):
        ln, toks = lines[1 + k]
        if len(toks) != 16:
            _fail(shown, ln, 1, f"a patch needs 16 control-point indices, got {len(toks)}")
        index[k] = [_number(shown, ln, c, t, integer=True) for c, t in toks]
        where.append((ln, toks))
    n_vertices = _count(shown, lines, 1 + n_patches, "the number of vertices")
    body = lines[2 + n_patches:]
    if len(body) != n_vertices:
        ln = (body[n_vertices][0] if len(body) > n_vertices
              else (body[-1][0] + 1 if body else lines[-1][0] + 1))
        _fail(shown, ln, 1, f"expected {n_vertices} vertex lines, got {len(body)}")
    pts = np.empty((n_vertices, 3))
    for k, (ln, toks) in enumerate(body):
        if len(toks) != 3:
            _fail(shown, ln, 1, f"a vertex needs 3 coordinates x,y,z, got {len(toks)}")
        pts[k] = [_number(shown, ln, c, t) for c, t in toks]
    for k, (ln, toks) in enumerate(where):
        for j, (c, _t) in enumerate(toks):
            if not 1 <= index[k, j] <= n_vertices:
                _fail(shown, ln, c,
                      f"control-point index {index[k, j]} out of range 1..{n_vertices}")
    return [pts[index[k] - 1].reshape(4, 4, 3) for k in range(n_patches)]


def _read_bpt(shown, lines):
    n_patches = _count(shown, lines, 0, "the number of patches")
    i = 1
    out = []
    for _ in range(n_patches):
        if i >= len(lines):
            _fail(shown, lines[-1][0] + 1, 1,
                  f"unexpected end of file: expected {n_patches} patches")
        ln, toks = lines[i]
        if len(toks) != 2:
            _fail(shown, ln, 1, f"expected the patch degrees 'n m', got {len(toks)} values")
        n, m = (_number(shown, ln, c, t, integer=True) for c, t in toks)
        if not (1 <= n <= 64 and 1 <= m <= 64):
            _fail(shown, ln, 1, f"patch degrees must be in 1..64, got {n} {m}")
        i += 1
        rows = lines[i:i + (n + 1) * (m + 1)]
        if len(rows) < (n + 1) * (m + 1):
            _fail(shown, lines[-1][0] + 1, 1, f"unexpected end of file: a degree ({n}, {m}) patch "
                                              f"needs {(n + 1) * (m + 1)} control points")
        pts = np.empty(((n + 1) * (m + 1), 3))
        for k, (rl, toks) in enumerate(rows):
            if len(toks) != 3:
                _fail(shown, rl, 1, f"a control point needs 3 coordinates, got {len(toks)}")
            pts[k] = [_number(shown, rl, c, t) for c, t in toks]
        out.append(pts.reshape(n + 1, m + 1, 3))
        i += (n + 1) * (m + 1)
    if i < len(lines):
        _fail(shown, lines[i][0], 1, f"unexpected data after {n_patches} patches")
    return out
