"""Image regression: every scene in scenes/ rendered small against a checked-in reference.

References live in tests/refs/<scene>[-<variant>].png (8-bit sRGB, as `cgrender raster`
writes them).  A mismatch writes the new render and a diff heat map to tests/_failures/
and names them in the failure.  `pytest --update-refs` rewrites the references; look at
each one before committing it.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import cgrender
from cgrender.film import compare, image_io

ROOT = Path(__file__).resolve().parent.parent
SCENES = ROOT / "scenes"
REFS = Path(__file__).resolve().parent / "refs"
FAILURES = Path(__file__).resolve().parent / "_failures"

# scene -> (size scale, {variant name: overrides}); every scene file must be listed.
VARIANTS = {
    "showcase": (0.5, {"": {}}),
    "shininess_grid": (0.6, {"": {}}),
    "shading_modes": (0.5, {"flat": {"shading": "flat"}, "gouraud": {"shading": "gouraud"},
                            "phong": {"shading": "phong"}}),
    "aliasing": (0.5, {"ssaa1": {"ssaa": 1}, "ssaa4": {"ssaa": 4}}),
    "painter_vs_zbuffer": (0.5, {"zbuffer": {"visibility": "zbuffer"},
                                 "painter": {"visibility": "painter"}}),
    "spot": (0.5, {"": {}}),
    # ray traced (a "backend" entry picks the renderer; the rest are overrides)
    "whitted": (0.4, {"": {"backend": "trace", "spp": 2}}),
    "cornell_box": (0.5, {"": {"backend": "trace", "spp": 1}}),
    "spot_shadows": (0.4, {"": {"backend": "trace", "spp": 2}}),
    "soft_shadows": (0.4, {"trace": {"backend": "trace", "spp": 16},
                           "raster": {"backend": "raster"}}),
    "raster_vs_trace": (0.5, {"raster": {"backend": "raster"},
                              "trace": {"backend": "trace"}}),
    "subdivision": (0.4, {"raster": {"backend": "raster"},
                          "trace": {"backend": "trace", "spp": 1}}),
    "creases": (0.5, {"raster": {"backend": "raster"},
                      "trace": {"backend": "trace", "spp": 1}}),
    "bezier_curves": (0.5, {"raster": {"backend": "raster"},
                            "trace": {"backend": "trace", "spp": 1}}),
    "teapot": (0.4, {"raster": {"backend": "raster"},
                     "trace": {"backend": "trace", "spp": 1}}),
    # implicit surfaces and point clouds
    "csg": (0.4, {"raster": {"backend": "raster", "ssaa": 1},
                  "trace": {"backend": "trace", "spp": 1}}),
    "point_cloud": (0.4, {"raster": {"backend": "raster", "ssaa": 1},
                          "trace": {"backend": "trace", "spp": 1}}),
    # textures
    "texture_filtering": (0.75, {"nearest": {"texture_filter": "nearest"},
                                 "bilinear": {"texture_filter": "bilinear"},
                                 "trilinear": {"texture_filter": "trilinear"},
                                 "anisotropic": {"texture_filter": "anisotropic"},
                                 "trace-anisotropic": {"backend": "trace",
                                                       "texture_filter": "anisotropic"}}),
    "textured_mesh": (0.5, {"raster": {"backend": "raster"},
                            "trace": {"backend": "trace", "spp": 1}}),
    "bump_vs_displacement": (0.6, {"raster": {"backend": "raster"},
                                   "trace": {"backend": "trace", "spp": 1}}),
    # materials from mesh files
    "pbr_spheres": (0.4, {"raster": {"backend": "raster"},
                          "trace": {"backend": "trace", "spp": 1}}),
    "cornell_box_mtl": (0.5, {"": {"backend": "trace", "spp": 1}}),
    "spot_gltf": (0.5, {"": {}}),
    # animation: one representative frame ("time" in seconds); "shutter" renders
    # that frame with motion blur through cgrender.animate (frame = time * fps)
    "robot_arm_ik": (0.5, {"": {"time": 0.5}}),
    "mocap_walk": (0.5, {"": {"time": 1.0}}),
    "skinned_bend": (0.5, {"": {"time": 1.0}}),
    # glTF clip, skin and blend shapes: the smile and the open mouth
    "expressions": (0.5, {"smile": {"time": 1.0}, "open": {"time": 2.0}}),
    "wheel": (0.4, {"raster": {"time": 2 / 24},
                    "trace-blur": {"backend": "trace", "time": 2 / 24, "spp": 8,
                                   "shutter": 0.5}}),
}

# Same machine: renders are bit-identical.  Across CPUs and Numba/LLVM versions float
# rounding may move an edge sample or a last bit of colour, hence a tolerance.
MIN_PSNR = 40.0
MAX_FRAC = 0.005     # share of pixels differing by more than 2/255

CASES = [(scene, variant) for scene, (_, vs) in VARIANTS.items() for variant in vs]


def test_every_scene_has_a_regression_case():
    files = sorted(p.stem for p in SCENES.glob("*.yaml"))
    assert files == sorted(VARIANTS), "add new scenes to VARIANTS in tests/test_scenes.py"


def _render(scene_name, variant):
    scale, variants = VARIANTS[scene_name]
    path = SCENES / f"{scene_name}.yaml"
    base = cgrender.load_scene(path)
    overrides = dict(variants[variant])
    backend = overrides.pop("backend", "raster")
    overrides.setdefault("width", max(8, round(base.render.width * scale)))
    overrides.setdefault("height", max(8, round(base.render.height * scale)))
    shutter = overrides.pop("shutter", 0.0)
    if shutter:
        from cgrender.animate import AnimateOptions, render_frame
        t = overrides.pop("time")
        frame = round(t * base.animation.fps)
        film = render_frame(path, frame, AnimateOptions(backend=backend, shutter=shutter,
                                                        overrides=overrides))
    else:
        scene = cgrender.load_scene(path, **overrides)
        film = cgrender.render(scene, backend=backend)
    # what the PNG stores, in [0, 1]: compare in the encoded space a viewer sees
    return image_io.quantize(film.rgb, 8).astype(np.float32) / 255.0, film


@pytest.mark.parametrize("scene_name,variant", CASES,
                         ids=[f"{s}-{v}" if v else s for s, v in CASES])
def test_scene_matches_reference(scene_name, variant, update_refs):
    name = f"{scene_name}-{variant}" if variant else scene_name
    ref_path = REFS / f"{name}.png"
    new, film = _render(scene_name, variant)
    assert np.isfinite(film.rgb).all()
    if update_refs:
        film.save(ref_path)
        pytest.skip(f"updated {ref_path.relative_to(ROOT)}")
    assert ref_path.exists(), f"missing reference {ref_path}; run pytest --update-refs"
    ref = image_io.read_image(ref_path).rgb
    m = compare.compare_arrays(new, ref)
    if not compare.within_tolerance(m, min_psnr=MIN_PSNR, max_frac=MAX_FRAC):
        FAILURES.mkdir(exist_ok=True)
        film.save(FAILURES / f"{name}-new.png")
        image_io.write_png(FAILURES / f"{name}-diff.png", compare.diff_image(new, ref))
        pytest.fail(f"{name}: {m.summary()}; wrote tests/_failures/{name}-new.png and "
                    f"{name}-diff.png")
