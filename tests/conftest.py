"""Shared fixtures: the FMUs are built once per test session into a temporary folder."""

from __future__ import annotations

import pytest

from fmus import builder


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory):
    """A folder holding freshly built FMUs of every component."""
    out = tmp_path_factory.mktemp("fmus")
    builder.build(out)
    return out
