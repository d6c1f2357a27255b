"""``pneucosim export-fmu``: a scenario's whole system as one FMI 2.0 Co-Simulation FMU, for hosts that take a
single FMU (Simulink, fmusim, a HIL rig).

The FMU is an fmu-manipulation-toolbox container (C): it embeds the system's FMUs, steps them at the scenario's
step (Jacobi, or Gauss-Seidel in the system's order), passes the connections with zero-order hold and exposes
the scenario's recorded variables as its outputs. pneucosim's own FMUs are embedded as their native C builds
(``fmus/wrappers/native_build.py``), so the container needs no Python; any other FMU is embedded as it is. The
scenario's effective parameters become the embedded FMUs' start values.

Beside ``pneucosim run`` with ``[master] extrapolation = "zoh"`` and ``time = "products"`` (the container passes
``t0 + n*h``) it gives the same numbers bit for bit (``tests/wrappers/test_native_fmus.py``).
"""

from __future__ import annotations

import os
import shutil
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

from ..engine.errors import ScenarioError
from ..engine.scenario import Scenario
from . import cosim


class ExportError(RuntimeError):
    """The container could not be written."""


def native_sources(system, mds: dict) -> dict[str, Path]:
    """Component name -> the FMU to embed: the native build of pneucosim's own FMUs, any other as it is."""
    from ...fmus.wrappers import builder, layout, native_build  # lazy: the builders only where one exports

    ours = builder.DEFAULT_OUT.resolve()
    native = None
    out = {}
    for c in system.components:
        model = mds[c.name].modelName
        if c.source.parent == ours and model in layout.MODELS:
            native = native or native_build.ensure_built()
            out[c.name] = native[model]
        else:
            out[c.name] = c.source
    return out


def _calculated_outputs(data: bytes) -> bytes:
    """The toolbox declares its outputs ``initial="exact"`` with a start value and lists them as initial
    unknowns; FMI 2.0 forbids both at once (fmpy's validation says so). They are computed from the embedded
    FMUs: ``initial="calculated"``, no start value."""
    root = ET.fromstring(data)
    for v in root.iter("ScalarVariable"):
        if v.get("causality") == "output":
            v.set("initial", "calculated")
            for kind in v:
                kind.attrib.pop("start", None)
    return ET.tostring(root, xml_declaration=True, encoding="UTF-8")


def _text(value) -> str:
    if isinstance(value, bool):
        return "1" if value else "0"
    return repr(float(value)) if isinstance(value, float) else str(value)


def export(sc: Scenario, out: Path) -> tuple[Path, list[str]]:
    """Write ``sc``'s system as one container FMU at ``out``: its path, and the components still needing Python."""
    try:
        from fmu_manipulation_toolbox.assembly import AssemblyNode  # optional: the [export] extra
    except ImportError as exc:
        raise ExportError(
            "export-fmu needs fmu-manipulation-toolbox: pip install 'pneucosim[export]' (or fmu-manipulation-toolbox)"
        ) from exc
    system, mds, params = cosim.load_system(sc)
    if sc.algorithm not in ("jacobi", "gauss-seidel") or sc.rates:
        raise ScenarioError(
            "master", [f"algorithm = {sc.algorithm!r}: a container steps single-rate Jacobi or Gauss-Seidel"]
        )
    sources = native_sources(system, mds)
    python = [c.name for c in system.components if _needs_python(sources[c.name])]
    out = Path(out)
    with tempfile.TemporaryDirectory(prefix="pneucosim_export_") as tmp:
        folder = Path(tmp)
        names = {}
        for c in system.components:
            # the file name is the embedded instance's name in the container; the outputs are named
            # component.variable, so the embedded names must differ from the components' names
            names[c.name] = f"{c.name}_{mds[c.name].modelName}.fmu"
            shutil.copy2(sources[c.name], folder / names[c.name])
        node = AssemblyNode(out.name, step_size=sc.step, sequential=sc.algorithm == "gauss-seidel")
        for c in system.components:
            node.add_fmu(names[c.name])
        for k in system.connections:
            node.add_link(names[k.src], k.src_var, names[k.dst], k.dst_var)
        for comp, values in params.items():
            for name, value in values.items():
                node.add_start_value(names[comp], name, _text(value))
        for name in sc.record:
            comp, var = name.split(".", 1)
            node.add_output(names[comp], var, name)
        try:
            node.make_fmu(folder)
        except Exception as exc:  # the toolbox raises plain exceptions with its reason
            raise ExportError(f"fmu-manipulation-toolbox could not build the container: {exc}") from exc
        partial = out.with_name(f".{out.name}-{os.getpid()}.partial")  # this process's own
        with (
            zipfile.ZipFile(folder / out.name) as zin,
            zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as zout,
        ):
            for item in zin.infolist():
                data = zin.read(item.filename)
                zout.writestr(
                    item, _calculated_outputs(data) if item.filename == "modelDescription.xml" else data
                )
        partial.replace(out)
    return out, python


def _needs_python(fmu: Path) -> bool:
    """Whether an FMU is a pythonfmu one (its binary runs Python from ``resources/``)."""
    with zipfile.ZipFile(fmu) as z:
        return "resources/slavemodule.txt" in z.namelist()
