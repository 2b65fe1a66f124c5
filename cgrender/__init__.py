"""cgrender: a command-line batch renderer for the classic graphics pipeline.

Python API::

    scene = cgrender.load_scene(path, **overrides)      # -> Scene (validated IR)
    film = cgrender.render(scene, backend="raster", aovs=("depth", "normal"))
    film.rgb            # (H, W, 3) float32, linear RGB
    film.aovs["Z"]      # (H, W) float32 camera-space depth, +inf on background
    film.aovs["N"]      # (H, W, 3) float32 world-space unit normal, 0 on background
    film.save("out.exr")

    rays = cgrender.RayScene(vertices, faces, accel="bvh")   # ray queries on a mesh
    hits = rays.intersect(origins, directions)          # hits.t, .triangle, .barycentric
    blocked = rays.occluded(origins, directions, t_max)
"""
from .api import load_scene, render
from .core import jit as _jit  # noqa: F401  (first: installs the kernel cache locator)
from .errors import CgrenderError
from .film.film import Film
from .rayscene import Hits, RayScene

__all__ = ["load_scene", "render", "Film", "CgrenderError", "RayScene", "Hits"]
__version__ = "0.1.0"
