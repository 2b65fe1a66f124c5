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


#: test file -> xdist group: with ``--dist loadgroup`` (pyproject.toml addopts) a group's
#: tests run on one worker, so its module fixtures are set up once, not once per worker.
#: test_distributed: one LocalCluster (two worker processes that import cgrender and
#: load its kernels) instead of one per worker.  Every other test is handed to whichever
#: worker is free, as with the default ``--dist load``.
#: The files after it compile test-only kernels (a helper of the test file, an uncached twin)
#: that their parametrized cases share: on one worker they compile once, not once per worker.
XDIST_GROUPS = {"test_distributed.py": "dask-cluster",
                "test_rasterize.py": "rasterize",              # raster_helpers.coverage_count
                "test_raster_footprint.py": "footprint"}       # the footprint callees' twins


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    for item in items:
        group = XDIST_GROUPS.get(item.path.name)
        if group is not None:
            item.add_marker(pytest.mark.xdist_group(group))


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
