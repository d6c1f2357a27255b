"""Shared fixtures: the FMUs are built once per test session into a temporary folder."""

from __future__ import annotations

import pytest
from hypothesis import settings
from pneucosim.fmus.wrappers import builder

# Every property test draws the same cases on every run and machine: derandomized, no example database
# (a database would replay cases found by earlier runs, so a clean clone and a used checkout would differ).
settings.register_profile("pneucosim", derandomize=True, database=None, deadline=None)
settings.load_profile("pneucosim")


#: ``make test`` runs the suite on every core (pytest-xdist >= 3.9, ``-n auto --dist loadgroup``; before 3.9 the
#: groups are lost under pytest 9.2) with each file's tests on one worker, so that what a module keeps for its
#: process (a run, a study of minutes) serves all of its tests. A test that reads what another file's tests
#: compute joins that file's group.
SHARES_WITH = {
    # the adaptation study (472 s in the suite on 2 cores): docs/tuning.md's tables and the numbers it quotes
    "tests/docs/test_docs.py::test_the_adaptation_and_start_tables_are_current": "tests/docs/test_doc_numbers.py",
}


def pytest_collection_modifyitems(config, items):
    if not config.pluginmanager.hasplugin("xdist"):  # its marker is unknown then (--strict-markers)
        return
    for item in items:
        item.add_marker(pytest.mark.xdist_group(SHARES_WITH.get(item.nodeid, item.nodeid.split("::")[0])))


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
