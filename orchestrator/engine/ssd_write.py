"""Writing an SSD: a system with its components, connectors, inline parameter bindings and connections,
the default experiment with libcosim's fixed-step annotation and the system with OMSimulator's master
(``ssp_export`` packs it with the FMUs into an ``.ssp``)."""

from __future__ import annotations

import xml.etree.ElementTree as ET

from .system import FMU_TYPE, NS, SystemDescription

OMS = "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"


def _omsimulator_master(system_element, step: float, q) -> None:
    """OMSimulator's fixed-step master annotation: it runs an SSD only with one, as the first annotation of
    the system (its ``oms-ma`` master; tools that do not know it skip it)."""
    ET.register_namespace("oms", OMS)
    ann = ET.SubElement(
        ET.SubElement(system_element, q("ssd", "Annotations")),
        q("ssc", "Annotation"),
        {"type": "org.openmodelica"},
    )
    info = ET.SubElement(ET.SubElement(ann, f"{{{OMS}}}Annotations"), f"{{{OMS}}}SimulationInformation")
    ET.SubElement(
        info,
        f"{{{OMS}}}FixedStepMaster",
        {"description": "oms-ma", "stepSize": repr(step), "relativeTolerance": "1e-4"},
    )


def _bindings_element(c, comp_name: str, values: dict, q) -> None:
    """A component's parameters as one inline ``ssv:ParameterSet``, each value typed."""
    pbs = ET.SubElement(c, q("ssd", "ParameterBindings"))
    pb = ET.SubElement(pbs, q("ssd", "ParameterBinding"))
    pv = ET.SubElement(pb, q("ssd", "ParameterValues"))
    ps = ET.SubElement(pv, q("ssv", "ParameterSet"), {"version": "1.0", "name": f"{comp_name}-parameters"})
    params = ET.SubElement(ps, q("ssv", "Parameters"))
    for name, value in values.items():
        p = ET.SubElement(params, q("ssv", "Parameter"), {"name": name})
        if isinstance(value, str):
            ET.SubElement(p, q("ssv", "String"), {"value": value})
        elif isinstance(value, bool):
            ET.SubElement(p, q("ssv", "Boolean"), {"value": str(value).lower()})
        elif isinstance(value, int):
            ET.SubElement(p, q("ssv", "Integer"), {"value": str(value)})
        else:
            ET.SubElement(p, q("ssv", "Real"), {"value": repr(float(value))})


def _libcosim_experiment(root, start: float, stop: float, step: float, q) -> None:
    """The default experiment with libcosim's fixed-step annotation."""
    osp = "http://opensimulationplatform.com/SSP/OSPAnnotations"
    ET.register_namespace("osp", osp)
    exp = ET.SubElement(
        root, q("ssd", "DefaultExperiment"), {"startTime": repr(start), "stopTime": repr(stop)}
    )
    ann = ET.SubElement(
        ET.SubElement(exp, q("ssd", "Annotations")),
        q("ssc", "Annotation"),
        {"type": "com.opensimulationplatform"},
    )
    alg = ET.SubElement(ann, f"{{{osp}}}Algorithm")
    ET.SubElement(alg, f"{{{osp}}}FixedStepAlgorithm", {"baseStepSize": repr(step)})


def write_ssd(
    system: SystemDescription, *, sources: dict, parameters: dict, start: float, stop: float, step: float
) -> bytes:
    """Serialise ``system`` as an SSD: ``sources`` maps component -> source URI, ``parameters`` component ->
    {name: value} written as inline bindings; a default experiment with libcosim's fixed-step annotation and
    the system with OMSimulator's."""
    ET.register_namespace("ssd", NS["ssd"])
    ET.register_namespace("ssc", NS["ssc"])
    ET.register_namespace("ssv", NS["ssv"])
    q = lambda ns, tag: f"{{{NS[ns]}}}{tag}"
    root = ET.Element(q("ssd", "SystemStructureDescription"), {"version": "1.0", "name": system.name})
    sysel = ET.SubElement(root, q("ssd", "System"), {"name": system.name})
    elements = ET.SubElement(sysel, q("ssd", "Elements"))
    for comp in system.components:
        c = ET.SubElement(
            elements,
            q("ssd", "Component"),
            {"name": comp.name, "type": FMU_TYPE, "source": sources[comp.name]},
        )
        if comp.connectors:
            cons = ET.SubElement(c, q("ssd", "Connectors"))
            for name, kind in comp.connectors:
                con = ET.SubElement(cons, q("ssd", "Connector"), {"name": name, "kind": kind})
                ET.SubElement(con, q("ssc", "Real"))
        values = parameters.get(comp.name) or {}
        if values:
            _bindings_element(c, comp.name, values, q)
    conns = ET.SubElement(sysel, q("ssd", "Connections"))
    _omsimulator_master(sysel, step, q)
    for conn in system.connections:
        ET.SubElement(
            conns,
            q("ssd", "Connection"),
            {
                "startElement": conn.src,
                "startConnector": conn.src_var,
                "endElement": conn.dst,
                "endConnector": conn.dst_var,
            },
        )
    _libcosim_experiment(root, start, stop, step, q)
    ET.indent(root)
    return ET.tostring(root, xml_declaration=True, encoding="UTF-8")
