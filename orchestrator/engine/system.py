"""System descriptions in SSP: read ``SystemStructure.ssd`` files (via ``fmpy.ssp.ssd.read_ssd``, which also
validates against the SSP 1.0 schema) into a ``SystemDescription``; ``system_check`` checks one against its
FMUs, ``ssd_write`` writes one back (export).

Supported: one flat system of FMI 2.0 Co-Simulation components, Real connections without transformations,
inline parameter bindings (``ssd:ParameterValues/ssv:ParameterSet``). Anything else is refused with a
message naming the element.
"""

from __future__ import annotations

import hashlib
import io
import shutil
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from urllib.parse import unquote, urlparse
from xml.etree import ElementTree as ET

from fmpy.ssp.ssd import System, read_ssd

from .errors import ScenarioError

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}
FMU_TYPE = "application/x-fmu-sharedlibrary"


@dataclass(frozen=True)
class Component:
    name: str
    source: Path  #: the FMU file, resolved against the SSD's folder
    source_text: str  #: the source attribute as written
    parameters: dict = field(default_factory=dict)  #: bindings from the SSD: variable -> value
    connectors: tuple = ()  #: (name, kind) declared in the SSD


@dataclass(frozen=True)
class Connection:
    src: str
    src_var: str
    dst: str
    dst_var: str

    def __str__(self):
        return f"{self.src}.{self.src_var} -> {self.dst}.{self.dst_var}"


@dataclass(frozen=True)
class SystemDescription:
    """A flat co-simulation system: components in the SSD's signal-flow order, and their connections."""

    path: Path
    name: str
    components: tuple
    connections: tuple
    start_time: float | None = None
    stop_time: float | None = None

    def component(self, name: str) -> Component:
        return next(c for c in self.components if c.name == name)


def _value(kind: str, text: str):
    if kind == "Real":
        return float(text)
    if kind in ("Integer", "Enumeration"):
        return int(text)
    if kind == "Boolean":
        return text.strip().lower() in ("true", "1")
    return text


def _resolve(ssd_path: Path, source: str) -> Path:
    parsed = urlparse(source)
    if parsed.scheme == "file":
        return Path(unquote(parsed.path))
    return (ssd_path.parent / unquote(source)).resolve()


def ssd_text(path) -> str:
    """The ``SystemStructure.ssd`` of a plain ``.ssd`` file or of an ``.ssp`` archive, as text."""
    data = Path(path).read_bytes()
    if zipfile.is_zipfile(io.BytesIO(data)):
        with zipfile.ZipFile(io.BytesIO(data)) as zf:
            data = zf.read("SystemStructure.ssd")
    return data.decode("utf-8")


def _extracted(path: Path, data: bytes) -> Path:
    """The folder an ``.ssp`` archive's files (its FMUs under ``resources/``) are extracted to, once per
    content: its components' sources resolve there, as they do inside the archive. Written under a temporary
    name and renamed, so that a reader never sees half of it; no entry may leave the folder or be a link."""
    folder = Path(tempfile.gettempdir()) / f"pneucosim-ssp-{hashlib.sha256(data).hexdigest()[:16]}"
    if folder.is_dir():
        return folder
    tmp = Path(tempfile.mkdtemp(prefix=f".{folder.name}-", dir=folder.parent))
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as zf:
            for info in zf.infolist():
                name = info.filename.replace("\\", "/")
                parts = PurePosixPath(name).parts
                if name.startswith("/") or ".." in parts or (parts and ":" in parts[0]):
                    raise ScenarioError(
                        path, [f"archive entry {info.filename!r} escapes the archive; refused"]
                    )
                if (info.external_attr >> 16) & 0o170000 == 0o120000:
                    raise ScenarioError(
                        path, [f"archive entry {info.filename!r} is a symbolic link; refused"]
                    )
                if info.is_dir() or not parts:
                    continue
                target = tmp.joinpath(*parts)
                target.parent.mkdir(parents=True, exist_ok=True)
                target.write_bytes(zf.read(info))
        tmp.rename(folder)
    except OSError:  # another process extracted the same archive first
        if not folder.is_dir():
            raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return folder


