"""The helper process that compiles half a backend on a cold cache (core/precompile.py).

The drift tests catch a type proxy that no longer matches the kernel's real call: the
types the driver hands the helper must be those the same render then calls the kernel
with (else the helper compiles a kernel nobody loads).  The render stops at that call,
so the tests compile the earlier stages only, not the kernel the helper would."""
from __future__ import annotations

import numba
import pytest

from cgrender import api
from cgrender.core import jit, precompile

SCENE = """
render: {width: 20, height: 14, background: [0.1, 0.1, 0.2]}
camera: {position: [0, 1.5, 5], look_at: [0, 0.4, 0], fov: 45}
lights:
  - {type: point, position: [2, 4, 3], intensity: [20, 20, 20]}
  - {type: area, position: [-1, 3, 1], u: [0.5, 0, 0], v: [0, 0, 0.5], intensity: [5, 5, 5]}
materials:
  board: {kd: {type: checker, scale: [4, 4]}}
  red: {kd: [0.7, 0.1, 0.1], ks: [0.5, 0.5, 0.5]}
  bumped: {kd: [0.6, 0.3, 0.2], bump: {type: checker, scale: [4, 4], strength: 0.05}}
objects:
  - {primitive: plane, size: [6, 6], material: board}
  - {primitive: sphere, radius: 0.4, center: [-1, 0.4, 0], material: red}
  - {primitive: box, size: [0.5, 0.5, 0.5], center: [1, 0.3, 0], material: %s}
%s
"""
IMPLICIT = ("  - {implicit: {sphere: {radius: 0.3}}, resolution: 8, material: red,\n"
            "     transform: {translate: [0, 1.2, 0]}}")


class _Stop(Exception):
    """Raised in place of the helper's kernel: its real arguments are recorded, and the
    kernel itself (the costly compile) need not run for the check."""


@pytest.fixture
def captured(monkeypatch):
    """Pretend a helper is armed and record the jobs the drivers hand it, and the types
    of the real call of each job's kernel (the render stops there, :class:`_Stop`)."""
    from cgrender.backends.raster import pipeline
    from cgrender.backends.trace import render
    jobs = []
    real = {}
    state = {"armed": True}
    monkeypatch.setattr(precompile, "armed", lambda: state["armed"])

    def start(js, own=()):
        jobs.extend(js)
        jobs.extend((d, args, "own") for d, args in own)
        state["armed"] = False
        return True

    monkeypatch.setattr(precompile, "start", start)
    for module in (pipeline, render):
        def recording(kernel, ranges, args, *rest, _run=module.run_ranges, **kw):
            if any(kernel is j[0] for j in jobs if len(j) == 2):
                a, b = ranges[0]
                scratch = kw.get("scratch")     # run_ranges appends a range's scratch
                extra = () if scratch is None else (scratch(*args),)
                real[kernel] = tuple(numba.typeof(v) for v in (a, b, *args, *extra))
                raise _Stop
            return _run(kernel, ranges, args, *rest, **kw)
        monkeypatch.setattr(module, "run_ranges", recording)
    return jobs, real


def _scene(tmp_path, material="red", extra="", **overrides):
    path = tmp_path / "s.yaml"
    path.write_text(SCENE % (material, extra))
    return api.load_scene(path, **overrides)


def _render(captured, scene, **kw):
    with pytest.raises(_Stop):
        api.render(scene, **kw)
    _check(*captured)


def _check(jobs, real):
    """The helper's kernels: the proxy types are those of the real call, exactly.  The
    driver's own callees (precompile.start's ``own``): they compile for the types
    guessed; that they are the very types the kernel's compile asks for was checked by
    hand on a cold cache (one cache file per function), as a real call from compiled
    code loaded from the cache leaves no signature behind to compare with."""
    assert any(len(j) == 2 for j in jobs), "the driver handed the helper nothing"
    for dispatcher, args, *own in jobs:
        sig = tuple(numba.typeof(a) for a in args)
        if own:
            dispatcher.compile(sig)
            continue
        assert dispatcher in real, f"{dispatcher.py_func.__name__} was never called"
        assert sig == real[dispatcher], (
            f"{dispatcher.py_func.__name__}: proxy types {sig} are not those of the "
            f"real call: {real[dispatcher]}")


