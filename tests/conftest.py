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
