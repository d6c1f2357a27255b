"""Figures like the paper's Figs. 3-7 and a Markdown report of a run or of a comparison."""

from __future__ import annotations

from pathlib import Path


def pyplot():
    """matplotlib, imported when a figure is drawn (half a second: a run's report needs it only there)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


#: (file stem, title, signal, y label, scale)
FIGURES = (
    ("displacement", "Sprung mass displacement (Fig. 3)", "plant.z_s", "z_s [m]", 1.0),
    ("acceleration", "Sprung mass acceleration (Fig. 4)", "plant.zddot_s", "zddot_s [m/s^2]", 1.0),
    ("rsd", "Relative suspension deflection (Fig. 5)", "plant.RSD", "RSD [-]", 1.0),
    ("rtf", "Relative tire force (Fig. 6)", "plant.RTF", "RTF [-]", 1.0),
    ("voltage", "Control signal (Fig. 7)", "controller.u", "u [V]", 1.0),
)


def figures(runs: dict, out_dir: Path, *, bounds: dict | None = None, prefix: str = "") -> list[Path]:
    """One PNG per quantity with every run of ``runs`` (label -> signals) overlaid; returns the files."""
    plt = pyplot()
    out_dir = Path(out_dir)
    files = []
    for stem, title, name, ylabel, scale in FIGURES:
        fig, ax = plt.subplots(figsize=(8, 3.6))
        for label, sig in runs.items():
            if name in sig and len(sig["time"]):
                ax.plot(sig["time"], sig[name] * scale, label=label, lw=1.0)
        if stem == "displacement":
            for sig in (bounds or runs).values():
                if "controller.ppf_upper" in sig and sig["controller.ppf_upper"].any():
                    ax.plot(sig["time"], sig["controller.ppf_upper"], "k--", lw=0.8, label="PPF bounds")
                    ax.plot(sig["time"], sig["controller.ppf_lower"], "k--", lw=0.8)
                    break
        if stem == "voltage":
            for sig in runs.values():
                if "valve.u_applied" in sig and len(runs) == 1:
                    ax.plot(sig["time"], sig["valve.u_applied"], lw=0.8, label="applied (after valve)")
        if stem == "voltage":  # commands reach thousands of volts while the valve applies at most u_L = 10 V
            ax.set_yscale("symlog", linthresh=10.0)
        ax.set_title(title)
        ax.set_xlabel("t [s]")
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8, loc="upper right")
        fig.tight_layout()
        path = out_dir / f"{prefix}{stem}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        files.append(path)
    return files


def _fmt(v) -> str:
    if v is None:
        return "never"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def run_report(result, metrics: dict, out_dir: Path) -> Path:
    """``report.md`` with the run's metrics and its five figures."""
    out_dir = Path(out_dir)
    files = figures({result.scenario.name: result.signals}, out_dir)
    meta = result.metadata
    lines = [f"# {result.scenario.name}", "", result.scenario.description or "", ""]
    if not result.complete:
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
    lines += [
        f"{how}; wall time {meta['run']['wall_time']:.2f} s.",
        "",
        "| metric | value |",
        "|---|---|",
    ]
    lines += [f"| {k} | {_fmt(v)} |" for k, v in metrics.items() if k != "events"]
    if meta.get("events"):
        lines += ["", "Events:", ""] + [
            f"- **{e['event']}**: "
            + ", ".join(f"{k} {v}" for k, v in e.items() if k not in ("event", "detail"))
            for e in meta["events"]
        ]
    lines.append("")
    for f in files:
        lines += [f"![{f.stem}]({f.name})", ""]
    path = out_dir / "report.md"
    path.write_text("\n".join(lines))
    return path
