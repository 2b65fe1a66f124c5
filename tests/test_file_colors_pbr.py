"""Materials from mesh files, the rest: vertex colours multiplying kd, the metallicRoughnessTexture per
texel, glTF cameras and lights under parent nodes, and the AOVs of emitters.  Each test
writes its own tiny files; pixels are checked against the values Blinn-Phong gives."""
from __future__ import annotations

import io
import math

import numba
import numpy as np
import pytest

import cgrender
from cgrender.geometry.file_material import pbr_to_blinn_phong
from cgrender.geometry.gltf import GltfWriter, read_gltf_cameras, read_gltf_lights
from cgrender.scene.arrays import NO_COLORS
from cgrender.scene.build import build_arrays

BACKENDS = ["raster", "trace"]

# the unit quad in z = 0 head-on under an orthographic camera, 8 x 8 pixels (pixel
# column j is x = (j + 0.5) / 8); a directional light along -z: n = v = l, so a pixel is
# kd + ks exactly (n.l = n.h = 1)
HEAD_ON = """
render: {{width: 8, height: 8, ssaa: 1, spp: 1, mode: cast, shadows: false,
          shading: {shading}, background: [0, 0, 0]}}
camera: {{type: orthographic, position: [0.5, 0.5, 3], look_at: [0.5, 0.5, 0], height: 1}}
lights: [{{type: directional, direction: {light}, intensity: [1, 1, 1]}}]
materials:
  m: {{ka: [0, 0, 0], kd: [0.8, 0.6, 1.0], ks: [0, 0, 0]}}
objects:
  - {{mesh: {mesh}{extra}}}
"""


def render(tmp_path, mesh, backend, extra="", shading="phong", light="[0, 0, -1]", aovs=()):
    p = tmp_path / "s.yaml"
    p.write_text(HEAD_ON.format(mesh=mesh, extra=extra, shading=shading, light=light))
    return cgrender.render(cgrender.load_scene(p), backend=backend, aovs=aovs)


