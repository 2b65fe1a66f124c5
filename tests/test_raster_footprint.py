"""The fragment stage's uv footprint (fragment._uv_footprint) against its definition:
the perspective-correct uv at the next sample to the right and below minus the uv at
the sample, both from the cached weights (fragment._cached_weights), for plain,
swapped and clipped screen triangles."""
from __future__ import annotations

import numpy as np
import pytest

from cgrender.backends.raster import fragment as F
from cgrender.backends.raster.rasterize import CSLOT_SWAPPED
from cgrender.core.constants import SUBPIXEL_SCALE


def _uv(ti, tf, cbary, px, py):
    b0, b1, b2 = F._cached_weights(ti, tf, cbary, px, py)
    return np.array([b0 * tf[F._TF_UV] + b1 * tf[F._TF_UV + 2] + b2 * tf[F._TF_UV + 4],
                     b0 * tf[F._TF_UV + 1] + b1 * tf[F._TF_UV + 3] + b2 * tf[F._TF_UV + 5]])


@pytest.mark.parametrize("cslot", [-1, CSLOT_SWAPPED, 1])
def test_footprint_is_the_uv_difference_to_the_next_samples(cslot):
    rng = np.random.default_rng(7 + cslot)
    cbary = rng.dirichlet(np.ones(3), size=(2, 3)).astype(np.float32)   # rows sum to ~1
    worst = 0.0
    for _ in range(20):
        ti = np.zeros(F.N_TI, np.int64)
        tf = np.zeros(F.N_TF)
        xy = rng.integers(0, 200 * SUBPIXEL_SCALE, size=(2, 3))
        ti[F._TI_X:F._TI_X + 3] = xy[0]
        ti[F._TI_X + 3:F._TI_X + 6] = xy[1]
        ti[F._TI_CSLOT] = cslot
        tf[F._TF_Q:F._TF_Q + 3] = rng.uniform(0.05, 2.0, 3)          # 1 / w, perspective
        tf[F._TF_UV:F._TF_UV + 6] = rng.uniform(-3.0, 3.0, 6)
        F._load_footprint(ti, tf, cbary)
        lo = xy.min(axis=1)
        hi = xy.max(axis=1)
        for _ in range(10):
            px = int(rng.integers(lo[0], hi[0] + 1))
            py = int(rng.integers(lo[1], hi[1] + 1))
            if abs(_uv(ti, tf, cbary, px, py)).max() > 1e6:   # (near) a zero denominator
                continue
            got = np.array(F._uv_footprint(ti, tf, px, py))
            base = _uv(ti, tf, cbary, px, py)
            want = np.concatenate([_uv(ti, tf, cbary, px + SUBPIXEL_SCALE, py) - base,
                                   _uv(ti, tf, cbary, px, py + SUBPIXEL_SCALE) - base])
            scale = max(1e-3, abs(want).max())
            worst = max(worst, abs(got - want).max() / scale)
    assert worst < 1e-7
