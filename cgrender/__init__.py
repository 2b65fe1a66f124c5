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
from importlib import import_module

__all__ = ["load_scene", "render", "Film", "CgrenderError", "RayScene", "Hits"]
__version__ = "0.1.0"

# The public names resolve on first use (PEP 562), so ``import cgrender`` costs nothing and
# the command line can decide how Numba is imported before any kernel module loads it.
# Every kernel module imports core.jit, which installs the kernel cache locator first.
_PUBLIC = {"load_scene": ".api", "render": ".api", "Film": ".film.film",
           "CgrenderError": ".errors", "RayScene": ".rayscene", "Hits": ".rayscene"}


def __getattr__(name):
    module = _PUBLIC.get(name)
    if module is None:
        raise AttributeError(f"module 'cgrender' has no attribute {name!r}")
    value = getattr(import_module(module, __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
