"""Point clouds: points with optional per-point normals and colours.

Sources
-------
- PLY (``.ply``): the vertex element through :func:`cgrender.geometry.mesh_io.load_ply_points`
  (faces are ignored); normals from ``nx ny nz``; colours from ``red green blue`` (uchar:
  8-bit sRGB, decoded to linear; float: linear 0..1).
- XYZ text (``.xyz``, ``.txt``, ``.pts``): one point per line, whitespace-separated::

      x y z                       3 columns: positions only
      x y z nx ny nz              6 columns: with normals
      x y z nx ny nz r g b        9 columns: with normals and colours
      x y z r g b                 not accepted as such: 6 columns are always normals

  ``r g b`` are 8-bit sRGB values 0..255 (decoded to linear).  Blank lines and lines
  starting with ``#`` are skipped; every point line must have the same column count.
- a mesh surface (:func:`sample_mesh`): ``count`` points, area-weighted: triangle k is
  chosen with probability A_k / sum A and the point is ``p0 + u e1 + v e2`` with (u, v)
  uniform on the triangle (``u, v ~ U(0, 1)``, reflected when u + v > 1); the normal is
  the face normal.  numpy's PCG64 generator seeded with ``seed``: the same seed gives the
  same points on any machine.

Normals are renormalised; a zero or non-finite normal makes the whole set absent (None).
Colours are linear RGB in [0, 1].
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..core.atomic import write_atomic
from ..errors import Location, MeshError

XYZ_EXTENSIONS = (".xyz", ".txt", ".pts")
POINT_EXTENSIONS = (".ply", *XYZ_EXTENSIONS)


class PointCloud(NamedTuple):
    positions: np.ndarray            # (n, 3) float64
    normals: np.ndarray | None       # (n, 3) float64 unit, or None
    colors: np.ndarray | None        # (n, 3) float64 linear RGB, or None


def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    """sRGB-encoded values in [0, 1] -> linear (IEC 61966-2-1)."""
    c = np.clip(np.asarray(c, np.float64), 0.0, 1.0)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def _unit_normals(n):
    if n is None:
        return None
    n = np.asarray(n, np.float64)
    ln = np.linalg.norm(n, axis=1, keepdims=True)
    if n.shape[0] == 0 or not np.all(np.isfinite(ln)) or not np.all(ln > 0):
        return None
    return n / ln


def read_xyz(path, *, location: Location | None = None) -> PointCloud:
    """Read an XYZ text point file (format in the module docstring)."""
    p = Path(os.path.abspath(os.fspath(path)))

    def fail(msg, line=None):
        where = f"{p}:{line}" if line is not None else str(p)
        return MeshError(f"point file {where}: {msg}", location=location)

    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise fail("file not found") from None
    except (OSError, UnicodeDecodeError) as e:
        raise fail(f"cannot read ({e})") from None
    rows = []
    ncol = None
    for ln, line in enumerate(text.splitlines(), 1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        parts = s.replace(",", " ").split()
        if len(parts) not in (3, 6, 9):
            raise fail(f"expected 3, 6 or 9 numbers (x y z [nx ny nz] [r g b]), got "
                       f"{len(parts)}", ln)
        if ncol is None:
            ncol = len(parts)
        elif len(parts) != ncol:
            raise fail(f"expected {ncol} numbers like the first point line, got {len(parts)}", ln)
        try:
            vals = [float(x) for x in parts]
        except ValueError:
            bad = next(x for x in parts if not _is_float(x))
            raise fail(f"not a number: {bad!r}", ln) from None
        if not all(np.isfinite(vals)):
            raise fail("non-finite coordinate", ln)
        rows.append(vals)
    if not rows:
        raise fail("holds no points")
    a = np.asarray(rows, np.float64)
    normals = _unit_normals(a[:, 3:6]) if ncol >= 6 else None
    colors = None
    if ncol == 9:
        rgb = a[:, 6:9]
        if rgb.min() < 0 or rgb.max() > 255:
            raise fail("colours must be 8-bit values in 0..255")
        colors = srgb_to_linear(rgb / 255.0)
    return PointCloud(a[:, :3].copy(), normals, colors)


def _is_float(x: str) -> bool:
    try:
        float(x)
        return True
    except ValueError:
        return False


def read_points(path, *, location: Location | None = None) -> PointCloud:
    """Read a PLY or XYZ point file (chosen by extension, case-insensitive)."""
    p = Path(os.path.abspath(os.fspath(path)))
    ext = p.suffix.lower()
    if ext == ".ply":
        from .mesh_io import load_ply_points
        pos, normals, colors, eight_bit = load_ply_points(p, location=location)
        if not np.all(np.isfinite(pos)):
            raise MeshError(f"point file {p}: non-finite coordinates", location=location)
        if pos.shape[0] == 0:
            raise MeshError(f"point file {p}: holds no points", location=location)
        if colors is not None:
            colors = srgb_to_linear(colors / 255.0) if eight_bit else np.clip(colors, 0.0, 1.0)
        return PointCloud(pos, _unit_normals(normals), colors)
    if ext in XYZ_EXTENSIONS:
        return read_xyz(p, location=location)
    raise MeshError(f"point file {p}: unsupported format {p.suffix or '(no extension)'!r}; "
                    f"supported: {', '.join(POINT_EXTENSIONS)}", location=location)


def sample_mesh(positions: np.ndarray, faces: np.ndarray, count: int, seed: int = 0) -> PointCloud:
    """``count`` area-weighted points on a triangle mesh with face normals (see above)."""
    v = np.asarray(positions, np.float64)
    f = np.asarray(faces, np.int64)
    p0 = v[f[:, 0]]
    e1 = v[f[:, 1]] - p0
    e2 = v[f[:, 2]] - p0
    cross = np.cross(e1, e2)
    area = 0.5 * np.linalg.norm(cross, axis=1)
    total = area.sum()
    if not total > 0:
        raise MeshError("cannot sample a mesh of zero area")
    rng = np.random.default_rng(seed)
    tri = rng.choice(f.shape[0], size=int(count), p=area / total)
    u = rng.random(int(count))
    w = rng.random(int(count))
    flip = u + w > 1.0
    u[flip] = 1.0 - u[flip]
    w[flip] = 1.0 - w[flip]
    pts = p0[tri] + u[:, None] * e1[tri] + w[:, None] * e2[tri]
    n = cross[tri] / np.maximum(2.0 * area[tri], 1e-300)[:, None]
    return PointCloud(pts, _unit_normals(n), None)


def sample_mesh_file(path, count: int, seed: int = 0, *,
                     location: Location | None = None) -> PointCloud:
    """:func:`sample_mesh` of a mesh file read through mesh_io.load_mesh."""
    from .mesh_io import load_mesh
    data = load_mesh(path, location=location)
    return sample_mesh(data.positions, data.faces, count, seed)


def write_ply_points(path, cloud: PointCloud) -> None:
    """Write a binary little-endian PLY of float32 x y z [nx ny nz] [uchar r g b sRGB]."""
    n = cloud.positions.shape[0]
    fields = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")]
    if cloud.normals is not None:
        fields += [("nx", "<f4"), ("ny", "<f4"), ("nz", "<f4")]
    if cloud.colors is not None:
        fields += [("red", "u1"), ("green", "u1"), ("blue", "u1")]
    rec = np.zeros(n, dtype=fields)
    for i, c in enumerate("xyz"):
        rec[c] = cloud.positions[:, i]
    if cloud.normals is not None:
        for i, c in enumerate(("nx", "ny", "nz")):
            rec[c] = cloud.normals[:, i]
    if cloud.colors is not None:
        lin = np.clip(cloud.colors, 0, 1)
        srgb = np.where(lin <= 0.0031308, 12.92 * lin, 1.055 * lin ** (1 / 2.4) - 0.055)
        for i, c in enumerate(("red", "green", "blue")):
            rec[c] = np.round(srgb[:, i] * 255)
    props = "".join(f"property {'float' if t == '<f4' else 'uchar'} {name}\n" for name, t in fields)
    header = f"ply\nformat binary_little_endian 1.0\nelement vertex {n}\n{props}end_header\n"
    write_atomic(path, header.encode("ascii") + rec.tobytes())
