"""``documentation/index.html`` of each FMU (FMI 2.0, section 2.1), written for the user of a tool: what the
FMU computes (its equations as maths, ``EQUATIONS``), what a host must provide to run it (a pythonfmu FMU
needs a CPython runtime that no ``modelDescription.xml`` field can state; a native one nothing), the
recommended communication step and the direct feedthrough, and its variables (from its own model
description)."""

from __future__ import annotations

import html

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


#: what each model computes, as maths for the user of a tool (the variables' names are the FMU's); the same
#: for the pythonfmu and the native FMU of a model. The project's docs/model.md gives the paper's reading.
EQUATIONS = {
    "PneumaticQuarterCar": """
<p>A quarter car whose body (sprung mass) rests on an air bellow, a coil spring and a damper over the wheel
(unsprung mass), the wheel on a linear tire. States: <i>z<sub>s</sub></i>, <i>ż<sub>s</sub></i> (body),
<i>z<sub>u</sub></i>, <i>ż<sub>u</sub></i> (wheel), measured from the static ride height [m, m/s], and the
absolute bellow pressure <i>P</i> [Pa]. Inputs: the mass flow <i>ṁ</i> into the bellow [kg/s] and the road
<i>z<sub>r</sub></i>, <i>ż<sub>r</sub></i>.</p>
<ul>
<li>bellow height <i>L</i> = <i>z</i><sub>as0</sub> + <i>z<sub>s</sub></i> − <i>z<sub>u</sub></i> (must stay
&gt; 0), volume <i>V</i> = <i>A</i><sub>as</sub> <i>L</i></li>
<li>adiabatic chamber: <i>Ṗ</i> = κ (<i>R T ṁ</i> − <i>P A</i><sub>as</sub> (<i>ż<sub>s</sub></i> −
<i>ż<sub>u</sub></i>)) / (<i>A</i><sub>as</sub> <i>L</i>)</li>
<li>sprung mass <i>m<sub>s</sub></i>(<i>t</i>) = <i>m</i><sub>s0</sub> + Δ<i>m<sub>s</sub></i> sin(π <i>t</i>)
(Δ<i>m<sub>s</sub></i> = <code>dm_s</code>, 0 for a constant mass)</li>
<li><i>m<sub>s</sub></i>(<i>t</i>) <i>z̈<sub>s</sub></i> = (<i>P</i> − <i>P</i><sub>atm</sub>)
<i>A</i><sub>as</sub> − <i>k<sub>s</sub></i> (<i>z<sub>s</sub></i> − <i>z<sub>u</sub></i>) −
<i>c<sub>a</sub></i> (<i>ż<sub>s</sub></i> − <i>ż<sub>u</sub></i>) − <i>m<sub>s</sub></i>(<i>t</i>) <i>g</i></li>
<li><i>m<sub>u</sub> z̈<sub>u</sub></i> = −(<i>P</i> − <i>P</i><sub>atm</sub>) <i>A</i><sub>as</sub> +
<i>k<sub>s</sub></i> (<i>z<sub>s</sub></i> − <i>z<sub>u</sub></i>) + <i>c<sub>a</sub></i>
(<i>ż<sub>s</sub></i> − <i>ż<sub>u</sub></i>) − <i>F<sub>t</sub></i> + <i>m</i><sub>s0</sub> <i>g</i>, with the
dynamic tire force <i>F<sub>t</sub></i> = <i>k</i><sub>st</sub> (<i>z<sub>u</sub></i> −
<i>z<sub>r</sub></i>) + <i>c</i><sub>at</sub> (<i>ż<sub>u</sub></i> − <i>ż<sub>r</sub></i>)</li>
<li>outputs beyond the states: <i>x</i><sub>5</sub> = (<i>P</i> − <i>P</i><sub>atm</sub>)
<i>A</i><sub>as</sub> / <i>m<sub>s</sub></i>(<i>t</i>), the relative suspension deflection RSD =
(<i>z<sub>s</sub></i> − <i>z<sub>u</sub></i>) / <i>z<sub>M</sub></i> and the relative tire force RTF =
<i>F<sub>t</sub></i> / ((<i>m<sub>s</sub></i> + <i>m<sub>u</sub></i>) <i>g</i>); RTF ≥ 1 means the wheel would
leave the road (the tire is linear and does not model it)</li>
</ul>
<p>Integrated with RK4 in sub-steps of at most <code>max_internal_step</code> inside each communication step,
the inputs held over the step. A collapsed bellow (<i>L</i> ≤ 0) or a pressure leaving (0, ∞) fails the
step with a typed message to the logger; no NaN ever leaves the FMU.</p>
""",
    "ProportionalValve": """
<p>A proportional valve that fills the bellow from a supply or exhausts it to the atmosphere. Input: the
command voltage <i>u</i> [V]; input <i>P</i>, the bellow pressure [Pa]. Output: the mass flow <i>ṁ</i>
[kg/s] (positive fills).</p>
<ul>
<li>dead zone: DZ(<i>u</i>) = <i>k<sub>a</sub></i> (<i>u</i> − <i>q<sub>a</sub></i>) for <i>u</i> ≥
<i>q<sub>a</sub></i>; 0 for −<i>q<sub>b</sub></i> &lt; <i>u</i> &lt; <i>q<sub>a</sub></i>;
<i>k<sub>b</sub></i> (<i>u</i> + <i>q<sub>b</sub></i>) for <i>u</i> ≤ −<i>q<sub>b</sub></i></li>
<li>smooth saturation: sat(<i>v</i>) = <i>u<sub>L</sub></i> erf(√π <i>v</i> / (2 <i>u<sub>L</sub></i>)),
slope 1 at 0, |sat| &lt; <i>u<sub>L</sub></i>; the applied voltage <code>u_applied</code> is
sat(DZ(<i>u</i>)), through a first-order lag of time constant τ if τ &gt; 0 (exact exponential update)</li>
<li><i>ṁ</i> = σ(<i>P</i>, <i>v</i>) <i>q</i><sub>as</sub> <i>v</i>, <i>v</i> the applied voltage: σ
fades linearly from 1 to 0 as <i>P</i> comes within <code>dP_fade</code> of the supply pressure
<i>P<sub>s</sub></i> (filling) or of <i>P</i><sub>atm</sub> (exhausting)</li>
</ul>
""",
    "RoadProfile": """
<p>The road height under the tire, <i>z<sub>r</sub></i>(<i>t</i>) [m], and its rate
<i>ż<sub>r</sub></i>(<i>t</i>) [m/s]; no input. <code>kind</code> picks the profile:</p>
<ul>
<li><code>sine</code>: <i>z<sub>r</sub></i> = <i>A</i> sin(2π <i>f t</i>)</li>
<li><code>bump</code>: <i>z<sub>r</sub></i> = (<i>H</i>/2) (1 − cos(2π <i>s</i>/<i>L<sub>b</sub></i>)) for 0 &lt;
<i>s</i> &lt; <i>L<sub>b</sub></i>, <i>s</i> = <i>v</i> (<i>t</i> − <i>t</i><sub>0</sub>); 0 elsewhere</li>
<li><code>iso8608</code>: <i>z<sub>r</sub></i> = Σ<sub><i>i</i></sub> <i>a<sub>i</sub></i> cos(2π
<i>n<sub>i</sub> v t</i> + φ<sub><i>i</i></sub>) − its value at <i>t</i> = 0, <i>a<sub>i</sub></i> =
√(2 <i>G<sub>d</sub></i>(<i>n<sub>i</sub></i>) Δ<i>n</i>), <i>G<sub>d</sub></i>(<i>n</i>) =
<i>G<sub>d</sub></i>(<i>n</i><sub>0</sub>) (<i>n</i>/<i>n</i><sub>0</sub>)<sup>−2</sup> of the class,
<i>n</i><sub>0</sub> = 0.1 cycle/m; the spatial frequencies <i>n<sub>i</sub></i> jittered in equal bins
between <code>n_min</code> and <code>n_max</code> and the phases φ<sub><i>i</i></sub> drawn from
<code>seed</code> (numpy's PCG64): a seed gives the same road on every machine</li>
<li><code>flat</code>: <i>z<sub>r</sub></i> = 0</li>
</ul>
""",
    "AdaptiveFuzzyController": """
<p>The controller computes the valve command <i>u</i> [V]. The proposed variant (<code>variant =
"proposed"</code>) is output feedback: it reads only <i>y</i> = <i>z<sub>s</sub></i>; the other variants
(<code>passive</code>: <i>u</i> = 0, <code>backstepping</code>, <code>back_cfc</code>, <code>back_ppf</code>,
<code>lqr</code>) read the full state <i>z<sub>s</sub></i>, <i>ż<sub>s</sub></i>, <i>z<sub>u</sub></i>,
<i>ż<sub>u</sub></i>, <i>P</i>. The proposed law, with <i>e</i><sub>1</sub> = <i>y</i>:</p>
<ul>
<li>fuzzy state observer: <i>x̂̇</i><sub>1</sub> = <i>x̂</i><sub>2</sub> + <i>a</i><sub>1</sub> <i>x̃</i><sub>1</sub>,
<i>x̂̇</i><sub>2</sub> = <i>x̂</i><sub>5</sub> + <i>f̂</i><sub>2</sub> + <i>a</i><sub>2</sub> <i>x̃</i><sub>1</sub>,
<i>x̂̇</i><sub>5</sub> = <i>ĝ u</i> + <i>f̂</i><sub>3</sub> + <i>a</i><sub>3</sub> <i>x̃</i><sub>1</sub>, with
<i>x̃</i><sub>1</sub> = <i>y</i> − <i>x̂</i><sub>1</sub> and the fuzzy terms <i>f̂</i><sub>2</sub> =
θ<sub>2</sub><sup>T</sup><i>S</i><sub>2</sub>(<i>x̂</i><sub>1</sub>, <i>x̂</i><sub>2</sub>), <i>f̂</i><sub>3</sub> =
θ<sub>3</sub><sup>T</sup><i>S</i><sub>3</sub>(<i>x̂</i><sub>1</sub>, <i>x̂</i><sub>2</sub>, <i>x̂</i><sub>5</sub>),
<i>ĝ</i> = max(θ<sub>G</sub><sup>T</sup><i>S</i><sub>G</sub>(<i>x̂</i><sub>1</sub>), <code>guard_fraction</code>
<i>g</i><sub>3,nominal</sub>) (normalised Gaussian bases, 9, 27 and 3 rules); a serial-parallel model of the same
drift, corrected by <i>ϖ<sub>i</sub></i> (<i>x̂<sub>i</sub></i> − <i>x̂̂<sub>i</sub></i>), gives the prediction
errors ν<sub><i>i</i></sub></li>
<li>prescribed performance: λ(<i>t</i>) = (λ<sub>0</sub> − λ<sub>∞</sub>) e<sup>−γ<i>t</i></sup> +
λ<sub>∞</sub>, φ = <i>e</i><sub>1</sub>/λ, <i>z</i> = ½ ln((φ + τ<sub>min</sub>)/(τ<sub>max</sub> − φ)),
<i>z</i><sub>1</sub> = <i>z</i> − ½ ln(τ<sub>min</sub>/τ<sub>max</sub>), β = (1/(2λ)) (1/(φ + τ<sub>min</sub>) −
1/(φ − τ<sub>max</sub>)); a bound broken is counted (<code>ppf_violations</code>), never hidden</li>
<li>command-filtered backstepping: α<sub>1</sub> = −<i>k</i><sub>1</sub> <i>z</i><sub>1</sub>/β +
<i>e</i><sub>1</sub> λ̇/λ; <i>e</i><sub>2</sub> = <i>x̂</i><sub>2</sub> − <i>x</i><sub>2</sub><sup>c</sup>,
α<sub>2</sub> = −β <i>z</i><sub>1</sub> − <i>f̂</i><sub>2</sub> − <i>k</i><sub>2</sub> <i>e</i><sub>2</sub> −
<i>a</i><sub>2</sub> <i>x̃</i><sub>1</sub> + <i>ẋ</i><sub>2</sub><sup>c</sup>; <i>e</i><sub>3</sub> =
<i>x̂</i><sub>5</sub> − <i>x</i><sub>3</sub><sup>c</sup>, <i>u</i> = (−<i>f̂</i><sub>3</sub> − <i>a</i><sub>3</sub>
<i>x̃</i><sub>1</sub> + <i>ẋ</i><sub>3</sub><sup>c</sup> − <i>k</i><sub>3</sub> <i>e</i><sub>3</sub> −
<i>e</i><sub>2</sub>)/<i>ĝ</i>; the virtual controls α pass second-order command filters
(<i>x<sup>c</sup></i>/α = ρ<sub>m</sub>²/(<i>s</i>² + 2<i>o</i><sub>m</sub>ρ<sub>m</sub><i>s</i> + ρ<sub>m</sub>²))
and compensators μ<sub>2</sub>, μ<sub>3</sub> give <i>z</i><sub>2</sub> = <i>e</i><sub>2</sub> − μ<sub>2</sub>,
<i>z</i><sub>3</sub> = <i>e</i><sub>3</sub> − μ<sub>3</sub></li>
<li>adaptive laws: θ̇<sub>2</sub> = ω<sub>2</sub>((<i>z</i><sub>2</sub> + ν<sub>2</sub>/ς<sub>2</sub>)
<i>S</i><sub>2</sub> − ξ<sub>2</sub> θ<sub>2</sub>), θ̇<sub>3</sub> = ω<sub>3</sub>((<i>z</i><sub>3</sub> +
ν<sub>3</sub>/ς<sub>3</sub>) <i>S</i><sub>3</sub> − ξ<sub>3</sub> θ<sub>3</sub>), θ̇<sub>G</sub> =
ω<sub>G</sub>(<i>z</i><sub>3</sub> <i>u S</i><sub>G</sub> − ξ<sub>G</sub> θ<sub>G</sub>)</li>
</ul>
<p>51 states in all, integrated with RK4 in sub-steps of at most <code>max_internal_step</code> with the
measurement held over the communication step. The output <i>u</i> is the command at the communication
point: a sampled command, which a host should hold over the next step (zero-order hold), not extrapolate. The FMU can get, set and serialise its state.
Until its first step the controller re-initialises its observer and filters from its input, so any master's
initial exchange gives the same start.</p>
""",
}


def _equations_for(model: str) -> str:
    return f"\n<h2>Equations</h2>\n{EQUATIONS[model]}"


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
        + _equations_for(model)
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
        + _equations_for(spec.model)
        + HOST.format(packages=packages, package=package)
        + _stepping(xml)
        + "\n<h2>Variables</h2>\n"
        + _variables(xml)
        + "\n</body></html>\n"
    )
