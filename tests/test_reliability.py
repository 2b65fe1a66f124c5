"""Reliability: every user mistake found by a probe of the CLI and API is a fast, clear
exit 2.

Each reproducer runs through the command line and must end with exit status 2, exactly
one stderr line ``cgrender: error: ...`` of bounded length, within a time limit, leaving
no temporary file behind.  Most run the CLI's ``main`` in this process (click's
CliRunner: the same code from argument parsing to exit status, without a 0.8 s process
start each); the ones a regression could hang or blow up (a read of /dev/zero, the
memory bombs) and the ones about the process itself (the stale temporaries of a dead
pid, usage errors of ``python -m cgrender.cli``) run a real subprocess with a timeout.
Plus the seeded scene fuzz (loader only) and the stale-temporary sweep.
"""
from __future__ import annotations

import contextlib
import json
import os
import struct
import subprocess
import sys
import time
import zlib
from pathlib import Path

import numpy as np
import pytest

from cgrender.core import atomic

ROOT = Path(__file__).resolve().parents[1]
MAX_LINE = 700          # "cgrender: error: " + the CLI's 600-character cap + a margin

SCENE = """\
render: {width: 16, height: 12}
camera: {position: [0, 0, 4], look_at: [0, 0, 0], fov: 40}
lights: [{type: point, position: [2, 3, 4], intensity: [20, 20, 20]}]
materials:
  red: {kd: [0.7, 0.1, 0.1]}
objects:
"""
SPHERE = "  - {primitive: sphere, radius: 0.5, material: red}\n"


