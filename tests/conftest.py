"""Shared pytest configuration: the --update-refs flag for image-regression tests."""
from __future__ import annotations

import pytest


def pytest_addoption(parser):
    parser.addoption("--update-refs", action="store_true", default=False,
                     help="Rewrite the reference images of the image-regression tests "
                          "instead of comparing (look at every changed image before "
                          "committing it).")


@pytest.fixture
def update_refs(request) -> bool:
    return bool(request.config.getoption("--update-refs"))


# A skip because test data is missing would make a user's clone run fewer tests than CI
# while looking green: every data file the tests need is in the repository (tests/data/,
# assets/), so such a skip is a failure.  Optional tools (chromium, bvhio) may still skip.
_MISSING_DATA_WORDS = ("data", "shared", "not present", "asset", "/work/")


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    if report.skipped and isinstance(report.longrepr, tuple):
        reason = str(report.longrepr[2]).lower()
        if any(w in reason for w in _MISSING_DATA_WORDS):
            report.outcome = "failed"
            report.longrepr = (f"skipped for missing test data ({report.longrepr[2]}); "
                               "test data must be in the repository (tests/data/, assets/)")


# Test order for pytest-xdist (.ci/run runs one worker per core).  On a cold kernel cache
# most of the suite's time is Numba compiling the two backends' kernels, and two workers
# that start on the same backend compile the same kernels at once (Numba's cache has no
# cross-process lock), each then saving an identical copy.  xdist's load scheduler hands
# worker k the k-th chunk of max(n // workers // 4, 2) consecutive tests first, so the
# tracer's test files fill the first chunk and the rasterizer's the second, topped up
# with tests that compile little: the workers compile different kernels side by side,
# and each later loads the other's from the cache.  Every test still runs; tests do not
# depend on their order (xdist already spreads a file over the workers).
_KERNEL_FAMILIES = (
    ("test_trace.py", "test_trace_cost.py", "test_sphere_tracing.py", "test_build_cache.py",
     "test_bvh.py", "test_kdtree.py", "test_accel_stats.py", "test_rayscene.py",
     "test_intersect.py", "test_simd_triangle.py", "test_fresnel.py"),
    ("test_pipeline.py", "test_rasterize.py", "test_clip.py", "test_overdraw.py",
     "test_visibility.py", "test_mipmap.py", "test_texture_lookup.py", "test_film.py",
     "test_blinn_phong.py", "test_bump.py"),
)
# no render and few kernels: what tops up a family's chunk
_LIGHT = ("test_bezier.py", "test_keyframes.py", "test_quaternion.py", "test_scene_time.py",
          "test_compare.py", "test_halfedge.py", "test_polygon_io.py", "test_scene_loader.py")


def pytest_collection_modifyitems(session, config, items):
    workers = getattr(config, "workerinput", {}).get("workercount", 1)
    if workers < 2 or len(items) < 4 * workers:
        return
    chunk = max(len(items) // workers // 4, 2)
    by_file: dict[str, list] = {}
    for item in items:
        by_file.setdefault(item.path.name, []).append(item)
    families = [[item for f in fam for item in by_file.get(f, ())]
                for fam in _KERNEL_FAMILIES[:workers]]
    placed = {f for fam in _KERNEL_FAMILIES[:workers] for f in fam}
    light = [item for f in _LIGHT if f not in placed for item in by_file.get(f, ())]
    light_ids = {id(item) for item in light}
    rest = [item for item in items if item.path.name not in placed and id(item) not in light_ids]
    ordered, spill = [], []
    for group in families:
        group = spill + group
        head, spill = group[:chunk], group[chunk:]
        pad = light[:chunk - len(head)]
        light = light[len(pad):]
        ordered += head + pad
    items[:] = ordered + spill + light + rest
