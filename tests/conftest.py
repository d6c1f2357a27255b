"""Shared fixtures: the FMUs are built once per test session into a temporary folder."""

from __future__ import annotations

import pytest
from hypothesis import settings
from pneucosim.fmus.wrappers import builder

# Every property test draws the same cases on every run and machine: derandomized, no example database
# (a database would replay cases found by earlier runs, so a clean clone and a used checkout would differ).
settings.register_profile("pneucosim", derandomize=True, database=None, deadline=None)
settings.load_profile("pneucosim")


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory):
    """A folder holding freshly built FMUs of every component."""
    out = tmp_path_factory.mktemp("fmus")
    builder.build(out)
    return out


@pytest.fixture(autouse=True)
def no_fmu_instance_left_behind():
    """Every test must leave no FMU instance alive (the master frees them on every path)."""
    from pneucosim.orchestrator.engine.fmi import FmuSlave

    yield
    leaked = [s.name for s in FmuSlave.live]
    for s in list(FmuSlave.live):
        s.close()
    assert not leaked, f"FMU instances left behind: {leaked}"


_status = {}


def pytest_sessionfinish(session, exitstatus):
    _status["code"] = int(exitstatus)


def pytest_unconfigure(config):
    """Leave without running the FMU binaries' static destructors, as the command does (see
    orchestrator.cli.entry; engine/pythonfmu_state.py is the cause found, fixed); pytest's report is out."""
    import os
    import sys

    if "code" in _status and sys.modules.get("pneucosim.orchestrator.engine.fmi") is not None:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(_status["code"])