def srgb_decode(c):
    c = np.asarray(c, np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def column_x(j):
    return (j + 0.5) / 8.0


# --------------------------------------------------------------------------- vertex colours

# left edge (x = 0) sRGB (1, 0.5, 0), right edge (x = 1) sRGB (0.2, 1, 0.5)
LEFT = np.array([1.0, 0.5, 0.0])
RIGHT = np.array([0.2, 1.0, 0.5])
COLOR_OBJ = ("v 0 0 0 {l}\nv 1 0 0 {r}\nv 1 1 0 {r}\nv 0 1 0 {l}\nf 1 2 3\nf 1 3 4\n")


def colour_obj(tmp_path):
    fmt = lambda c: " ".join(f"{x:g}" for x in c)       # noqa: E731
    (tmp_path / "c.obj").write_text(COLOR_OBJ.format(l=fmt(LEFT), r=fmt(RIGHT)))
    return "c.obj"


@pytest.mark.parametrize("backend", BACKENDS)
def test_obj_vertex_colours_multiply_kd_interpolated_in_linear(tmp_path, backend):
    film = render(tmp_path, colour_obj(tmp_path), backend, extra=", material: m")
    kd = np.array([0.8, 0.6, 1.0])
    for j in range(8):
        x = column_x(j)
        # OBJ colours are sRGB-encoded: decoded at the vertices, interpolated linearly
        c = (1 - x) * srgb_decode(LEFT) + x * srgb_decode(RIGHT)
        np.testing.assert_allclose(film.rgb[:, j], np.tile(kd * c, (8, 1)), atol=2e-5,
                                   err_msg=f"column {j}")


@pytest.mark.parametrize("backend", BACKENDS)
def test_albedo_aov_is_the_textured_kd_times_the_vertex_colour(tmp_path, backend):
    # a checker kd texture (2 x 2 cells over the quad, red / blue, nearest) on the
    # vertex-coloured quad, head-on: the pixel is kd exactly (n.l = 1, ks = ka = 0), so
    # the albedo AOV must equal the image, in both backends
    fmt = lambda c: " ".join(f"{x:g}" for x in c)       # noqa: E731
    (tmp_path / "t.obj").write_text(
        f"v 0 0 0 {fmt(LEFT)}\nv 1 0 0 {fmt(RIGHT)}\nv 1 1 0 {fmt(RIGHT)}\n"
        f"v 0 1 0 {fmt(LEFT)}\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
        "f 1/1 2/2 3/3\nf 1/1 3/3 4/4\n")
    p = tmp_path / "s.yaml"
    p.write_text(HEAD_ON.format(mesh="t.obj", extra=", material: m", shading="phong",
                                light="[0, 0, -1]").replace(
        "kd: [0.8, 0.6, 1.0]", "kd: {type: checker, scale: [2, 2], "
        "colors: [[1, 0, 0], [0, 0, 1]], filter: nearest}"))
    film = cgrender.render(cgrender.load_scene(p), backend=backend, aovs=("albedo",))
    alb = film.aovs["albedo"]
    for j in range(8):
        x = column_x(j)
        c = (1 - x) * srgb_decode(LEFT) + x * srgb_decode(RIGHT)
        for i in range(8):
            y = 1.0 - (i + 0.5) / 8.0        # image row i, top first
            cell = [1.0, 0.0, 0.0] if (int(2 * x) + int(2 * y)) % 2 == 0 else [0.0, 0.0, 1.0]
            np.testing.assert_allclose(alb[i, j], np.array(cell) * c, atol=2e-5,
                                       err_msg=f"pixel {i}, {j}")
    np.testing.assert_allclose(alb, film.rgb, atol=2e-5)


@pytest.mark.parametrize("shading", ["flat", "gouraud"])
def test_raster_flat_and_gouraud_use_the_colours(tmp_path, shading):
    film = render(tmp_path, colour_obj(tmp_path), "raster", extra=", material: m",
                  shading=shading)
    kd = np.array([0.8, 0.6, 1.0])
    lin_l, lin_r = srgb_decode(LEFT), srgb_decode(RIGHT)
    if shading == "gouraud":   # lit at the vertices, interpolated: the same affine field
        for j in range(8):
            x = column_x(j)
            np.testing.assert_allclose(film.rgb[3, j], kd * ((1 - x) * lin_l + x * lin_r),
                                       atol=2e-5)
    else:                      # one colour per triangle, at its centroid
        lower = kd * (lin_l + 2 * lin_r) / 3    # triangle 1 2 3 (two right vertices)
        upper = kd * (2 * lin_l + lin_r) / 3    # triangle 1 3 4
        np.testing.assert_allclose(film.rgb[7, 6], lower, atol=2e-5)    # below the diagonal
        np.testing.assert_allclose(film.rgb[0, 1], upper, atol=2e-5)


def test_perspective_correct_colours_match_the_tracer(tmp_path):
    # a quad receding from a perspective camera: the rasterizer's perspective-correct
    # interpolation must give what the tracer computes at each exact hit
    colour_obj(tmp_path)
    text = ("render: {width: 16, height: 16, ssaa: 1, spp: 1, mode: cast, shadows: false,"
            " background: [0, 0, 0]}\n"
            "camera: {position: [0.5, -0.4, 0.7], look_at: [0.5, 0.5, 0], up: [0, 0, 1], "
            "fov: 60}\n"
            "lights: [{type: directional, direction: [0, 0, -1], intensity: [1, 1, 1]}]\n"
            "materials:\n  m: {ka: [0, 0, 0], kd: [1, 1, 1], ks: [0, 0, 0]}\n"
            "objects:\n  - {mesh: c.obj, material: m}\n")
    p = tmp_path / "p.yaml"
    p.write_text(text)
    sc = cgrender.load_scene(p)
    ras = cgrender.render(sc, backend="raster").rgb
    tr = cgrender.render(sc, backend="trace").rgb
    inside = (ras.sum(axis=2) > 0) & (tr.sum(axis=2) > 0)
    assert inside.sum() > 60
    np.testing.assert_allclose(ras[inside], tr[inside], atol=2e-4)
    # and the colour really varies across the image (red falls off to the right)
    rows = np.flatnonzero(inside.any(axis=1))
    r = ras[rows[len(rows) // 2]]
    lit = r[:, 0] > 0
    assert r[lit, 0][0] > 1.5 * r[lit, 0][-1]


@pytest.mark.parametrize("backend", BACKENDS)
def test_ply_8bit_colours_are_srgb(tmp_path, backend):
    rgb8 = [(255, 128, 0), (51, 255, 128)]
    verts = [(0, 0, *rgb8[0]), (1, 0, *rgb8[1]), (1, 1, *rgb8[1]), (0, 1, *rgb8[0])]
    text = ("ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
            "property float z\nproperty uchar red\nproperty uchar green\n"
            "property uchar blue\nelement face 2\nproperty list uchar int vertex_indices\n"
            "end_header\n" + "".join(f"{x} {y} 0 {r} {g} {b}\n" for x, y, r, g, b in verts)
            + "3 0 1 2\n3 0 2 3\n")
    (tmp_path / "c.ply").write_text(text)
    film = render(tmp_path, "c.ply", backend, extra=", material: m")
    lin = srgb_decode(np.array(rgb8) / 255.0)
    x = column_x(0)
    want = np.array([0.8, 0.6, 1.0]) * ((1 - x) * lin[0] + x * lin[1])
    np.testing.assert_allclose(film.rgb[4, 0], want, atol=2e-5)


def colour_gltf(path, colors, material):
    w = GltfWriter()
    pos = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], np.float32)
    attrs = {"POSITION": w.accessor(pos),
             "COLOR_0": w.accessor(np.asarray(colors, np.float32)),
             "TEXCOORD_0": w.accessor(np.array([[0, 1], [1, 1], [1, 0], [0, 0]], np.float32))}
    w.doc["materials"] = [material]
    w.doc["meshes"] = [{"primitives": [{"attributes": attrs, "material": 0,
                                        "indices": w.accessor(np.array([0, 1, 2, 0, 2, 3],
                                                                       np.uint16))}]}]
    w.doc["nodes"] = [{"mesh": 0}]
    w.doc["scenes"] = [{"nodes": [0]}]
    w.save(path)
    return path.name


@pytest.mark.parametrize("backend", BACKENDS)
def test_gltf_color_0_is_linear_and_multiplies_the_base_colour(tmp_path, backend):
    c = [[0.25, 0.5, 1.0]] * 4
    name = colour_gltf(tmp_path / "c.gltf", c, {"pbrMetallicRoughness": {
        "baseColorFactor": [0.8, 0.8, 0.4, 1], "metallicFactor": 0, "roughnessFactor": 1}})
    film = render(tmp_path, name, backend)
    # kd = base * COLOR_0 (no decoding), ks = F0 = 0.04 untinted (dielectric)
    np.testing.assert_allclose(film.rgb[4, 4], [0.2 + 0.04, 0.4 + 0.04, 0.4 + 0.04], atol=2e-5)


def test_scenes_without_colours_give_the_kernels_the_same_types(tmp_path):
    # no extra compile: a mesh without colours carries a zero-row float32 array, typed
    # like a coloured mesh's
    (tmp_path / "plain.obj").write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 3\n")
    colour_obj(tmp_path)
    arrays = {}
    for name in ("plain.obj", "c.obj"):
        p = tmp_path / f"{name}.yaml"
        p.write_text(HEAD_ON.format(mesh=name, extra="", shading="phong", light="[0, 0, -1]"))
        arrays[name] = build_arrays(cgrender.load_scene(p))
    plain, coloured = arrays["plain.obj"].mesh, arrays["c.obj"].mesh
    assert plain.colors is NO_COLORS and plain.colors.shape == (0, 3)
    assert coloured.colors.shape == (4, 3)
    assert numba.typeof(plain) == numba.typeof(coloured)


def test_objects_without_colours_are_white_next_to_coloured_ones(tmp_path):
    colour_obj(tmp_path)
    text = HEAD_ON.format(mesh="c.obj", extra="", shading="phong", light="[0, 0, -1]")
    text += "  - {primitive: sphere, radius: 0.1, center: [5, 5, 5]}\n"
    p = tmp_path / "two.yaml"
    p.write_text(text)
    a = build_arrays(cgrender.load_scene(p))
    sphere = a.mesh.object_id == 1
    np.testing.assert_array_equal(a.mesh.colors[a.mesh.indices[sphere].ravel()], 1.0)
    np.testing.assert_allclose(a.mesh.colors[:4], srgb_decode([LEFT, RIGHT, RIGHT, LEFT]),
                               rtol=1e-6)


# ------------------------------------------------------------- metallicRoughness per texel

def png_bytes(rgb8):
    from PIL import Image
    buf = io.BytesIO()
    Image.fromarray(np.asarray(rgb8, np.uint8)).save(buf, format="PNG")
    return buf.getvalue()


def mr_gltf(path, base_png=None):
    """The unit quad with a 2 x 1 metallicRoughnessTexture: left texel G = 255 (rough 1),
    B = 0 (dielectric); right texel G = 178 (roughness 178/255), B = 255 (metal)."""
    w = GltfWriter()
    pos = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], np.float32)
    uv = np.array([[0, 1], [1, 1], [1, 0], [0, 0]], np.float32)
    attrs = {"POSITION": w.accessor(pos), "TEXCOORD_0": w.accessor(uv)}
    pbr = {"baseColorFactor": [0.8, 0.6, 0.4, 1], "metallicFactor": 1, "roughnessFactor": 1,
           "metallicRoughnessTexture": {"index": 0}}
    images = [w.image(png_bytes([[[0, 255, 0], [0, 178, 255]]]))]
    if base_png is not None:
        images.append(w.image(base_png))
        pbr["baseColorTexture"] = {"index": 1}
    w.doc["samplers"] = [{"magFilter": 9728, "minFilter": 9728}]
    w.doc["textures"] = [{"source": i, "sampler": 0} for i in images]
    w.doc["materials"] = [{"pbrMetallicRoughness": pbr}]
    w.doc["meshes"] = [{"primitives": [{"attributes": attrs, "material": 0,
                                        "indices": w.accessor(np.array([0, 1, 2, 0, 2, 3],
                                                                       np.uint16))}]}]
    w.doc["nodes"] = [{"mesh": 0}]
    w.doc["scenes"] = [{"nodes": [0]}]
    w.save(path)
    return path.name


