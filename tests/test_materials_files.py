"""Materials from mesh files: OBJ/MTL and glTF read into per-face materials,
overrides, textures, cameras and lights from glTF, and every malformed file a clear
error.  Each test writes the tiny files it needs; pixels are checked against the
Blinn-Phong values they must have."""
import io
import json
import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cgrender import api
from cgrender.cli import main
from cgrender.errors import MeshError
from cgrender.film import image_io
from cgrender.geometry.file_material import pbr_to_blinn_phong
from cgrender.geometry.gltf import GltfWriter, read_gltf_cameras, read_gltf_lights
from cgrender.geometry.mesh_io import load_mesh
from cgrender.geometry.mtl import read_mtl
from cgrender.scene.build import build_arrays
from cgrender.scene.loader import load_scene

ROOT = Path(__file__).resolve().parent.parent

# a unit quad in z = 0 seen head-on by an orthographic camera: every pixel sees it, with
# n = v = l, so a pixel is kd * E + ks * E (n.h = 1) exactly
QUAD_SCENE = """
render: {{width: 8, height: 8, ssaa: 1, spp: 1, mode: cast, shadows: false}}
camera: {{type: orthographic, position: [0.5, 0.5, 3], look_at: [0.5, 0.5, 0], height: 1}}
lights: [{{type: directional, direction: [0, 0, -1], intensity: [1, 1, 1]}}]
objects:
  - {{mesh: {mesh}{extra}}}
{tail}"""


def scene_file(tmp_path, mesh, extra="", tail=""):
    p = tmp_path / "s.yaml"
    p.write_text(QUAD_SCENE.format(mesh=mesh, extra=extra, tail=tail))
    return p


def render(path, backend):
    return api.render(load_scene(path), backend=backend).rgb


# two triangles of the unit quad, one per material, written with relative indices
TWO_MTL_OBJ = """mtllib two.mtl
v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0
vt 0 0
vt 1 0
vt 1 1
vt 0 1
g quad
usemtl red
f -4/-4 -3/-3 -2/-2
usemtl green
f 1/1 3/3 4/4
"""
TWO_MTL = """# two colours
newmtl red
Kd 0.8 0.1 0.1
Ks 0.1 0.1 0.1
Ns 10
newmtl green
Kd 0.1 0.6 0.2
"""


def write_two(tmp_path, mtl=TWO_MTL, obj=TWO_MTL_OBJ):
    (tmp_path / "two.obj").write_text(obj)
    (tmp_path / "two.mtl").write_text(mtl)
    return tmp_path / "two.obj"


# --------------------------------------------------------------------------- OBJ reader


def test_obj_relative_indices_and_two_usemtl_groups(tmp_path):
    m = load_mesh(write_two(tmp_path))
    assert [fm.name for fm in m.materials] == ["red", "green"]
    assert m.face_material.tolist() == [0, 1]
    np.testing.assert_array_equal(m.positions[m.faces[0]], [[0, 0, 0], [1, 0, 0], [1, 1, 0]])
    np.testing.assert_array_equal(m.positions[m.faces[1]], [[0, 0, 0], [1, 1, 0], [0, 1, 0]])
    assert m.materials[0].kd == (0.8, 0.1, 0.1) and m.materials[0].shininess == 10
    assert m.warnings == []


def test_obj_relative_indices_count_from_the_statements_read_so_far(tmp_path):
    # the second triangle's -3 -2 -1 refers to the three vertices just above it
    text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\nv 0 0 5\nv 1 0 5\nv 0 1 5\nf -3 -2 -1\n"
    p = tmp_path / "rel.obj"
    p.write_text(text)
    m = load_mesh(p)
    z = m.positions[m.faces][:, :, 2]
    np.testing.assert_array_equal(z, [[0, 0, 0], [5, 5, 5]])


