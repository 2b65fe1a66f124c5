"""Shared pytest configuration: the --update-refs flag for image-regression tests, and
one kernel warm-up before parallel workers start."""
from __future__ import annotations

import os
import subprocess
import sys
import time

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


@pytest.hookimpl(tryfirst=True)
def pytest_sessionstart(session):
    """Under pytest-xdist, compile the render kernels once (``cgrender warmup``) before
    the workers start.

    On a cold kernel cache every worker's first render test would otherwise compile the
    same raster and trace kernels at the same moment, each on its own core, and the suite
    would pay the biggest compiles once per worker.  ``warmup --backend all`` compiles the
    two backends in two processes, one per core, and the workers then load them from the
    cache.  A single-process run (no ``-n``) skips this: it compiles each kernel once
    anyway, only when a test needs it.  Runs only in the xdist controller; workers carry
    ``workerinput``."""
    config = session.config
    if hasattr(config, "workerinput") or not isinstance(
            getattr(config.option, "numprocesses", None), int) or config.option.numprocesses < 2:
        return
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "cgrender.cli", "warmup", "--backend", "all",
                           "-q"], capture_output=True, text=True, env=os.environ.copy())
    # a failed warm-up is not a failure of its own: the tests that render will say more
    status = "done" if proc.returncode == 0 else f"failed ({proc.stderr.strip()[-300:]})"
    sys.stderr.write(f"cgrender warmup before the workers: {status} in "
                     f"{time.perf_counter() - t0:.0f} s\n")
