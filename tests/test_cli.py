"""The command line: exit codes, outputs written atomically, compare and info."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from cgrender.cli import main
from cgrender.film import image_io

ROOT = Path(__file__).resolve().parent.parent

SMALL = """
render: {width: 32, height: 24, background: [0.1, 0.2, 0.3]}
camera: {position: [0, 0, 3], look_at: [0, 0, 0], fov: 45}
lights:
  - {type: ambient, intensity: [0.2, 0.2, 0.2]}
  - {type: point, position: [0, 2, 3], intensity: [10, 10, 10]}
materials:
  m: {ka: [1, 1, 1], kd: [0.6, 0.6, 0.6], ks: [0.2, 0.2, 0.2], shininess: 20}
objects:
  - {primitive: sphere, radius: 0.8, segments: 24, material: m}
"""


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


@pytest.fixture
def scene(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text(SMALL)
    return p


def test_raster_writes_png_with_background_and_sphere(scene, tmp_path):
    out = tmp_path / "o" / "a.png"
    r = run("raster", scene, "-o", out, "-q")
    assert r.exit_code == 0, r.output
    img = image_io.read_linear(out)
    assert img.shape == (24, 32, 3)
    # corner = background exactly (to 8-bit rounding), centre lit
    np.testing.assert_allclose(img[0, 0], [0.1, 0.2, 0.3], atol=0.01)
    assert img[12, 16].mean() > 0.3


def test_raster_overrides_and_exr_aovs(scene, tmp_path):
    out = tmp_path / "a.exr"
    r = run("raster", scene, "-o", out, "--width", 20, "--height", 10, "--ssaa", 2,
            "--aov", "depth,normal", "-q")
    assert r.exit_code == 0, r.output
    im = image_io.read_image(out)
    assert im.rgb.shape == (10, 20, 3)
    assert {"R", "G", "B", "Z", "N.X", "N.Y", "N.Z"} <= set(im.channels)
    z = im.channels["Z"]
    assert np.isinf(z[0, 0]) and np.isfinite(z[5, 10])
    assert 2.1 < z[5, 10] < 2.3   # sphere of radius 0.8 seen from distance 3


def test_user_errors_exit_2_and_write_nothing(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(SMALL.replace("segments: 24", "segmnts: 24"))
    out = tmp_path / "never.png"
    r = run("raster", bad, "-o", out)
    assert r.exit_code == 2
    assert "bad.yaml:" in r.output and "segmnts" in r.output and "segments" in r.output
    assert not out.exists()
    assert list(tmp_path.iterdir()) == [bad]   # no temporary file left behind


def test_missing_scene_and_bad_override(scene, tmp_path):
    assert run("raster", tmp_path / "nope.yaml").exit_code == 2
    r = run("raster", scene, "--shading", "phnog", "-o", tmp_path / "x.png")
    assert r.exit_code == 2 and "phong" in r.output
    r = run("raster", scene, "--aov", "depth", "-o", tmp_path / "x.png")
    assert r.exit_code == 2 and ".exr" in r.output
    assert not (tmp_path / "x.png").exists()


def test_compare_exit_codes_and_diff(scene, tmp_path):
    a = tmp_path / "a.png"
    b = tmp_path / "b.png"
    run("raster", scene, "-o", a, "-q")
    run("raster", scene, "-o", b, "-q", "--shading", "flat")
    same = run("compare", a, a)
    assert same.exit_code == 0 and "PSNR       inf" in same.output
    diff = tmp_path / "d.png"
    r = run("compare", a, b, "--min-psnr", 60, "--diff", diff)
    assert r.exit_code == 1 and "FAIL" in r.output
    assert diff.exists() and image_io.read_image(diff).rgb.max() > 0
    assert run("compare", a, b, "--max-abs", 1.0).exit_code == 0
    c = tmp_path / "c.png"
    run("raster", scene, "-o", c, "-q", "--width", 16)
    r = run("compare", a, c)
    assert r.exit_code == 2 and "size mismatch" in r.output
    assert run("compare", a, tmp_path / "missing.png").exit_code == 2


def test_info_reports_counts(scene):
    r = run("info", scene)
    assert r.exit_code == 0, r.output
    assert "triangles" in r.output and "lights     2" in r.output
    # a 24-segment UV sphere: 24 x 12 cells, pole rows are triangles
    assert " 528 triangles" in r.output


def test_console_script_internal_error_is_one_line(tmp_path, monkeypatch):
    """An unexpected exception is exit 1 with one line, no traceback (without --debug)."""
    code = ("import sys; import cgrender.api as a; "
            "a.render_to_file = lambda *x, **k: (_ for _ in ()).throw(RuntimeError('boom')); "
            "from cgrender.cli import main; sys.argv = ['cgrender', 'raster', sys.argv[1], '-q']; main()")
    p = tmp_path / "s.yaml"
    p.write_text(SMALL)
    r = subprocess.run([sys.executable, "-c", code, str(p)], capture_output=True, text=True)
    assert r.returncode == 1
    assert "internal error: RuntimeError: boom" in r.stderr
    assert "Traceback" not in r.stderr


def test_trace_command_and_its_options(scene, tmp_path):
    out = tmp_path / "t.exr"
    r = run("trace", scene, "-o", out, "--spp", 2, "--mode", "cast", "--accel", "kdtree",
            "--no-shadows", "--aov", "depth", "-q")
    assert r.exit_code == 0, r.output
    im = image_io.read_image(out)
    assert 2.1 < im.channels["Z"][12, 16] < 2.3 and np.isinf(im.channels["Z"][0, 0])
    r = run("trace", scene, "--mode", "whited", "-o", tmp_path / "x.png")
    assert r.exit_code == 2 and "whitted" in r.output
    r = run("trace", scene, "--max-depth", -1, "-o", tmp_path / "x.png")
    assert r.exit_code == 2 and "--max-depth: expected an integer in [0, 64]" in r.output
    assert not (tmp_path / "x.png").exists()


