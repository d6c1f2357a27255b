"""A Markdown report of a run (``run_report``): its metrics with units, beside the passive car's with the
reduction against it, the counts with what they are out of, its physical limits and events, and the
figures like the paper's Figs. 3-7 (``paper_figures.py``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...fmus.numerics.integrators import substeps
from ..engine.errors import ScenarioError
from ..engine.recorder import columns
from ..engine.stop_signals import STOP
from . import metric_labels, reference
from . import metrics as _metrics
from .closed_loop import build
from .counter_events import COUNTERS  # metric -> event: the counters behind the controller's events
from .limits import COUNT_KEYS, EVENTS
from .models import variant_scenario
from .paper_figures import figures


def span(signals) -> tuple[int, float | None, float | None]:
    """``(samples, first time, last time)`` of ``signals`` (a dict or a ``ResultsFile``, whose time column
    alone is read)."""
    t = columns(signals, ["time"]).get("time", np.zeros(0))
    return (len(t), float(t[0]), float(t[-1])) if len(t) else (0, None, None)


#: masters whose communication step is fixed, so that the controller's sub-steps can be counted afterwards
FIXED_STEP = ("jacobi", "gauss-seidel")


def closed_loop(sc):
    """The scenario's closed loop as the monolithic reference builds it, or None where the reference does not
    know the system (not the four pneucosim components)."""
    try:
        return build(sc)
    except ScenarioError:
        return None


def count_totals(result, loop=None, span_=None) -> dict:
    """What each event count of ``result`` is out of: ``{metric: (total, what)}``.

    The co-simulated controller counts its RK4 sub-steps, ``substeps(h_c, max_internal_step)`` in each of its
    communication steps ``h_c`` (the master step times the controller's rate), which only a fixed-step master
    makes known afterwards; the reference counts its output intervals (``ClosedLoop.event_counters``);
    ``ppf_violations_sampled`` counts recorded samples. ``loop``: ``closed_loop(result.scenario)``, if built;
    ``span_``: ``span(result.signals)``, if known.
    """
    n, first, last = span_ if span_ is not None else span(result.signals)
    out = {k: (n, "samples") for k in ("ppf_violations_sampled", *COUNT_KEYS)} if n else {}
    if n < 2:
        return out
    meta, sc = result.metadata, result.scenario
    if "reference" in meta:
        total, what = n - 1, "output intervals"
    elif meta.get("master", {}).get("algorithm") in FIXED_STEP:
        loop = loop or closed_loop(sc)
        if loop is None:
            return out
        h = sc.step * sc.rates.get(loop.roles["controller"], 1)
        total = round((last - first) / h) * substeps(h, loop.g.max_internal_step)
        what = "controller sub-steps"
    else:
        return out
    out["ppf_violations"] = out["guard_active"] = (total, what)
    return out


def passive_baseline(result, loop) -> tuple[dict | None, str]:
    """``(metrics, source)``: the passive car on ``result``'s scenario (the controller variant "passive"),
    solved by the monolithic reference, a fraction of a co-simulation's cost, and a sentence that says where
    the numbers come from; ``(None, why)`` where there is none (the run is the passive car, or the reference
    does not know the system). The metrics carry ``end_time`` and ``count_totals`` for the table."""
    if loop is None:
        return None, "No passive baseline: the monolithic reference does not know this system."
    if loop.g.variant == "passive":
        return None, "This run is the passive car: no passive baseline beside it."
    if not result.complete and not result.metadata.get("run", {}).get("failed_on"):  # (a strict limit: whole)
        return None, "No passive baseline: the run is incomplete (a baseline would cover another span)."
    # a signal during the baseline ends the baseline, not the report: the command exits 128 + n after it;
    # its outputs stream into the metrics, a block of rows at a time (none kept: flat in the run's length)
    stream = _metrics.Stream(limits=result.metadata.get("limits"))
    run = reference.simulate(variant_scenario(result.scenario, "passive", loop.roles["controller"]),
                             stop=STOP, keep=False, observe=stream.feed)  # fmt: skip
    if STOP.requested:
        return None, "No passive baseline: a signal stopped it."
    m = stream.result()
    n, first, last = stream.samples, stream.first_time, stream.last_time
    m["end_time"] = float(last) if n else None
    m["count_totals"] = count_totals(run, span_=(n, None if first is None else float(first), m["end_time"]))
    r = run.metadata["reference"]
    source = (
        f'Passive baseline: the same scenario with the controller variant "passive", solved by the monolithic '
        f"reference ({r['integrator']} {r['method']}, rtol {r['rtol']:g}), not co-simulated."
    )
    if not run.complete and run.metadata["run"].get("failed_on"):  # strict: its results are whole
        source += f" The passive car reaches a physical limit too: {run.metadata['run']['failed_on']}."
    elif not run.complete:
        source += f" **The baseline is incomplete**: {run.error}"
    return m, source


def value_text(key: str, m: dict, totals: dict | None = None, end_time: float | None = None) -> str:
    """One metric of ``m`` as a report shows it: a count with its fraction of ``totals``' total, a settling
    time that ``metrics.settled`` rejects (or none) as "never", a missing value (or one the run is too short
    for: NaN) as "—"."""
    v = m.get(key)
    if isinstance(v, float) and v != v:
        v = None
    if key == "settling_time":
        v = _metrics.settled(v, end_time)
        return "never" if v is None else f"{v:.4g}"
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if (totals or {}).get(key) and not isinstance(v, float):
        total, what = totals[key]
        return f"{v} of {total} {what} ({100.0 * v / total:.1f} %)"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def metrics_table(m: dict, totals: dict, end_time, passive: dict | None = None) -> list[str]:
    """The run's metrics, with units, beside the passive car's and the reduction against it (``passive``,
    from ``passive_baseline``), in Markdown lines."""
    head = "| metric | key in metrics.json | unit | this run |"
    if passive is not None:
        head += " passive (monolithic reference) | reduction vs passive [%] |"
    lines = [head, "|---" * (head.count("|") - 1) + "|"]
    for key, v in m.items():
        if key == "events":
            continue
        d = metric_labels.METRICS.get(key, metric_labels.Metric(key, key, "—"))
        row = f"| {d.label} | `{key}` | {d.unit} | {value_text(key, m, totals, end_time)} |"
        if passive is not None:
            red = metric_labels.reduction(v, passive.get(key)) if d.lower_is_better else None
            row += (
                f" {value_text(key, passive, passive['count_totals'], passive['end_time'])} |"
                f" {'—' if red is None else f'{red:+.1f}'} |"
            )
        lines.append(row)
    return lines


def run_report(result, metrics: dict, out_dir: Path) -> Path:
    """``report.md`` with the run's metrics (units, fractions of counts, "never" for a settling time the run
    does not show), the passive car's beside them with the reduction against it, and the five figures."""
    out_dir = Path(out_dir)
    meta = result.metadata
    lines = [f"# {result.scenario.name}", "", result.scenario.description or "", ""]
    if not result.complete and meta.get("run", {}).get("failed_on"):
        lines += [
            f"**FAILED ON A PHYSICAL LIMIT** (strict; the results cover the whole run) — {result.error}",
            "",
        ]
    elif not result.complete:
        lines += [f"**INCOMPLETE RUN** — {result.error}", ""]
    if "master" in meta:
        m = meta["master"]
        how = f"Co-simulation, {m['algorithm']}, step {m['step']} s, {m['start_time']}–{m['stop_time']} s"
    else:
        r = meta["reference"]
        solver = r.get(
            "integrator", "scipy solve_ivp"
        )  # "pneucosim kernels" (the compiled DOP853) by default
        how = f"Monolithic reference, {solver} {r['method']}, rtol {r['rtol']:g}, {r['rhs_calls']} rhs calls"
    loop = closed_loop(result.scenario)
    # the baseline before the figures: its solve and matplotlib are not in memory at once
    passive, source = passive_baseline(result, loop)
    files = figures({result.scenario.name: result.signals}, out_dir)
    span_ = span(result.signals)
    end_time = span_[2]
    lines += [f"{how}; wall time {meta['run']['wall_time']:.2f} s.", "", source, ""]
    if passive is not None:
        lines += [f"{metric_labels.REDUCTION_RULE}; shown where lower is better.", ""]
    totals = count_totals(result, loop, span_)
    lines += metrics_table(metrics, totals, end_time, passive)
    lines += ["", _settling_note(metrics.get("settling_time"), end_time)]
    if meta.get("limits"):
        lines += ["", limits_note(meta["limits"], meta.get("events", []))]
    if meta.get("events"):
        lines += ["", "Events:", ""] + [_event_line(e, totals) for e in meta["events"]]
    lines.append("")
    for f in files:
        lines += [f"![{f.stem}]({f.name})", ""]
    path = out_dir / "report.md"
    path.write_text("\n".join(lines))
    return path