# light 60 degrees off the normal, in the xz plane: n.l = 1/2, n.h = cos 30 degrees
OFF_AXIS = "[-0.8660254037844386, 0, -0.5]"


def blinn_phong(kd, ks, p):
    return np.asarray(kd) * 0.5 + np.asarray(ks) * math.cos(math.radians(30)) ** p


@pytest.mark.parametrize("backend", BACKENDS)
def test_metallic_roughness_texture_per_texel(tmp_path, backend):
    name = mr_gltf(tmp_path / "mr.glb")
    film = render(tmp_path, name, backend, light=OFF_AXIS)
    base = np.array([0.8, 0.6, 0.4])
    left = pbr_to_blinn_phong(base, 0.0, 1.0)        # kd = base, ks = 0.04, p = 1
    right = pbr_to_blinn_phong(base, 1.0, 178 / 255)  # kd = 0, ks = base, p = 2/a^2 - 2
    assert right["shininess"] == pytest.approx(2 / (178 / 255) ** 4 - 2)
    want_l = blinn_phong(left["kd"], left["ks"], left["shininess"])
    want_r = blinn_phong(right["kd"], right["ks"], right["shininess"])
    for j in range(8):
        want = want_l if j < 4 else want_r
        np.testing.assert_allclose(film.rgb[:, j], np.tile(want, (8, 1)), atol=2e-5,
                                   err_msg=f"column {j}")
    assert np.abs(want_r - want_l).min() > 0.05       # two clearly different halves


