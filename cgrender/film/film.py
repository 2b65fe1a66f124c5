"""The film every backend writes into: linear RGB plus optional AOVs, and resolve kernels.

Conventions (docs/film.md has the full story)
---------------------------------------------
* Pixel ``(x, y)`` covers ``[x, x+1) x [y, y+1)`` in raster space with its centre at
  ``(x + 0.5, y + 0.5)``; row 0 is the top row; arrays are indexed ``[y, x]``.
* ``rgb`` is linear RGB, box-filtered over the pixel's samples.
* ``Z`` (AOV ``depth``) is camera-space depth: the distance along the viewing axis
  (-z in camera space), positive in front of the camera, not the distance along the ray.
  Background = +inf.
* ``N`` (AOV ``normal``) is the world-space unit shading normal facing the viewer side.
  Background = (0, 0, 0).
* ``albedo`` (AOV ``albedo``) is the linear diffuse reflectance of the visible surface,
  box-filtered like colour.  Background = (0, 0, 0).
* Geometric AOVs (Z, N) come from the *front-most* sample of the pixel (smallest Z),
  not an average: averaging depths or normals across an edge yields values that lie on
  no surface.  :func:`resolve_front` does this for supersampled buffers.

Supersampled buffers
--------------------
With ``n x n`` samples per pixel a backend may render into an ``(H*n, W*n, ...)`` buffer
where sample ``(i, j)`` of pixel ``(x, y)`` sits at ``[y*n + j, x*n + i]``, centred at
``(x + (i + 0.5)/n, y + (j + 0.5)/n)``; :func:`box_resolve` and :func:`resolve_front`
reduce it to pixels.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import prange

from cgrender.errors import CgrenderError
from cgrender.film import image_io

from ..core.jit import hot_inline, jit, parallel

AOV_NAMES = ("depth", "normal", "albedo", "cost", "overdraw")   # user-facing names for --aov
# --aov name -> Film.aovs key
AOV_KEYS = {"depth": "Z", "normal": "N", "albedo": "albedo", "cost": "cost",
            "overdraw": "overdraw"}
#: AOVs only the ray tracer renders
TRACE_ONLY_AOVS = ("cost",)
#: AOVs only the rasterizer renders
RASTER_ONLY_AOVS = ("overdraw",)

# Film.aovs key -> EXR channel names, in the order Film.channels() lists them.
_EXR_CHANNELS = {
    "Z": ("Z",),
    "N": ("N.X", "N.Y", "N.Z"),
    "albedo": ("albedo.R", "albedo.G", "albedo.B"),
    "cost": ("cost",),
    "overdraw": ("overdraw",),
}


class Film:
    """Linear RGB and the requested AOV buffers of one image.

    Parameters
    ----------
    width, height : int > 0
    aovs : iterable of str, a subset of :data:`AOV_NAMES`; anything else raises
        :class:`CgrenderError`.

    Attributes
    ----------
    rgb : (height, width, 3) float32, zeros — linear RGB.
    aovs : dict, only the requested keys:
        ``"Z"``      (height, width)    float32 filled with +inf,
        ``"N"``      (height, width, 3) float32 zeros,
        ``"albedo"`` (height, width, 3) float32 zeros,
        ``"cost"``   (height, width)    float32 zeros: traversal cost of the camera rays,
                     nodes visited + primitives tested per ray, mean over the pixel's
                     samples (ray tracer only; backends/trace/cost.py),
        ``"overdraw"`` (height, width) float32 zeros: triangle fragments per pixel, the
                     mean over its samples of the triangles that covered each (raster
                     only; backends/raster/rasterize.py).
    """

    def __init__(self, width: int, height: int, aovs=()):
        if isinstance(aovs, str):
            aovs = (aovs,)
        unknown = [a for a in aovs if a not in AOV_NAMES]
        if unknown:
            raise CgrenderError(f"unknown AOV {unknown[0]!r}; choose from {', '.join(AOV_NAMES)}")
        for name, value in (("width", width), ("height", height)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value <= 0:
                raise CgrenderError(f"image {name} must be a positive integer, got {value!r}")
        self.width = int(width)
        self.height = int(height)
        self.rgb = np.zeros((self.height, self.width, 3), np.float32)
        self.aovs: dict[str, np.ndarray] = {}
        requested = set(aovs)
        for name in AOV_NAMES:                  # fixed order whatever the request order
            if name not in requested:
                continue
            key = AOV_KEYS[name]
            if key == "Z":
                self.aovs[key] = np.full((self.height, self.width), np.inf, np.float32)
            elif key in ("cost", "overdraw"):
                self.aovs[key] = np.zeros((self.height, self.width), np.float32)
            else:
                self.aovs[key] = np.zeros((self.height, self.width, 3), np.float32)

    def __repr__(self) -> str:
        return f"Film({self.width}x{self.height}, aovs={list(self.aovs)})"

    def channels(self) -> dict[str, np.ndarray]:
        """The EXR channel layout: name -> (height, width) float32 view.

        Order: ``R G B``, then ``Z``, ``N.X N.Y N.Z``, ``albedo.R albedo.G albedo.B``,
        ``cost``, ``overdraw`` for the AOVs present.  The arrays are views into the film's
        buffers (not copies).
        """
        out = {"R": self.rgb[:, :, 0], "G": self.rgb[:, :, 1], "B": self.rgb[:, :, 2]}
        for key, names in _EXR_CHANNELS.items():
            if key not in self.aovs:
                continue
            buf = self.aovs[key]
            if buf.ndim == 2:
                out[names[0]] = buf
            else:
                for i, name in enumerate(names):
                    out[name] = buf[:, :, i]
        return out

    def set_aovs(self, z, n, albedo) -> None:
        """Copy full-size Z (H, W), N (H, W, 3) and albedo (H, W, 3) buffers into the
        AOVs that were requested (the others are dropped)."""
        for key, buf in (("Z", z), ("N", n), ("albedo", albedo)):
            if key in self.aovs:
                self.aovs[key][...] = buf

    def paste(self, tile: "Film", y0: int, x0: int = 0) -> None:
        """Copy ``tile`` (a film of a sub-rectangle of this image, e.g. a band of rows
        rendered by a worker) into rows ``y0 .. y0 + tile.height - 1`` and columns
        ``x0 .. x0 + tile.width - 1``: colour and every AOV both films hold.  Values are
        copied bit for bit, so tiles assembled here equal a whole-frame render.  A tile
        that does not fit, or lacks an AOV this film has, raises ValueError."""
        y1, x1 = y0 + tile.height, x0 + tile.width
        if y0 < 0 or x0 < 0 or y1 > self.height or x1 > self.width:
            raise ValueError(f"tile {tile.width}x{tile.height} at ({x0}, {y0}) does not fit "
                             f"a {self.width}x{self.height} film")
        missing = set(self.aovs) - set(tile.aovs)
        if missing:
            raise ValueError(f"tile lacks the AOVs {sorted(missing)}")
        self.rgb[y0:y1, x0:x1] = tile.rgb
        for key, buf in self.aovs.items():
            buf[y0:y1, x0:x1] = tile.aovs[key]

    def save(self, path, bit_depth: int = 8) -> None:
        """Write the film; the format follows the suffix.

        ``.png``: sRGB-encoded colour only, 8 or 16 bit.  ``.exr``: every channel of
        :meth:`channels`, linear float32.  Written atomically (see ``image_io``).
        """
        extra = {k: v for k, v in self.channels().items() if k not in ("R", "G", "B")}
        image_io.save_image(path, self.rgb, extra, bit_depth)


# ---------------------------------------------------------------------------- resolve kernels

class FilmBuffers(NamedTuple):
    """The resolved outputs a backend kernel writes (row-major, row 0 at the top)."""

    rgb: np.ndarray           # (h, w, 3) float32 linear RGB
    z: np.ndarray             # (h, w) float32 camera-space depth, +inf on the background
    n: np.ndarray             # (h, w, 3) float32 world-space unit normal, 0 on background
    albedo: np.ndarray        # (h, w, 3) float32


def film_buffers(film: "Film", also=()) -> FilmBuffers:
    """New Z / N / albedo buffers beside ``film.rgb`` (handed back by Film.set_aovs).

    An AOV the film does not hold (and that is not in ``also``, keys such as "Z") gets
    an empty (0-row) buffer, which :func:`store_pixel` skips: a frame without AOVs
    writes colour only.
    """
    h, w = film.rgb.shape[:2]

    def buf(key, *shape):
        rows, cols = (h, w) if key in film.aovs or key in also else (0, 0)
        return np.empty((rows, cols) + shape, np.float32)

    return FilmBuffers(film.rgb, buf("Z"), buf("N", 3), buf("albedo", 3))


@hot_inline
def store_pixel(out, y, x, inv_n, r, g, b, alr, alg, alb, z, nx, ny, nz):
    """Write one resolved pixel into ``out`` (FilmBuffers): colour and albedo are sums
    over its samples, scaled by ``inv_n`` = 1 / samples (the box filter); Z and N are the
    front-most sample's.  Empty AOV buffers (not requested) are not written."""
    rgb = out.rgb
    z_out = out.z
    n_out = out.n
    albedo_out = out.albedo
    rgb[y, x, 0] = r * inv_n
    rgb[y, x, 1] = g * inv_n
    rgb[y, x, 2] = b * inv_n
    if albedo_out.shape[0] != 0:        # empty: an AOV not requested (film_buffers)
        albedo_out[y, x, 0] = alr * inv_n
        albedo_out[y, x, 1] = alg * inv_n
        albedo_out[y, x, 2] = alb * inv_n
    if z_out.shape[0] != 0:
        z_out[y, x] = z
    if n_out.shape[0] != 0:
        n_out[y, x, 0] = nx
        n_out[y, x, 1] = ny
        n_out[y, x, 2] = nz


