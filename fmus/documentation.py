"""``documentation/index.html`` of each FMU (FMI 2.0, section 2.1): what the FMU computes (the equations, from
the docstrings of the modules it bundles), its variables (from its own model description), and what a host must
provide to run it: the FMU runs Python code, so it needs a CPython runtime that no ``modelDescription.xml``
field can state."""

from __future__ import annotations

import html
import sys

#: bundled modules that carry plumbing rather than equations
_PLUMBING = ("__init__", "validation", "slavebase", "integrators")

HOST = """
<h2>What the host must provide</h2>
<p>This FMU is Python code run by pythonfmu's binary,
which links no Python library: it uses the running process's CPython through the stable ABI.</p>
<ul>
<li><b>CPython 3.8 or newer</b>, 64-bit, as a shared library whose symbols the process has loaded
globally. A Python host (fmpy, libcosimpy, a Python script) already has it. A host that is not Python
(a C program, fmusim, OMSimulator) fails with <code>undefined symbol: _Py_NoneStruct</code> unless it
is preloaded:
<ul>
<li>Linux: <code>LD_PRELOAD=$(python3 -c 'import os, sysconfig; print(os.path.join(
sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("LDLIBRARY")))') your-tool ...</code>;
the library is Debian's and Ubuntu's <code>libpython3.X</code> package, conda's Python, or a
pyenv/source build configured with <code>--enable-shared</code>. A C host can instead call
<code>dlopen("libpython3.X.so", RTLD_NOW | RTLD_GLOBAL)</code> before loading the FMU.</li>
<li>Windows: the binary imports <code>python3.dll</code>; put the folder of a python.org or conda
installation (it holds <code>python3.dll</code> and <code>python3X.dll</code>) on <code>PATH</code>.</li>
</ul></li>
<li><b>Python packages</b>: {packages}</li>
<li>Everything else ships in <code>resources/</code> under a package name unique to this FMU and build
(<code>{package}</code>), pythonfmu's runtime included, so this FMU loads beside any other Python FMU.</li>
</ul>
"""


def _variables(xml) -> str:
    rows = []
    for v in xml.find("ModelVariables"):
        kind = next(iter(v))
        rows.append(
            "<tr>"
            + "".join(
                f"<td>{html.escape(str(x))}</td>"
                for x in (
                    v.get("name"),
                    v.get("causality", "local"),
                    kind.tag,
                    kind.get("start", ""),
                    kind.get("unit", ""),
                    v.get("description", ""),
                )
            )
            + "</tr>"
        )
    head = "".join(f"<th>{h}</th>" for h in ("name", "causality", "type", "start", "unit", "description"))
    return f"<table><tr>{head}</tr>\n" + "\n".join(rows) + "\n</table>"


def _equations(root: str) -> str:
    parts = []
    for name, module in sorted(sys.modules.items()):
        if name.startswith(root + ".") and "_pythonfmu" not in name and name.split(".")[-1] not in _PLUMBING:
            doc = (module.__doc__ or "").strip()
            if doc:
                title = name[len(root) + 1 :]
                parts.append(f"<h3><code>{html.escape(title)}</code></h3>\n<pre>{html.escape(doc)}</pre>")
    return "\n".join(parts)


def _stepping(xml) -> str:
    """The recommended communication step and which outputs react to inputs within a step."""
    names = [v.get("name") for v in xml.find("ModelVariables")]
    ex = xml.find("DefaultExperiment")
    step = ex.get("stepSize") if ex is not None else None
    direct = []
    for u in xml.iter("Unknown"):
        deps = [names[int(i) - 1] for i in (u.get("dependencies") or "").split()]
        if deps:
            direct.append(f"<li><code>{names[int(u.get('index')) - 1]}</code> on {', '.join(deps)}</li>")
    feed = (
        "<p>Direct feedthrough (outputs that change with inputs set at the same time instant):</p>\n<ul>"
        + "".join(direct)
        + "</ul>"
        if direct
        else "<p>No output depends directly on an input: every output follows from the state.</p>"
    )
    return (
        "<h2>Stepping</h2>\n"
        + (
            f"<p>Recommended communication step: {step} s (the model sub-steps inside a step as it needs).</p>\n"
            if step
            else ""
        )  # fmt: skip
        + feed
    )


def render_native(model: str, xml, doc: str) -> str:
    """The page of the native FMU ``model``: what it is, what a host needs (nothing), stepping, variables."""
    return (
        f"<!DOCTYPE html>\n<html><head><meta charset='utf-8'><title>{model}</title>{_STYLE}</head><body>\n"
        f"<h1>{model}</h1>\n<p>{html.escape(doc)}</p>\n<p>Built by pneucosim (native C); GUID "
        f"<code>{html.escape(xml.get('guid', ''))}</code>.</p>\n"
        "<h2>What the host must provide</h2>\n<p>Nothing beyond the platform's C library: the FMU is C "
        "(<code>sources/</code>), compiled for linux64 and win64 in <code>binaries/</code>. On another platform "
        "compile <code>sources/fmu.c</code> (it includes the other files) with the FMI 2.0 headers, e.g. with "
        "fmpy's <code>build_platform_binary</code>; build without fused multiply-add "
        "(<code>-ffp-contract=off</code>) to get the linux64 binary's numbers.</p>\n"
        + _stepping(xml)
        + "\n<h2>Variables</h2>\n"
        + _variables(xml)
        + "\n</body></html>\n"
    )


_STYLE = (
    "<style>body{font-family:sans-serif;max-width:60em;margin:auto} td,th{border:1px solid #ccc;"
    "padding:2px 6px} table{border-collapse:collapse} pre{background:#f6f6f6;padding:6px}</style>"
)


def render(spec, xml, slave_module) -> str:
    """The page of FMU ``spec`` from its model description ``xml`` and its imported slave module."""
    cls = getattr(slave_module, spec.model)
    package = cls.__module__.split(".")[0]
    packages = ", ".join(f"<code>{p}</code>" for p in spec.needs) or "none beyond the standard library"
    doc = html.escape((cls.__doc__ or "").strip())
    return (
        f"<!DOCTYPE html>\n<html><head><meta charset='utf-8'><title>{spec.model}</title>"
        "<style>body{font-family:sans-serif;max-width:60em;margin:auto} td,th{border:1px solid #ccc;"
        "padding:2px 6px} table{border-collapse:collapse} pre{background:#f6f6f6;padding:6px}</style>"
        f"</head><body>\n<h1>{spec.model}</h1>\n<p>{doc}</p>\n<p>Built by pneucosim; "
        f"GUID <code>{html.escape(xml.get('guid', ''))}</code>.</p>\n"
        + HOST.format(packages=packages, package=package)
        + _stepping(xml)
        + "\n<h2>Variables</h2>\n"
        + _variables(xml)
        + "\n<h2>Equations</h2>\n<p>The docstrings of the modules this FMU runs (equation numbers are the "
        "paper's; the project's docs/model.md gives the reading of the paper they implement).</p>\n"
        + _equations(package)
        + "\n</body></html>\n"
    )