@pytest.mark.parametrize("backend", BACKENDS)
def test_base_colour_factor_times_texture_feeds_the_metal_highlight(tmp_path, backend):
    # base texture: one sRGB texel (188, 255, 255) -> linear (0.5, 1, 1); x factor
    base_png = png_bytes([[[188, 255, 255]]])
    name = mr_gltf(tmp_path / "mrb.glb", base_png=base_png)
    film = render(tmp_path, name, backend, light=OFF_AXIS)
    base = np.array([0.8, 0.6, 0.4]) * srgb_decode(np.array([188, 255, 255]) / 255.0)
    left = pbr_to_blinn_phong(base, 0.0, 1.0)
    right = pbr_to_blinn_phong(base, 1.0, 178 / 255)
    np.testing.assert_allclose(film.rgb[4, 1], blinn_phong(left["kd"], left["ks"], 1.0),
                               atol=2e-5)
    np.testing.assert_allclose(film.rgb[4, 6],
                               blinn_phong(right["kd"], right["ks"], right["shininess"]),
                               atol=2e-5)


def test_metallic_roughness_slots_in_the_arrays(tmp_path):
    name = mr_gltf(tmp_path / "mr.glb")
    p = tmp_path / "a.yaml"
    p.write_text(HEAD_ON.format(mesh=name, extra="", shading="phong", light="[0, 0, -1]"))
    a = build_arrays(cgrender.load_scene(p))
    r = a.mesh.material_id[0]
    assert a.textures.mat_mr[r] >= 0
    np.testing.assert_allclose(a.textures.mat_pbr[r], [0.8, 0.6, 0.4, 1, 1, 1], rtol=1e-6)
    # the scene's own materials are not converted per point
    others = [k for k in range(a.textures.mat_pbr.shape[0]) if k != r]
    assert others and (a.textures.mat_pbr[others] == 0).all()