@pytest.mark.parametrize("material, extra, overrides, aovs", [
    ("red", "", dict(shading="phong"), ()),
    ("bumped", "", dict(shading="phong", ssaa=2), ("depth", "normal", "albedo")),
    ("red", "", dict(shading="gouraud"), ("depth",)),
    ("red", "  - {points: pts.xyz, radius: 0.05, material: red}",
     dict(shading="flat", visibility="painter"), ("normal",)),
])
def test_raster_proxies_have_the_types_of_the_real_call(captured, tmp_path, material, extra,
                                                         overrides, aovs):
    (tmp_path / "pts.xyz").write_text("0 1.5 0\n0.2 1.6 0\n")
    _render(captured, _scene(tmp_path, material, extra, **overrides), backend="raster", aovs=aovs)


@pytest.mark.parametrize("material, extra, overrides, aovs", [
    ("red", "", dict(accel="bvh", mode="whitted"), ()),
    ("bumped", "", dict(accel="kdtree", mode="cast"), ("depth", "normal", "albedo")),
    ("red", IMPLICIT, dict(accel="none", spp=2), ("cost",)),
    ("red", "", dict(accel="bvh-median"), ()),
])
def test_trace_proxies_have_the_types_of_the_real_call(captured, tmp_path, material, extra,
                                                        overrides, aovs):
    _render(captured, _scene(tmp_path, material, extra, **overrides), backend="trace", aovs=aovs)


def test_no_helper_under_pytest_unless_asked(monkeypatch):
    monkeypatch.delenv("CGRENDER_PRECOMPILE", raising=False)
    assert not precompile.enabled()            # PYTEST_CURRENT_TEST is set here
    assert not precompile.arm(("cgrender.accel.intersect",))
    monkeypatch.setenv("CGRENDER_PRECOMPILE", "0")
    assert not precompile.enabled()
    # without a helper the hooks are no-ops
    assert not precompile.armed() and not precompile.start([]) and not precompile.wait()


@pytest.fixture
def helper_allowed(monkeypatch):
    if (__import__("os").cpu_count() or 1) < 2 or jit.CACHE_PRIVATE:
        pytest.skip("the helper needs two CPUs and a kernel cache")
    monkeypatch.setenv("CGRENDER_PRECOMPILE", "1")
    yield
    precompile.disarm()


def test_the_helper_compiles_into_the_cache_and_the_parent_loads_it(helper_allowed):
    from cgrender.accel.bvh import _half_area
    # a signature no render uses (int16 box corners), so it is not in the cache yet
    # unless an earlier run of this test put it there; either way the parent must load it
    args = tuple(numba.int16(v) for v in (0, 0, 0, 2, 3, 4))
    assert precompile.arm(("cgrender.accel.bvh",))
    assert precompile.start([(_half_area, args)])
    assert precompile.wait()
    misses = dict(_half_area.stats.cache_misses)
    assert _half_area(*args) == 2 * 3 + 3 * 4 + 4 * 2
    assert dict(_half_area.stats.cache_misses) == misses     # loaded, not compiled here


def test_a_failing_helper_changes_nothing(helper_allowed):
    from cgrender.accel.bvh import _half_area
    # arguments the kernel cannot be compiled for: the helper fails, the caller carries on
    assert precompile.arm()
    assert precompile.start([(_half_area, ("a", "b", "c", "d", "e", "f"))])
    assert precompile.wait() is False
    assert not precompile.armed()


def test_an_unused_helper_is_stopped(helper_allowed):
    assert precompile.arm()
    proc = precompile._helper
    precompile.disarm()
    assert proc.poll() is not None and not precompile.armed()


def test_cache_saves_are_locked_across_processes():
    from numba.core.caching import IndexDataCacheFile
    assert getattr(IndexDataCacheFile.save, "_cgrender_locked", False)
    with jit._cache_lock():
        assert (jit.CACHE_DIR / ".lock").exists()
