"""The co-simulation engine: any FMI 2.0 Co-Simulation system of an SSP, loaded, checked, stepped and recorded.

It knows nothing of the models it runs, and builds nothing: the caller makes the FMUs ready first (pneucosim's
``cosim.simulate`` builds its own). What a caller knows of the models comes in as a ``Domain`` (their
parameter schema, default outputs, limits, versions: ``cosim.py`` hands in pneucosim's; the default knows
nothing and checks parameters by the model description's types only) and as ``observers`` beside the recorder
that read events from the recorded outputs as the run goes (pneucosim's controller counters).

``simulate`` always frees every FMU instance, and always writes what it recorded: ``results.csv`` (time
column plus the recorded outputs, readable by ``fmpy.util.read_csv``) and ``metadata.json`` (versions,
scenario, step, algorithm, completion, events). A run that fails or is interrupted keeps its results up to
the failure and says so (``"complete": false``, the error, and the fault as a typed event).
"""

from __future__ import annotations

import hashlib
import os
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .domain import GENERIC, Domain, versions
from .errors import CosimError
from .execution import Cosimulation, input_extrapolation, make_algorithm
from .loading import load_system, models
from .recorder import Recorder
from .runfolder import write_json
from .scenario import Scenario
from .stop_signals import STOP
from .system import SystemDescription


def fault_event(exc: CosimError | None, error: str | None) -> dict | None:
    """The fault that stopped a run as a typed event: the FMI call, status, instance and time, and the
    fault's code (the FMU's log category, or the master's: ``non_finite_output``, ``step_timeout``)."""
    if exc is not None:
        return {
            "event": exc.code or "fmu_failure",
            "instance": exc.instance,
            "call": exc.call,
            "status": exc.status,
            "time": exc.time,
            **({"variable": exc.variable} if exc.variable else {}),
            "message": str(exc).splitlines()[0],
            "detail": str(exc),
        }
    if error:
        return {"event": "interrupted", "message": error}
    return None


def strict_failure(found: list[dict], strict: bool) -> tuple[str, dict] | None:
    """Under ``strict``: the limit events ``found`` made faults (``"severity": "fault"``), and ``(error,
    first)``: the error of the run that fails on the first of them, and that event; None where the run does
    not fail on them."""
    if not (strict and found):
        return None
    for e in found:
        e["severity"] = "fault"
    first = min(found, key=lambda e: e.get("first_time", float("inf")))
    where = f" at t = {first['first_time']:.9g} s" if "first_time" in first else ""
    error = (
        f"limit event {first['event']}{where} in {first.get('instance', '?')} (the scenario is strict: "
        f"limit events are faults): {first.get('note', '')}"
    )
    return error, first


@dataclass
class RunResult:
    """What a run produced. ``signals`` maps ``"time"`` and each recorded ``"component.variable"`` to arrays."""

    scenario: Scenario
    signals: dict
    metadata: dict
    out_dir: Path | None = None
    complete: bool = True
    error: str | None = None
    events: list = field(default_factory=list)