# ----------------------------------------------------- cameras and lights under parent nodes

def rot_y(deg):
    a = math.radians(deg)
    return np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])


def camera_rig_gltf(path):
    """A red unit quad in z = 0 (facing +z), and a camera node (carrying a point light)
    under a parent "rig" rotated 90 degrees about y and translated: only the whole chain
    puts the camera at (0.5, 0.5, 4) looking down -z at the quad's centre."""
    w = GltfWriter()
    pos = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], np.float32)
    w.doc["materials"] = [{"pbrMetallicRoughness": {"baseColorFactor": [1, 0, 0, 1],
                                                    "metallicFactor": 0}}]
    w.doc["meshes"] = [{"primitives": [{"attributes": {"POSITION": w.accessor(pos)},
                                        "material": 0,
                                        "indices": w.accessor(np.array([0, 1, 2, 0, 2, 3],
                                                                       np.uint16))}]}]
    s = math.sqrt(0.5)
    # parent: rotation +90 degrees about y (quaternion (0, sin 45, 0, cos 45)), then
    # translation (0.5, 0.5, 0); child (camera): local translation (-4, 0, 0) and a local
    # rotation of -90 degrees about y, so its world -z is the world -z
    w.doc["cameras"] = [{"type": "perspective", "name": "rigged",
                         "perspective": {"yfov": 0.5, "znear": 0.1, "zfar": 100}}]
    w.doc["extensions"] = {"KHR_lights_punctual": {"lights": [
        {"type": "point", "intensity": 16.0, "color": [1, 1, 1]},
        {"type": "directional", "intensity": 1.0}]}}
    w.doc["extensionsUsed"] = ["KHR_lights_punctual"]
    w.doc["nodes"] = [
        {"mesh": 0},
        {"name": "rig", "translation": [0.5, 0.5, 0], "rotation": [0, s, 0, s],
         "children": [2, 3]},
        {"camera": 0, "translation": [-4, 0, 0], "rotation": [0, -s, 0, s],
         "extensions": {"KHR_lights_punctual": {"light": 0}}},
        {"scale": [2, 2, 2], "extensions": {"KHR_lights_punctual": {"light": 1}}},
    ]
    w.doc["scenes"] = [{"nodes": [0, 1]}]
    w.save(path)
    return path


