"""``pneucosim export-ssp``: a standard SSP archive of a scenario's system.

The archive holds ``SystemStructure.ssd`` and the FMUs under ``resources/``; every effective parameter is an
inline binding (``ssd:ParameterValues/ssv:ParameterSet``), and the default experiment carries start, stop
and libcosim's fixed-step annotation (``osp:FixedStepAlgorithm baseStepSize``), so that both
``fmpy.ssp.ssd.read_ssd(validate=True)`` and ``libcosim``'s ``CosimExecution.from_ssp_file`` read it.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

from orchestrator.cosim import load_system
from orchestrator.scenario import Scenario
from orchestrator.system import write_ssd


def export(scenario: Scenario, path: Path) -> Path:
    system, mds, params = load_system(scenario)
    sources = {c.name: f"resources/{c.source.name}" for c in system.components}
    ssd = write_ssd(
        system,
        sources=sources,
        parameters=params,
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
    return path