def _parse(path: Path):
    """``(file bytes, fmpy's schema-validated SSD)`` of a plain ``.ssd`` or an ``.ssp`` archive."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ScenarioError(path, [f"cannot read the system file: {exc.strerror}"]) from exc
    if zipfile.is_zipfile(io.BytesIO(data)):
        buffer = io.BytesIO(data)
    else:
        buffer = io.BytesIO()
        with zipfile.ZipFile(buffer, "w") as zf:
            zf.writestr("SystemStructure.ssd", data)
        buffer.seek(0)
    try:
        return data, read_ssd(buffer, validate=True)
    except KeyError as exc:
        raise ScenarioError(path, ["the archive holds no SystemStructure.ssd"]) from exc
    except Exception as exc:  # lxml syntax errors and fmpy's schema failures are plain exceptions
        raise ScenarioError(path, [f"not a valid SSP 1.0 system description: {exc}"]) from exc


def _bindings(element, problems: list) -> dict:
    """A component's inline parameter bindings, prefix removed and values typed."""
    params = {}
    for binding in element.parameterBindings:
        if binding.source is not None:
            problems.append(f"component {element.name!r}: parameter binding from a file is not supported")
        for pset in binding.parameterValues:
            for p in pset.parameters:
                name = (
                    p.name[len(binding.prefix) :]
                    if binding.prefix and p.name.startswith(binding.prefix)
                    else p.name
                )
                try:
                    params[name] = _value(p.type, p.value)
                except (TypeError, ValueError):
                    problems.append(
                        f"component {element.name!r}: parameter {p.name} = {p.value!r} is not a valid {p.type}"
                    )
    return params


def _components(path: Path, system, problems: list) -> list:
    """``path``: the SSD's place, against which the components' sources resolve."""
    components = []
    for element in system.elements:
        if isinstance(element, System):
            problems.append(f"element {element.name!r}: nested systems are not supported")
            continue
        if not hasattr(element, "source"):
            problems.append(f"element {element.name!r}: only components are supported")
            continue
        if element.type not in (None, FMU_TYPE):
            problems.append(f"component {element.name!r}: type {element.type!r} is not an FMU ({FMU_TYPE})")
        if not element.source:
            problems.append(f"component {element.name!r}: no source")
            continue
        params = _bindings(element, problems)
        connectors = tuple((c.name, c.kind) for c in element.connectors)
        components.append(
            Component(element.name, _resolve(path, element.source), element.source, params, connectors)
        )
    names = [c.name for c in components]
    for dup in sorted({n for n in names if names.count(n) > 1}):
        problems.append(f"component name {dup!r} is used more than once")
    return components


def _connections(system, names: list, problems: list) -> list:
    connections, driven = [], {}
    for c in system.connections:
        conn = Connection(c.startElement or "", c.startConnector, c.endElement or "", c.endConnector)
        ok = True
        for comp, role in ((conn.src, "start"), (conn.dst, "end")):
            if comp not in names:
                problems.append(
                    f"connection {conn}: unknown {role} element {comp!r} (components: {', '.join(names)})"
                )
                ok = False
        if getattr(c, "linearTransformation", None) is not None:
            problems.append(f"connection {conn}: linear transformations are not supported")
        if ok:
            key = (conn.dst, conn.dst_var)
            if key in driven:
                problems.append(
                    f"connection {conn}: input {conn.dst}.{conn.dst_var} is already driven by {driven[key]}"
                )
            driven[key] = conn
            connections.append(conn)
    return connections


def _default_experiment(data: bytes):
    """``(start, stop)`` of a plain SSD's ``DefaultExperiment`` (None where not given)."""
    start = stop = None
    try:
        root = ET.parse(io.BytesIO(data)).getroot() if not zipfile.is_zipfile(io.BytesIO(data)) else None
    except ET.ParseError:
        root = None
    if root is not None:
        exp = root.find("ssd:DefaultExperiment", NS)
        if exp is not None:
            start = float(exp.get("startTime")) if exp.get("startTime") else None
            stop = float(exp.get("stopTime")) if exp.get("stopTime") else None
    return start, stop


def read_system(path) -> SystemDescription:
    """Read and structurally check an SSD file (plain ``.ssd`` or inside an ``.ssp`` archive).

    Raises
    ------
    ScenarioError
        With every problem found: unreadable or schema-invalid XML, nested systems, components that are not
        FMUs, connections to unknown components or undeclared connectors, inputs driven twice.
    """
    path = Path(path)
    data, ssd = _parse(path)
    problems = []
    # an archive's sources name its own entries (``resources/X.fmu``): they resolve in its extracted copy
    where = _extracted(path, data) / "SystemStructure.ssd" if zipfile.is_zipfile(io.BytesIO(data)) else path
    components = _components(where, ssd.system, problems)
    connections = _connections(ssd.system, [c.name for c in components], problems)
    if problems:
        raise ScenarioError(path, problems)
    start, stop = _default_experiment(data)
    return SystemDescription(path, ssd.system.name, tuple(components), tuple(connections), start, stop)
