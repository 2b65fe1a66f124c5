"""Pack a scene's textures into the :class:`~cgrender.scene.arrays.Textures` kernel arrays.

Build-time only (plain Python and numpy).  Each distinct image texture (same file, same
colorspace, same wrap and filter) gets one mipmap pyramid (mipmap.build_pyramid), built
once however many materials use it; procedural checkers own no texels, only a row of
``params``.  The compiled lookup reads all of it from one array, ``levels``
(scene/arrays.level_table: the level rows, the checker parameters and the texels as
int32 words, the same float32 values as ``texels`` and ``params``); ``texels`` is a
view of its texel words, so the texels are held once.
"""
from __future__ import annotations

import numpy as np

from ..scene import arrays as A
from .lookup import FILTER_CODES
from .mipmap import Pyramid, build_pyramid

WRAP_CODES = {"repeat": A.WRAP_REPEAT, "clamp": A.WRAP_CLAMP, "mirror": A.WRAP_MIRROR}


class TextureAtlas:
    """Collects textures; :meth:`add_image` / :meth:`add_checker` return the texture index
    and :meth:`finish` packs everything with the per-material slots."""

    def __init__(self, filter_override: str | None = None):
        self.filter_override = filter_override
        self.pyramids: list[Pyramid | None] = []
        self.rows: list[tuple[int, int, int, tuple]] = []   # kind, wrap, filter, params
        self._keys: dict = {}

    def _filter(self, name: str) -> int:
        return FILTER_CODES[self.filter_override or name]

    def add_image(self, key, image, wrap: str = "repeat", filt: str = "trilinear") -> int:
        """Texture index of an (h, w, 3) linear image (``key`` identifies its source so a
        texture used twice is stored once)."""
        full = ("image", key, wrap, filt)
        if full in self._keys:
            return self._keys[full]
        self.pyramids.append(build_pyramid(image))
        self.rows.append((A.TEX_IMAGE, WRAP_CODES[wrap], self._filter(filt), (0.0,) * 8))
        self._keys[full] = len(self.rows) - 1
        return self._keys[full]

    def add_checker(self, scale, colors, filt: str = "trilinear") -> int:
        params = (float(scale[0]), float(scale[1]), *map(float, colors[0]), *map(float, colors[1]))
        full = ("checker", params, filt)
        if full in self._keys:
            return self._keys[full]
        self.pyramids.append(None)
        self.rows.append((A.TEX_CHECKER, A.WRAP_REPEAT, self._filter(filt), params))
        self._keys[full] = len(self.rows) - 1
        return self._keys[full]

    def finish(self, mat_kd, mat_ks, mat_bump, bump_strength, mat_normal, mat_ke=None,
               mat_alpha=None, normal_scale=None, mat_mr=None, mat_pbr=None) -> A.Textures:
        texels, offsets, widths, heights, first, count = [], [], [], [], [], []
        base = 0
        nlev = 0
        for pyr in self.pyramids:
            first.append(nlev)
            if pyr is None:
                count.append(0)
                continue
            texels.append(pyr.texels)
            offsets.append(pyr.offset + base)
            widths.append(pyr.width)
            heights.append(pyr.height)
            count.append(len(pyr.width))
            base += pyr.texels.shape[0]
            nlev += len(pyr.width)
        cat = lambda parts, dt, shape=(0,): (np.ascontiguousarray(np.concatenate(parts), dt)
                                             if parts else np.zeros(shape, dt))
        i32 = lambda x: np.ascontiguousarray(x, np.int32)
        level_offset = cat(offsets, np.int64)
        level_width = cat(widths, np.int32)
        level_height = cat(heights, np.int32)
        params = np.array([r[3] for r in self.rows], np.float32).reshape(-1, 8)
        words = A.level_table(level_offset, level_width, level_height,
                              cat(texels, np.float32, (0, 3)), params)
        return A.Textures(
            texels=A.table_texels(words, len(params)),
            level_offset=level_offset, level_width=level_width, level_height=level_height,
            first_level=np.array(first, np.int32), n_levels=np.array(count, np.int32),
            kind=np.array([r[0] for r in self.rows], np.int8),
            wrap=np.array([r[1] for r in self.rows], np.int8),
            filter=np.array([r[2] for r in self.rows], np.int8),
            params=params,
            mat_kd=i32(mat_kd), mat_ks=i32(mat_ks), mat_bump=i32(mat_bump),
            mat_bump_strength=np.ascontiguousarray(bump_strength, np.float32),
            mat_normal=i32(mat_normal),
            mat_ke=i32(mat_ke if mat_ke is not None else np.full(len(mat_kd), -1)),
            mat_alpha=i32(mat_alpha if mat_alpha is not None else np.full(len(mat_kd), -1)),
            mat_normal_scale=np.ascontiguousarray(
                normal_scale if normal_scale is not None else np.ones(len(mat_kd)), np.float32),
            mat_mr=i32(mat_mr if mat_mr is not None else np.full(len(mat_kd), -1)),
            mat_pbr=np.ascontiguousarray(
                np.asarray(mat_pbr, np.float32).reshape(-1, 6) if mat_pbr is not None
                else np.zeros((len(mat_kd), 6)), np.float32),
            levels=words)