@jit
def box_resolve(samples, n):
    """Box-filter average of each ``n x n`` block of samples.

    samples : (H*n, W*n, C) float32 — a supersampled buffer (see the module docstring).
    n : int >= 1
    Returns (H, W, C) float32::

        out[y, x, c] = (1 / n²) · Σ_{j<n, i<n} samples[y*n + j, x*n + i, c]

    summed in float64.  Trailing rows/columns that do not fill a block are ignored.
    """
    h = samples.shape[0] // n
    w = samples.shape[1] // n
    nc = samples.shape[2]
    out = np.empty((h, w, nc), np.float32)
    inv = 1.0 / (n * n)
    for y in range(h):
        _box_row(samples, n, y, w, nc, inv, out)
    return out


@parallel
def box_resolve_parallel(samples, n):
    """:func:`box_resolve` with rows in parallel (``prange``); results are identical."""
    h = samples.shape[0] // n
    w = samples.shape[1] // n
    nc = samples.shape[2]
    out = np.empty((h, w, nc), np.float32)
    inv = 1.0 / (n * n)
    for y in prange(h):
        # int64 as in box_resolve (a prange index is uint64): one _box_row variant for both
        _box_row(samples, n, np.int64(y), w, nc, inv, out)
    return out


@jit
def _box_row(samples, n, y, w, nc, inv, out):
    for x in range(w):
        for c in range(nc):
            acc = 0.0
            for j in range(n):
                for i in range(n):
                    acc += samples[y * n + j, x * n + i, c]
            out[y, x, c] = acc * inv


