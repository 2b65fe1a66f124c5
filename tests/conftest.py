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
