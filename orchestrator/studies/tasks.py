"""Cases on Dask worker processes, for sweeps and tunings: the self-contained payload a worker needs (the
scenario, its system and the FMU files as bytes), its materialisation in a per-content cache folder on the
worker's machine, and ``run_tasks``, which runs one task per case and yields each row as it ends (a row
for a case whose worker died too)."""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path


def scenario_payload(path: Path) -> dict:
    """The scenario at ``path`` and its system, with the FMU files as bytes, self-contained for any worker."""
    from ..engine import scenario
    from . import cosim

    path = Path(path)
    base = scenario.load(path)
    system, mds, params = cosim.load_system(base)  # builds our FMUs if needed; checks everything once
    fmus = {c.name: c.source.read_bytes() for c in system.components}
    return {
        "scenario_text": path.read_text(),
        "scenario_name": base.name,
        "ssd_text": system.path.read_text(),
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
        import re

        text = re.sub(r"(?m)^system\s*=.*$", 'system = "system.ssd"', p["scenario_text"])
        tmp = folder / f".{os.getpid()}.toml"
        tmp.write_text(text)
        tmp.replace(scenario_path)
    return scenario_path


#: how long to wait for a remote scheduler to answer [s]
SCHEDULER_TIMEOUT = 20


def run_tasks(p: dict, todo: list, task: tuple, *, workers, scheduler, progress):
    """``task[0](remote payload, case, *task[1:])`` for every case of ``todo`` on Dask worker processes (a
    local cluster of ``workers``, or the cluster at ``scheduler``); yield each row as it ends, a row for a
    case whose worker died too. Sweeps and tunings run their cases through here."""
    import dask
    from dask.distributed import Client, LocalCluster

    cluster = None
    if scheduler:
        try:
            client = Client(scheduler, timeout=SCHEDULER_TIMEOUT)
        except (OSError, TimeoutError) as exc:
            from ..engine.errors import ScenarioError

            raise ScenarioError(
                "--scheduler", [f"{scheduler!r}: no Dask scheduler answers there ({exc})"]
            ) from exc
    else:
        # a case that kills its worker is data: fail its task at the first death instead of killing more.
        # A worker holds only the task it runs (saturation 1.0), so the death is blamed on that case alone
        # and not on the cases queued behind it.
        config = {"distributed.scheduler.allowed-failures": 0, "distributed.scheduler.worker-saturation": 1.0}
        with dask.config.set(config):
            cluster = LocalCluster(
                n_workers=workers or os.cpu_count() or 1,
                threads_per_worker=1,
                processes=True,
                dashboard_address="127.0.0.1:0",  # a free port: two clusters at once do not collide
            )
        client = Client(cluster)
    try:
        yield from _gather_rows(client, todo, p, progress, task)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
            # workers stopped in the middle of a case could not clean up: their processes are gone now
            from ..engine.runfolder import remove_dead_extractions

            remove_dead_extractions()


#: how often a case lost with a worker it did not kill (a finished result or the scattered inputs went
#: down with the process another case killed) is run again before it is recorded as failed
LOST_CASE_RETRIES = 3


def _gather_rows(client, todo: list, p: dict, progress, task: tuple):
    """Run ``todo`` on the cluster, yield each row as its task ends.

    No more cases are handed out than the cluster has worker threads: a worker then holds only the case it
    runs, and when it dies (``KilledWorker``) that case alone is to blame. Any other loss -- a finished
    result or the scattered inputs gone down with a process another case killed -- is the cluster's, and
    the case runs again (at most ``LOST_CASE_RETRIES`` times).
    """
    from dask.distributed import KilledWorker, wait

    from ..engine.runfolder import checkpoint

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

    waiting = [(c, 0) for c in reversed(todo)]  # popped from the end: in sweep order
    running: dict = {}
    finished = 0
    while waiting or running:
        checkpoint()  # at least every 0.1 s: a signal is seen at once (runfolder.STOP)
        slots = max(1, sum(client.nthreads().values()))
        while waiting and len(running) < slots:
            submit(*waiting.pop())
        try:
            wait(list(running), timeout=0.1, return_when="FIRST_COMPLETED")
        except TimeoutError:
            pass
        for fut in [f for f in running if f.done()]:
            case, attempt = running.pop(fut)
            try:
                row = fut.result()
            except Exception as exc:
                if not isinstance(exc, KilledWorker) and attempt < LOST_CASE_RETRIES:
                    waiting.append((case, attempt + 1))
                    continue
                row = {"case": case["case"], **case["values"], "status": "failed"}
                row["error"] = (
                    f"worker process died: {type(exc).__name__}: {' '.join(str(exc).split())[:300]}"
                )
                row["wall_time"] = None
            finished += 1
            yield row
            if progress:
                progress(finished, len(todo))
