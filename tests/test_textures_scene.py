"""Textures end to end: scene keys and their errors, missing uvs, unreadable images, both
backends reproducing a texture exactly, and anisotropic vs trilinear on a grazing plane."""
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import cgrender
from cgrender.cli import main
from cgrender.errors import ImageError, MeshError, SceneError
from cgrender.film import image_io
from cgrender.scene import arrays as A
from cgrender.scene.build import build_arrays

ROOT = Path(__file__).resolve().parent.parent


def _scene(tmp_path, materials, objects="- {primitive: plane, size: [2, 2], material: m}",
           render="{width: 8, height: 8, ssaa: 1, spp: 1, mode: cast, shadows: false}",
           name="s.yaml"):
    text = f"""
render: {render}
camera: {{type: orthographic, position: [0, 5, 0], look_at: [0, 0, 0], up: [0, 0, -1], height: 2}}
lights: [{{type: directional, direction: [0, -1, 0], intensity: [1, 1, 1]}}]
materials:
{materials}
objects:
  {objects}
"""
    path = tmp_path / name
    path.write_text(text)
    return path


def _png(path, rng_seed=0, size=(8, 8)):
    rng = np.random.default_rng(rng_seed)
    lin = image_io.srgb_decode(rng.integers(0, 256, (*size, 3)) / 255.0)
    image_io.write_png(path, lin)
    return image_io.read_texture(path, "srgb")


def test_texture_slots_are_read_with_their_defaults(tmp_path):
    (tmp_path / "tex").mkdir()
    _png(tmp_path / "tex" / "a.png")
    path = _scene(tmp_path, """  m:
    kd: {texture: tex/a.png}
    ks: {type: checker, scale: [2, 3], colors: [[1, 0, 0], [0, 0, 1]], filter: nearest}
    bump: {texture: tex/a.png, strength: 0.25, wrap: clamp}
    normal_map: {texture: tex/a.png, filter: anisotropic}
    displacement: {texture: {type: checker}, scale: 0.1, tessellate: 1}""")
    m = cgrender.load_scene(path).materials["m"]
    assert m.kd_texture.path == tmp_path / "tex" / "a.png"
    assert (m.kd_texture.kind, m.kd_texture.filter, m.kd_texture.wrap,
            m.kd_texture.colorspace) == ("image", "trilinear", "repeat", "srgb")
    assert (m.ks_texture.kind, m.ks_texture.scale, m.ks_texture.filter) == ("checker", (2, 3), "nearest")
    assert m.ks_texture.colors == ((1, 0, 0), (0, 0, 1))
    assert (m.bump.colorspace, m.bump.wrap, m.bump_strength) == ("linear", "clamp", 0.25)
    assert (m.normal_map.colorspace, m.normal_map.filter) == ("linear", "anisotropic")
    assert (m.displacement.kind, m.displacement_scale, m.displacement_tessellate) == ("checker", 0.1, 1)
    arrays = build_arrays(cgrender.load_scene(path))
    tex = arrays.textures
    # one image pyramid for a.png in srgb, one in linear (bump and normal map differ in
    # wrap / filter, so they are separate entries), plus the checker
    assert tex.mat_kd[0] >= 0 and tex.mat_ks[0] >= 0 and tex.mat_bump[0] >= 0
    assert tex.kind[tex.mat_ks[0]] == A.TEX_CHECKER
    assert tex.mat_bump_strength[0] == pytest.approx(0.25)
    # --texture-filter replaces every texture's filter
    over = build_arrays(cgrender.load_scene(path, texture_filter="nearest")).textures
    assert set(over.filter.tolist()) == {A.FILTER_NEAREST}
    assert set(tex.filter.tolist()) == {A.FILTER_TRILINEAR, A.FILTER_NEAREST, A.FILTER_ANISOTROPIC}


@pytest.mark.parametrize("kd,message", [
    ("{texture: nope.png}", "texture file not found"),
    ("{texture: a.png, filter: bilinaer}", "did you mean 'bilinear'"),
    ("{texture: a.png, strength: 2}", "unknown key 'strength'"),
    ("{type: checker, wrap: clamp}", "only for image textures"),
    ("{type: checker, colors: [[1, 1, 1]]}", "expected 2 colours"),
    ("{type: checker, scale: [0, 1]}", "expected a number > 0"),
    ("{texture: a.png, colorspace: gamma}", "expected one of srgb, linear"),
    ("{filter: nearest}", "missing required key 'texture'"),
])
def test_texture_key_errors(tmp_path, kd, message):
    _png(tmp_path / "a.png")
    path = _scene(tmp_path, f"  m: {{kd: {kd}}}")
    with pytest.raises(SceneError, match=message) as err:
        cgrender.load_scene(path)
    assert "s.yaml:" in str(err.value) and "materials.m.kd" in str(err.value)


@pytest.mark.parametrize("disp,message", [
    ("{type: checker, scale: 0.1}", "write the checkerboard as texture"),
    ("{texture: a.png, tessellate: 9}", r"expected an integer in \[0, 6\]"),
    ("{texture: a.png, scale: big}", "expected a number"),
])
def test_displacement_key_errors(tmp_path, disp, message):
    _png(tmp_path / "a.png")
    path = _scene(tmp_path, f"  m: {{displacement: {disp}}}")
    with pytest.raises(SceneError, match=message):
        cgrender.load_scene(path)