def test_obj_every_face_form_colours_and_continuation(tmp_path):
    text = ("v 0 0 0 1 0 0\nv 1 0 0 0 1 0\nv 1 1 0 0 0 1\nv 0 1 0 1 1 1\n"
            "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 0 1\n"
            "o a\nf 1 2 3\ng b\nf 1/1 3/3 \\\n 4/4\nf 1//1 2//1 3//1\nf 1/1/1 2/2/1 3/3/1\n")
    p = tmp_path / "forms.obj"
    p.write_text(text)
    from cgrender.geometry.obj import read_obj
    d = read_obj(p)
    assert d.sizes.tolist() == [3, 3, 3, 3]
    assert d.group_names == ["a", "b"] and d.face_group.tolist() == [0, 1, 1, 1]
    assert d.face_line.tolist() == [11, 13, 15, 16]       # the continued face keeps line 13
    np.testing.assert_array_equal(d.colors, [[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]])
    m = load_mesh(p)
    assert m.colors is not None and len(m.faces) == 4
    # corners without vt/vn exist: neither can be used, with a warning
    assert m.uvs is None and m.normals is None
    assert any("could not be used" in w for w in m.warnings)


def test_polygon_and_render_paths_agree_on_relative_indices(tmp_path):
    from cgrender.geometry.polygon_io import read_obj_polygons
    p = write_two(tmp_path)
    poly = read_obj_polygons(p)
    m = load_mesh(p)
    for f in range(2):
        np.testing.assert_array_equal(poly.positions[poly.polygons.face(f)],
                                      m.positions[m.faces[f]])


