"""Reference timings from Mesa's llvmpipe, the CPU OpenGL rasterizer, through moderngl.

Used by ``bench_raster.py`` to time the same mesh, camera, lights and material as cgrender's
rasterizer.  Needs the optional ``bench`` extra (moderngl) and, on Debian, the packages
``libegl1 libegl-mesa0 libgl1-mesa-dri``.  Nothing in the ``cgrender`` package imports this.

The GL side mirrors cgrender's conventions:

- camera: ``look_at(eye, target, up)`` with the camera looking down -z, OpenGL perspective
  with vertical ``fov_y`` in degrees, aspect = width / height;
- per-pixel Blinn-Phong in world space, linear RGB out (no tonemap, no sRGB)::

      L = ka Ia + sum_lights [ kd E max(0, n.l) + ks E max(0, n.h)^p ],   h = normalize(v + l)
      E = I / r^2 for a point light at distance r,  E = E_dir for a directional light

  with the directional light's ``direction`` the way the light travels (so l = -direction);
- the shading normal is flipped towards the viewer (two-sided), depth test on, no culling.

The thread count of llvmpipe is read from ``LP_NUM_THREADS`` when the first context is
created; :func:`gl_context` sets it from its ``threads`` argument if it is not already set,
and later calls in the same process keep whatever the first one got.
"""
from __future__ import annotations

import math
import os
import statistics
import time
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CameraParams:
    eye: tuple = (0.0, 0.0, 3.2)
    target: tuple = (0.0, 0.0, 0.0)
    up: tuple = (0.0, 1.0, 0.0)
    fov_y: float = 45.0          # vertical field of view, degrees
    near: float = 0.1
    far: float = 100.0


@dataclass(frozen=True)
class LightParams:
    ambient: tuple = (0.1, 0.1, 0.1)             # Ia
    point_position: tuple = (2.0, 3.0, 4.0)
    point_intensity: tuple = (25.0, 25.0, 25.0)  # I, falls off as I / r^2
    dir_direction: tuple = (-0.57735027, -0.57735027, -0.57735027)  # direction light travels
    dir_intensity: tuple = (0.3, 0.3, 0.35)      # E


@dataclass(frozen=True)
class MaterialParams:
    ka: tuple = (0.8, 0.3, 0.2)
    kd: tuple = (0.8, 0.3, 0.2)
    ks: tuple = (0.5, 0.5, 0.5)
    shininess: float = 32.0


# --------------------------------------------------------------------------- matrices

def look_at(eye, target, up) -> np.ndarray:
    """World -> camera (4, 4) float64; rows of the rotation are (right, up', -forward)."""
    eye = np.asarray(eye, dtype=np.float64)
    f = np.asarray(target, dtype=np.float64) - eye
    f /= np.linalg.norm(f)
    r = np.cross(f, np.asarray(up, dtype=np.float64))
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = r, u, -f
    m[:3, 3] = -(m[:3, :3] @ eye)
    return m


def perspective(fov_y_degrees: float, aspect: float, near: float, far: float) -> np.ndarray:
    """OpenGL perspective projection (4, 4) float64, w_clip = -z_camera."""
    f = 1.0 / math.tan(math.radians(fov_y_degrees) / 2.0)
    m = np.zeros((4, 4))
    m[0, 0] = f / aspect
    m[1, 1] = f
    m[2, 2] = (far + near) / (near - far)
    m[2, 3] = 2.0 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


# --------------------------------------------------------------------------- GL objects

_VERTEX_SHADER = """
#version 330
uniform mat4 u_view_proj;
in vec3 in_position;
in vec3 in_normal;
out vec3 v_position;
out vec3 v_normal;
void main() {
    v_position = in_position;
    v_normal = in_normal;
    gl_Position = u_view_proj * vec4(in_position, 1.0);
}
"""

