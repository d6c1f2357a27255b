"""Regression of the co-simulation against the monolithic reference: error vs communication step.

For each step ``h`` the scenario is co-simulated (its algorithm, zero-order hold) and compared with one
reference solution on the common output grid (the largest step). Reported per variable: max and RMS error,
and the observed convergence order between successive steps, ``log(e_i/e_{i+1}) / log(h_i/h_{i+1})``.
Its defaults come of the scenario's ``[regress]`` section (``regress_section.py``, ``settings``).
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from ..engine.scenario import Scenario
from ..engine.stop_signals import checkpoint
from . import cosim, reference
from .paper_figures import pyplot
from .regress_section import Settings, settings  # noqa: F401 (this module's interface: its [regress] section)

VARIABLES = ("plant.z_s", "plant.zddot_s", "plant.P", "controller.u")


def regress(
    scenario: Scenario,
    steps,
    *,
    variables=VARIABLES,
    tolerances: reference.Tolerances | None = None,
    progress=None,
) -> dict:
    """Run the reference once and the co-simulation at every step; return the error table."""
    tolerances = tolerances or reference.Tolerances()
    steps = sorted(steps, reverse=True)
    grid = steps[0]
    # (step and interval change together: every Scenario is valid, so no half-changed one may exist)
    base = scenario.with_changes(output_interval=grid, step=grid, record=tuple(variables))
    t0 = time.perf_counter()
    ref = reference.simulate(base, tolerances=tolerances)
    ref_wall = time.perf_counter() - t0
    rows = []
    for h in steps:
        t0 = time.perf_counter()
        run = cosim.simulate(base.with_changes(step=h))
        checkpoint()
        wall = time.perf_counter() - t0
        row = {"step": h, "wall_time": wall, "complete": run.complete, "error_message": run.error}
        n = min(len(run.signals["time"]), len(ref.signals["time"]))
        for v in variables:
            e = run.signals[v][:n] - ref.signals[v][:n]
            row[v] = {"max": float(np.max(np.abs(e))), "rms": float(np.sqrt(np.mean(e * e)))}
        rows.append(row)
        if progress:
            progress(h)
    for prev, row in zip(rows, rows[1:]):
        for v in variables:
            a, b = prev[v]["max"], row[v]["max"]
            row[v]["order"] = (
                math.log(a / b) / math.log(prev["step"] / row["step"]) if a > 0 and b > 0 else None
            )
    return {
        "scenario": scenario.name,
        "horizon": [scenario.start_time, scenario.stop_time],
        "algorithm": scenario.algorithm,
        "variables": list(variables),
        "reference": {
            "method": tolerances.method,
            "rtol": tolerances.rtol,
            "wall_time": ref_wall,
            "rhs_calls": ref.metadata["reference"]["rhs_calls"],
            "complete": ref.complete,
        },
        "rows": rows,
    }


def table(result: dict, *, wall: bool = True) -> str:
    """The error table as Markdown (without the wall-time column: what a page generates and a test checks,
    the same on every machine)."""
    vs = result["variables"]
    head = (
        "| step [s] | "
        + " | ".join(f"{v} max / rms / order" for v in vs)
        + (" | wall [s] |" if wall else " |")
    )
    lines = [head, "|" + "---|" * (len(vs) + 1 + wall)]
    for row in result["rows"]:
        cells = []
        for v in vs:
            d = row[v]
            order = d.get("order")
            cells.append(f"{d['max']:.3g} / {d['rms']:.3g} / {'—' if order is None else f'{order:.2f}'}")
        lines.append(
            f"| {row['step']:g} | " + " | ".join(cells) + (f" | {row['wall_time']:.2f} |" if wall else " |")
        )
    return "\n".join(lines)


def violations(result: dict, thresholds: dict) -> list[str]:
    """Errors beyond the thresholds at the smallest step (``"component.variable" -> max abs error``)."""
    last = result["rows"][-1]
    out = []
    for v, limit in thresholds.items():
        if v in last and last[v]["max"] > limit:
            out.append(f"{v}: max error {last[v]['max']:.3g} > threshold {limit:g} at h = {last['step']:g} s")
    return out


def plot(result: dict, path: Path) -> Path:
    plt = pyplot()

    hs = np.array([r["step"] for r in result["rows"]])
    fig, ax = plt.subplots(figsize=(6, 4))
    for v in result["variables"]:
        e = np.array([r[v]["max"] for r in result["rows"]])
        if e[0] > 0 and np.all(e > 0):  # a variable the run never moved (passive command) has no curve
            ax.loglog(hs, e / e[0], "o-", label=v)
    ax.loglog(hs, hs / hs[0], "k--", lw=0.8, label="order 1")
    ax.loglog(hs, (hs / hs[0]) ** 2, "k:", lw=0.8, label="order 2")
    ax.set_xlabel("communication step h [s]")
    ax.set_ylabel("max error / max error at largest h")
    ax.set_title(f"{result['scenario']}: co-simulation vs reference")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write(result: dict, out_dir: Path) -> list[Path]:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "regress.json").write_text(json.dumps(result, indent=2) + "\n")
    (out_dir / "regress.md").write_text(
        f"# {result['scenario']}: regression\n\n{table(result)}\n\n![error vs step](regress.png)\n"
    )
    return [out_dir / "regress.json", out_dir / "regress.md", plot(result, out_dir / "regress.png")]


#: tolerances of the adaptive step in the methods comparison
ADAPTIVE_RTOLS = (1.0, 1e-1, 1e-2)


def methods(scenario: Scenario, steps, *, variable: str = "plant.z_s", tolerances=None) -> dict:
    """Error vs wall time of fixed-step ZOH, fixed-step linear extrapolation and the adaptive step (Jacobi),
    against one reference, on the grid of the largest step."""
    tolerances = tolerances or reference.Tolerances()
    steps = sorted(steps, reverse=True)
    grid = steps[0]
    base = scenario.with_changes(output_interval=grid, step=grid, record=(variable,), algorithm="jacobi")
    ref = reference.simulate(base, tolerances=tolerances).signals[variable]
    rows = []

    def measure(label, setting, sc):
        t0 = time.perf_counter()
        run = cosim.simulate(sc)
        checkpoint()
        wall = time.perf_counter() - t0
        n = min(len(ref), len(run.signals[variable]))
        e = run.signals[variable][:n] - ref[:n]
        row = {
            "method": label,
            "setting": setting,
            "max_error": float(np.max(np.abs(e))),
            "rms_error": float(np.sqrt(np.mean(e * e))),
            "wall_time": wall,
            "complete": run.complete,
        }
        if "adaptive" in run.metadata:
            row.update({k: run.metadata["adaptive"][k] for k in ("accepted", "rejected")})
        else:
            row["accepted"], row["rejected"] = sc.n_steps, 0
        rows.append(row)

    for ext in ("zoh", "linear"):
        for h in steps:
            measure(f"fixed {ext}", f"h = {h:g} s", base.with_changes(step=h, extrapolation=ext))
    for rtol in ADAPTIVE_RTOLS:
        ad = {
            **base.adaptive,
            "rtol": rtol,
            "atol": rtol * 1e-3,
            "h_max": grid,
            "h_min": min(1e-5, steps[-1]),
        }
        measure(
            "adaptive linear",
            f"rtol = {rtol:g}",
            base.with_changes(algorithm="adaptive", extrapolation="linear", step=steps[-1], adaptive=ad),
        )
    return {
        "scenario": scenario.name,
        "variable": variable,
        "horizon": [scenario.start_time, scenario.stop_time],
        "rows": rows,
    }


def methods_table(result: dict, *, wall: bool = True) -> str:
    """The coupling methods as Markdown; ``wall=False`` leaves the wall time out (see ``table``)."""
    lines = [
        f"| method | setting | max error of {result['variable']} [m] | rms error [m] | steps (rejected) |"
        + (" wall [s] |" if wall else ""),
        "|---|---|---|---|---|" + ("---|" if wall else ""),
    ]
    for r in result["rows"]:
        lines.append(
            f"| {r['method']} | {r['setting']} | {r['max_error']:.3g} | {r['rms_error']:.3g} | "
            f"{r['accepted']} ({r['rejected']}) |" + (f" {r['wall_time']:.2f} |" if wall else "")
        )
    return "\n".join(lines)