def test_obj_reader_needs_no_trimesh():
    # the OBJ reader is our own (its speed: benchmarks/bench_setup.py); reading Spot must
    # not import trimesh, which costs a warm process most of a second
    import subprocess
    import sys
    code = ("import sys; from cgrender.geometry.mesh_io import load_mesh; "
            f"load_mesh({str(ROOT / 'assets' / 'spot.obj')!r}); "
            "print('trimesh' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT, check=True).stdout.split()
    assert out == ["False"]


def test_cornell_box_asset_keeps_every_wall():
    m = load_mesh(ROOT / "assets" / "cornell_box.obj")
    assert m.positions[:, 1].max() == pytest.approx(548.8)
    names = [fm.name for fm in m.materials]
    assert {"white", "red", "green", "light"} <= set(names)
    red = m.materials[names.index("red")]
    assert red.kd[0] > 3 * red.kd[1]
    light = m.materials[names.index("light")]
    assert max(light.ke) > 1.0


# --------------------------------------------------------------------------- MTL


def test_obj_materials_render_per_face_in_both_backends(tmp_path):
    s = scene_file(tmp_path, "two.obj")
    write_two(tmp_path)
    for backend in ("raster", "trace"):
        rgb = render(s, backend)
        # lower right triangle (red), upper left (green); no ambient term (Ka = 0)
        np.testing.assert_allclose(rgb[6, 5], [0.9, 0.2, 0.2], atol=2e-3)
        np.testing.assert_allclose(rgb[1, 2], [0.1, 0.6, 0.2], atol=2e-3)


def test_material_key_replaces_file_materials_and_override_by_name(tmp_path):
    write_two(tmp_path)
    s = scene_file(tmp_path, "two.obj", ", material: {kd: [0, 0, 1]}")
    rgb = render(s, "raster")
    np.testing.assert_allclose(rgb[6, 5], [0, 0, 1], atol=2e-3)
    np.testing.assert_allclose(rgb[1, 2], [0, 0, 1], atol=2e-3)
    s = scene_file(tmp_path, "two.obj", ", materials_override: {green: blue}",
                   "materials:\n  blue: {kd: [0, 0, 0.5]}\n")
    rgb = render(s, "raster")
    np.testing.assert_allclose(rgb[6, 5], [0.9, 0.2, 0.2], atol=2e-3)
    np.testing.assert_allclose(rgb[1, 2], [0, 0, 0.5], atol=2e-3)
    out = CliRunner().invoke(main, ["info", str(s)])
    assert out.exit_code == 0, out.output
    assert "file material 'red'" in out.output and "-> 'red': from the file" in out.output
    assert "-> 'blue': overridden by 'blue' (materials_override)" in out.output


def test_mtl_keys_and_options(tmp_path):
    png = tmp_path / "t.png"
    image_io.write_png(png, np.full((2, 2, 3), 0.5))
    (tmp_path / "k.mtl").write_text(
        "newmtl mirror\nKd 0.1 0.1 0.1\nKs 0.7 0.6 0.5\nillum 3\n"
        "newmtl glass\nKd 0 0 0\nKs 0.1 0.1 0.1\nTf 0.9 0.8 0.7\nNi 1.33\nd 0.2\nillum 7\n"
        "newmtl cut\nKd 1 1 1\nd 0.3\nmap_d -imfchan g t.png\n"
        "newmtl lamp\nKe 4 3 2\nmap_Ke t.png\n"
        "newmtl tex\nmap_Kd -s 2 3 -o 0.5 0.25 -clamp on t.png\n"
        "map_Bump -bm 0.05 t.png\nnorm t.png\nmap_Ks t.png\n"
        "newmtl tr\nTr 0.25\n")
    w = []
    mats = read_mtl(tmp_path / "k.mtl", w)
    assert w == []
    assert mats["mirror"].reflectance == (0.7, 0.6, 0.5)
    g = mats["glass"]
    assert g.transmission == (0.9, 0.8, 0.7) and g.ior == 1.33 and g.alpha_cutoff == 0.0
    c = mats["cut"]
    assert c.alpha == 0.3 and c.alpha_cutoff == 0.5 and c.alpha_map.channel == "green"
    assert mats["lamp"].ke == (4, 3, 2) and mats["lamp"].ke_map.colorspace == "srgb"
    t = mats["tex"]
    assert t.kd_map.uv_scale == (2, 3) and t.kd_map.uv_offset == (0.5, 0.25)
    assert t.kd_map.wrap == "clamp"
    assert t.bump_map.strength == 0.05 and t.normal_map.colorspace == "linear"
    assert t.ks_map is not None
    assert mats["tr"].alpha == 0.75


def test_mtl_uv_transform_applied_to_the_uvs(tmp_path):
    image_io.write_png(tmp_path / "t.png", np.full((2, 2, 3), 0.5))
    write_two(tmp_path, mtl="newmtl red\nmap_Kd -s 2 2 -o 0.5 0 t.png\nnewmtl green\n")
    m = load_mesh(tmp_path / "two.obj")
    red = m.faces[m.face_material == 0][0]
    green = m.faces[m.face_material == 1][0]
    np.testing.assert_allclose(m.uvs[red], [[0.5, 0], [2.5, 0], [2.5, 2]])
    np.testing.assert_allclose(m.uvs[green], [[0, 0], [1, 1], [0, 1]])


def test_new_array_fields_are_filled(tmp_path):
    image_io.write_png(tmp_path / "t.png", np.full((2, 2, 3), 0.5))
    write_two(tmp_path, mtl="newmtl red\nKe 1 2 3\nmap_Ke t.png\nd 0.4\n"
                            "newmtl green\nmap_d t.png\n")
    a = build_arrays(load_scene(scene_file(tmp_path, "two.obj")))
    mt, tx = a.materials, a.textures
    rows = a.mesh.material_id
    r, g = rows[0], rows[1]
    np.testing.assert_allclose(mt.ke[r], [1, 2, 3])
    assert mt.alpha[r] == pytest.approx(0.4) and mt.alpha_cutoff[r] == 0.5
    assert tx.mat_ke[r] >= 0 and tx.mat_alpha[r] == -1
    assert mt.alpha[g] == 1.0 and mt.alpha_cutoff[g] == 0.5 and tx.mat_alpha[g] >= 0
    np.testing.assert_allclose(mt.ke[g], 0)


def test_windows_paths_and_letter_case_found_with_a_warning(tmp_path):
    (tmp_path / "Tex").mkdir()
    image_io.write_png(tmp_path / "Tex" / "Blue.png", np.tile([0.0, 0.0, 1.0], (2, 2, 1)))
    write_two(tmp_path, mtl="newmtl red\nKd 1 0 0\nmap_Kd .\\tex\\BLUE.PNG\nnewmtl green\n")
    s = scene_file(tmp_path, "two.obj")
    with pytest.warns(UserWarning, match=r"two.mtl:3: texture '.\\\\tex\\\\BLUE.PNG' was found"):
        rgb = render(s, "raster")
    np.testing.assert_allclose(rgb[6, 5], [0, 0, 1], atol=2e-3)


def test_missing_texture_warns_and_keeps_the_constant(tmp_path):
    write_two(tmp_path, mtl="newmtl red\nKd 1 0 0\nmap_Kd nothere.png\nnewmtl green\n")
    s = scene_file(tmp_path, "two.obj")
    with pytest.warns(UserWarning, match=r"texture file not found: 'nothere.png'"):
        rgb = render(s, "raster")
    np.testing.assert_allclose(rgb[6, 5], [1, 0, 0], atol=2e-3)


@pytest.mark.parametrize("line, reason", [
    ("Kd 0.5 x 0.2", "Kd needs 3 numbers"),
    ("Ns", "Ns needs one number"),
    ("d 2", "d must be in [0, 1]"),
    ("map_Kd -s", "option -s needs 1 to 3 numbers"),
    ("map_Kd -clamp maybe t.png", "option -clamp takes on or off"),
])
def test_bad_mtl_line_names_file_and_line(tmp_path, line, reason):
    write_two(tmp_path, mtl=f"newmtl red\nKd 1 0 0\n{line}\nnewmtl green\n")
    with pytest.raises(MeshError) as e:
        load_mesh(tmp_path / "two.obj")
    assert f"two.mtl:3: {reason}" in str(e.value)
    out = CliRunner().invoke(main, ["raster", str(scene_file(tmp_path, "two.obj"))])
    assert out.exit_code == 2 and "Traceback" not in out.output
    assert "two.mtl:3" in out.output


def test_missing_mtllib_and_undefined_material_warn(tmp_path):
    (tmp_path / "two.obj").write_text(TWO_MTL_OBJ)
    m = load_mesh(tmp_path / "two.obj")
    assert m.materials == () and m.face_material is None
    assert any("material library not found: 'two.mtl'" in w for w in m.warnings)
    assert any("'red', 'green'" in w for w in m.warnings)


# --------------------------------------------------------------------------- glTF


def quad_gltf(path, material=None, uv=None, extra_doc=None, png=None, sampler=None,
              texcoord1=None):
    w = GltfWriter()
    pos = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], np.float32)
    idx = np.array([0, 1, 2, 0, 2, 3], np.uint16)
    attrs = {"POSITION": w.accessor(pos)}
    if uv is not None:
        attrs["TEXCOORD_0"] = w.accessor(np.asarray(uv, np.float32))
    if texcoord1 is not None:
        attrs["TEXCOORD_1"] = w.accessor(np.asarray(texcoord1, np.float32))
    prim = {"attributes": attrs, "indices": w.accessor(idx)}
    if material is not None:
        w.doc["materials"] = [material]
        prim["material"] = 0
    if png is not None:
        img = w.image(png)
        w.doc["textures"] = [{"source": img, **({"sampler": 0} if sampler else {})}]
        if sampler:
            w.doc["samplers"] = [sampler]
    w.doc["meshes"] = [{"primitives": [prim]}]
    w.doc["nodes"] = [{"mesh": 0}]
    w.doc["scenes"] = [{"nodes": [0]}]
    w.doc["scene"] = 0
    for k, v in (extra_doc or {}).items():
        w.doc[k] = v
    w.save(path)
    return path


