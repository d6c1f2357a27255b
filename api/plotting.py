"""Figures of one result or several overlaid: ``plot``."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

from .results import Result

if TYPE_CHECKING:
    from matplotlib.figure import Figure

#: signal -> axis label (SI units, as the FMUs declare them)
LABELS = {
    "plant.z_s": "body displacement z_s [m]",
    "plant.zddot_s": "body acceleration [m/s²]",
    "plant.RSD": "relative suspension deflection [-]",
    "plant.RTF": "relative tire force [-]",
    "plant.P": "bellow pressure [Pa]",
    "controller.u": "command u [V]",
    "valve.u_applied": "applied voltage [V]",
    "road.z_r": "road height z_r [m]",
}
DEFAULT = ("plant.z_s", "plant.zddot_s", "plant.RSD", "controller.u")


def plot(
    results: Result | Sequence[Result] | Mapping[str, Result],
    signals: str | Sequence[str] = DEFAULT,
    *,
    labels: Sequence[str] | None = None,
    figsize: tuple[float, float] | None = None,
) -> Figure:
    """One axis per signal against time, every result overlaid.

    Parameters
    ----------
    results : Result, list of Result or dict of str to Result
        What to draw; a dict's keys (or ``labels``) name the lines, else each result's name.
    signals : sequence of str
        Recorded ``component.variable`` names (default: body displacement and acceleration, relative
        suspension deflection, command). A signal a result did not record is left out of its axis.
    labels : list of str, optional
        Line labels, one per result.
    figsize : tuple, optional
        matplotlib's figure size [in] (default 8 wide, 2.4 per axis).

    Returns
    -------
    matplotlib.figure.Figure
        ``fig.savefig("runs.png")`` writes it; in a notebook it is shown.
    """
    import matplotlib.pyplot as plt  # lazy: pyplot (about 0.4 s) loads only when a figure is drawn

    if isinstance(results, Result):
        results = [results]
    if isinstance(results, dict):
        labels, results = list(results), list(results.values())
    results = list(results)
    labels = list(labels) if labels is not None else [r.name for r in results]
    if len(labels) != len(results):
        raise ValueError(f"plot: {len(labels)} labels for {len(results)} results")
    signals = [signals] if isinstance(signals, str) else list(signals)
    recorded = {s for r in results for s in r.signals}
    missing = [s for s in signals if s not in recorded]
    if missing:
        raise KeyError(f"plot: {', '.join(missing)} not recorded by any result")
    fig, axes = plt.subplots(len(signals), 1, sharex=True, squeeze=False,
                             figsize=figsize or (8, 2.4 * len(signals)))  # fmt: skip
    for ax, name in zip(axes[:, 0], signals):
        for r, label in zip(results, labels):
            if name in r.signals:
                ax.plot(r.signals["time"], r.signals[name], lw=1.0, label=label)
        ax.set_ylabel(LABELS.get(name, name), fontsize=8)
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(fontsize=8, loc="upper right")
    axes[-1, 0].set_xlabel("t [s]")
    fig.tight_layout()
    return fig
