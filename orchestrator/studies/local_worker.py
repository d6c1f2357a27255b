"""What a worker of the local Dask cluster (``tasks.run_tasks`` without ``--scheduler``) sets up as it starts:
a Dask preload, whose ``dask_setup`` runs in every worker process, in one restarted after a case killed its
predecessor too.

The local scheduler lives in the command's own process. So a worker's heartbeat finds it gone only while the
command closes the cluster: at the end, or after a signal. distributed logs that at ERROR, with the
traceback of the closed connection, into the terminal of a command that stopped as asked; under load it was
seen once in 20 SIGTERMs to a tuning's process group. That record alone is dropped: every other worker
record passes, and a worker of a cluster at ``--scheduler`` keeps its own logging."""

from __future__ import annotations

import logging

#: the start of distributed's record of a heartbeat that could not reach the scheduler (distributed/worker.py)
HEARTBEAT_LOST = "Failed to communicate with scheduler during heartbeat"


class ClosingHeartbeat(logging.Filter):
    """Drops the record of a heartbeat that found the local scheduler gone."""

    def filter(self, record: logging.LogRecord) -> bool:
        return not record.getMessage().startswith(HEARTBEAT_LOST)


def dask_setup(worker) -> None:
    """Called by Dask in each local worker process as it starts (``preload``)."""
    logger = logging.getLogger("distributed.worker")
    if not any(isinstance(f, ClosingHeartbeat) for f in logger.filters):
        logger.addFilter(ClosingHeartbeat())