_FRAGMENT_SHADER = """
#version 330
uniform vec3 u_eye;
uniform vec3 u_ambient;
uniform vec3 u_point_position;
uniform vec3 u_point_intensity;
uniform vec3 u_dir_direction;   // direction the light travels
uniform vec3 u_dir_intensity;
uniform vec3 u_ka;
uniform vec3 u_kd;
uniform vec3 u_ks;
uniform float u_shininess;
in vec3 v_position;
in vec3 v_normal;
out vec4 f_color;

vec3 blinn_phong(vec3 n, vec3 v, vec3 l, vec3 E) {
    vec3 h = normalize(v + l);
    return u_kd * E * max(0.0, dot(n, l)) + u_ks * E * pow(max(0.0, dot(n, h)), u_shininess);
}

void main() {
    vec3 n = normalize(v_normal);
    vec3 v = normalize(u_eye - v_position);
    if (dot(n, v) < 0.0) n = -n;           // two-sided: face the viewer
    vec3 L = u_ka * u_ambient;
    vec3 d = u_point_position - v_position;
    float r2 = dot(d, d);
    L += blinn_phong(n, v, d * inversesqrt(r2), u_point_intensity / r2);
    L += blinn_phong(n, v, -normalize(u_dir_direction), u_dir_intensity);
    f_color = vec4(L, 1.0);
}
"""

_CONTEXT = None


def gl_context(threads: int | None = 2):
    """The process's moderngl standalone EGL context (created once).

    ``threads`` sets ``LP_NUM_THREADS`` unless the environment already does; it only has
    an effect before the first context exists.
    """
    global _CONTEXT
    if _CONTEXT is None:
        if threads is not None:
            os.environ.setdefault("LP_NUM_THREADS", str(threads))
        import moderngl

        _CONTEXT = moderngl.create_standalone_context(backend="egl")
    return _CONTEXT


def gl_info(threads: int | None = 2) -> dict:
    """GL_RENDERER, GL_VERSION, LP_NUM_THREADS and whether the renderer is llvmpipe."""
    ctx = gl_context(threads)
    renderer = ctx.info["GL_RENDERER"]
    return {
        "gl_renderer": renderer,
        "gl_version": ctx.info["GL_VERSION"],
        "lp_num_threads": os.environ.get("LP_NUM_THREADS"),
        "is_llvmpipe": "llvmpipe" in renderer.lower(),
    }


class _Setup:
    """Buffers, program, framebuffer and uniforms for one mesh / view; release() frees them."""

    def __init__(self, ctx, positions, normals, faces, width, height, camera, lights,
                 material, float_color):
        import moderngl

        self.ctx = ctx
        positions = np.ascontiguousarray(positions, dtype=np.float32).reshape(-1, 3)
        normals = np.ascontiguousarray(normals, dtype=np.float32).reshape(-1, 3)
        faces = np.ascontiguousarray(faces, dtype=np.int32).reshape(-1, 3)
        self.n_triangles = len(faces)
        self.prog = ctx.program(vertex_shader=_VERTEX_SHADER, fragment_shader=_FRAGMENT_SHADER)
        interleaved = np.hstack([positions, normals]).astype(np.float32)
        self.vbo = ctx.buffer(interleaved.tobytes())
        self.ibo = ctx.buffer(faces.tobytes())
        self.vao = ctx.vertex_array(
            self.prog, [(self.vbo, "3f 3f", "in_position", "in_normal")],
            index_buffer=self.ibo, index_element_size=4)
        dtype = "f4" if float_color else "f1"
        self.color = ctx.renderbuffer((width, height), components=4, dtype=dtype)
        self.depth = ctx.depth_renderbuffer((width, height))  # 24-bit depth on Mesa
        self.fbo = ctx.framebuffer(color_attachments=[self.color], depth_attachment=self.depth)
        self.float_color = float_color
        self.width, self.height = width, height

        view = look_at(camera.eye, camera.target, camera.up)
        proj = perspective(camera.fov_y, width / height, camera.near, camera.far)
        view_proj = (proj @ view).astype(np.float32)
        # GLSL mat4 uniforms are column-major: write the transpose's rows.
        self.prog["u_view_proj"].write(view_proj.T.copy().tobytes())
        uniforms = {
            "u_eye": camera.eye,
            "u_ambient": lights.ambient,
            "u_point_position": lights.point_position,
            "u_point_intensity": lights.point_intensity,
            "u_dir_direction": lights.dir_direction,
            "u_dir_intensity": lights.dir_intensity,
            "u_ka": material.ka,
            "u_kd": material.kd,
            "u_ks": material.ks,
        }
        for name, value in uniforms.items():
            self.prog[name].value = tuple(float(x) for x in value)
        self.prog["u_shininess"].value = float(material.shininess)

        ctx.disable(moderngl.CULL_FACE)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.depth_func = "<"

    def frame(self):
        """Clear + draw (asynchronous until finish / read)."""
        self.fbo.use()
        self.fbo.clear(0.0, 0.0, 0.0, 1.0, depth=1.0)
        self.vao.render()

    def read_rgb(self) -> np.ndarray:
        """The colour buffer as (H, W, 3) float32, row 0 at the top."""
        if self.float_color:
            data = self.fbo.read(components=3, dtype="f4")
            img = np.frombuffer(data, dtype=np.float32)
        else:
            data = self.fbo.read(components=3, dtype="f1")
            img = np.frombuffer(data, dtype=np.uint8).astype(np.float32) / 255.0
        return img.reshape(self.height, self.width, 3)[::-1]

    def release(self):
        for obj in (self.vao, self.fbo, self.color, self.depth, self.ibo, self.vbo, self.prog):
            obj.release()