def png_bytes(rgb8, alpha=None):
    from PIL import Image
    a = np.asarray(rgb8, np.uint8)
    if alpha is not None:
        a = np.concatenate([a, np.asarray(alpha, np.uint8)[:, :, None]], axis=2)
    buf = io.BytesIO()
    Image.fromarray(a).save(buf, format="PNG")
    return buf.getvalue()


def test_pbr_mapping_values():
    d = pbr_to_blinn_phong((1, 0, 0), 0.0, 1.0)
    assert d["kd"] == (1, 0, 0) and d["ks"] == pytest.approx((0.04,) * 3)
    assert d["shininess"] == 1.0 and d["reflectance"] == (0, 0, 0)
    d = pbr_to_blinn_phong((0.9, 0.6, 0.2), 1.0, 0.5)
    assert d["kd"] == (0, 0, 0) and d["ks"] == pytest.approx((0.9, 0.6, 0.2))
    assert d["shininess"] == pytest.approx(2 / 0.25 ** 2 - 2)           # alpha = r^2
    assert d["reflectance"] == pytest.approx((0.9 * 0.25, 0.6 * 0.25, 0.2 * 0.25))


@pytest.mark.parametrize("suffix", [".gltf", ".glb"])
def test_gltf_red_factor_renders_red(tmp_path, suffix):
    p = quad_gltf(tmp_path / f"red{suffix}", {
        "name": "red", "pbrMetallicRoughness": {"baseColorFactor": [1, 0, 0, 1],
                                                "metallicFactor": 0, "roughnessFactor": 1}})
    s = scene_file(tmp_path, p.name)
    for backend in ("raster", "trace"):
        rgb = render(s, backend)
        # kd = (1, 0, 0), ks = F0 = 0.04 with n.h = 1
        np.testing.assert_allclose(rgb[4, 4], [1.04, 0.04, 0.04], atol=2e-3)
    out = CliRunner().invoke(main, ["info", str(s)])
    assert "material from the file" in out.output and "'red'" in out.output