def test_gltf_camera_and_lights_follow_the_parent_chain(tmp_path):
    p = camera_rig_gltf(tmp_path / "rig.gltf")
    (cam,) = read_gltf_cameras(p)
    # world = T(0.5, 0.5, 0) R_y(90) [T(-4, 0, 0) R_y(-90)]: R_y(90) (-4, 0, 0) = (0, 0, 4)
    np.testing.assert_allclose(cam["position"], [0.5, 0.5, 4], atol=1e-12)
    np.testing.assert_allclose(np.subtract(cam["look_at"], cam["position"]), [0, 0, -1],
                               atol=1e-12)
    np.testing.assert_allclose(cam["up"], [0, 1, 0], atol=1e-12)
    assert cam["fov"] == pytest.approx(math.degrees(0.5))
    warnings: list = []
    point, sun = read_gltf_lights(p, warnings)
    np.testing.assert_allclose(point["position"], [0.5, 0.5, 4], atol=1e-12)
    # the directional light's node: under the rig, rotated 90 degrees about y (scale
    # does not change a direction): -z -> R_y(90) (0, 0, -1) = (-1, 0, 0)
    np.testing.assert_allclose(sun["direction"], rot_y(90) @ [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(sun["direction"], [-1, 0, 0], atol=1e-12)


@pytest.mark.parametrize("backend", BACKENDS)
def test_rigged_gltf_camera_sees_the_quad_centred(tmp_path, backend):
    camera_rig_gltf(tmp_path / "rig.gltf")
    s = tmp_path / "rig.yaml"
    s.write_text("render: {width: 9, height: 9, ssaa: 1, spp: 1, mode: cast, shadows: false,"
                 " background: [0, 0, 1]}\n"
                 "camera: {from: rig.gltf}\n"
                 "lights: [{from: rig.gltf}]\n"
                 "objects:\n  - {mesh: rig.gltf}\n")
    rgb = cgrender.render(cgrender.load_scene(s), backend=backend).rgb
    # the point light sits at the eye, 4 units from the quad: E = 16 / 16 = 1 on the
    # centre, n = v = l there: kd + ks = (1.04, 0.04, 0.04); the directional light (-x)
    # grazes the quad and adds nothing; the quad spans 2 atan(0.5 / 4) < yfov 0.5, so
    # the corners see the blue background
    np.testing.assert_allclose(rgb[4, 4], [1.04, 0.04, 0.04], atol=2e-3)
    for y, x in ((0, 0), (0, 8), (8, 0), (8, 8)):
        np.testing.assert_allclose(rgb[y, x], [0, 0, 1], atol=1e-6)
    assert (rgb[4, :, 0] > 0.5).sum() == (rgb[:, 4, 0] > 0.5).sum()     # centred, square


# ----------------------------------------------------------------------- emitter AOVs

LOOK_UP = ("render: {width: 8, height: 8, background: [0, 0, 0], mode: cast}\n"
           "camera: {type: orthographic, position: [0, 0, 0], look_at: [0, 3, 0], "
           "up: [0, 0, 1], height: 4.0}\n"
           "lights:\n  - {type: area, position: [0, 2, 0], u: [2, 0, 0], v: [0, 0, 2], "
           "intensity: [2, 1, 0.5]}\n"
           "materials:\n  m: {kd: [0.5, 0.5, 0.5]}\n"
           "objects:\n  - {primitive: sphere, radius: 0.45, center: [0, 1, 0], "
           "material: m}\n")


@pytest.mark.parametrize("backend", BACKENDS)
def test_camera_ray_on_an_emitter_reports_its_depth_and_normal(tmp_path, backend):
    p = tmp_path / "up.yaml"
    p.write_text(LOOK_UP)
    film = cgrender.render(cgrender.load_scene(p), backend=backend,
                           aovs=("depth", "normal", "albedo"))
    z, n, alb = film.aovs["Z"], film.aovs["N"], film.aovs["albedo"]
    # the image spans x, z in [-2, 2] (0.5 per pixel); the light covers [-1, 1]^2 =
    # pixels 2..5; the sphere (radius 0.45 at y = 1) hides the centre 2 x 2 pixels
    # (centres 0.354 from its axis), at depth 1 - sqrt(0.45^2 - 0.125) = 0.722
    light = np.zeros((8, 8), bool)
    light[2:6, 2:6] = True
    sphere = np.zeros((8, 8), bool)
    sphere[3:5, 3:5] = True
    only_light = light & ~sphere
    np.testing.assert_allclose(film.rgb[only_light], np.tile([0.5, 0.25, 0.125],
                                                             (only_light.sum(), 1)), atol=1e-6)
    np.testing.assert_allclose(z[only_light], 2.0, atol=1e-5)          # y = 2 from y = 0
    np.testing.assert_allclose(n[only_light], np.tile([0, -1, 0], (only_light.sum(), 1)),
                               atol=1e-6)                             # emitting side, down
    np.testing.assert_allclose(alb[only_light], 0.0)
    assert np.isinf(z[~light]).all() and (n[~light] == 0).all()       # misses stay misses
    # the sphere in front of the light is depth-tested against it (both backends)
    assert (z[sphere] < 0.76).all() and (z[sphere] > 0.7).all()
    assert (alb[sphere] > 0.4).all()