def cli(*args, cwd, timeout=120, env=None, process=False):
    """Run the command line ``cgrender ARGS`` in folder ``cwd`` -> (exit status, stdout,
    stderr, seconds): its ``main`` in this process, or with ``process`` as
    ``python -m cgrender.cli ARGS`` in a subprocess (killed after ``timeout`` s)."""
    t0 = time.perf_counter()
    if process:
        e = dict(os.environ,
                 PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
        e.update(env or {})
        r = subprocess.run([sys.executable, "-m", "cgrender.cli", *map(str, args)], cwd=cwd,
                           capture_output=True, text=True, timeout=timeout, env=e)
        return r.returncode, r.stdout, r.stderr, time.perf_counter() - t0
    from click.testing import CliRunner

    from cgrender.cli import main
    with contextlib.chdir(cwd):
        r = CliRunner().invoke(main, [str(a) for a in args], env=env)
    if r.exception is not None and not isinstance(r.exception, SystemExit):
        raise r.exception               # an internal error: show its traceback
    return r.exit_code, r.stdout, r.stderr, time.perf_counter() - t0


def leftovers(folder: Path) -> list[str]:
    return [p.name for p in folder.rglob("*") if p.name.endswith((".tmp", ".tmp.mp4"))]


def user_error(folder, *args, contains=(), seconds=30.0, env=None, process=False):
    """Assert the command fails as a user error: status 2, one bounded line, in time,
    nothing left behind; return the line (``process``: see :func:`cli`)."""
    code, _out, err, dt = cli(*args, cwd=folder, env=env, process=process)
    lines = err.strip().splitlines()
    assert code == 2, (code, err[-2000:])
    assert len(lines) == 1 and lines[0].startswith("cgrender: error: "), err[-2000:]
    assert len(lines[0]) <= MAX_LINE, len(lines[0])
    for c in contains:
        assert c in lines[0], lines[0]
    assert dt < seconds, dt
    assert leftovers(Path(folder)) == []
    return lines[0]


def scene(tmp_path, objects=SPHERE, name="s.yaml", head=SCENE):
    p = tmp_path / name
    p.write_text(head + objects)
    return p


# ----------------------------------------------------------------- over-long path strings

@pytest.mark.parametrize("obj", [
    "  - {{mesh: {p}, material: red}}\n",
    "  - {{primitive: plane, material: {{kd: {{texture: {p}}}}}}}\n",
    "  - {{patches: {p}, material: red}}\n",
    "  - {{points: {p}, material: red}}\n",
    "  - {{skeleton: {{motion: {p}}}}}\n",
])
def test_a_path_over_255_characters_is_a_user_error(tmp_path, obj):
    long = "d" * 300 + ".obj"
    p = scene(tmp_path, obj.format(p=long))
    user_error(tmp_path, "info", p, contains=("cannot be opened", "characters)"))


# ----------------------------------------------------------------- implicit expressions

@pytest.mark.parametrize("expr, words", [
    ("(" * 200 + "x" + ")" * 200, ("nested deeper than",)),
    ("^".join(["x"] * 496), ("nested deeper than",)),
    ("-" * 991 + "x", ("nested deeper than",)),
    ("x + \u0663", ("unexpected character",)),        # Arabic-Indic three
    ("x + \uff11", ("unexpected character",)),        # full-width one
    ("1/(x-x) + y", ("infinite at every sample",)),
    ("sqrt(-1 - x*x) + y", ("NaN (undefined)",)),
])
def test_hostile_expressions_are_user_errors(tmp_path, expr, words):
    obj = (f"  - {{implicit: {{expression: {json.dumps(expr)}}}, "
           "bounds: [[-1, -1, -1], [1, 1, 1]], resolution: 4, material: red}\n")
    user_error(tmp_path, "info", scene(tmp_path, obj), contains=words)


def test_a_flat_sum_of_1000_terms_is_fine(tmp_path):
    obj = ("  - {implicit: {expression: \"" + "+".join(["x"] * 1000) + " - 0.5\"}, "
           "bounds: [[-1, -1, -1], [1, 1, 1]], resolution: 4, material: red}\n")
    code, out, err, _ = cli("info", scene(tmp_path, obj), cwd=tmp_path)
    assert code == 0, err
    assert "triangles" in out


def test_division_by_zero_follows_ieee_in_both_evaluators():
    from cgrender.geometry import implicit as imp

    pts = np.array([[0.0, 0.5, 0.0], [1.0, 0.5, 0.0], [0.0, 0.0, 0.0]])
    f = imp.evaluate(imp.Expression("y - 1/x"), pts)
    assert f[0] == -np.inf and f[1] == pytest.approx(-0.5 / np.sqrt(2.0))
    assert np.isnan(imp.evaluate(imp.Expression("x/x"), pts[2:])[0])


def test_an_npy_header_claiming_petabytes_is_refused_before_allocating(tmp_path):
    from numpy.lib import format as npf

    with open(tmp_path / "bomb.npy", "wb") as f:
        npf.write_array_header_1_0(f, {"descr": "<f8", "fortran_order": False,
                                       "shape": (100000, 100000, 100000)})
    assert (tmp_path / "bomb.npy").stat().st_size < 200
    obj = ("  - {implicit: {grid: bomb.npy, bounds: [[-1, -1, -1], [1, 1, 1]]}, "
           "material: red}\n")
    user_error(tmp_path, "info", scene(tmp_path, obj), contains=("bomb.npy", "at most"))


def _alias_bomb(depth):
    s = "&c0 {sphere: {radius: 0.5}}"
    for d in range(1, depth + 1):
        s = f"&c{d} {{union: [{s}, " + ", ".join([f"*c{d - 1}"] * 8) + "]}"
    return f"  - {{implicit: {s}, bounds: [[-1, -1, -1], [1, 1, 1]], material: red}}\n"


def test_an_alias_bomb_in_an_implicit_tree_is_refused_fast(tmp_path):
    p = scene(tmp_path, _alias_bomb(9))
    assert p.stat().st_size < 1000
    # a subprocess: expanded, the bomb would take the test worker's memory
    user_error(tmp_path, "info", p, contains=("YAML aliases expanded", "at most"), seconds=20,
               process=True)


# ----------------------------------------------------------------- textures

def _grey_png(path: Path, w: int, h: int) -> None:
    """A w x h 8-bit grey PNG of zeros, compressed row by row (a few hundred KB)."""
    def chunk(t, d):
        return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d))
    comp = zlib.compressobj(9)
    row = b"\x00" * (w + 1)
    data = b"".join(comp.compress(row) for _ in range(h)) + comp.flush()
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0))
                     + chunk(b"IDAT", data) + chunk(b"IEND", b""))


