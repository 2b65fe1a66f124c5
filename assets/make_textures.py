"""Regenerate the texture assets of scenes/texture_filtering.yaml, textured_mesh.yaml and
bump_vs_displacement.yaml (run from the repository root:
``python assets/make_textures.py [--spot SOURCE.png]``).

- checker_512.png: 512 x 512 sRGB checkerboard of 4 x 4-texel cells (128 x 128 cells),
  the high-frequency pattern that aliases on a grazing plane;
- bumps_height.png: 256 x 128 linear height map (code / 255 = h) for a UV sphere: round
  bumps on a 16 x 8 grid in (u, v), h = max(0, cos(2 pi 16 u) cos(2 pi 8 v));
- tiles_normal.png: 256 x 256 tangent-space normal map (OpenGL convention, linear) of
  4 x 4 bevelled tiles, the exact normals of the height field described in _tiles();
- spot_texture_256.png: the public-domain Spot texture (Keenan Crane's 1024 x 1024
  spot_texture.png, see LICENSES.md; pass its path with ``--spot``) area-averaged to
  256 x 256 in linear light (two mipmap reductions).  Without ``--spot`` the committed
  file is left as it is.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from cgrender.film.image_io import read_texture, srgb_decode, write_png
from cgrender.textures.mipmap import next_level

HERE = Path(__file__).resolve().parent


def _centres(n):
    return (np.arange(n) + 0.5) / n


def write_data_png(path, values):
    """Write data values in [0, 1] so that code / 255 = value (write_png encodes sRGB)."""
    write_png(path, srgb_decode(np.clip(values, 0.0, 1.0)))


def checker(n=512, cell=4):
    j, i = np.mgrid[0:n, 0:n]
    on = ((i // cell + j // cell) % 2 == 0)
    img = np.where(on[..., None], 0.9, 0.05).astype(np.float64) * np.ones(3)
    return img


def bumps(w=256, h=128):
    u = _centres(w)[None, :]
    v = 1.0 - _centres(h)[:, None]           # row 0 is the top: v = 1 - (j + 0.5) / h
    height = np.maximum(0.0, np.cos(2 * np.pi * 16 * u) * np.cos(2 * np.pi * 8 * v))
    return np.repeat(height[..., None], 3, axis=2)


def _tiles(n=256, tiles=4, bevel=0.12):
    """Height of 4 x 4 tiles: 1 on each tile's top, falling linearly to 0 over a bevel of
    ``bevel`` tile widths at its edges; returns the unit tangent-space normals of
    z = s h(u, v) with s = 0.02 uv units of height per unit h."""
    s = 0.02
    u = _centres(n)[None, :] * tiles
    v = (1.0 - _centres(n))[:, None] * tiles
    fu = u - np.floor(u)
    fv = v - np.floor(v)
    # distance to the nearest tile edge along each axis, in tile widths
    du = np.minimum(fu, 1.0 - fu)
    dv = np.minimum(fv, 1.0 - fv)
    # slope dh/du (per uv unit) where that axis's bevel is the active one
    su = np.where(fu < 0.5, 1.0, -1.0) * tiles / bevel
    sv = np.where(fv < 0.5, 1.0, -1.0) * tiles / bevel
    active_u = (du < bevel) & (du <= dv)
    active_v = (dv < bevel) & (dv < du)
    dhdu = np.where(active_u, su, 0.0) * np.ones_like(dv)
    dhdv = np.where(active_v, sv, 0.0) * np.ones_like(du)
    nrm = np.stack([-s * dhdu, -s * dhdv, np.ones_like(dhdu)], axis=-1)
    nrm /= np.linalg.norm(nrm, axis=-1, keepdims=True)
    return 0.5 * (nrm + 1.0)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spot", type=Path, default=None,
                        help="Spot's 1024 x 1024 spot_texture.png, to regenerate "
                             "spot_texture_256.png")
    spot = parser.parse_args(argv).spot
    write_png(HERE / "checker_512.png", checker())
    write_data_png(HERE / "bumps_height.png", bumps())
    write_data_png(HERE / "tiles_normal.png", _tiles())
    if spot is not None:
        if not spot.is_file():
            print(f"{spot}: no such file", file=sys.stderr)
            return 2
        img = read_texture(spot, "srgb").astype(np.float64)
        while img.shape[0] > 256:
            img = next_level(img)
        write_png(HERE / "spot_texture_256.png", img)
    return 0


if __name__ == "__main__":
    sys.exit(main())
