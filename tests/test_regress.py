"""`cgrender regress`: suite files, tolerances, exit codes, --update, --only, reports."""
from __future__ import annotations

import base64
import math
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from cgrender.cli import main
from cgrender.errors import SceneError
from cgrender.film import compare as cmp
from cgrender.film import image_io
from cgrender.regress import tolerance_failures
from cgrender.scene.suite import DEFAULT_TOLERANCE, load_suite

ROOT = Path(__file__).resolve().parent.parent
BG = (0.1, 0.2, 0.3)

SCENE = """
render: {width: 32, height: 24, background: [0.1, 0.2, 0.3]}
camera: {position: [0, 0, 3], look_at: [0, 0, 0], fov: 45}
lights:
  - {type: ambient, intensity: [0.2, 0.2, 0.2]}
  - {type: point, position: [0, 2, 3], intensity: [10, 10, 10]}
materials:
  m: {ka: [1, 1, 1], kd: [KD], ks: [0.2, 0.2, 0.2], shininess: 20}
objects:
  - {primitive: sphere, radius: 0.8, segments: 24, material: m}
"""


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


def write_scene(folder: Path, name: str, kd="0.6, 0.6, 0.6") -> Path:
    p = folder / f"{name}.yaml"
    p.write_text(SCENE.replace("KD", kd))
    return p


@pytest.fixture
def suite(tmp_path):
    """A suite of two raster scenes (grey and red spheres) without references yet."""
    write_scene(tmp_path, "grey")
    write_scene(tmp_path, "red", "0.8, 0.1, 0.1")
    p = tmp_path / "suite.yaml"
    p.write_text("name: tiny\n"
                 "defaults:\n  options: {seed: 3}\n  tolerance: {min_psnr: 45}\n"
                 "scenes:\n"
                 "  - scene: grey.yaml\n"
                 "  - {scene: red.yaml, name: red-flat, options: {shading: flat}}\n")
    return p


# ---------------------------------------------------------------- suite files

def test_suite_file_defaults_names_and_references(suite, tmp_path):
    (tmp_path / "refs").mkdir()
    image_io.write_exr(tmp_path / "refs" / "red-flat.exr",
                       {c: np.zeros((24, 32), np.float32) for c in "RGB"})
    s = load_suite(suite)
    assert s.name == "tiny"
    grey, red = s.cases
    assert (grey.name, red.name) == ("grey", "red-flat")
    assert grey.options == {"seed": 3} and red.options == {"seed": 3, "shading": "flat"}
    assert grey.tolerance == {"min_psnr": 45.0}
    # refs/NAME.png unless only refs/NAME.exr exists
    assert grey.reference == tmp_path / "refs" / "grey.png"
    assert red.reference == tmp_path / "refs" / "red-flat.exr"
    assert grey.backend == "raster" and grey.scene == tmp_path / "grey.yaml"


def test_example_suite_loads_and_has_its_references():
    s = load_suite(ROOT / "examples" / "regress" / "suite.yaml")
    assert [c.name for c in s.cases] == ["showcase", "shading-flat", "whitted", "cornell_box"]
    assert all(c.reference.is_file() and c.scene.is_file() for c in s.cases)
    assert s.cases[3].options == {"width": 64, "height": 64, "seed": 1, "spp": 1}


@pytest.mark.parametrize("text,where,message", [
    ("scenes:\n  - {scene: grey.yaml, tolerence: {min_psnr: 3}}\n", ":2:", "did you mean 'tolerance'"),
    ("scenes:\n  - {scene: grey.yaml, tolerance: {max_frac: 2}}\n", ":2:",
     "scenes[0].tolerance.max_frac: expected a number in [0, 1]"),
    ("scenes:\n  - {scene: nope.yaml}\n", ":2:", "scene file not found"),
    ("scenes:\n  - {scene: grey.yaml}\n  - {scene: grey.yaml}\n", ":3:", "duplicate scene name 'grey'"),
    ("scenes:\n  - {scene: grey.yaml, options: {spp: 0}}\n", ":2:", "scenes[0].options.spp"),
    ("scenes:\n  - {scene: grey.yaml, backend: rays}\n", ":2:", "expected one of raster, trace"),
    ("scenes: []\n", ":1:", "non-empty list"),
    ("name: x\n", "", "missing required key 'scenes'"),
])
def test_suite_file_errors_are_located(tmp_path, text, where, message):
    write_scene(tmp_path, "grey")
    p = tmp_path / "bad.yaml"
    p.write_text(text)
    with pytest.raises(SceneError) as e:
        load_suite(p)
    assert message in str(e.value)
    assert f"bad.yaml{where}" in str(e.value)


