"""Figures like the paper's Figs. 3-7: one PNG per quantity with every run overlaid, each line decimated to
what a figure shows (``decimated``), and matplotlib, imported only when a figure is drawn (``pyplot``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..engine.recorder import ResultsFile, blocks


def pyplot():
    """matplotlib, imported when a figure is drawn (half a second: a run's report needs it only there)."""
    import matplotlib  # lazy: half a second, and only a figure needs it

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazy: after the Agg backend is chosen

    return plt


#: (file stem, title, signal, y label, scale)
FIGURES = (
    ("displacement", "Sprung mass displacement (Fig. 3)", "plant.z_s", "z_s [m]", 1.0),
    ("acceleration", "Sprung mass acceleration (Fig. 4)", "plant.zddot_s", "zddot_s [m/s^2]", 1.0),
    ("rsd", "Relative suspension deflection (Fig. 5)", "plant.RSD", "RSD [-]", 1.0),
    ("rtf", "Relative tire force (Fig. 6)", "plant.RTF", "RTF [-]", 1.0),
    ("voltage", "Control signal (Fig. 7)", "controller.u", "u [V]", 1.0),
)


#: the signals the figures draw
FIGURE_SIGNALS = tuple(f[2] for f in FIGURES) + (
    "controller.ppf_upper",
    "controller.ppf_lower",
    "valve.u_applied",
)
#: a line of more samples is drawn from ``DECIMATE_BUCKETS`` buckets, each its min and max (so the peaks
#: stay): a figure 880 pixels wide shows no more, and a long run's figures cost what a short run's do
MAX_POINTS = 4000
DECIMATE_BUCKETS = MAX_POINTS // 2


def decimated(signals, names=FIGURE_SIGNALS, buckets: int = DECIMATE_BUCKETS) -> dict:
    """``{name: (t, y)}`` of those ``names`` that ``signals`` (a dict or a ``ResultsFile``) has: the samples
    as they are where there are at most ``2 buckets``, else each bucket's minimum and maximum in the order
    they came (NaN kept: it is its bucket's extreme). Reads a ``ResultsFile`` once, a block of rows at a
    time."""
    names = [n for n in names if n in signals and n != "time"]
    if not names:
        return {}
    rows = signals.rows if isinstance(signals, ResultsFile) else len(signals["time"])
    if rows is None:
        rows = len(signals["time"])
    if rows <= 2 * buckets:
        cols = blocks(signals, ["time", *names], rows=max(rows, 1))
        block = next(cols, None) or {n: np.zeros(0) for n in ["time", *names]}
        return {n: (block["time"], block[n]) for n in names}
    size = -(-rows // buckets)  # samples per bucket
    parts = {n: ([], []) for n in names}
    carry: dict = {}
    for block in blocks(signals, ["time", *names]):
        block = {n: np.concatenate([carry[n], v]) for n, v in block.items()} if carry else block
        whole = len(block["time"]) // size * size
        _min_max(block, names, whole, size, parts)
        carry = {n: v[whole:] for n, v in block.items()}
    if carry and len(carry["time"]):
        _min_max(carry, names, len(carry["time"]), len(carry["time"]), parts)
    return {n: (np.concatenate(ts), np.concatenate(ys)) for n, (ts, ys) in parts.items()}


def _min_max(block: dict, names, whole: int, size: int, parts: dict) -> None:
    """Append each bucket's min and max (by time order) of ``block[:whole]`` (``whole // size`` buckets)."""
    if not whole:
        return
    base = np.arange(0, whole, size)[:, None]
    for n in names:
        y = block[n][:whole].reshape(-1, size)
        lo, hi = np.argmin(y, axis=1)[:, None], np.argmax(y, axis=1)[:, None]
        idx = (base + np.sort(np.hstack([lo, hi]), axis=1)).ravel()
        parts[n][0].append(block["time"][idx])
        parts[n][1].append(block[n][idx])


def figures(runs: dict, out_dir: Path, *, bounds: dict | None = None, prefix: str = "") -> list[Path]:
    """One PNG per quantity with every run of ``runs`` (label -> signals: a dict or a ``ResultsFile``)
    overlaid, each line decimated (``decimated``); returns the files."""
    plt = pyplot()
    out_dir = Path(out_dir)
    lines = {label: decimated(sig) for label, sig in runs.items()}
    bound_lines = {k: decimated(v) for k, v in bounds.items()} if bounds else lines
    files = []
    for stem, title, name, ylabel, scale in FIGURES:
        fig, ax = plt.subplots(figsize=(8, 3.6))
        for label, sig in lines.items():
            if name in sig and len(sig[name][0]):
                ax.plot(sig[name][0], sig[name][1] * scale, label=label, lw=1.0)
        if stem == "displacement":
            for sig in bound_lines.values():
                if "controller.ppf_upper" in sig and sig["controller.ppf_upper"][1].any():
                    ax.plot(*sig["controller.ppf_upper"], "k--", lw=0.8, label="PPF bounds")
                    ax.plot(*sig["controller.ppf_lower"], "k--", lw=0.8)
                    break
        if stem == "voltage":
            for sig in lines.values():
                if "valve.u_applied" in sig and len(lines) == 1:
                    ax.plot(*sig["valve.u_applied"], lw=0.8, label="applied (after valve)")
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
