"""cgrender warmup and the first-run notice (cgrender/warmup.py, cli._Progress)."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from cgrender import api
from cgrender.cli import main
from cgrender.core import jit
from cgrender.warmup import warmup, warmup_in_process

ROOT = Path(__file__).resolve().parents[1]
SCENE = ROOT / "benchmarks" / "scenes" / "first_picture.yaml"


def test_warmup_renders_every_backend_and_marks_the_cache_warm(monkeypatch, tmp_path):
    marks = []
    monkeypatch.setattr(jit, "mark_warm", marks.append)
    lines = []
    results = warmup("raster", report=lines.append)
    assert set(marks) == {"raster", "raster-batched"} and list(results) == ["raster"]
    assert len(lines) == 1 and lines[0].startswith("raster: ")
    # the compiled set is what this process had not compiled yet: names are module paths
    assert all(k.startswith("cgrender.") for k in results["raster"]["kernels"])


def test_a_cold_cache_says_so_once_before_rendering(monkeypatch, tmp_path):
    monkeypatch.setattr(api, "kernels_cached", lambda backend, scene=None: False)
    r = CliRunner().invoke(main, ["raster", str(SCENE), "-o", str(tmp_path / "a.png"),
                                  "--width", "16", "--height", "12"])
    assert r.exit_code == 0, r.output
    notes = [ln for ln in r.output.splitlines() if "compiling raster kernels" in ln]
    assert len(notes) == 1 and "first run only" in notes[0] and "cgrender warmup" in notes[0]
    assert (tmp_path / "a.png").exists()


def test_a_warm_cache_and_quiet_are_silent(monkeypatch, tmp_path):
    monkeypatch.setattr(api, "kernels_cached", lambda backend, scene=None: True)
    r = CliRunner().invoke(main, ["raster", str(SCENE), "-o", str(tmp_path / "a.png"),
                                  "--width", "16", "--height", "12"])
    assert r.exit_code == 0 and "compiling" not in r.output
    monkeypatch.setattr(api, "kernels_cached", lambda backend, scene=None: False)
    r = CliRunner().invoke(main, ["raster", str(SCENE), "-o", str(tmp_path / "b.png"),
                                  "--width", "16", "--height", "12", "--quiet"])
    assert r.exit_code == 0 and r.output == ""


def test_a_large_phong_frame_has_its_own_kernel_set(monkeypatch, tmp_path):
    """A raster frame shaded in batches compiles another fragment kernel: a small render
    leaves it cold, and the first-run notice says so for the large frame."""
    monkeypatch.setattr(jit, "warm_marker", lambda name: tmp_path / f"warm-{name}")
    small = api.load_scene(SCENE, width=8, height=6)
    large = api.load_scene(SCENE, width=320, height=240)
    assert api.kernel_set(small, "raster") == "raster"
    assert api.kernel_set(large, "raster") == "raster-batched"
    assert api.kernel_set(api.load_scene(SCENE, width=320, height=240, ssaa=2),
                          "raster") == "raster"
    assert api.kernel_set(large, "trace") == "trace"
    api.render(small, backend="raster")
    assert api.kernels_cached("raster", small) and not api.kernels_cached("raster", large)
    r = CliRunner().invoke(main, ["raster", str(SCENE), "-o", str(tmp_path / "a.png"),
                                  "--width", "320", "--height", "240"])
    assert r.exit_code == 0, r.output
    notes = [ln for ln in r.output.splitlines() if "compiling raster kernels" in ln]
    assert len(notes) == 1 and "frames this large" in notes[0]
    assert api.kernels_cached("raster", large)


def test_a_render_marks_its_backend_warm(monkeypatch, tmp_path):
    marker = tmp_path / "warm-raster"
    monkeypatch.setattr(jit, "warm_marker", lambda name: tmp_path / f"warm-{name}")
    assert not jit.is_warm("raster")
    api.render(api.load_scene(SCENE, width=8, height=6), backend="raster")
    assert marker.exists() and jit.is_warm("raster") and not jit.is_warm("trace")


_PROBE = """
import json, sys
from numba.core import event
import cgrender
compiled = []
class Listener(event.Listener):
    def on_start(self, ev):
        pass
    def on_end(self, ev):
        f = ev.data["dispatcher"].py_func
        if f.__module__.startswith("cgrender."):
            compiled.append(f.__module__ + "." + f.__qualname__)
event.register("numba:compile", Listener())
backend = sys.argv[1]
# (raster: also an image big enough for the fragment stage's batched kernel)
sizes = [(12, 8)] + ([(320, 240)] if backend == "raster" else [])
for path in sys.argv[2:]:
    for w, h in sizes:
        scene = cgrender.load_scene(path, width=w, height=h, spp=1)
        cgrender.render(scene, backend=backend)
json.dump(sorted(set(compiled)), sys.stdout)
"""

#: one scene of each kind: no image texture and no shapes, image
#: textures, implicits (traced as shapes), points, displacement maps
_KINDS = [SCENE, ROOT / "scenes" / "textured_mesh.yaml", ROOT / "scenes" / "csg.yaml",
          ROOT / "scenes" / "point_cloud.yaml", ROOT / "scenes" / "whitted.yaml",
          ROOT / "scenes" / "bump_vs_displacement.yaml"]


@pytest.mark.parametrize("backend", ["raster", "trace"])
def test_after_warmup_scenes_of_every_kind_compile_nothing(backend):
    # the warm-up runs in this process, the renders in a fresh one that has nothing in
    # memory: every kernel it needs must come from the cache the warm-up filled
    warmup_in_process(backend)
    out = subprocess.run([sys.executable, "-c", _PROBE, backend, *map(str, _KINDS)],
                         capture_output=True, text=True, env=dict(os.environ), check=True)
    assert json.loads(out.stdout) == []
