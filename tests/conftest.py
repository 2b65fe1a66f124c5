"""Shared pytest configuration: the --update-refs flag for image-regression tests, the
kernel warm-up of a parallel run, its xdist groups, and the missing-data rule."""
from __future__ import annotations

import os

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


#: A parallel run (pytest-xdist, ``--dist loadgroup --no-loadscope-reorder`` in
#: pyproject.toml's addopts) hands out whole test files: every test is in the xdist group
#: of its file, so a worker runs all of a file's tests.  Handed out one test at a time,
#: both workers ran neighbouring tests of one file together, and the second waited on
#: core/compile_lock.py while the first compiled the kernels both needed (about 40 s of
#: one core idle in a cold run of session 12: test_sphere_tracing 16 s, test_ik 8 s,
#: test_bvh 6 s, ...).  Whole files also set a module fixture up once (test_distributed's
#: LocalCluster, two worker processes).
#:
#: The files are handed out longest first (then in collection order), so that the last
#: ones are short and both workers finish together: CPU seconds of the file's tests and
#: their subprocesses, cold cache (ctime profile of the suite, session 13; the warm-up is
#: not counted), except test_distributed: its wall on a quiet machine, most of its work
#: being in the cluster's processes.  A file not listed counts as short.
XDIST_SECONDS = {"test_distributed.py": 24, "test_reliability.py": 16, "test_animate.py": 12,
                 "test_jit.py": 10, "test_scenes.py": 9, "test_sphere_tracing.py": 8,
                 "test_bvh.py": 7, "test_implicit.py": 7, "test_build_cache.py": 7,
                 "test_warmup.py": 7, "test_accel_stats.py": 6, "test_rayscene.py": 6,
                 "test_trace_cost.py": 5, "test_film.py": 5, "test_scene_loader.py": 5,
                 "test_compile_lock.py": 4, "test_texture_lookup.py": 4, "test_mocap.py": 2,
                 "test_precompile.py": 2}


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    if not os.environ.get("PYTEST_XDIST_WORKER"):
        return                  # a run without workers keeps the collection order
    for item in items:
        item.add_marker(pytest.mark.xdist_group(item.path.name))

    # stable: a file's tests keep their order
    items.sort(key=lambda item: -XDIST_SECONDS.get(item.path.name, 0))


#: a parallel run of at least this many tests warms the kernel cache first (below); a
#: run of a few files compiles only what those files use
WARM_MIN_TESTS = 300


@pytest.fixture(scope="session", autouse=True)
def _warm_kernels(request):
    """On a cold kernel cache, a pytest-xdist run first splits the warm-up between its
    first two workers (gw0 and gw1 render cgrender/warmup.py's two halves, _SPLIT).

    Without it the workers' first tests each need both backends and compile the same big
    kernels (shade_rows, raster_tile, trace_rows...) at the same time: 91 of the 327
    variants of a cold run were compiled twice.  core/compile_lock.py turns the second
    compile into a wait, which saves the CPU but leaves a core idle; the split keeps both
    cores compiling different kernels.  Tests then load those kernels from the cache and
    compile only the variants no render reaches."""
    worker = os.environ.get("PYTEST_XDIST_WORKER", "")
    if int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1")) < 2 or not worker[2:].isdigit() \
            or len(request.session.items) < WARM_MIN_TESTS:
        return
    from cgrender import warmup
    from cgrender.core import jit
    share = int(worker[2:])
    if share < len(warmup._SPLIT) and not (jit.is_warm("raster") and jit.is_warm("trace")):
        try:
            warmup.run_renders(warmup._SPLIT[share])
        except Exception as err:  # tests/test_warmup.py fails for it; the rest compile alone
            import warnings
            warnings.warn(f"kernel warm-up failed, tests compile their own kernels: {err!r}",
                          stacklevel=1)
