"""Wavefront OBJ: the one OBJ reader of the project (numpy, no trimesh).

:func:`read_obj` parses a file into polygons exactly as written; both the render path
(:func:`cgrender.geometry.mesh_io.load_mesh`, which triangulates and splits vertices)
and the polygon path (:func:`cgrender.geometry.polygon_io.read_obj_polygons`, for
subdivision) start from it, so the two agree on every file.

Statements read
---------------
- ``v x y z [w]`` and ``v x y z r g b`` (the common vertex-colour extension: six numbers
  mean a colour, returned 0..1 as written; the render path, mesh_io, decodes them as
  sRGB-encoded display colours; a vertex without one gets white when some vertex has
  one).
- ``vt u [v [w]]`` (v defaults to 0), ``vn x y z``.
- ``f`` with corners ``v``, ``v/vt``, ``v//vn`` or ``v/vt/vn``, forms may mix.  Indices
  are 1-based; a negative index counts back from the last ``v`` / ``vt`` / ``vn`` read
  *so far* (``-1`` = the latest), as the OBJ specification defines.
- ``usemtl name`` (the material of the following faces), ``mtllib a.mtl [b.mtl ...]``,
  ``g name ...`` and ``o name`` (groups and objects, recorded per face).
- A backslash at the end of a line joins it to the next; ``#`` starts a comment.
Every other statement (``s``, ``l``, ``p``, curves, ...) is ignored.

Indices are resolved here but not checked: an index of 0 or one outside the list read so
far becomes -2 (``BAD``), an absent ``vt`` / ``vn`` is -1 (``NONE``).  The callers decide:
the render path drops such faces with a warning, the polygon path refuses the file.

Speed: one Python pass over the lines sorts statements into lists; numbers are converted
in bulk by numpy.  assets/spot.obj (12k lines) reads in about 30 ms (2-core machine,
lightly loaded).
"""
from __future__ import annotations

import os
import re
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..errors import Location, MeshError

NONE = -1      # corner without vt / vn
BAD = -2       # index 0, or outside the statements read so far


class ObjData(NamedTuple):
    """Polygons of an OBJ file as written.

    positions      : (n, 3) float64
    colors         : (n, 3) float64 vertex colours as written (sRGB-encoded display
                     values), or None when no ``v`` has one
    texcoords      : (t, 2) float64 (OBJ convention, v up)
    normals        : (q, 3) float64 as written (not normalised)
    corner_v       : (c,) int64 0-based position index of each face corner (BAD if invalid)
    corner_t       : (c,) int64 texcoord index, NONE if absent, BAD if invalid
    corner_n       : (c,) int64 normal index, NONE if absent, BAD if invalid
    offsets        : (f + 1,) int64 face f has corners offsets[f] .. offsets[f + 1] - 1
    face_line      : (f,) int64 1-based line of each ``f`` statement
    face_material  : (f,) int32 index into material_names, -1 before any ``usemtl``
    face_group     : (f,) int32 index into group_names (``g``/``o`` combined), -1 = none
    material_names : list[str] in order of first ``usemtl``
    group_names    : list[str]
    mtllibs        : list[str] file names as written in ``mtllib`` (relative to the OBJ)
    """

    positions: np.ndarray
    colors: np.ndarray | None
    texcoords: np.ndarray
    normals: np.ndarray
    corner_v: np.ndarray
    corner_t: np.ndarray
    corner_n: np.ndarray
    offsets: np.ndarray
    face_line: np.ndarray
    face_material: np.ndarray
    face_group: np.ndarray
    material_names: list
    group_names: list
    mtllibs: list
    tags: list = []           # OpenSubdiv 't' statements: (line number, tokens after 't')

    @property
    def sizes(self) -> np.ndarray:
        return np.diff(self.offsets)


def _fail(p: Path, reason: str, line: int | None = None, location: Location | None = None):
    where = f"{p}:{line}" if line is not None else str(p)
    return MeshError(f"mesh file {where}: {reason}", location=location)