def test_a_texture_over_the_pixel_limit_is_named_with_the_limit(tmp_path):
    _grey_png(tmp_path / "huge.png", 20000, 20000)
    obj = "  - {primitive: plane, material: {kd: {texture: huge.png}}}\n"
    # a subprocess: decoded, the texture would take 4.8 GB of the test worker's memory
    user_error(tmp_path, "info", scene(tmp_path, obj), contains=("huge.png", "at most 268435456"),
               process=True)


def test_a_texture_that_cannot_fit_in_memory_is_refused(tmp_path):
    _grey_png(tmp_path / "big.png", 4096, 4096)
    obj = "  - {primitive: plane, material: {kd: {texture: big.png}}}\n"
    user_error(tmp_path, "info", scene(tmp_path, obj), contains=("big.png", "available"),
               env={"CGRENDER_MEMORY_LIMIT": "64M"})


# ----------------------------------------------------------------- output paths

BAD_OUTPUTS = {
    "proc": ("/proc/x.png", "does not hold regular files"),
    "under a file": ("afile/x.png", "is a file, not a folder"),
    "name too long": ("n" * 252 + ".png", "bytes; at most 255"),
    "suffix": ("x.jpg", "unsupported format"),
    "a folder": ("adir", "is a folder"),
}


@pytest.mark.parametrize("case", sorted(BAD_OUTPUTS))
@pytest.mark.parametrize("command", ["raster", "trace"])
def test_bad_outputs_of_renders_fail_before_rendering(tmp_path, case, command):
    out, words = BAD_OUTPUTS[case]
    (tmp_path / "afile").write_text("x")
    (tmp_path / "adir").mkdir()
    # 4096 x 4096 spp 64: a render that would take minutes if it started
    user_error(tmp_path, command, scene(tmp_path), "-o", out, "--width", "4096", "--height",
               "4096", *(["--spp", "64"] if command == "trace" else []), contains=(words,),
               seconds=30)