def test_tolerance_failures_name_each_broken_bound():
    m = cmp.Metrics(psnr=30.0, rmse=0.03, max_abs=0.2, frac_over=0.1, width=4, height=4)
    assert tolerance_failures(m, {"min_psnr": 30.0, "max_abs": 0.2, "max_frac": 0.1}) == []
    broken = tolerance_failures(m, {"min_psnr": 31.0, "max_abs": 0.1, "max_frac": 0.05})
    assert [b.split()[0] for b in broken] == ["PSNR", "max", "10.000%"]
    # no bound at all: identical images required, as compare.within_tolerance
    assert tolerance_failures(m, {}) and not tolerance_failures(m._replace(max_abs=0.0), {})
    assert DEFAULT_TOLERANCE == {"min_psnr": 40.0}


# ---------------------------------------------------------------- runs and exit codes

def test_missing_references_fail_then_update_then_pass(suite, tmp_path):
    r = run("regress", suite, "-q")
    assert r.exit_code == 1, r.output
    assert r.output.count("MISSING") == 2 and "run with --update" in r.output
    r = run("regress", suite, "--update", "-q")
    assert r.exit_code == 0, r.output
    assert "2 references updated" in r.output
    # the references are the renders: grey sphere on the background colour
    grey = image_io.read_linear(tmp_path / "refs" / "grey.png")
    np.testing.assert_allclose(grey[0, 0], BG, atol=0.005)
    red = image_io.read_linear(tmp_path / "refs" / "red-flat.png")
    assert red[12, 16, 0] > 2 * red[12, 16, 1]
    r = run("regress", suite, "-q")
    assert r.exit_code == 0, r.output
    assert r.output.count("PASS") == 2 and "PSNR inf dB" in r.output


def _perturbed_reference(tmp_path, suite) -> tuple[Path, cmp.Metrics]:
    """refs/grey.png with a 4x4 patch turned white; the metrics expected against it."""
    assert run("regress", suite, "--update", "-q").exit_code == 0
    ref = tmp_path / "refs" / "grey.png"
    clean = image_io.read_image(ref).rgb.copy()
    bad = clean.copy()
    bad[2:6, 2:6] = 1.0
    image_io.write_png(ref, image_io.srgb_decode(bad))
    return ref, cmp.compare_arrays(clean, image_io.read_image(ref).rgb)


def test_per_scene_tolerances_decide_pass_and_fail(suite, tmp_path):
    ref, m = _perturbed_reference(tmp_path, suite)
    # 16 of 768 pixels differ; PSNR from the hand-made patch
    assert m.frac_over == pytest.approx(16 / 768)
    d = 1.0 - np.asarray(image_io.srgb_encode(np.array(BG)), np.float64)
    expected_psnr = 10 * math.log10(1.0 / (16 * np.sum(np.round(d * 255) ** 2 / 255 ** 2) / (768 * 3)))
    assert m.psnr == pytest.approx(expected_psnr, abs=0.05)
    suite.write_text(
        "scenes:\n"
        f"  - {{scene: grey.yaml, name: loose, reference: refs/grey.png, tolerance: "
        f"{{min_psnr: {m.psnr - 0.1:.3f}, max_frac: 0.03}}}}\n"
        f"  - {{scene: grey.yaml, name: strict-psnr, reference: refs/grey.png, tolerance: "
        f"{{min_psnr: {m.psnr + 0.1:.3f}}}}}\n"
        "  - {scene: grey.yaml, name: strict-frac, reference: refs/grey.png, tolerance: "
        "{max_frac: 0.01}}\n")
    r = run("regress", suite, "-q")
    assert r.exit_code == 1, r.output
    lines = {ln.split()[1]: ln.split()[0] for ln in r.output.splitlines() if ln[:4] in ("PASS", "FAIL")}
    assert lines == {"loose": "PASS", "strict-psnr": "FAIL", "strict-frac": "FAIL"}
    assert "2.083% of pixels over 0.007843 > max_frac 1%" in r.output
    # --update rewrites only the failing scenes' reference (here the shared file) and
    # afterwards everything passes
    r = run("regress", suite, "--only", "strict-*", "--update", "-q")
    assert r.exit_code == 0 and r.output.count("UPDATED") == 2
    assert run("regress", suite, "-q").exit_code == 0


def test_only_selects_by_glob_and_a_typo_is_bad_input(suite, tmp_path):
    run("regress", suite, "--update", "-q")
    r = run("regress", suite, "--only", "red*", "-q")
    assert r.exit_code == 0 and "red-flat" in r.output and "grey" not in r.output
    r = run("regress", suite, "--only", "blue*", "-q")
    assert r.exit_code == 2 and "matches no scene" in r.output


def test_bad_input_exits_2_before_rendering(suite, tmp_path):
    write_scene(tmp_path, "broken").write_text(SCENE.replace("KD", "0.6, 0.6"))
    suite.write_text("scenes:\n  - scene: grey.yaml\n  - scene: broken.yaml\n")
    junit = tmp_path / "j.xml"
    r = run("regress", suite, "--junit", junit, "-q")
    assert r.exit_code == 2
    assert "broken.yaml:8:" in r.output and "expected 3 numbers" in r.output
    assert not junit.exists() and not (tmp_path / "refs").exists()
    assert run("regress", tmp_path / "none.yaml").exit_code == 2