def test_gltf_textured_quad_with_sampler_and_transform(tmp_path):
    # 2x2 texture: top row red, green; bottom row blue, white (glTF: row 0 is v = 0)
    png = png_bytes([[[255, 0, 0], [0, 255, 0]], [[0, 0, 255], [255, 255, 255]]])
    uv = [[0, 1], [1, 1], [1, 0], [0, 0]]       # quad's bottom-left at the image's bottom-left
    mat = {"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}, "metallicFactor": 0,
                                    "roughnessFactor": 1}}
    quad_gltf(tmp_path / "tex.glb", mat, uv=uv, png=png,
                  sampler={"magFilter": 9728, "minFilter": 9728, "wrapS": 33071, "wrapT": 33071})
    a = build_arrays(load_scene(scene_file(tmp_path, "tex.glb")))
    t = a.textures.mat_kd[a.mesh.material_id[0]]
    assert a.textures.filter[t] == 0 and a.textures.wrap[t] == 1       # nearest, clamp
    rgb = render(scene_file(tmp_path, "tex.glb"), "raster")
    spec = 0.04
    np.testing.assert_allclose(rgb[1, 1], [1 + spec, spec, spec], atol=3e-3)     # top left red
    np.testing.assert_allclose(rgb[1, 6], [spec, 1 + spec, spec], atol=3e-3)     # top right green
    np.testing.assert_allclose(rgb[6, 1], [spec, spec, 1 + spec], atol=3e-3)     # bottom left blue
    # KHR_texture_transform offset of half the image in u: left half now shows the right
    mat["pbrMetallicRoughness"]["baseColorTexture"]["extensions"] = {
        "KHR_texture_transform": {"offset": [0.5, 0]}}
    quad_gltf(tmp_path / "tex.glb", mat, uv=uv, png=png,
              sampler={"magFilter": 9728, "minFilter": 9728},
              extra_doc={"extensionsUsed": ["KHR_texture_transform"]})
    m = load_mesh(tmp_path / "tex.glb")
    np.testing.assert_allclose(m.uvs[:, 0], np.array(uv)[:, 0] + 0.5)
    np.testing.assert_allclose(m.uvs[:, 1], 1 - np.array(uv)[:, 1])