def test_bad_texture_filter_override(tmp_path):
    path = _scene(tmp_path, "  m: {kd: [1, 1, 1]}")
    with pytest.raises(SceneError, match="--texture-filter.*anisotropic"):
        cgrender.load_scene(path, texture_filter="aniso")


def test_missing_uvs_name_the_object(tmp_path):
    _png(tmp_path / "a.png")
    (tmp_path / "tri.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    path = _scene(tmp_path, "  m: {kd: {texture: a.png}}",
                  objects="- {mesh: tri.obj, name: triangle, material: m}")
    with pytest.raises(MeshError, match="object triangle: material 'm' uses textures but "
                                        "the object has no texture coordinates"):
        build_arrays(cgrender.load_scene(path))
    out = tmp_path / "out.png"
    r = CliRunner().invoke(main, ["raster", str(path), "-o", str(out)])
    assert r.exit_code == 2 and "triangle" in r.output and not out.exists()


def test_unreadable_image_exits_2(tmp_path):
    (tmp_path / "bad.png").write_bytes(b"not a png at all")
    path = _scene(tmp_path, "  m: {kd: {texture: bad.png}}")
    with pytest.raises(ImageError, match="bad.png: cannot read image"):
        build_arrays(cgrender.load_scene(path))
    out = tmp_path / "out.png"
    r = CliRunner().invoke(main, ["trace", str(path), "-o", str(out)])
    assert r.exit_code == 2 and "cannot read image" in r.output and not out.exists()
    (tmp_path / "a.tga").write_bytes(b"x")
    with pytest.raises(ImageError, match="unsupported texture format"):
        image_io.read_texture(tmp_path / "a.tga")


def test_jpeg_textures_are_read(tmp_path):
    from PIL import Image
    Image.new("RGB", (4, 2), (255, 128, 0)).save(tmp_path / "c.jpg", quality=100)
    got = image_io.read_texture(tmp_path / "c.jpg", "srgb")
    assert got.shape == (2, 4, 3)
    np.testing.assert_allclose(got[0, 0], image_io.srgb_decode(np.array([255, 128, 0]) / 255),
                               atol=0.01)


@pytest.mark.parametrize("backend", ["raster", "trace"])
@pytest.mark.parametrize("filt", ["nearest", "bilinear", "trilinear", "anisotropic"])
def test_a_plane_seen_head_on_reproduces_its_texture(tmp_path, backend, filt):
    """Orthographic, one pixel per texel, lit with E = 1 along the normal: every pixel
    centre is a texel centre, so each filter returns the texel and radiance = kd.  This
    pins the uv convention (v up, row 0 at the top) in both backends."""
    texture = _png(tmp_path / "a.png", rng_seed=7)
    path = _scene(tmp_path, f"  m: {{kd: {{texture: a.png, filter: {filt}}}}}")
    film = cgrender.render(cgrender.load_scene(path), backend=backend)
    np.testing.assert_allclose(film.rgb, texture, atol=2e-5)


def test_textured_spheres_are_traced_as_triangles(tmp_path):
    path = _scene(tmp_path, "  m: {kd: {type: checker}}\n  p: {kd: [1, 1, 1]}",
                  objects="- {primitive: sphere, material: m}\n  - {primitive: sphere, "
                          "center: [3, 0, 0], material: p}")
    sp = build_arrays(cgrender.load_scene(path)).spheres
    assert sp.object_id.tolist() == [1]


def _far_band(scene, **kw):
    film = cgrender.render(cgrender.load_scene(ROOT / "scenes" / "texture_filtering.yaml",
                                               width=160, height=80, **kw))
    return image_io.quantize(film.rgb).astype(float) / 255.0


def test_anisotropic_keeps_the_grazing_checkerboard_sharp_without_aliasing():
    ref = _far_band(None, texture_filter="nearest", ssaa=8)      # box-filtered ground truth
    bg = np.all(np.abs(ref - ref[0, 0]) < 1e-6, axis=2)
    first = int(np.argmax(~bg.all(axis=1)))                       # horizon row
    band = slice(first + 2, first + 16)                           # the distant plane
    out = {f: _far_band(None, texture_filter=f)[band] for f in
           ("nearest", "trilinear", "anisotropic")}
    truth = ref[band]
    err = {f: float(np.sqrt(np.mean((img - truth) ** 2))) for f, img in out.items()}
    contrast = {f: float(img.std()) for f, img in out.items()}
    # anisotropic is closest to the supersampled truth: trilinear over-blurs (too little
    # contrast), nearest aliases (wrong contrast: moire)
    assert err["anisotropic"] < 0.75 * err["trilinear"]
    assert err["anisotropic"] < 0.75 * err["nearest"]
    assert contrast["anisotropic"] > 1.3 * contrast["trilinear"]
    assert abs(contrast["anisotropic"] - truth.std()) < abs(contrast["nearest"] - truth.std())