def test_folder_of_scenes_with_exr_and_png_references(tmp_path):
    write_scene(tmp_path, "a")
    b = write_scene(tmp_path, "b", "0.1, 0.7, 0.1")
    assert run("regress", tmp_path, "--update", "-q").exit_code == 0
    assert (tmp_path / "refs" / "a.png").is_file()
    # an EXR reference (linear, unclipped highlights) from `cgrender raster`: the new
    # render is written as EXR too and compared in linear space, bit for bit
    (tmp_path / "refs" / "b.png").unlink()
    exr = tmp_path / "refs" / "b.exr"
    assert run("raster", b, "-o", exr, "-q").exit_code == 0
    assert image_io.read_image(exr).rgb.max() > 1.0        # a highlight PNG would clip
    r = run("regress", tmp_path, "-q")
    assert r.exit_code == 0, r.output
    assert re.search(r"PASS\s+b\s+PSNR inf dB", r.output)
    # scaling the EXR by 1.1 is a linear-space change the comparison sees
    image_io.save_image(exr, image_io.read_image(exr).rgb * 1.1)
    r = run("regress", tmp_path, "-q")
    assert r.exit_code == 1 and re.search(r"FAIL\s+b\s+PSNR [0-9.]+ dB", r.output)


# ---------------------------------------------------------------- reports

def _report(suite, tmp_path):
    _perturbed_reference(tmp_path, suite)
    junit, html = tmp_path / "out" / "report.xml", tmp_path / "out" / "html"
    r = run("regress", suite, "--junit", junit, "--html", html, "-q")
    assert r.exit_code == 1
    return junit, html / "index.html"


def test_junit_report_structure(suite, tmp_path):
    junit, _ = _report(suite, tmp_path)
    root = ET.parse(junit).getroot()
    assert root.tag == "testsuites"
    (ts,) = root.findall("testsuite")
    assert ts.get("name") == "tiny"
    assert (ts.get("tests"), ts.get("failures"), ts.get("errors")) == ("2", "1", "0")
    cases = {tc.get("name"): tc for tc in ts.findall("testcase")}
    assert set(cases) == {"grey", "red-flat"}
    assert all(re.fullmatch(r"\d+\.\d{3}", tc.get("time"))
               and tc.get("classname") == "cgrender.regress.tiny" for tc in cases.values())
    (failure,) = cases["grey"].findall("failure")
    assert failure.get("type") == "ImageMismatch"
    assert re.search(r"PSNR [0-9.]+ dB < min_psnr 45; PSNR [0-9.]+ dB, RMSE", failure.get("message"))
    assert not cases["red-flat"].findall("failure")
    assert "PSNR inf dB" in cases["red-flat"].find("system-out").text


def test_html_report_failures_first_with_embedded_images(suite, tmp_path):
    _, page = _report(suite, tmp_path)
    text = page.read_text()
    sections = re.findall(r'<section class="(\w+)" id="([^"]+)"', text)
    assert sections == [("fail", "grey"), ("pass", "red-flat")]
    srcs = re.findall(r'<img src="([^"]+)"', text)
    assert len(srcs) == 6 and all(s.startswith("data:image/png;base64,") for s in srcs)
    assert "http" not in text and "<link" not in text        # self-contained
    # the embedded images are the reference as compared, the render and the diff map
    img_dir = page.parent / "images"
    first = [base64.b64decode(s.split(",", 1)[1]) for s in srcs[:3]]
    assert first == [(img_dir / f"grey.{k}.png").read_bytes() for k in ("ref", "new", "diff")]
    diff = image_io.read_image(img_dir / "grey.diff.png").rgb
    assert (diff[2:6, 2:6] > 0.99).all() and diff[8:, 8:].max() == 0.0   # white patch only
    assert "PSNR" in text and "min_psnr 45" in text


@pytest.mark.skipif(not Path("/usr/bin/chromium").exists(),
                    reason="needs Debian's chromium (apt-get install -y chromium)")
def test_html_report_in_chromium(suite, tmp_path):
    _, page = _report(suite, tmp_path)
    shot = tmp_path / "shot.png"
    r = subprocess.run([sys.executable, str(ROOT / "tools" / "screenshot_report.py"), page, shot,
                        "--check", "--width", "900", "--height", "700"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.count("natural size 32x24") == 6
    # the images are painted: the scene's background colour (as the PNG encodes it)
    # covers most of six 64x48 images (drawn at 2x) in the screenshot
    rgb = image_io.read_image(shot).rgb
    bg = image_io.quantize(np.array([[BG]], np.float32), 8)[0, 0] / 255.0
    near = np.all(np.abs(rgb - bg) < 1.5 / 255, axis=2).sum()
    ref_bg = np.all(np.abs(image_io.read_image(page.parent / "images" / "grey.ref.png").rgb
                           - bg) < 1.5 / 255, axis=2).sum()
    # reference + new render of both scenes, each pixel drawn as 2x2 (the perturbed
    # reference has 16 fewer background pixels, hence the margin)
    assert near >= 4 * 4 * (ref_bg - 16)
