"""Cases on Dask worker processes, for sweeps and tunings: the self-contained payload a worker needs (the
scenario, its system and the FMU files as bytes), its materialisation in a per-content cache folder on the
worker's machine, and ``run_tasks``, which runs one task per case and yields each row as it ends (a row
for a case whose worker died too)."""

from __future__ import annotations

import contextlib
import hashlib
import logging
import os
import re
import signal
import socket
import tempfile
from pathlib import Path

from ..engine.errors import ScenarioError
from ..engine.runfolder import remove_dead_extractions
from ..engine.stop_signals import SIGNALS, checkpoint
from ..engine.system import ssd_text
from . import cosim, local_worker


def scenario_payload(path: Path) -> dict:
    """The scenario at ``path`` and its system, with the FMU files as bytes, self-contained for any worker."""
    path = Path(path)
    base = cosim.load(path)
    system, mds, params = cosim.load_system(base)  # builds our FMUs if needed; checks everything once
    fmus = {c.name: c.source.read_bytes() for c in system.components}
    return {
        "scenario_text": path.read_text(),
        "scenario_name": base.name,
        "ssd_text": ssd_text(system.path),  # a plain .ssd's text, or an .ssp archive's SystemStructure.ssd
        "fmus": fmus,
        "sources": {c.name: c.source_text for c in system.components},
    }


def materialise(p: dict) -> Path:
    """Write the payload's FMUs and SSD into a per-content cache folder on this machine; the scenario path."""
    h = hashlib.sha256()
    for name in sorted(p["fmus"]):
        h.update(name.encode())
        h.update(p["fmus"][name])
    h.update(p["ssd_text"].encode())
    h.update(p["scenario_text"].encode())
    folder = Path(tempfile.gettempdir()) / f"pneucosim-sweep-{h.hexdigest()[:16]}"
    scenario_path = folder / f"{p['scenario_name']}.toml"
    if not scenario_path.exists():
        folder.mkdir(parents=True, exist_ok=True)
        ssd = p["ssd_text"]
        for name, data in p["fmus"].items():
            target = folder / f"{name}.fmu"
            target.write_bytes(data)
            ssd = ssd.replace(f'source="{p["sources"][name]}"', f'source="{target.name}"')
        (folder / "system.ssd").write_text(ssd)
        text = re.sub(r"(?m)^system\s*=.*$", 'system = "system.ssd"', p["scenario_text"])
        tmp = folder / f".{os.getpid()}.toml"
        tmp.write_text(text)
        tmp.replace(scenario_path)
    return scenario_path