@jit
def resolve_front(z_samples, n_samples, n):
    """Front-most-sample resolve for geometric AOVs.

    z_samples : (H*n, W*n) float32 — camera-space depth per sample, +inf for background.
    n_samples : (H*n, W*n, C) float32 — e.g. normals, 0 for background.
    n : int >= 1
    Returns ``(z (H, W) float32, attr (H, W, C) float32)``: per pixel, the depth and
    attribute of the sample with the smallest depth (ties: the first in row-major order
    inside the block).  A pixel whose samples are all background gets +inf and 0.
    NaN depths never win.
    """
    h = z_samples.shape[0] // n
    w = z_samples.shape[1] // n
    nc = n_samples.shape[2]
    z_out = np.empty((h, w), np.float32)
    a_out = np.zeros((h, w, nc), np.float32)
    for y in range(h):
        _front_row(z_samples, n_samples, n, y, w, nc, z_out, a_out)
    return z_out, a_out


@parallel
def resolve_front_parallel(z_samples, n_samples, n):
    """:func:`resolve_front` with rows in parallel (``prange``); results are identical."""
    h = z_samples.shape[0] // n
    w = z_samples.shape[1] // n
    nc = n_samples.shape[2]
    z_out = np.empty((h, w), np.float32)
    a_out = np.zeros((h, w, nc), np.float32)
    for y in prange(h):
        # int64 as in resolve_front (a prange index is uint64): one _front_row variant
        _front_row(z_samples, n_samples, n, np.int64(y), w, nc, z_out, a_out)
    return z_out, a_out


@jit
def _front_row(z_samples, n_samples, n, y, w, nc, z_out, a_out):
    for x in range(w):
        best = np.inf
        by = -1
        bx = -1
        for j in range(n):
            for i in range(n):
                z = z_samples[y * n + j, x * n + i]
                if z < best:                     # strict: first wins ties; NaN and inf never win
                    best = z
                    by = y * n + j
                    bx = x * n + i
        z_out[y, x] = best
        if by >= 0:
            for c in range(nc):
                a_out[y, x, c] = n_samples[by, bx, c]