def llvmpipe_frame_ms(positions, normals, faces, width: int = 1920, height: int = 1080,
                      camera: CameraParams = CameraParams(), lights: LightParams = LightParams(),
                      material: MaterialParams = MaterialParams(), repeats: int = 5, *,
                      warmup: int = 2, float_color: bool = True,
                      threads: int | None = 2) -> dict:
    """Median milliseconds per frame of llvmpipe drawing the mesh with per-pixel Blinn-Phong.

    positions, normals : (n, 3) float32, world space;  faces : (m, 3) int32.
    Geometry is uploaded once, outside the timing.  Two timings, each the median of
    ``repeats`` frames after ``warmup`` untimed ones:

    - ``ms_per_frame``: clear + draw + ``ctx.finish()`` (the image is in the framebuffer);
    - ``ms_per_frame_readback``: clear + draw + ``fbo.read()`` of the RGB colour into a numpy
      array (cgrender hands back a numpy image, so this is the like-for-like figure).

    Returns a dict with those, the individual samples, ``triangles``, the size, the colour
    format and :func:`gl_info`'s fields.
    """
    ctx = gl_context(threads)
    info = gl_info(threads)
    setup = _Setup(ctx, positions, normals, faces, width, height, camera, lights, material,
                   float_color)
    try:
        for _ in range(max(warmup, 1)):
            setup.frame()
            setup.read_rgb()
        finish_ms = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            setup.frame()
            ctx.finish()
            finish_ms.append((time.perf_counter() - t0) * 1e3)
        readback_ms = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            setup.frame()
            img = setup.read_rgb()
            readback_ms.append((time.perf_counter() - t0) * 1e3)
        del img
    finally:
        setup.release()
    return {
        "ms_per_frame": statistics.median(finish_ms),
        "ms_per_frame_readback": statistics.median(readback_ms),
        "samples_ms": finish_ms,
        "samples_readback_ms": readback_ms,
        "triangles": int(len(faces)),
        "width": width,
        "height": height,
        "color_format": "RGBA32F" if float_color else "RGBA8",
        **info,
    }


def llvmpipe_image(positions, normals, faces, width: int = 320, height: int = 240,
                   camera: CameraParams = CameraParams(), lights: LightParams = LightParams(),
                   material: MaterialParams = MaterialParams(), *, float_color: bool = True,
                   threads: int | None = 2) -> np.ndarray:
    """The llvmpipe render as (H, W, 3) float32 linear RGB, row 0 at the top."""
    ctx = gl_context(threads)
    setup = _Setup(ctx, positions, normals, faces, width, height, camera, lights, material,
                   float_color)
    try:
        setup.frame()
        return setup.read_rgb().copy()
    finally:
        setup.release()


def save_png(img: np.ndarray, path) -> None:
    """Write linear (H, W, 3) float RGB as an sRGB-encoded 8-bit PNG (for eyeballing)."""
    from PIL import Image

    c = np.clip(img, 0.0, 1.0)
    srgb = np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1.0 / 2.4) - 0.055)
    Image.fromarray((srgb * 255.0 + 0.5).astype(np.uint8)).save(path)


if __name__ == "__main__":
    # Sanity check: a lit sphere at 320x240 in /tmp/llvmpipe_check.png.
    import sys

    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from bench_raster import sphere_mesh

    p, n, f = sphere_mesh(4)
    print(gl_info())
    save_png(llvmpipe_image(p, n, f), "/tmp/llvmpipe_check.png")
    print("wrote /tmp/llvmpipe_check.png")