@contextlib.contextmanager
def _terminal_signals_blocked():
    """Block SIGINT, SIGTERM and SIGHUP in this thread while a local cluster starts.

    A terminal sends Ctrl-C (and SIGHUP) to its whole foreground process group: the local worker processes
    would die of it, and their running cases be recorded as failed. A signal mask is inherited by every
    thread started from this one (the cluster's event loop, the threads that start the worker processes)
    and kept across ``exec``, so the workers -- those started now and those a nanny starts again later --
    never see these signals: only this process does, and it decides at its next safe point
    (``stop_signals.checkpoint``). A signal that arrives meanwhile is not lost: it is held until the mask is
    restored, or taken by another thread of this process (either way the handler runs). The workers still
    end when this process closes the cluster (a message, then SIGKILL) and when it dies (the nanny's pipe
    closes)."""
    if not hasattr(signal, "pthread_sigmask"):  # not POSIX: no process groups to share a Ctrl-C with
        yield
        return
    from multiprocessing import resource_tracker  # lazy: only where a local cluster starts

    old = signal.pthread_sigmask(signal.SIG_BLOCK, SIGNALS)
    # multiprocessing starts its resource tracker with the first worker process, and then unblocks SIGINT
    # and SIGTERM in the thread that started it: started here, with the mask held, it is not started later
    # from the threads that start the workers
    resource_tracker.ensure_running()
    signal.pthread_sigmask(signal.SIG_BLOCK, SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


#: how long to wait for a remote scheduler to answer [s]
SCHEDULER_TIMEOUT = 20


class SchedulerLost(RuntimeError):
    """The connection to the Dask scheduler was lost while cases ran: what finished is recorded, the rest
    runs on a resume."""

    def __init__(self, scheduler: str | None, cause: BaseException):
        self.scheduler, self.cause = scheduler, cause
        where = f"the Dask scheduler at {scheduler}" if scheduler else "the local Dask scheduler"
        super().__init__(f"lost the connection to {where} ({type(cause).__name__})")


def check_scheduler_answers(scheduler: str) -> None:
    """Refuse (``ScenarioError`` on ``--scheduler``, exit 2) an address where nothing listens, at once: a
    refused TCP connection says so without the Dask client's retries until its timeout."""
    m = re.fullmatch(r"(?:(tcp|tls|ws|wss)://)?\[?([^\[\]]+?)\]?:(\d{1,5})", scheduler)
    if m is None:  # another scheme (ucx): left to the Dask client
        return
    host, port = m.group(2), int(m.group(3))
    try:
        with socket.create_connection((host, port), timeout=SCHEDULER_TIMEOUT):
            pass
    except OSError as exc:
        raise ScenarioError(
            "--scheduler", [f"{scheduler!r}: no Dask scheduler answers there ({exc.strerror or exc})"]
        ) from None


def run_tasks(p: dict, todo: list, task: tuple, *, workers, scheduler, progress):
    """``task[0](remote payload, case, *task[1:])`` for every case of ``todo`` on Dask worker processes (a
    local cluster of ``workers``, or the cluster at ``scheduler``); yield each row as it ends, a row for a
    case whose worker died too. Sweeps and tunings run their cases through here.

    Raises ``SchedulerLost`` when the scheduler goes away meanwhile (no case is then recorded as failed for
    it), and ``stop_signals.Interrupted`` at the first safe point after a signal."""
    import dask  # lazy: dask only where cases run (the payload and its materialisation need none)
    from dask.distributed import Client, LocalCluster  # lazy: as above

    cluster = None
    if scheduler:
        try:
            client = Client(scheduler, timeout=SCHEDULER_TIMEOUT)
        except (OSError, TimeoutError) as exc:
            raise ScenarioError(
                "--scheduler", [f"{scheduler!r}: no Dask scheduler answers there ({exc})"]
            ) from exc
    else:
        # a case that kills its worker is data: fail its task at the first death instead of killing more.
        # A worker holds only the task it runs (saturation 1.0), so the death is blamed on that case alone
        # and not on the cases queued behind it.
        config = {"distributed.scheduler.allowed-failures": 0, "distributed.scheduler.worker-saturation": 1.0}
        with dask.config.set(config), _terminal_signals_blocked():
            cluster = LocalCluster(
                n_workers=workers or os.cpu_count() or 1,
                threads_per_worker=1,
                processes=True,
                dashboard_address="127.0.0.1:0",  # a free port: two clusters at once do not collide
                # a worker's warnings when the cluster closes under a running case (cancelled: it is run
                # again on resume) are no news to the user
                silence_logs=logging.ERROR,
                preload=[local_worker.__name__],  # no traceback of the heartbeat that finds it closing
            )
            client = Client(cluster)
    try:
        yield from _gather_rows(client, todo, p, progress, task, scheduler)
    finally:
        _close_quietly(client, cluster)
        if cluster is not None:
            # workers stopped in the middle of a case could not clean up: their processes are gone now
            remove_dead_extractions()


def _close_quietly(client, cluster) -> None:
    """Close the client and the local cluster; a scheduler already gone is no news then (the error that
    brought us here is)."""
    quiet = [logging.getLogger(n) for n in ("distributed", "distributed.client", "distributed.batched")]
    levels = [lg.level for lg in quiet]
    for lg in quiet:
        lg.setLevel(logging.CRITICAL)
    try:
        for thing in (client, cluster):
            if thing is not None:
                try:
                    thing.close()
                except Exception:  # noqa: BLE001 (a connection already lost)
                    pass
    finally:
        for lg, level in zip(quiet, levels):
            lg.setLevel(level)


def _connection_lost(client, exc: BaseException) -> bool:
    """Whether ``exc``, raised by a call to the client or by a task's result, means the scheduler is gone
    (the client reconnecting or closed, a closed comm, futures cancelled with the connection)."""
    from distributed.comm import CommClosedError  # lazy: as dask in run_tasks

    if isinstance(exc, CommClosedError) or "scheduler-connection-lost" in str(exc):
        return True
    return client.status not in ("running", "newly-created")


#: how often a case lost with a worker it did not kill (a finished result or the scattered inputs went
#: down with the process another case killed) is run again before it is recorded as failed
LOST_CASE_RETRIES = 3


def _gather_rows(client, todo: list, p: dict, progress, task: tuple, scheduler=None):
    """Run ``todo`` on the cluster, yield each row as its task ends.

    No more cases are handed out than the cluster has worker threads: a worker then holds only the case it
    runs, and when it dies (``KilledWorker``) that case alone is to blame. Any other loss -- a finished
    result or the scattered inputs gone down with a process another case killed -- is the cluster's, and
    the case runs again (at most ``LOST_CASE_RETRIES`` times). A signal (seen at the safe point of each
    0.1 s poll) or the loss of the scheduler ends the loop: neither is the fault of a case, so no row is
    yielded for the cases that were running then.
    """
    from dask.distributed import KilledWorker  # lazy: as in run_tasks

    state = {"remote": None}

    def submit(case, attempt):
        # a dict scatters as one future per value; any of them lost (with the only worker holding it)
        # means scattering again
        if state["remote"] is None or any(f.status != "finished" for f in state["remote"].values()):
            state["remote"] = client.scatter(p, broadcast=True)
        fut = client.submit(
            task[0], state["remote"], case, *task[1:], key=f"case-{case['case']}-{attempt}", pure=False
        )
        running[fut] = (case, attempt)

    def cluster_failed(exc: BaseException) -> None:
        checkpoint()  # a signal first: whatever failed then failed because we stop
        if _connection_lost(client, exc):
            raise SchedulerLost(scheduler, exc) from exc

    waiting = [(c, 0) for c in reversed(todo)]  # popped from the end: in sweep order
    running: dict = {}
    finished = 0
    while waiting or running:
        checkpoint()  # at least every 0.1 s: a signal is seen at once (stop_signals.STOP)
        try:
            _hand_out(client, waiting, running, submit)
        except Exception as exc:
            cluster_failed(exc)
            raise
        for fut in [f for f in running if f.done()]:
            case, attempt = running.pop(fut)
            try:
                row = fut.result()
            except Exception as exc:
                cluster_failed(exc)
                if not isinstance(exc, KilledWorker) and attempt < LOST_CASE_RETRIES:
                    waiting.append((case, attempt + 1))
                    continue
                row = _failed_row(case, exc)
            finished += 1
            yield row
            if progress:
                progress(finished, len(todo))


def _hand_out(client, waiting: list, running: dict, submit) -> None:
    """Submit cases of ``waiting`` (from its end) while the cluster has a worker thread free for each, then
    wait at most 0.1 s for the first of ``running`` to end."""
    from dask.distributed import wait  # lazy: as in run_tasks

    slots = max(1, sum(client.nthreads().values()))
    while waiting and len(running) < slots:
        submit(*waiting.pop())
    try:
        wait(list(running), timeout=0.1, return_when="FIRST_COMPLETED")
    except TimeoutError:
        pass


def _failed_row(case: dict, exc: BaseException) -> dict:
    """The row of a case whose worker died under it (``KilledWorker``) or that was lost too often."""
    row = {"case": case["case"], **case["values"], "status": "failed"}
    row["error"] = f"worker process died: {type(exc).__name__}: {' '.join(str(exc).split())[:300]}"
    row["wall_time"] = None
    return row