def test_gltf_texcoord_set_emission_and_mask(tmp_path):
    png = png_bytes(np.full((2, 2, 3), 255), alpha=[[255, 0], [255, 0]])
    mat = {"pbrMetallicRoughness": {"baseColorTexture": {"index": 0, "texCoord": 1},
                                    "baseColorFactor": [1, 1, 1, 0.8]},
           "emissiveFactor": [0.5, 0.25, 1.0], "alphaMode": "MASK", "alphaCutoff": 0.3,
           "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 4}}}
    uv0 = np.zeros((4, 2))
    uv1 = [[0, 1], [1, 1], [1, 0], [0, 0]]
    quad_gltf(tmp_path / "m.gltf", mat, uv=uv0, texcoord1=uv1, png=png)
    m = load_mesh(tmp_path / "m.gltf")
    np.testing.assert_allclose(m.uvs[:, 1], 1 - np.array(uv1)[:, 1])      # set 1 was used
    fm = m.materials[0]
    assert fm.ke == (2.0, 1.0, 4.0) and fm.alpha == 0.8 and fm.alpha_cutoff == 0.3
    assert fm.alpha_map.channel == "alpha"
    assert a_normal_scale(tmp_path) == pytest.approx(0.25)
    a = build_arrays(load_scene(scene_file(tmp_path, "m.gltf")))
    r = a.mesh.material_id[0]
    np.testing.assert_allclose(a.materials.ke[r], [2, 1, 4])
    assert a.materials.alpha_cutoff[r] == pytest.approx(0.3)
    ta = a.textures.mat_alpha[r]
    assert ta >= 0
    # the alpha texture holds the image's alpha in every channel (1 left, 0 right)
    lv = a.textures.first_level[ta]
    w = a.textures.level_width[lv]
    off = a.textures.level_offset[lv]
    texels = a.textures.texels[off:off + 4].reshape(2, w, 3)
    np.testing.assert_allclose(texels[:, :, 0], [[1, 0], [1, 0]])


def a_normal_scale(tmp_path):
    png = png_bytes(np.full((2, 2, 3), 128))
    quad_gltf(tmp_path / "n.gltf", {"normalTexture": {"index": 0, "scale": 0.25}},
              uv=np.zeros((4, 2)), png=png)
    a = build_arrays(load_scene(scene_file(tmp_path, "n.gltf")))
    r = a.mesh.material_id[0]
    assert a.textures.mat_normal[r] >= 0
    return float(a.textures.mat_normal_scale[r])


def test_gltf_blend_warns_and_opaque_has_no_cutout(tmp_path):
    quad_gltf(tmp_path / "b.gltf", {"alphaMode": "BLEND"})
    m = load_mesh(tmp_path / "b.gltf")
    assert any("BLEND is rendered as MASK" in w for w in m.warnings)
    assert m.materials[0].alpha_cutoff == 0.5
    quad_gltf(tmp_path / "o.gltf", {"pbrMetallicRoughness": {"baseColorFactor": [1, 1, 1, 0.1]}})
    assert load_mesh(tmp_path / "o.gltf").materials[0].alpha_cutoff == 0.0


def test_gltf_metallic_roughness_texture_mean(tmp_path):
    # G (roughness) = 0.5 everywhere, B (metallic) = 1 on half the texels: mean 0.5
    png = png_bytes([[[0, 128, 255], [0, 128, 0]]])
    mat = {"pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.8, 0.8, 1],
                                    "metallicRoughnessTexture": {"index": 0}}}
    quad_gltf(tmp_path / "mr.gltf", mat, uv=np.zeros((4, 2)), png=png)
    a = build_arrays(load_scene(scene_file(tmp_path, "mr.gltf")))
    r = a.mesh.material_id[0]
    want = pbr_to_blinn_phong((0.8, 0.8, 0.8), 0.5, 128 / 255)
    np.testing.assert_allclose(a.materials.kd[r], want["kd"], rtol=1e-6)
    np.testing.assert_allclose(a.materials.shininess[r], want["shininess"], rtol=1e-5)


def test_gltf_camera_and_lights_from_the_file(tmp_path):
    s2 = math.sqrt(0.5)
    doc = {"cameras": [{"type": "perspective", "name": "cam",
                        "perspective": {"yfov": 0.5, "znear": 0.1, "zfar": 50}}],
           "extensionsUsed": ["KHR_lights_punctual"],
           "extensions": {"KHR_lights_punctual": {"lights": [
               {"type": "point", "color": [1, 0.5, 0.25], "intensity": 8},
               {"type": "directional", "intensity": 3}]}},
           "nodes": [{"mesh": 0}, {"camera": 0, "translation": [0.5, 0.5, 4]},
                     {"translation": [1, 2, 3], "extensions": {"KHR_lights_punctual": {"light": 0}}},
                     # rotated -90 degrees about x: -z turns into -y (light travels down)
                     {"rotation": [-s2, 0, 0, s2],
                      "extensions": {"KHR_lights_punctual": {"light": 1}}}],
           "scenes": [{"nodes": [0, 1, 2, 3]}]}
    quad_gltf(tmp_path / "c.gltf", {"name": "grey"}, extra_doc=doc)
    cams = read_gltf_cameras(tmp_path / "c.gltf")
    assert cams[0]["position"] == pytest.approx((0.5, 0.5, 4))
    assert cams[0]["look_at"] == pytest.approx((0.5, 0.5, 3))
    assert cams[0]["fov"] == pytest.approx(math.degrees(0.5))
    w = []
    lights = read_gltf_lights(tmp_path / "c.gltf", w)
    assert lights[0]["type"] == "point" and lights[0]["position"] == pytest.approx((1, 2, 3))
    assert lights[0]["intensity"] == pytest.approx((8, 4, 2))
    assert lights[1]["direction"] == pytest.approx((0, -1, 0), abs=1e-12)
    s = tmp_path / "from.yaml"
    s.write_text("camera: {from: c.gltf, camera: cam}\n"
                 "lights: [{from: c.gltf, intensity_scale: 0.5}, {type: ambient}]\n"
                 "objects: [{mesh: c.gltf}]\n")
    sc = load_scene(s)
    assert sc.camera.position == pytest.approx((0.5, 0.5, 4)) and sc.camera.far == 50
    assert [lt.type for lt in sc.lights] == ["point", "directional", "ambient"]
    assert sc.lights[0].intensity == pytest.approx((4, 2, 1))


