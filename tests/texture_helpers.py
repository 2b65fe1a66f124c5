"""Small builders shared by the texture tests: a Textures atlas from images / checkers."""
from __future__ import annotations

import numpy as np

from cgrender.textures.atlas import TextureAtlas


def atlas_of(*images, wrap="repeat", filt="bilinear", checkers=(), slots=None):
    """Textures holding ``images`` (indices 0..) then ``checkers`` ((scale, colors) pairs);
    ``slots``: dict of per-material slot lists (default: one material, no textures)."""
    a = TextureAtlas()
    for k, img in enumerate(images):
        a.add_image(("test", k), np.asarray(img, np.float64), wrap, filt)
    for scale, colors in checkers:
        a.add_checker(scale, colors, filt)
    s = {"mat_kd": [-1], "mat_ks": [-1], "mat_bump": [-1], "bump_strength": [0.0],
         "mat_normal": [-1]}
    s.update(slots or {})
    return a.finish(s["mat_kd"], s["mat_ks"], s["mat_bump"], s["bump_strength"],
                    s["mat_normal"])


#: a bilinear-textured sphere, 32 x 24 (``.format(png=path)``), for the tests of what a
#: textured scene's build caches and ships
TEXTURED_SPHERE = """
render: {{width: 32, height: 24, spp: 1}}
camera: {{position: [0, 0, 3], look_at: [0, 0, 0], fov: 45}}
lights:
  - {{type: point, position: [2, 4, 3], intensity: [20, 20, 20]}}
materials:
  tex: {{kd: {{texture: {png}, filter: bilinear}}}}
objects:
  - {{primitive: sphere, radius: 0.8, material: tex}}
"""