def _digest(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _either(stop, flag):
    return flag if stop is None or stop is flag else (lambda: flag.requested or stop())


def _set_timeouts(scenario: Scenario, cosim: Cosimulation, meta: dict) -> None:
    if scenario.step_timeout > 0:
        if threading.current_thread() is threading.main_thread():
            for s in cosim.slaves:
                s.timeout = scenario.step_timeout
        else:
            meta["warnings"] = ["master.step_timeout is not enforced off the main thread (no SIGALRM there)"]


def _metadata(scenario: Scenario, system: SystemDescription, mds: dict, params: dict, domain: Domain) -> dict:
    return {
        "scenario": {
            "name": scenario.name,
            "file": str(scenario.path),
            "sha256": _digest(scenario.path),
            "description": scenario.description,
        },
        "system": {
            "file": str(system.path),
            "sha256": _digest(system.path),
            "fmus": {
                c.name: {"file": str(c.source), "sha256": _digest(c.source), "model": mds[c.name].modelName}
                for c in system.components
            },
        },
        "master": {
            "algorithm": scenario.algorithm,
            "extrapolation": scenario.extrapolation,
            "rates": scenario.rates,
            "step": scenario.step,
            "start_time": scenario.start_time,
            "stop_time": scenario.stop_time,
            "steps": scenario.n_steps,
            "output_interval": scenario.output_interval,
        },
        "parameters": params,
        "versions": versions(domain),
    }


def simulate(
    scenario: Scenario,
    *,
    domain: Domain = GENERIC,
    out_dir: Path | None = None,
    stop=None,
    progress=None,
    observers=(),
) -> RunResult:
    """Co-simulate ``scenario``; write ``results.csv`` and ``metadata.json`` into ``out_dir`` if given.

    Raises ``ScenarioError`` before anything runs if the scenario or system is invalid. An FMU failure (its
    instantiation included) or a stop request does not raise: the result comes back with ``complete = False``
    and ``error`` set, and ``metadata.json`` says so. A signal that must end the work at once (``Interrupted``,
    ``KeyboardInterrupt``) is re-raised after the folder is marked ``interrupted``. ``metadata.json`` says
    how far the run got: the algorithm's steps and the communication point it reached.

    ``observers``: fresh objects that see the recorder's points (``bind(slots, every)``: each recorded
    ``"component.variable"`` -> its entry of ``Y``, and the recorder's output every ``every`` steps; then
    ``observe(n, t, Y)``); their ``events()`` open the run's events in ``metadata.json``. The FMUs must be
    ready: nothing is built here.
    """
    system, mds, params = load_system(scenario, domain=domain)
    limits = domain.limits(scenario.limits, models(system, mds), params)[0]
    out_dir = _mark_running(out_dir)
    meta = _metadata(scenario, system, mds, params, domain)
    if limits:
        meta["limits"] = {**limits, "strict": scenario.strict}
    # a signal stops any run at its next communication point, whoever called it (stop_signals.STOP)
    stop = _either(stop, STOP)
    t_wall = time.perf_counter()
    cosim = recorder = failure = abort = algorithm = None
    complete, error = False, None
    try:
        cosim = Cosimulation(scenario, system, params, scenario.record)
        algorithm, every, n_rows = make_algorithm(scenario, cosim)
        meta["master"]["inputs"] = input_extrapolation(scenario, cosim)  # per input, by what feeds it
        recorder = _recorder(scenario, cosim, out_dir, every, n_rows)
        slots = {v: cosim.slots[tuple(v.split(".", 1))] for v in scenario.record}
        for obs in observers:
            obs.bind(slots, every)
        cosim.initialize(algorithm)
        meta.update(domain.initialized({sl.name: list(sl.log) for sl in cosim.slaves}))
        _set_timeouts(scenario, cosim, meta)
        complete = _step_to_end(scenario, cosim, algorithm, [recorder, *observers], meta, out_dir,
                                stop=stop, progress=progress)  # fmt: skip
        if not complete:
            error = f"interrupted at t = {algorithm.now():.9g} s"
    except CosimError as exc:
        failure, error = exc, str(exc)
    except BaseException as exc:  # a signal that ends the work at once: mark the folder, then let it go on
        abort, error = exc, f"interrupted ({exc or type(exc).__name__})"
    finally:
        if recorder is not None:
            recorder.close()
        if cosim is not None:
            cosim.close()
    return _finish(scenario, meta, recorder, domain, out_dir, stop, t_wall, complete, error, algorithm,
                   failure, abort, limits, observers)  # fmt: skip


def _mark_running(out_dir: Path | None) -> Path | None:
    """The output folder made, its ``metadata.json`` marked as running until the end rewrites it: after a
    kill -9 the folder says it is incomplete."""
    if out_dir is None:
        return None
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    write_json(out_dir / "metadata.json", {"run": {"command": "run", "complete": False, "status": "running",
                                                   "pid": os.getpid()}})  # fmt: skip
    return out_dir


def _step_to_end(scenario: Scenario, cosim: Cosimulation, algorithm, observers: list, meta: dict, out_dir, *,
                 stop, progress) -> bool:  # fmt: skip
    """The stepping loop, to the scenario's end or a stop (True where the end was reached); its wall time,
    the algorithm's summary and its log files recorded."""
    t_loop = time.perf_counter()
    complete = algorithm.run(scenario, observers, stop=stop, progress=progress, names=cosim.names)
    meta["loop_wall_time"] = time.perf_counter() - t_loop
    if algorithm.summary() is not None:
        meta[algorithm.name] = algorithm.summary()
    if out_dir is not None:
        algorithm.write_log(out_dir)
    return complete


def _recorder(scenario: Scenario, cosim: Cosimulation, out_dir, every: int, n_rows: int) -> Recorder:
    slots = [cosim.slots[tuple(v.split(".", 1))] for v in scenario.record]
    return Recorder(out_dir / "results.csv" if out_dir else None, list(scenario.record), slots, every, n_rows)


def _finish(scenario, meta, recorder, domain, out_dir, stop, t_wall, complete, error, algorithm, failure, abort,
            limits=None, observers=()):  # fmt: skip
    """The run's metadata and events written, the result returned (or the signal raised on). A strict
    scenario's run with limit events fails on the first of them (its results whole, for the diagnosis). How
    far the run got is the algorithm's: its steps and the communication point it reached, whatever stopped
    it (the start where there is no algorithm yet)."""
    interrupted = abort is not None or (not complete and stop is not None and stop())
    steps_done, until = (algorithm.n, algorithm.now()) if algorithm is not None else (0, scenario.start_time)
    meta["run"] = {
        "command": "run",
        "complete": complete,
        "status": "complete" if complete else "interrupted" if interrupted else "failed",
        "error": error,
        "steps_done": steps_done,
        "loop_wall_time": meta.pop("loop_wall_time", None),
        "simulated_until": until,
        "wall_time": time.perf_counter() - t_wall,
    }
    if abort is not None:
        if out_dir is not None:
            write_json(out_dir / "metadata.json", meta)
        raise abort
    signals = recorder.result() if recorder else {"time": np.zeros(0)}
    fault = fault_event(failure, None if complete else error)
    found = domain.limit_events(signals, limits) if limits else []
    strict = strict_failure(found, scenario.strict)
    if strict and complete:
        complete, error = False, strict[0]
        meta["run"].update(complete=False, status="failed", error=error, failed_on=strict[1]["event"])
    meta["events"] = [e for obs in observers for e in obs.events()] + found + ([fault] if fault else [])
    if out_dir is not None:
        write_json(out_dir / "metadata.json", meta)
    return RunResult(scenario, signals, meta, out_dir, complete, error)