@pytest.mark.parametrize("name, doc, reason", [
    ("bad.gltf", "{not json", "cannot parse GLTF file (bad JSON"),
    ("acc.gltf", {"asset": {"version": "2.0"}, "meshes": [{"primitives": [
        {"attributes": {"POSITION": 7}}]}], "nodes": [{"mesh": 0}]},
     "accessor index 7 is out of range (0 accessors)"),
    ("view.gltf", {"asset": {"version": "2.0"}, "buffers": [{"byteLength": 4,
        "uri": "data:application/octet-stream;base64,AAAAAA=="}],
        "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 400}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3"}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}], "nodes": [{"mesh": 0}]},
     "bufferView 0 reads bytes 0..400 of a 4-byte buffer"),
    ("ext.gltf", {"asset": {"version": "2.0"}, "extensionsRequired": ["EXT_fancy"]},
     "requires the unsupported extension EXT_fancy"),
    ("mat.gltf", {"asset": {"version": "2.0"}, "meshes": [{"primitives": [
        {"attributes": {"POSITION": 0}, "material": 3}]}], "nodes": [{"mesh": 0}],
        "accessors": [{"componentType": 5126, "count": 3, "type": "VEC3"}]},
     "material index 3 is out of range"),
])
def test_malformed_gltf_is_a_clear_error(tmp_path, name, doc, reason):
    p = tmp_path / name
    p.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    with pytest.raises(MeshError) as e:
        load_mesh(p)
    assert str(p) in str(e.value) and reason in str(e.value)
    assert "\n" not in str(e.value)
    s = scene_file(tmp_path, name)
    out = CliRunner().invoke(main, ["raster", str(s)])
    assert out.exit_code == 2 and reason in out.output and "Traceback" not in out.output


def test_missing_gltf_image_warns(tmp_path):
    quad_gltf(tmp_path / "i.gltf", {"pbrMetallicRoughness": {"baseColorTexture": {"index": 0},
                                                             "baseColorFactor": [0, 1, 0, 1],
                                                             "metallicFactor": 0}},
              uv=np.zeros((4, 2)),
              extra_doc={"images": [{"uri": "gone.png"}], "textures": [{"source": 0}]})
    m = load_mesh(tmp_path / "i.gltf")
    assert any("texture image not found: 'gone.png'" in x for x in m.warnings)
    assert m.materials[0].kd_map is None and m.materials[0].kd == (0, 1, 0)


def _draco_quad(tmp_path):
    DracoPy = pytest.importorskip("DracoPy")
    pos = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], np.float32)
    uv = np.array([[0, 1], [1, 1], [1, 0], [0, 0]], np.float64)      # glTF: v down
    blob = DracoPy.encode(pos, np.array([[0, 1, 2], [0, 2, 3]], np.uint32), tex_coord=uv)
    mesh = DracoPy.decode(blob)
    ids = {a["attribute_type"]: a["unique_id"] for a in mesh.attributes}   # 0 position, 3 uv
    w = GltfWriter()
    view = w._view(blob)
    w.doc["accessors"] = [{"componentType": 5126, "count": 4, "type": "VEC3"},
                          {"componentType": 5126, "count": 4, "type": "VEC2"},
                          {"componentType": 5125, "count": 6, "type": "SCALAR"}]
    w.doc["meshes"] = [{"primitives": [{
        "attributes": {"POSITION": 0, "TEXCOORD_0": 1}, "indices": 2,
        "extensions": {"KHR_draco_mesh_compression": {
            "bufferView": view, "attributes": {"POSITION": ids[0], "TEXCOORD_0": ids[3]}}}}]}]
    w.doc["nodes"] = [{"mesh": 0}]
    w.doc["extensionsUsed"] = w.doc["extensionsRequired"] = ["KHR_draco_mesh_compression"]
    w.save(tmp_path / "d.glb")
    return tmp_path / "d.glb"