def settling_rule() -> str:
    """The rule by which every report calls a run settled, in words."""
    return (
        f"Settling time: the first time after which abs z_s stays below {_metrics.SETTLE_BAND * 1e3:g} mm to the "
        f'end of the run, and for at least {_metrics.SETTLE_HOLD:g} s before that end; "never" otherwise.'
    )


def _settling_note(raw, end_time) -> str:
    note = settling_rule()
    if raw is not None and _metrics.settled(raw, end_time) is None:
        note += (
            f" `metrics.json`'s `settling_time` is the last entry into the band, however late: {raw:.4g} s "
            f"here, {end_time - raw:.3g} s before the end."
        )
    return note


def limits_note(limits: dict, events: list) -> str:
    """The physical limits the run was judged by (``limits.py``), and whether it reached any."""

    def value(k, unit, scale=1.0):
        v = limits.get(k)
        return "off" if v is None else f"{v / scale:.4g} {unit}"

    reached = [e["event"] for e in events if e.get("event") in EVENTS]
    kind = (
        "faults: the scenario is strict" if limits.get("strict") else "warnings; `strict` makes them faults"
    )
    return (
        f"Physical limits ({kind}): wheel lift-off at RTF >= 1, bump stop {value('bump_stop', 'm')} and "
        f"rebound stop {value('rebound_stop', 'm')} of travel from ride height, bellow pressure from "
        f"{value('P_min', 'bar', 1e5)} to {value('P_max', 'bar', 1e5)}: "
        + (f"**reached**: {', '.join(reached)} (events below)." if reached else "none reached.")
    )


def _event_line(e: dict, totals: dict) -> str:
    """One event of the run's metadata; a count with its fraction, as in the table: a controller counter's
    of its sub-steps, a physical limit's of the recorded samples (the event says how many)."""
    key = {event: k for k, event in COUNTERS.items()}.get(e["event"])
    parts = []
    for k, v in e.items():
        if k in ("event", "detail", "samples"):
            continue
        if k == "count" and e.get("samples"):
            v = f"{v} of {e['samples']} samples ({100.0 * v / e['samples']:.1f} %)"
        elif k == "count" and key in totals:
            total, what = totals[key]
            v = f"{v} of {total} {what} ({100.0 * v / total:.1f} %)"
        elif isinstance(v, float) and e.get("samples"):
            v = f"{v:.6g}"
        parts.append(f"{k} {v}")
    return f"- **{e['event']}**: " + ", ".join(parts)