def test_an_unwritable_folder_is_a_user_error(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        if os.access(ro, os.W_OK):        # root: permissions do not stop us; /sys does
            user_error(tmp_path, "raster", scene(tmp_path), "-o", "/sys/x.png",
                       contains=("does not hold regular files",))
        else:
            user_error(tmp_path, "raster", scene(tmp_path), "-o", ro / "x.png",
                       contains=("permission denied",))
    finally:
        ro.chmod(0o755)


def test_a_name_that_fits_only_without_the_temporary_suffix_is_written(tmp_path):
    """A 250-character name: the temporary name is shortened, not the target."""
    name = "n" * 246 + ".png"
    code, _o, err, _ = cli("raster", scene(tmp_path), "-o", name, cwd=tmp_path)
    assert code == 0, err
    assert (tmp_path / name).is_file() and leftovers(tmp_path) == []


@pytest.mark.parametrize("case", sorted(BAD_OUTPUTS))
def test_bad_outputs_of_other_commands(tmp_path, case):
    out, words = BAD_OUTPUTS[case]
    (tmp_path / "afile").write_text("x")
    (tmp_path / "adir").mkdir()
    from cgrender.film.image_io import write_png

    write_png(tmp_path / "a.png", np.zeros((4, 4, 3)))
    diff_out = out if case != "suffix" else "x.exr"
    user_error(tmp_path, "compare", "a.png", "a.png", "--diff", diff_out, contains=(words,))
    mesh_out = out.replace(".png", ".obj") if case != "suffix" else "x.stl"
    user_error(tmp_path, "subdivide", ROOT / "assets" / "cube_triangles.obj", mesh_out)
    if case in ("proc", "under a file", "name too long"):
        pattern = out.replace(".png", "_%04d.png")
        user_error(tmp_path, "animate", scene(tmp_path), "--frames", "0:1", "-o", pattern,
                   contains=(words,))
    if case == "a folder":
        user_error(tmp_path, "animate", scene(tmp_path), "--frames", "0:1", "-o", "adir",
                   contains=("frame-number field",))


def test_usage_errors_are_one_line(tmp_path):
    # the console entry point itself: python -m cgrender.cli's exit status and stderr
    user_error(tmp_path, "raster", "--no-such-option", contains=("No such option",),
               process=True)
    user_error(tmp_path, "raster", contains=("Missing argument",), process=True)


# ----------------------------------------------------------------- memory

@pytest.mark.parametrize("args, words", [
    (("raster", "--width", "32768", "--height", "32768", "--ssaa", "16"), ("TiB", "fits")),
    (("raster", "--width", "16384", "--height", "16384", "--ssaa", "4"), ("GiB", "ssaa")),
    (("trace", "--width", "32768", "--height", "32768"), ("GiB", "fits")),
])
def test_renders_that_cannot_fit_in_memory_are_refused_up_front(tmp_path, args, words):
    # a subprocess: started, the render would take the test worker's memory
    line = user_error(tmp_path, args[0], scene(tmp_path), *args[1:], "-o", "out.png",
                      contains=words, seconds=30, env={"CGRENDER_MEMORY_LIMIT": "16G"},
                      process=True)
    assert "16 GiB is available" in line


def test_info_reports_both_estimates_and_the_peak(tmp_path):
    code, out, err, _ = cli("info", scene(tmp_path), cwd=tmp_path)
    assert code == 0, err
    line = [ln for ln in out.splitlines() if ln.startswith("memory")][0]
    assert "(raster)" in line and "(trace)" in line and "peaked at" in line


# ----------------------------------------------------------------- bounded messages

def test_a_two_megabyte_value_is_echoed_short(tmp_path):
    p = tmp_path / "long.yaml"
    p.write_text(SCENE.replace("fov: 40", "fov: " + "x" * 2_000_000) + SPHERE)
    user_error(tmp_path, "info", p, contains=("characters)",))


def test_a_file_that_is_not_a_scene_is_echoed_short(tmp_path):
    p = tmp_path / "passwd.yaml"
    p.write_text("".join(f"user{i}:x:{i}:{i}:User {i}:/home/user{i}:/bin/sh\n"
                         for i in range(100)))
    user_error(tmp_path, "info", p, contains=("must be a mapping",))


def test_a_colour_beyond_float32_is_refused(tmp_path):
    p = scene(tmp_path, "  - {primitive: sphere, material: {kd: [1e308, 0, 0]}}\n")
    user_error(tmp_path, "info", p, contains=("float32",))


# ----------------------------------------------------------------- temporaries

def test_stale_temporaries_of_dead_writers_are_swept(tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    target = tmp_path / "out.png"
    stale = tmp_path / atomic.temp_name(target).replace(f"cgr-{os.getpid()}-",
                                                        f"cgr-{dead.pid}-")
    live = tmp_path / atomic.temp_name(target)                       # ours: alive
    foreign = tmp_path / ".out.png.abcdefgh.png.tmp"                 # not our naming
    for p in (stale, live, foreign):
        p.write_bytes(b"partial")
    # a subprocess: the CLI's own pid differs from this (live) one's
    code, _o, err, _ = cli("raster", scene(tmp_path), "-o", target, cwd=tmp_path, process=True)
    assert code == 0, err
    assert target.is_file()
    assert not stale.exists() and live.exists() and foreign.exists()


def test_temporary_names_fit_the_filesystem(tmp_path):
    target = tmp_path / ("n" * 255)
    assert len(atomic.temp_name(target)) <= 255
    assert atomic.temp_name(tmp_path / "a.png").startswith(".a.png.cgr-")


def test_a_write_that_fails_leaves_nothing(tmp_path, monkeypatch):
    from cgrender.core.atomic import atomic_target

    with pytest.raises(RuntimeError), atomic_target(tmp_path / "x.png") as tmp:
        Path(tmp).write_bytes(b"half")
        raise RuntimeError("disk full")
    assert list(tmp_path.iterdir()) == []


# ----------------------------------------------------------------- fuzz

def test_seeded_scene_fuzz_only_clean_rejections(tmp_path):
    """2,000 mutants of the quick example scenes, loader only: each is accepted or a
    CgrenderError; any other exception is a crash (a bug)."""
    sys.path.insert(0, str(Path(__file__).parent))
    import fuzz_scenes

    counts = fuzz_scenes.run(2000, seed=17, workdir=tmp_path, only=fuzz_scenes.QUICK)
    crashes = {k: v for k, v in counts.items() if k.startswith("crash")}
    assert crashes == {}, (crashes, counts.crashes)
    assert counts["rejected"] > 1000 and counts["accepted"] > 50


# ----------------------------------------------------------------- progress

def test_trace_progress_moves_per_row_with_many_samples_and_keeps_the_image(tmp_path,
                                                                            monkeypatch):
    """Many samples per pixel: one progress step per row (the ETA moves on a tiny image);
    the band size does not change a pixel."""
    import cgrender
    from cgrender.backends.trace import render as tr

    sc = cgrender.load_scene(scene(tmp_path), width=8, height=6, spp=1024)
    calls = []
    ref = cgrender.render(sc, backend="trace", progress=lambda d, t: calls.append((d, t)))
    assert calls[-1] == (6, 6) and len(calls) == 6
    sc64 = cgrender.load_scene(scene(tmp_path), width=8, height=6, spp=64)
    a = cgrender.render(sc64, backend="trace").rgb
    monkeypatch.setattr(tr, "ROW_BATCH", 1)
    b = cgrender.render(sc64, backend="trace").rgb
    np.testing.assert_array_equal(a, b)
    assert ref.rgb.shape == (6, 8, 3)


@pytest.mark.parametrize("bad, words", [
    ("/dev/zero", "not a regular file"),             # would be read for ever
    ("q" * 300 + ".yaml", "File name too long"),
    (".", "is a directory"),
])
def test_scene_arguments_that_are_not_scene_files(tmp_path, bad, words):
    # /dev/zero in a subprocess with a timeout: read by mistake, it never ends
    user_error(tmp_path, "info", bad, contains=(words,), process=bad == "/dev/zero")


# ----------------------------------------------------------------- check_output in-process

def test_check_output_rules(tmp_path, monkeypatch):
    from cgrender.errors import CgrenderError

    ok = atomic.check_output(tmp_path / "new" / "deeper" / "x.png", (".png",))
    assert ok == tmp_path / "new" / "deeper" / "x.png" and not (tmp_path / "new").exists()
    (tmp_path / "f").write_text("x")
    for bad, words in [(tmp_path / "f" / "x.png", "is a file"), (tmp_path, "is a folder"),
                       (tmp_path / "x.PNG.jpg", "unsupported format"),
                       (tmp_path / ("n" * 256 + ".png"), "at most 255"), ("", "not a file")]:
        with pytest.raises(CgrenderError, match=words):
            atomic.check_output(bad, (".png",))
    monkeypatch.setattr(atomic.os, "access", lambda p, mode: False)
    with pytest.raises(CgrenderError, match="permission denied"):
        atomic.check_output(tmp_path / "x.png", (".png",))


def test_memory_estimate_and_advice(monkeypatch):
    import cgrender
    from cgrender.errors import CgrenderError

    sc = cgrender.load_scene(ROOT / "scenes" / "aliasing.yaml", width=4000, height=3000, ssaa=4)
    assert cgrender.api.render_memory(sc, "raster") == 4000 * 3000 * (180 + 8 * 16)
    # a budget of 0.9 x 3e9 bytes over 12e6 pixels leaves 225 B per pixel: ssaa 2 fits
    monkeypatch.setenv("CGRENDER_MEMORY_LIMIT", "3000000000")
    with pytest.raises(CgrenderError, match=r"needs about 3.44 GiB of memory; 2.79 GiB is "
                                            r"available: at most \d+x\d+ fits at ssaa 4; at "
                                            r"4000x3000 at most ssaa 2 fits"):
        cgrender.api.check_render_memory(sc, "raster")
    monkeypatch.setenv("CGRENDER_MEMORY_LIMIT", "4G")
    cgrender.api.check_render_memory(sc, "raster")      # fits: silent