def test_draco_primitives_decode_with_the_extra(tmp_path):
    m = load_mesh(_draco_quad(tmp_path))
    assert len(m.faces) == 2
    tri = m.positions[m.faces]
    assert {tuple(map(float, p)) for p in tri.reshape(-1, 3)} == {
        (0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)}
    # the uv of every corner is its position (after the flip to v up)
    np.testing.assert_allclose(m.uvs[m.faces], tri[:, :, :2], atol=1e-3)


def test_draco_without_dracopy_is_a_clear_error(tmp_path, monkeypatch):
    p = _draco_quad(tmp_path)
    import sys
    monkeypatch.setitem(sys.modules, "DracoPy", None)       # import DracoPy fails
    with pytest.raises(MeshError) as e:
        load_mesh(p)
    msg = str(e.value)
    assert str(p) in msg and "pip install 'cgrender[draco]'" in msg
    assert "KHR_draco_mesh_compression is not supported without DracoPy" in msg


_MTL_TOKENS = ["newmtl", "m", "Kd", "Ka", "Ks", "Ke", "Ns", "d", "Tr", "Ni", "illum", "Tf",
               "map_Kd", "map_d", "bump", "norm", "-s", "-o", "-bm", "-clamp", "on", "-imfchan",
               "x", "0", "1", "0.5", "-1", "2", "nan", "t.png", "\\\\t.png", "#"]


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.lists(st.sampled_from(_MTL_TOKENS), max_size=6), max_size=10))
def test_fuzzed_mtl_never_crashes(lines):
    import tempfile
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        image_io.write_png(d / "t.png", np.full((2, 2, 3), 0.5))
        (d / "two.obj").write_text(TWO_MTL_OBJ)
        (d / "two.mtl").write_text("\n".join(" ".join(t) for t in lines))
        try:
            m = load_mesh(d / "two.obj")
        except MeshError as e:
            assert "\n" not in str(e) and "two.mtl" in str(e)
        else:
            assert len(m.faces) == 2


def _leaves(x, path=()):
    if isinstance(x, dict):
        for k, v in x.items():
            yield from _leaves(v, path + (k,))
    elif isinstance(x, list):
        for i, v in enumerate(x):
            yield from _leaves(v, path + (i,))
    yield path


@pytest.fixture(scope="module")
def valid_gltf_doc(tmp_path_factory):
    d = tmp_path_factory.mktemp("g")
    png = png_bytes([[[255, 0, 0], [0, 255, 0]]])
    quad_gltf(d / "q.gltf", {"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}},
                             "normalTexture": {"index": 0, "scale": 2}, "alphaMode": "MASK"},
              uv=[[0, 1], [1, 1], [1, 0], [0, 0]], png=png,
              sampler={"magFilter": 9728, "wrapS": 33071})
    return json.loads((d / "q.gltf").read_text())


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                  HealthCheck.function_scoped_fixture])
@given(st.data())
def test_mutated_gltf_never_crashes(valid_gltf_doc, data):
    import copy
    import tempfile
    doc = copy.deepcopy(valid_gltf_doc)
    paths = [p for p in _leaves(doc) if p and p[0] != "buffers"]
    path = data.draw(st.sampled_from(paths))
    junk = data.draw(st.sampled_from([None, -1, 99, "x", [], {}, 1.5, True, [0, 0], {"a": 1}]))
    node = doc
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = junk
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "m.gltf"
        p.write_text(json.dumps(doc))
        try:
            m = load_mesh(p)
        except MeshError as e:
            assert "\n" not in str(e) and str(p) in str(e)
        else:
            assert len(m.faces) >= 1 and m.faces.max() < len(m.positions)
            assert m.face_material is None or len(m.face_material) == len(m.faces)
