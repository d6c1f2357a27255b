"""``pneucosim compare``: one co-simulation per controller variant, a comparison table and overlaid figures,
and the paper's claims side by side with what this physics gives (``compare_claims.py``).

The Markdown this writes into a documentation page between ``<!-- compare:<scenario>:begin -->`` and
``<!-- compare:<scenario>:end -->`` is produced by the command (``--readme docs/results.md`` for the paper
scenario); a test checks it is current.
"""

from __future__ import annotations

import json
from pathlib import Path

from ..engine.errors import ScenarioError
from ..engine.scenario import Scenario
from ..engine.stop_signals import checkpoint
from . import cosim, limits, metric_labels, metrics, paper_figures, reference, report
from .compare_claims import LABELS, PAPER_VARIANTS, claims, tuned_key
from .models import variant_scenario

#: what ``compare`` runs by default: the paper's five and the LQR row, what a linear design gets from this valve
VARIANTS = PAPER_VARIANTS + ("lqr",)
#: (key, format) of the table's columns; titles and units from ``metric_labels.METRICS``
COLUMNS = (
    ("rms_acceleration", "{:.3f}"),
    ("rms_acceleration_after_2s", "{:.3f}"),
    ("reduction_vs_passive", "{:+.1f}"),
    ("wk_rms_acceleration", "{:.3f}"),
    ("max_abs_rsd", "{:.2f}"),
    ("max_abs_rsd_after_2s", "{:.2f}"),
    ("max_rtf", "{:.2f}"),
    ("rms_command", "{:.3g}"),
    ("max_abs_command", "{:.3g}"),
    ("rms_applied_voltage", "{:.2f}"),
    ("max_abs_applied_voltage", "{:.2f}"),
    ("settling_time", "{:.2f}"),
    ("ppf_violations", "{}"),
    ("limit_events", "{}"),  # the physical limits reached: each with its count of recorded samples
)


def title(key: str) -> str:
    """A column's title: the metric's short label and its unit."""
    d = metric_labels.METRICS[key]
    return f"{d.short} [{d.unit}]"


def _metrics(run) -> dict:
    """``metrics.compute``'s, the maxima after 2 s, and what the table needs to say "never" and give the
    counts' fractions (``end_time``, ``count_totals``)."""
    m = metrics.compute(run.signals, limits=run.metadata.get("limits"))
    t = run.signals["time"]
    after = t >= 2.0
    if "plant.RSD" in run.signals and after.any():
        m["max_abs_rsd_after_2s"] = float(abs(run.signals["plant.RSD"][after]).max())
        m["max_rtf_after_2s"] = float(abs(run.signals["plant.RTF"][after]).max())
    m["complete"], m["error"] = run.complete, run.error
    m["end_time"] = float(t[-1]) if len(t) else None
    m["count_totals"] = report.count_totals(run)
    return m


def _reductions(results: dict):
    ref = results.get("passive", {}).get("rms_acceleration")
    for m in results.values():
        red = metric_labels.reduction(m.get("rms_acceleration"), ref)
        if red is not None:
            m["reduction_vs_passive"] = red


def tuned_scenario(sc: Scenario, tuned: Path, controller: str = "controller") -> tuple[str, Scenario]:
    """``sc`` with the controller parameters of the scenario file ``tuned`` (a ``pneucosim tune`` result),
    and its row (``tuned``, ``lqr_tuned``: by the variant of that file's controller)."""
    params = {k: dict(v) for k, v in sc.parameters.items()}
    params[controller] = {**params.get(controller, {}), **cosim.load(tuned).parameters.get(controller, {})}
    key = tuned_key(params[controller].get("variant", "proposed"))
    return key, sc.with_changes(parameters=params, name=f"{sc.name}-{key.replace('_', '-')}")


def compare(
    sc: Scenario,
    variants=VARIANTS,
    *,
    out_dir: Path | None = None,
    with_reference: bool = True,
    progress=None,
    tuned=None,
) -> dict:
    """Co-simulate every variant (and solve its monolithic reference); return metrics and signals. With
    ``tuned`` (a scenario file, or a list of them), one more row per file: the controller with that file's
    parameters (``tuned`` for a tuned proposed controller, ``lqr_tuned`` for a tuned LQR).

    The reference separates what the controller does from what the co-simulation's coupling delay (about
    two communication steps around the loop with Jacobi) does to it.
    """
    results, signals, refs = {}, {}, {}
    runs = [(v, variant_scenario(sc, v)) for v in variants]
    for path in [] if tuned is None else [tuned] if isinstance(tuned, (str, Path)) else tuned:
        runs.append(tuned_scenario(sc, Path(path)))
    for v, vs in runs:
        run = cosim.simulate(vs, out_dir=(Path(out_dir) / v) if out_dir else None)
        checkpoint()
        results[v], signals[v] = _metrics(run), run.signals
        if with_reference:
            refs[v] = _metrics(reference.simulate(vs))
        if progress:
            progress(v)
    _reductions(results)
    _reductions(refs)
    return {
        "scenario": sc.name,
        "description": sc.description,
        "step": sc.step,
        "algorithm": sc.algorithm,
        "variants": results,
        "reference": refs,
        "signals": signals,
    }


#: co-simulation and reference RMS body acceleration further apart than this [%] are flagged: the
#: difference is then the coupling's (delay, hold) more than the controller's
AGREEMENT_LIMIT = 3.0


