"""Stanford PLY (ascii, binary little- and big-endian) read with numpy (no trimesh).

:func:`read_ply` returns every element as a dict of arrays: scalar properties as (count,)
arrays, list properties as (values, offsets) pairs (element i owns values[offsets[i] :
offsets[i + 1]] of the flattened values; values is 1-D with int64 offsets, or a (count,
k) view into the file's bytes with offsets ``range(0, (count + 1) * k, k)`` when a binary
element's lists all have k entries).
:func:`cgrender.geometry.mesh_io.load_mesh` and
:func:`~cgrender.geometry.mesh_io.load_ply_points` build on it.

Speed: binary elements whose properties are all scalars, or whose lists all have the
same length (triangle meshes), are read with one structured ``np.frombuffer``; other
binary lists fall back to a loop over the element's rows (the constant length is checked
by a small compiled pass, :func:`_all_equal`).  ASCII bodies are converted in
one ``np.array(tokens, float)``.  Errors are ValueError with a one-line reason (mesh_io
adds the file name).
"""
from __future__ import annotations

import os

import numpy as np

from ..core.jit import band
from ..core.parallel import run_ranges, split

_TYPES = {"char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2",
          "int16": "i2", "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4",
          "uint": "u4", "uint32": "u4", "float": "f4", "float32": "f4", "double": "f8",
          "float64": "f8"}


def _header(data):
    # the header is searched in growing leading slices: ``data`` may be a file's bytes or
    # a numpy view of them (read_ply_file), which has no find
    head, end, size = b"", -1, 1 << 16
    while end < 0:
        head = bytes(data[:size])
        end = head.find(b"end_header")
        if size >= len(data):
            break
        size *= 16
    if not head.startswith(b"ply") or end < 0:
        raise ValueError("not a PLY file (no 'ply' magic or no 'end_header')")
    nl = head.find(b"\n", end)
    body_start = len(data) if nl < 0 else nl + 1
    fmt, elements = None, []
    for raw in head[:end].decode("ascii", errors="replace").splitlines()[1:]:
        parts = raw.split()
        if not parts or parts[0] in ("comment", "obj_info"):
            continue
        if parts[0] == "format":
            if len(parts) < 2 or parts[1] not in ("ascii", "binary_little_endian",
                                                   "binary_big_endian"):
                raise ValueError(f"unknown PLY format {' '.join(parts[1:])!r}")
            fmt = parts[1]
        elif parts[0] == "element":
            if len(parts) != 3 or not parts[2].isdigit():
                raise ValueError(f"bad element line {raw.strip()!r}")
            elements.append((parts[1], int(parts[2]), []))
        elif parts[0] == "property":
            if not elements:
                raise ValueError("a property before any element")
            if len(parts) == 5 and parts[1] == "list":
                if parts[2] not in _TYPES or parts[3] not in _TYPES:
                    raise ValueError(f"unknown property type in {raw.strip()!r}")
                elements[-1][2].append((parts[4], _TYPES[parts[2]], _TYPES[parts[3]]))
            elif len(parts) == 3 and parts[1] in _TYPES:
                elements[-1][2].append((parts[2], _TYPES[parts[1]], None))
            else:
                raise ValueError(f"bad property line {raw.strip()!r}")
    if fmt is None:
        raise ValueError("the header has no format line")
    return fmt, elements, body_start


def read_ply_file(path) -> dict[str, dict]:
    """:func:`read_ply` of the file at ``path``, read into a numpy byte buffer.

    The binary elements are views into that buffer, as they are into the bytes given to
    read_ply.  ``readinto`` a numpy array (which numpy backs with huge pages) instead of
    ``Path.read_bytes``: the 25 MB of a 1.3M-triangle mesh took 13-17 ms of CPU as a new
    bytes object (a page fault per 4 KiB) against 6-8 ms so.  Not a memory map, which
    would cost nothing up front, but turns a file truncated while it is read (an exporter
    rewriting it in place) into a SIGBUS instead of a parse error."""
    with open(path, "rb", buffering=0) as fh:
        size = os.fstat(fh.fileno()).st_size
        buf = np.empty(size, np.uint8)
        got = fh.readinto(buf) if size else 0
    # read-only, as bytes are: the views typed as before (one compiled variant), and
    # nothing downstream can write into the file's records
    buf.flags.writeable = False
    return read_ply(buf[:got])


def read_ply(data) -> dict[str, dict]:
    """All elements of a PLY file (see the module docstring); ``data`` is its bytes, or
    a 1-d uint8 array of them."""
    fmt, elements, start = _header(data)
    if fmt == "ascii":
        return _read_ascii(bytes(data[start:]), elements)
    order = "<" if fmt == "binary_little_endian" else ">"
    out: dict[str, dict] = {}
    pos = start
    for name, count, props in elements:
        out[name], pos = _read_binary(data, pos, count, props, order, name)
    return out


