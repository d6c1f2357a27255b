"""``pneucosim export-ssp``: a standard SSP archive of a scenario's system.

The archive holds ``SystemStructure.ssd`` and the FMUs under ``resources/``; every effective parameter is an
inline binding (``ssd:ParameterValues/ssv:ParameterSet``), the default experiment carries start, stop and
libcosim's fixed-step annotation (``osp:FixedStepAlgorithm baseStepSize``) and the system OMSimulator's
(``oms:FixedStepMaster``), so that ``fmpy.ssp.ssd.read_ssd(validate=True)``, libcosim's
``CosimExecution.from_ssp_file`` and OMSimulator read it.

OMSimulator (3.0) has no ``ssv:String`` bindings: it drops them with an error and runs on. A string parameter
equal to the FMU's own start value is therefore left out (that changes nothing in any tool); any other is
written, and ``export`` names it, so the command can warn that OMSimulator would not apply it.

An SSP carries the system, its parameters and a fixed step, nothing of how a master exchanges: the
scenario's extrapolation, multi-rate and Gauss-Seidel or adaptive stepping stay pneucosim's, and
``not_carried`` names them so that the command can say what the other tools will run instead.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

from ..engine.scenario import Scenario
from ..engine.ssd_write import write_ssd
from .cosim import load_system


def _bindings(params: dict, mds: dict) -> tuple[dict, list[str]]:
    """``params`` less the strings that equal the FMU's start value, and the names of the strings kept."""
    kept, strings = {}, []
    for comp, values in params.items():
        start = {v.name: v.start for v in mds[comp].modelVariables}
        kept[comp] = {}
        for name, value in values.items():
            if isinstance(value, str):
                if value == start.get(name):
                    continue
                strings.append(f"{comp}.{name}")
            kept[comp][name] = value
    return kept, strings


def not_carried(sc: Scenario) -> list[str]:
    """The scenario's master settings an SSP cannot carry (the other tools run plain Jacobi with
    zero-order hold at the fixed step)."""
    out = []
    if sc.extrapolation != "zoh":
        out.append(f"master.extrapolation = {sc.extrapolation!r}")
    if any(v != "zoh" for v in sc.extrapolate.values()):
        out.append("master.extrapolate")
    if any(r != 1 for r in sc.rates.values()):
        out.append("master.rates")
    if sc.algorithm != "jacobi":
        out.append(f"master.algorithm = {sc.algorithm!r}")
    return out


def export(scenario: Scenario, path: Path) -> tuple[Path, list[str]]:
    """Write the archive; return its path and the string parameters bound in it (``comp.name``)."""
    system, mds, params = load_system(scenario)
    bindings, strings = _bindings(params, mds)
    sources = {c.name: f"resources/{c.source.name}" for c in system.components}
    ssd = write_ssd(
        system,
        sources=sources,
        parameters=bindings,
        start=scenario.start_time,
        stop=scenario.stop_time,
        step=scenario.step,
    )
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("SystemStructure.ssd", ssd)
        for c in system.components:
            zf.write(c.source, sources[c.name])
    return path, strings
