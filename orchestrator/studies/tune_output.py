"""What ``pneucosim tune`` writes beside its log: ``convergence.png`` (every candidate's score and the best so
far) and ``tuned.toml`` (the base scenario with the best values)."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

from ..engine import toml_file
from .paper_figures import pyplot
from .tune import Tuning
from .tune_design import fmu_values, is_design_weight
from .tune_score import FAILED


def convergence_plot(history: list[dict], path: Path, *, road_set: bool = False) -> Path:
    plt = pyplot()
    scores = [r["score"] if r.get("score") is not None else FAILED for r in history]
    best, b = [], math.inf
    for s in scores:
        b = min(b, s)
        best.append(b)
    fig, ax = plt.subplots(figsize=(7, 3.6))
    ax.semilogy(
        range(1, len(scores) + 1), [min(s, FAILED) for s in scores], ".", ms=3, alpha=0.4, label="candidate"
    )
    ax.semilogy(range(1, len(best) + 1), best, "-", lw=1.5, label="best so far")
    ax.set_xlabel("evaluation")
    ax.set_ylabel(
        "score (mean RMS acc. / passive + penalties)"
        if road_set
        else "robust score (worst RMS acc. + penalties)"
    )
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} as TOML")


def _toml_tables(data: dict, prefix: str = "") -> list[str]:
    lines = [f"{k} = {_toml_value(v)}" for k, v in data.items() if not isinstance(v, dict)]
    for k, v in data.items():
        if isinstance(v, dict):
            name = f"{prefix}{k}"
            sub = _toml_tables(v, name + ".")
            if any(not isinstance(x, dict) for x in v.values()):
                lines += ["", f"[{name}]"]
            lines += sub
    return lines


def write_scenario(t: Tuning, values: dict, path: Path, *, score: float) -> Path:
    """The base scenario with the tuned values, as a scenario file at ``path`` (its system path rewritten
    relative to ``path``)."""
    data = toml_file.read(t.base, "scenario file")
    system = (Path(t.base).parent / data["system"]).resolve()
    data["system"] = os.path.relpath(system, Path(path).resolve().parent)
    bound = data.setdefault("parameters", {}).setdefault(t.component, {})
    bound.update(fmu_values(values, bound))
    described = data.get("description", t.base.stem)
    tag = "tuned by pneucosim tune"  # once, where the base is itself a tuned scenario
    data["description"] = described if described.endswith(tag) else f"{described}; {tag}"
    head = [
        f"# {Path(t.base).name} with {', '.join(values)} tuned by `pneucosim tune` (robust score {score:.4g}:",
        "# worst RMS body acceleration of co-simulation at h and h/4 and the reference, plus penalties)"
        if not t.cases
        else f"# the mean over the base and {len(t.cases)} road cases of the RMS body acceleration over the passive car's, plus penalties)",
    ]
    weights = {k: v for k, v in values.items() if is_design_weight(k)}
    if weights:  # the gains above are the Riccati design of these weights (controller/lqr.py)
        head.append("# the LQR's gains lqr_k1..6 designed from the weights " + ", ".join(
            f"{k[4:]} = {v!r}" for k, v in weights.items()))  # fmt: skip
    Path(path).write_text("\n".join(head + _toml_tables(data)) + "\n")
    return Path(path)