def _read_binary(data, pos, count, props, order, name):
    if all(p[2] is None for p in props):
        dt = np.dtype([(p[0], order + p[1]) for p in props])
        need = dt.itemsize * count
        if pos + need > len(data):
            raise ValueError(f"the file ends inside element {name!r}")
        rec = np.frombuffer(data, dt, count, pos)
        return {p[0]: rec[p[0]] for p in props}, pos + need
    # lists: try a constant length per row (all triangles, say), read from the first row
    if count:
        fields, off, lengths = [], pos, {}
        for pname, t, item in props:
            if item is None:
                fields.append((pname, order + t))
                off += np.dtype(t).itemsize
                continue
            k = int(np.frombuffer(data, order + t, 1, off)[0]) if off < len(data) else 0
            if k <= 0:
                fields = None
                break
            lengths[pname] = k
            fields += [(pname + "#n", order + t), (pname, order + item, (k,))]
            off += np.dtype(t).itemsize + k * np.dtype(item).itemsize
        if fields is not None:
            dt = np.dtype(fields)
            if pos + dt.itemsize * count <= len(data):
                rec = np.frombuffer(data, dt, count, pos)
                if all(_all_equal(rec[n + "#n"], k) for n, k in lengths.items()):
                    res = {}
                    for pname, _t, item in props:
                        # a list's values stay a (count, k) view into the file's bytes
                        # ... and its offsets a range (an int64 arange would be 10 MB
                        # of new memory at a million triangles, which nothing reads)
                        res[pname] = rec[pname] if item is None else (
                            rec[pname], range(0, (count + 1) * lengths[pname], lengths[pname]))
                    return res, pos + dt.itemsize * count
    # general: row by row
    cols: dict = {p[0]: [] for p in props}
    sizes: dict = {p[0]: [] for p in props if p[2] is not None}
    for _ in range(count):
        for pname, t, item in props:
            size = np.dtype(t).itemsize
            if pos + size > len(data):
                raise ValueError(f"the file ends inside element {name!r}")
            v = np.frombuffer(data, order + t, 1, pos)[0]
            pos += size
            if item is None:
                cols[pname].append(v)
            else:
                k = int(v)
                isz = np.dtype(item).itemsize
                if k < 0 or pos + k * isz > len(data):
                    raise ValueError(f"bad list length {k} in element {name!r}")
                cols[pname].append(np.frombuffer(data, order + item, k, pos))
                sizes[pname].append(k)
                pos += k * isz
    res = {}
    for pname, t, item in props:
        if item is None:
            res[pname] = np.asarray(cols[pname], dtype=t)
        else:
            vals = np.concatenate(cols[pname]) if cols[pname] else np.zeros(0, item)
            res[pname] = (vals, np.concatenate([[0], np.cumsum(sizes[pname])]).astype(np.int64))
    return res, pos


def _read_ascii(body: bytes, elements):
    tokens = body.split()
    try:
        values = np.array(tokens, dtype=np.float64)
    except ValueError:
        bad = next(t for t in tokens if not _is_number(t))
        raise ValueError(f"cannot parse {bad.decode(errors='replace')!r} as a number") from None
    out: dict[str, dict] = {}
    pos = 0
    for name, count, props in elements:
        if all(p[2] is None for p in props):
            k = len(props)
            if pos + k * count > len(values):
                raise ValueError(f"the file ends inside element {name!r}")
            block = values[pos:pos + k * count].reshape(count, k)
            out[name] = {p[0]: block[:, j].astype(p[1]) for j, p in enumerate(props)}
            pos += k * count
            continue
        if len(props) == 1 and count and pos < len(values):     # one list: constant length?
            k = int(values[pos])
            end = pos + count * (k + 1)
            if k > 0 and end <= len(values):
                block = values[pos:end].reshape(count, k + 1)
                if (block[:, 0] == k).all():
                    pname, _, item = props[0]
                    out[name] = {pname: (block[:, 1:].reshape(-1).astype(item),
                                         np.arange(count + 1, dtype=np.int64) * k)}
                    pos = end
                    continue
        cols: dict = {p[0]: [] for p in props}
        sizes: dict = {p[0]: [] for p in props if p[2] is not None}
        for _ in range(count):
            for pname, _t, item in props:
                if pos >= len(values):
                    raise ValueError(f"the file ends inside element {name!r}")
                if item is None:
                    cols[pname].append(values[pos])
                    pos += 1
                else:
                    k = int(values[pos])
                    if k < 0 or pos + 1 + k > len(values):
                        raise ValueError(f"bad list length {values[pos]:g} in element {name!r}")
                    cols[pname].append(values[pos + 1:pos + 1 + k])
                    sizes[pname].append(k)
                    pos += 1 + k
        res = {}
        for pname, t, item in props:
            if item is None:
                res[pname] = np.asarray(cols[pname]).astype(t)
            else:
                vals = np.concatenate(cols[pname]) if cols[pname] else np.zeros(0)
                res[pname] = (vals.astype(item),
                              np.concatenate([[0], np.cumsum(sizes[pname])]).astype(np.int64))
        out[name] = res
    return out


def _is_number(t: bytes) -> bool:
    try:
        float(t)
        return True
    except ValueError:
        return False


#: list lengths checked by the compiled pass from this many rows (numpy below it)
_COMPILED_CHECK_ROWS = 1 << 16


def _all_equal(lengths, k: int) -> bool:
    """Every entry of ``lengths`` (a binary element's list-length column, a strided view
    into the file's records) is k.  8-bit lengths of a large element (a triangle mesh's
    ``uchar`` counts) in a compiled pass over two ranges on the thread pool: numpy's
    ``(lengths == k).all()`` took 2.6 ms of the main thread at 1.3M faces, with a bool
    temporary of that length."""
    if lengths.dtype != np.uint8 or len(lengths) < _COMPILED_CHECK_ROWS:
        return bool((lengths == k).all())
    if not 0 <= k <= 255:
        return False
    chunk = -(-len(lengths) // 2)
    ranges = split(len(lengths), chunk)
    differ = np.zeros(len(ranges), np.uint8)
    run_ranges(_differs_range, ranges, (lengths, np.uint8(k), differ, chunk))
    return not differ.any()


@band
def _differs_range(i0, i1, lengths, k, differ, chunk):
    """differ[i0 // chunk] = nonzero when some lengths[i] of the range is not k (no
    branch in the loop: one OR of XORs)."""
    d = np.uint8(0)
    for i in range(i0, i1):
        d |= lengths[i] ^ k
    differ[i0 // chunk] = d