def _numbers(tokens: list[str], width: int, lines: list[int], p: Path, what: str,
             location) -> np.ndarray:
    """tokens (k * width strings) -> (k, width) float64; a bad token names its line."""
    if not tokens:
        return np.zeros((0, width))
    try:
        return np.array(tokens, dtype=np.float64).reshape(-1, width)
    except ValueError:
        for i, t in enumerate(tokens):
            try:
                float(t)
            except ValueError:
                raise _fail(p, f"cannot parse {t!r} as a number in a {what!r} statement",
                            lines[i // width], location) from None
        raise


def _resolve(idx: np.ndarray, count: np.ndarray, absent_ok: bool) -> np.ndarray:
    """1-based / negative OBJ indices -> 0-based; 0 (absent) -> NONE, out of range -> BAD."""
    out = np.where(idx < 0, count + idx, idx - 1)
    bad = (out < 0) | (out >= count)
    if absent_ok:
        absent = idx == 0
        out = np.where(absent, NONE, np.where(bad, BAD, out))
    else:
        out = np.where(bad, BAD, out)
    return out


def _join_continued(lines: list[str]) -> None:
    """Join lines ending in a backslash to the next one, in place; the joined statement
    keeps the number of its first line and the lines it swallowed become blank."""
    i = 0
    while i < len(lines):
        line = lines[i].rstrip()
        if line.endswith("\\"):
            j = i
            while line.endswith("\\") and j + 1 < len(lines):
                j += 1
                line = line[:-1] + " " + lines[j].rstrip()
                lines[j] = ""
            lines[i] = line[:-1] if line.endswith("\\") else line
            i = j + 1
        else:
            i += 1


def _rows(lines: list[str], idx: np.ndarray, width: int, p: Path, what: str, location,
          optional: int = 0):
    """The numbers of the statements at line indices ``idx`` -> (k, width) float64, and
    when ``optional`` > 0 the (k, optional) numbers after them where present (NaN rows
    where absent), e.g. vertex colours."""
    k = len(idx)
    if k == 0:
        return np.zeros((0, width)), None
    sel = [lines[i] for i in idx.tolist()]
    toks = " ".join(sel).split()
    extra = None
    for per in ((1 + width,) if not optional else (1 + width, 1 + width + optional)):
        if len(toks) == per * k:
            try:
                a = np.array(toks, dtype=object).reshape(k, per)[:, 1:].astype(np.float64)
            except ValueError:
                break
            if per > 1 + width:
                extra = a[:, width:]
            return np.ascontiguousarray(a[:, :width]), extra
    # ragged or bad: statement by statement (names the line of a bad number)
    out = np.zeros((k, width))
    extra = np.full((k, optional), np.nan) if optional else None
    for r, (i, line) in enumerate(zip(idx.tolist(), sel)):
        parts = line.split()[1:]
        if what == "vt" and len(parts) == 1:
            parts.append("0")
        if len(parts) < width:
            raise _fail(p, f"a {what!r} statement needs {width} coordinates, got {len(parts)}",
                        i + 1, location)
        try:
            out[r] = [float(x) for x in parts[:width]]
            if optional and len(parts) >= width + optional:
                extra[r] = [float(x) for x in parts[len(parts) - optional:]]
        except ValueError:
            bad = next(x for x in parts if not _is_float(x))
            raise _fail(p, f"cannot parse a coordinate: {bad!r} is not a number "
                           f"(in a {what!r} statement)", i + 1, location) from None
    return out, extra


def _is_float(x: str) -> bool:
    try:
        float(x)
        return True
    except ValueError:
        return False


_HEAD = re.compile(r"^[ \t\r\f\v]*(\S*)", re.M)


def read_obj(path, *, location: Location | None = None) -> ObjData:
    """Parse an OBJ file (see the module docstring).  Raises MeshError naming the file
    (and line) for an unreadable file or a number that does not parse."""
    p = Path(os.path.abspath(os.path.expanduser(os.fspath(path))))
    try:
        data = p.read_bytes()
    except FileNotFoundError:
        raise _fail(p, "file not found", location=location) from None
    except IsADirectoryError:
        raise _fail(p, "is a directory, not a mesh file", location=location) from None
    except OSError as e:
        raise _fail(p, f"cannot read ({e.strerror or e})", location=location) from None
    text = data.decode("utf-8", errors="replace")
    if "#" in text:
        text = re.sub(r"#[^\n]*", "", text)
    lines = text.split("\n")
    if "\\" in text:
        _join_continued(lines)
        text = "\n".join(lines)
    heads = _HEAD.findall(text)
    if len(heads) != len(lines):        # cannot happen with '\n' line ends; be safe
        heads = [ln.split(None, 1)[0] if ln.split() else "" for ln in lines]
    heads = np.array(heads, dtype=object)
    is_v, is_vt, is_vn, is_f = (heads == "v"), (heads == "vt"), (heads == "vn"), (heads == "f")
    iv, it, i_n, i_f = (np.flatnonzero(m) for m in (is_v, is_vt, is_vn, is_f))

    pos, col = _rows(lines, iv, 3, p, "v", location, optional=3)
    uv, _ = _rows(lines, it, 2, p, "vt", location)
    nrm, _ = _rows(lines, i_n, 3, p, "vn", location)
    if col is not None:
        col = None if np.isnan(col).all() else np.where(np.isnan(col), 1.0, col)

    # faces: corner tokens and sizes
    flines = [lines[i] for i in i_f.tolist()]
    toks = " ".join(flines).split()
    nf = len(flines)
    if len(toks) == 4 * nf:           # all triangles
        sizes_a = np.full(nf, 3, np.int64)
        corners = np.array(toks, dtype=object).reshape(nf, 4)[:, 1:].ravel().tolist()
    else:
        split = [line.split() for line in flines]
        sizes_a = np.array([len(s) - 1 for s in split], np.int64)
        corners = [c for s in split for c in s[1:]]
    c_v, c_t, c_n = _corner_indices(corners)
    corner_face = np.repeat(np.arange(nf), sizes_a)
    # the v / vt / vn read before each face: relative indices count back from there
    counts = np.stack([np.cumsum(m)[i_f] for m in (is_v, is_vt, is_vn)], axis=1) \
        if nf else np.zeros((0, 3), np.int64)
    counts = counts[corner_face]
    c_v = _resolve(c_v, counts[:, 0], absent_ok=False)
    c_t = _resolve(c_t, counts[:, 1], absent_ok=True)
    c_n = _resolve(c_n, counts[:, 2], absent_ok=True)
    too_few = np.flatnonzero(sizes_a < 3)
    if len(too_few):       # marked invalid; the caller drops or reports the face
        starts = np.concatenate([[0], np.cumsum(sizes_a)])[too_few]
        c_v[starts[sizes_a[too_few] > 0]] = BAD

    # state statements: usemtl, g / o, mtllib (few; plain Python)
    materials: dict[str, int] = {}
    groups: dict[str, int] = {}
    mtllibs: list[str] = []
    state = np.flatnonzero((heads == "usemtl") | (heads == "g") | (heads == "o")
                           | (heads == "mtllib"))
    mat_at, grp_at = [], []          # (line index, id) changes
    for i in state.tolist():
        parts = lines[i].split()
        head, rest = parts[0], " ".join(parts[1:])
        if head == "usemtl":
            mat_at.append((i, materials.setdefault(rest, len(materials))))
        elif head in ("g", "o"):
            grp_at.append((i, groups.setdefault(rest, len(groups)) if rest else -1))
        elif rest:
            whole = lines[i].split(None, 1)[1].strip()
            # a name with spaces is one file if it exists as such, else a list of files
            mtllibs += [whole] if (p.parent / whole).is_file() else parts[1:]

    def per_face(changes):
        if not changes:
            return np.full(nf, -1, np.int32)
        at = np.array([c[0] for c in changes])
        ids = np.array([c[1] for c in changes] + [-1], np.int32)
        return ids[np.searchsorted(at, i_f) - 1]      # -1 before the first change

    return ObjData(
        positions=pos, colors=col, texcoords=uv, normals=nrm,
        corner_v=c_v, corner_t=c_t, corner_n=c_n,
        offsets=np.concatenate([[0], np.cumsum(sizes_a)]).astype(np.int64),
        face_line=i_f.astype(np.int64) + 1,
        face_material=per_face(mat_at), face_group=per_face(grp_at),
        material_names=list(materials), group_names=list(groups), mtllibs=mtllibs,
        tags=[(i + 1, lines[i].split()[1:]) for i in np.flatnonzero(heads == "t").tolist()])


_I = r"-?[0-9]+"
_FORMS = {      # slashes (+1 for '//') -> (pattern of all corners joined, fields)
    0: (re.compile(rf"{_I}(?: {_I})*"), 1),
    1: (re.compile(rf"{_I}/{_I}(?: {_I}/{_I})*"), 2),
    2: (re.compile(rf"{_I}/{_I}/{_I}(?: {_I}/{_I}/{_I})*"), 3),
    3: (re.compile(rf"{_I}//{_I}(?: {_I}//{_I})*"), 2),
}


def _corner_indices(corners: list[str]):
    """Face-corner tokens -> raw (v, vt, vn) int64 arrays, 0 where a field is absent.

    A field that does not parse as an integer makes the whole corner invalid (v = 0, an
    index OBJ never uses), so the face is dropped or reported by the caller."""
    n = len(corners)
    if n == 0:
        z = np.zeros(0, np.int64)
        return z, z.copy(), z.copy()
    # fast path: all corners of one form ('v', 'v/vt', 'v//vn' or 'v/vt/vn'), checked
    # by one regular expression over the joined tokens
    joined = " ".join(corners)
    form = _FORMS.get(corners[0].count("/") + ("//" in corners[0]))
    if form is not None and form[0].fullmatch(joined):
        width = form[1]
        # the pattern guarantees plain integers, so numpy's text parser reads them all
        a = np.fromstring(joined.replace("/", " "), dtype=np.int64, sep=" ").reshape(n, -1)
        zero = np.zeros(n, np.int64)
        if width == 2 and a.shape[1] == 2 and "//" in corners[0]:      # v//vn
            return a[:, 0], zero, a[:, 1]
        return a[:, 0], a[:, 1] if width > 1 else zero, a[:, 2] if width > 2 else zero
    # general path, token by token
    v = np.zeros(n, np.int64)
    t = np.zeros(n, np.int64)
    nn = np.zeros(n, np.int64)
    for c, tok in enumerate(corners):
        f = tok.split("/")
        try:
            if len(f) > 3 or not f[0]:
                raise ValueError
            v[c] = int(f[0])
            if len(f) > 1 and f[1]:
                t[c] = int(f[1])
            if len(f) > 2 and f[2]:
                nn[c] = int(f[2])
        except ValueError:
            v[c] = 0
    return v, t, nn
