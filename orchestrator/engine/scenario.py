"""Scenario files (TOML): which system, parameter overrides per component, experiment, master and output.

    name = "paper-sine"                      # optional, default: the file's stem
    description = "..."
    system = "paper-loop.ssd"                # SSP system description, relative to this file

    [experiment]   start_time = 0.0, stop_time = 10.0
    [master]       algorithm = "jacobi" | "gauss-seidel", step = 1e-3 [s], step_timeout = 0 [s wall, 0 = none],
                   initial_exchange = "iterate" | "single-pass", exchange = "simultaneous" | "connection-order",
                   time = "nanoseconds" | "products" (t_n = t0 + n*h, each step h: as fmpy and containers count),
                   extrapolation = "zoh" | "linear" | "quadratic", extrapolate = {...}, rates = {...},
                   adaptive = {rtol, atol, h_min, h_max, safety} (algorithm = "adaptive")
    [output]       interval = 1e-3 [s], variables = ["plant.z_s", ...] (default: the domain's, read from the
                   system's FMUs: the generic one records every Real output, components in the system's
                   order, each one's outputs in its model description's)
    [parameters.<component>]  <parameter> = <value>    (on top of the SSD's bindings)
    [limits]       strict = false | true, <setting> = <value>  (the domain's limit events, read from the
                   recorded outputs: warnings, or with strict = true faults that fail the run; the domain
                   names and checks the settings)

Any other table is a study's (pneucosim's ``[regress]``: ``studies/regress_section.py``): the engine keeps
it as it is (``Scenario.studies``) and the domain checks it (``Domain.STUDIES``); a table that no study of
the domain reads is an unknown key.

Parsed once into a frozen ``Scenario``; every problem in the file is reported together, each naming the key,
its value and what is allowed.
"""

from __future__ import annotations

from pathlib import Path

from . import toml_file
from .archive import check_archive
from .domain import GENERIC, Domain
from .errors import ScenarioError
from .scenario_file import from_dict
from .scenario_spec import (  # noqa: F401 (this module's interface)
    ADAPTIVE_KEYS,
    ALGORITHMS,
    EXCHANGES,
    EXTRAPOLATIONS,
    INITIAL_EXCHANGE,
    TIME_GRIDS,
    Scenario,
    _allowed_keys,
)
from .system import read_system


def load(path, *, domain: Domain = GENERIC) -> Scenario:
    """Read and validate a scenario file; raise ``ScenarioError`` listing every problem. A file that names no
    ``output.variables`` records ``domain``'s default for its system (``Domain.record``), read from the
    FMUs as they are: a caller whose FMUs are built on demand builds them first (``studies.cosim.load``)."""
    path = Path(path)
    sc = from_dict(toml_file.read(path, "scenario file"), path)
    return sc if sc.record is not None else _with_default_record(sc, domain)


def _with_default_record(sc: Scenario, domain: Domain) -> Scenario:
    """``sc`` recording the domain's default outputs of its system; as it is (``record = None``) where the
    system or an FMU cannot be read: ``loading.load_system`` says why."""
    try:
        system = read_system(sc.system)
    except ScenarioError:
        return sc
    try:
        mds = {c.name: check_archive(c.source) for c in system.components}
    except Exception:  # any refusal of an archive: load_system lists them all
        return sc
    return sc.with_changes(record=domain.record(system, mds))