def agreement(result: dict) -> dict:
    """Per variant: co-simulation RMS body acceleration relative to the monolithic reference's [%]."""
    out = {}
    for v, m in result["variants"].items():
        r = (result.get("reference") or {}).get(v, {})
        if m.get("rms_acceleration") is not None and r.get("rms_acceleration"):
            out[v] = 100.0 * (m["rms_acceleration"] / r["rms_acceleration"] - 1.0)
    return out


def agreement_table(result: dict) -> str:
    lines = [
        "| variant | co-simulation RMS acc. [m/s²] | reference RMS acc. [m/s²] | co-simulation vs reference [%] "
        "(positive: co-simulation higher) |",
        "|---|---|---|---|",
    ]
    for v, d in agreement(result).items():
        flag = f"**{d:+.1f} %, over {AGREEMENT_LIMIT:g} %**" if abs(d) > AGREEMENT_LIMIT else f"{d:+.1f} %"
        co, ref = result["variants"][v]["rms_acceleration"], result["reference"][v]["rms_acceleration"]
        lines.append(f"| {LABELS.get(v, v)} | {co:.3f} | {ref:.3f} | {flag} |")
    return "\n".join(lines)


def flagged(result: dict) -> list[str]:
    """The variants whose co-simulation is more than ``AGREEMENT_LIMIT`` from their reference."""
    return [v for v, d in agreement(result).items() if abs(d) > AGREEMENT_LIMIT]


def _cell(m: dict, key: str, fmt: str) -> str:
    if key == "limit_events":
        return limits.cell(m)
    v = m.get(key)
    if key == "settling_time":
        v = metrics.settled(v, m.get("end_time"))
        return "never" if v is None else fmt.format(v)
    if v is None:
        return "—"
    total = (m.get("count_totals") or {}).get(key)
    if total:
        return f"{fmt.format(v)} ({100.0 * v / total[0]:.1f} %)"
    return fmt.format(v)


def table(result: dict, which: str = "variants") -> str:
    lines = [
        "| variant | " + " | ".join(title(k) for k, _ in COLUMNS) + " |",
        "|---" * (len(COLUMNS) + 1) + "|",
    ]
    for v, m in result[which].items():
        name = LABELS.get(v, v) + ("" if m.get("complete") else " (incomplete)")
        lines.append(f"| {name} | " + " | ".join(_cell(m, k, f) for k, f in COLUMNS) + " |")
    return "\n".join(lines)


def conventions() -> str:
    """What the tables' signs, counts and "never" mean, stated once above them."""
    return (
        f"{metric_labels.REDUCTION_RULE}. {report.settling_rule()} PPF violations [count]: in brackets, the "
        "count's fraction of the controller's RK4 sub-steps (co-simulation) or of the output intervals "
        "(reference). Limits reached [count]: the recorded samples with the wheel lifted off (RTF >= 1), beyond "
        "the bump or rebound stop or with the bellow pressure out of range (docs/troubleshooting.md), and their "
        "fraction; warnings, not faults, unless the scenario is strict."
    )


def markdown_block(result: dict) -> str:
    parts = [
        f"Scenario `{result['scenario']}`: {result['description']}",
        "",
        conventions(),
        "",
        f"Co-simulation ({result['algorithm']}, h = {result['step']:g} s):",
        "",
        table(result),
    ]
    if result.get("reference"):
        parts += [
            "",
            "Monolithic reference (same equations, nothing held over a step):",
            "",
            table(result, "reference"),
            "",
            f"Co-simulation against the reference (RMS body acceleration; over {AGREEMENT_LIMIT:g} % is "
            "flagged: there the coupling, not the controller, makes the difference):",
            "",
            agreement_table(result),
        ]
    c = claims(result)
    if c:
        parts += ["", c]
    return "\n".join(parts)


def write(result: dict, out_dir: Path) -> list[Path]:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    files = paper_figures.figures(
        {LABELS.get(v, v): s for v, s in result["signals"].items()},
        out_dir,
        bounds={"proposed": result["signals"].get("proposed", {})},
        prefix="compare_",
    )
    js = out_dir / "comparison.json"
    data = {k: v for k, v in result.items() if k != "signals"}
    if result.get("reference"):
        data["cosim_vs_reference_percent"] = agreement(result)
    js.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")
    md = out_dir / "comparison.md"
    md.write_text(
        f"# Comparison: {result['scenario']}\n\n{markdown_block(result)}\n\n"
        + "\n\n".join(f"![{f.stem}]({f.name})" for f in files)
        + "\n"
    )
    return [js, md, *files]


def render_readme(text: str, result: dict) -> str:
    """``text`` with the scenario's generated comparison block replaced."""
    begin, end = f"<!-- compare:{result['scenario']}:begin -->", f"<!-- compare:{result['scenario']}:end -->"
    if begin not in text or end not in text:
        raise ScenarioError("--readme", [f"no {begin} ... {end} block to update"])
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    return f"{head}{begin}\n{markdown_block(result)}\n{end}{tail}"


def update_readme(readme: Path, result: dict) -> bool:
    """Replace the scenario's generated block in ``readme`` (docs/results.md for the paper scenario); return True
    if it changed."""
    text = readme.read_text()
    new = render_readme(text, result)
    if new != text:
        readme.write_text(new)
        return True
    return False
