"""The paper's claims beside what pneucosim measures (``claims``: a table of ``pneucosim compare``'s
Markdown), and the names every comparison gives the controller variants (``LABELS``)."""

from __future__ import annotations

from . import metrics

#: the paper's five (its claims are about these)
PAPER_VARIANTS = ("passive", "backstepping", "back_cfc", "back_ppf", "proposed")
LABELS = {
    "passive": "Passive",
    "backstepping": "Backstepping",
    "back_cfc": "Back-CFC",
    "back_ppf": "Back-PPF",
    "proposed": "Proposed (Table 2)",
    "tuned": "Proposed (tuned)",
    "lqr": "LQR (full state)",
    "lqr_tuned": "LQR (tuned weights)",
}


def tuned_key(variant: str) -> str:
    """The row of a tuned controller of ``variant``: ``tuned`` for the proposed one, ``<variant>_tuned``
    for a baseline (``lqr_tuned``)."""
    return "tuned" if variant == "proposed" else f"{variant}_tuned"


def claims(result: dict) -> str:
    """The paper's claims next to what pneucosim measures (only where the paper's five variants ran)."""
    cols = [result["variants"]] + ([result["reference"]] if result.get("reference") else [])
    if not all(v in r for r in cols for v in PAPER_VARIANTS):
        return ""
    texts = [_claims(r) for r in cols]
    head = f"| claim | paper | pneucosim co-simulation ({result['algorithm']}, h = {result['step']:g} s) |"
    sep = "|---|---|---|"
    if len(texts) > 1:
        head += " pneucosim monolithic reference |"
        sep += "---|"
    lines = [
        "The paper's claims beside pneucosim's; a reduction vs passive [%] is positive where the RMS body "
        "acceleration is lower than the passive car's (better), the paper's as pneucosim's.",
        "",
        head,
        sep,
    ]
    for i, (a, b, _) in enumerate(texts[0]):
        lines.append(f"| {a} | {b} | " + " | ".join(t[i][2] for t in texts) + " |")
    return "\n".join(lines)


#: the paper's RMS body acceleration reduction, proposed vs passive [%] (its "70.6 % lower")
PAPER_REDUCTION = 70.6


def vs_passive(red: float) -> str:
    """A reduction vs passive [%] in the tables' convention, and what it means in words."""
    text = f"{red:+.1f} %"
    if round(red, 1) == 0:
        return f"{text} (as passive)"
    return f"{text} ({'lower' if red > 0 else 'higher'} than passive)"


def _claims(r: dict) -> list:
    p = r["proposed"]
    by_acc = sorted(PAPER_VARIANTS, key=lambda v: r[v]["rms_acceleration"])
    by_u = sorted([v for v in PAPER_VARIANTS if v != "passive"], key=lambda v: r[v]["rms_command"])
    settle = metrics.settled(p.get("settling_time"), p.get("end_time"))
    rows = [
        (
            "RMS body acceleration, proposed vs passive: reduction [%]",
            vs_passive(PAPER_REDUCTION),
            f"{vs_passive(p['reduction_vs_passive'])}: "
            f"{p['rms_acceleration']:.3f} vs {r['passive']['rms_acceleration']:.3f} m/s²",
        ),
        (
            "convergence of z_s",
            "to zero by t ≈ 2.0 s",
            f"abs z_s < 1 mm for good (for at least {metrics.SETTLE_HOLD:g} s before the end of the run): "
            + (f"from t = {settle:.2f} s" if settle is not None else "never"),
        ),
        (
            "RSD < 1 (proposed)",
            "yes",
            f"max abs RSD {p['max_abs_rsd']:.2f} (t = 0: z_s(0)/z_M = 1.25), "
            f"{p.get('max_abs_rsd_after_2s', float('nan')):.2f} after 2 s",
        ),
        ("RTF < 1 (proposed)", "yes", f"max RTF {p['max_rtf']:.2f}"),
        ("smallest control voltage", "proposed", " < ".join(LABELS[v] for v in by_u) + " (RMS command)"),
        ("ranking by RMS acceleration", "proposed best", " < ".join(LABELS[v] for v in by_acc)),
        ("PPF bounds kept (proposed)", "yes", f"{p.get('ppf_violations_sampled', 0)} samples outside"),
    ]
    return rows[:1] + _yardsticks(r) + rows[1:]


def _yardsticks(r: dict) -> list:
    """The rows of the tuned controllers and the LQR, where they ran: what the proposed controller is measured
    against beside the paper's claims."""
    p, out = r["proposed"], []
    if "lqr" in r:
        q = r["lqr"]
        best = min(("proposed", "tuned"), key=lambda v: r.get(v, p)["rms_acceleration"])
        out.append(
            (
                "RMS body acceleration, full-state LQR (linear, this valve inverted) vs passive: reduction [%]",
                "—",
                f"{vs_passive(q['reduction_vs_passive'])}: {q['rms_acceleration']:.3f} m/s²; "
                f"{LABELS[best]} at {r[best]['rms_acceleration'] / q['rms_acceleration']:.2f}× the LQR's",
            ),
        )
    if "lqr_tuned" in r:
        q = r["lqr_tuned"]
        out.append(
            (
                "RMS body acceleration, full-state LQR **tuned** (`pneucosim tune`, its design weights) vs "
                "passive: reduction [%]",
                "—",
                f"{vs_passive(q['reduction_vs_passive'])}: {q['rms_acceleration']:.3f} m/s²"
                + (f"; Proposed (tuned) at {r['tuned']['rms_acceleration'] / q['rms_acceleration']:.2f}× its RMS"
                   if "tuned" in r else ""),
            ),
        )  # fmt: skip
    if "tuned" in r:
        t = r["tuned"]
        out.append(
            (
                "RMS body acceleration, proposed **tuned** (`pneucosim tune`) vs passive: reduction [%]",
                "—",
                f"{vs_passive(t['reduction_vs_passive'])}: {t['rms_acceleration']:.3f} m/s²",
            ),
        )
    return out[::-1]  # the tuned proposed controller first, then the tuned LQR, then the LQR
