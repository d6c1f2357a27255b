"""The local Dask cluster's workers drop the one record a closing cluster makes them log
(orchestrator/studies/local_worker.py): a heartbeat that finds the local scheduler gone."""

from __future__ import annotations

import logging

import pytest
from pneucosim.orchestrator.studies import local_worker, tasks


def _record(msg: str, level=logging.ERROR) -> logging.LogRecord:
    return logging.LogRecord("distributed.worker", level, __file__, 1, msg, None, None)


def test_the_filter_drops_the_closing_heartbeat_and_nothing_else():
    f = local_worker.ClosingHeartbeat()
    assert not f.filter(_record("Failed to communicate with scheduler during heartbeat."))
    for kept in (
        "Unexpected exception during heartbeat. Closing worker.",
        "Compute Failed",
        "Worker is at 95% memory usage.",
    ):
        assert f.filter(_record(kept)), kept


def _worker_filters(payload, case) -> dict:
    """A task: the filters on the worker process's ``distributed.worker`` logger."""
    names = [type(f).__name__ for f in logging.getLogger("distributed.worker").filters]
    return {"case": case["case"], "filters": names}


@pytest.mark.integration
def test_every_local_worker_has_the_filter_installed_once():
    rows = list(
        tasks.run_tasks({"payload": b""}, [{"case": i} for i in range(4)], (_worker_filters,), workers=2, scheduler=None,
                        progress=None)
    )  # fmt: skip
    assert sorted(r["case"] for r in rows) == [0, 1, 2, 3]
    assert all(r["filters"] == ["ClosingHeartbeat"] for r in rows), rows
