"""What the adaptation and the start contribute, measured: the tables of docs/tuning.md.

    python -m pneucosim.orchestrator.studies.adaptation        # from the repository root: rewrite the blocks

**Adaptation** (``measure``). A shipped scenario is co-simulated as shipped (``live``) and with the adaptive
laws (59), (71), (72) changed through their gains, over ``HORIZONS`` (the 10 s figures are the first 10 s of
the 30 s run: a fixed-step master gives the same samples):

- ``frozen``: ``omega2 = omega3 = omegaG = 0``, every weight held at its start (``theta_2 = theta_3 = 0``,
  ``theta_G = g3_nominal``). For ``theta_2, theta_3`` this removes the learning term only: they start at 0,
  where their leakage has nothing to act on. For ``theta_G`` it removes learning **and** leakage.
- ``theta23 frozen``: ``omega2 = omega3 = 0`` alone (the learning of ``f2``, ``f3`` removed, ``theta_G`` live).
- ``thetaG frozen``: ``omegaG = 0`` alone (``theta_G`` held at ``g3_nominal``: no learning, no leakage).
- ``thetaG no leakage``: ``varsigmaG = 0`` (``xi_G``): the learning term of (72) alone.

No parameter removes ``theta_G``'s learning term and keeps its leakage (``omega_G`` multiplies both). With
the learning term gone, (72) is ``theta_G' = -omega_G xi_G theta_G``: every entry decays as
``exp(-omega_G xi_G t)``, so ``|theta_G|`` would be exactly ``|theta_G(0)| exp(-omega_G xi_G t)``. The live
run's largest distance from that curve, relative to ``|theta_G(0)|`` (``leakage_deviation``), bounds what
the learning term did to ``theta_G``.

The guard ``ghat = max(theta_G^T S_G, guard_fraction g3_nominal)`` is counted by the controller per RK4
sub-step (``guard_active_time``): the active fraction is that time over the horizon, and it first comes on at
the first sample whose counter is non-zero (as the run's events say).

**Start** (``start``). The plant alone, from the paper scenario's initial state on its road and mass, with the
spool voltage held: at ``u_L`` (the valve's largest flow ``q_as u_L``, the limit of ``sat`` for a command
without bound), at ``sat(DZ(u_L))`` (the flow the valve gives at the command ``u_L``) and at 0 (valve shut,
for comparison: the body then stops on the spring and the lifted air alone). ``t0`` is when the
body acceleration first reaches zero; ``cost`` = ``sqrt(∫_0^t0 a² dt / T)`` with ``T`` the scenario's stop
time: the RMS over the run that the fall at the start alone contributes, counted as if the acceleration were zero
afterwards: a figure for scale, not a bound proven for every controller. Integrated with ``solve_ivp``
(DOP853, tight tolerances) and an event at ``a = 0``.
"""

from __future__ import annotations

import copy
import functools
import math
import re
import sys
from pathlib import Path

import numpy as np

from ...fmus.models import plant, valve
from . import closed_loop, cosim, doc_tables

ROOT = Path(__file__).resolve().parents[2]
PAGE = "docs/tuning.md"
#: row label -> (scenario, the scenario whose controller parameters it runs with, None: its own)
SCENARIOS = {
    "paper-sine-tuned": ("paper-sine-tuned", None),
    "paper-sine": ("paper-sine", None),
    "iso8608-b-60kmh": ("iso8608-b-60kmh", None),
    "iso8608-b-60kmh, tuned gains": ("iso8608-b-60kmh", "paper-sine-tuned"),
}
HORIZONS = (10.0, 30.0)
#: label -> controller parameter changes
VARIANTS = {
    "live": {},
    "frozen": {"omega2": 0.0, "omega3": 0.0, "omegaG": 0.0},
    "theta23 frozen": {"omega2": 0.0, "omega3": 0.0},
    "thetaG frozen": {"omegaG": 0.0},
    "thetaG no leakage": {"varsigmaG": 0.0},
}
RECORD = (
    "plant.zddot_s",
    "controller.thetaG_norm",
    "controller.guard_active",
    "controller.guard_active_time",
)


def _scenario(name: str, root: Path = ROOT):
    return cosim.load(root / "scenarios" / f"{name}.toml")


def _run(sc, changes: dict, stop_time: float):
    params = {k: dict(v) for k, v in sc.parameters.items()}
    params.setdefault("controller", {}).update(changes)
    s = sc.with_changes(parameters=params, record=RECORD, stop_time=stop_time)
    r = cosim.simulate(s)
    if not r.complete:
        raise RuntimeError(f"{sc.description}: {changes} stopped: {r.error}")
    return r.signals


def _rms(x) -> float:
    x = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(x * x)))


def _gains(sc):
    return closed_loop.build(sc).g


def measure(name: str, root: Path = ROOT, horizons=HORIZONS, gains: str | None = None) -> dict:
    """``_measure``, kept for the process (the runs take minutes; the page and its quotes read the same)."""
    return copy.deepcopy(_measure(name, Path(root), tuple(horizons), gains))


@functools.cache
def _measure(name: str, root: Path, horizons: tuple, gains: str | None) -> dict:
    """The adaptation study of scenario ``name``: ``{horizon: {...}}`` with, per horizon, ``rms`` (variant
    label -> RMS body acceleration [m/s²]), ``moved`` (label -> max ||theta_G|(t)/|theta_G(0)| - 1|),
    ``leakage_deviation`` (live, max ||theta_G|(t) - |theta_G(0)| e^(-omega_G xi_G t)| / |theta_G(0)|),
    ``guard_fraction`` (label -> guard time over the horizon), ``guard_on`` (label -> first time on [s] or
    None) and ``guard_after_on`` (label -> the guard's fraction from its first time on to the horizon).
    ``gains``: another shipped scenario whose controller parameters replace ``name``'s."""
    sc = _scenario(name, root)
    if gains is not None:
        params = {**sc.parameters, "controller": dict(_scenario(gains, root).parameters["controller"])}
        sc = sc.with_changes(parameters=params)
    g = _gains(sc)
    longest = max(horizons)
    runs = {label: _run(sc, ch, sc.start_time + longest) for label, ch in VARIANTS.items()}
    out = {}
    for horizon in horizons:
        row = {"rms": {}, "moved": {}, "guard_fraction": {}, "guard_on": {}, "guard_after_on": {}}
        for label, s in runs.items():
            t = s["time"] - sc.start_time
            keep = t <= horizon + 1e-9
            t = t[keep]
            th = s["controller.thetaG_norm"][keep]
            count, active = s["controller.guard_active"][keep], s["controller.guard_active_time"][keep]
            row["rms"][label] = _rms(s["plant.zddot_s"][keep])
            row["moved"][label] = float(np.max(np.abs(th / th[0] - 1.0)))
            row["guard_fraction"][label] = float(active[-1]) / horizon
            on = np.flatnonzero(count > 0)
            first = float(t[on[0]]) if on.size else None
            row["guard_on"][label] = first
            row["guard_after_on"][label] = (
                float(active[-1] - active[on[0]]) / (horizon - first) if on.size and horizon > first else None
            )
            if label == "live":
                decay = th[0] * np.exp(-g.omegaG * g.varsigmaG * t)
                row["leakage_deviation"] = float(np.max(np.abs(th - decay)) / th[0])
        out[horizon] = row
    return out


def start(name: str = "paper-sine", root: Path = ROOT) -> dict:
    """The start of scenario ``name`` with the valve held: ``{label: {...}}`` for ``"full flow"`` (spool at
    ``u_L``), ``"at u_L"`` (spool at ``sat(DZ(u_L))``) and ``"valve shut"``, each with ``voltage`` [V], ``flow`` (at t = 0)
    [kg/s], ``a0`` [m/s²], ``t0`` (the body acceleration first zero) [s], ``integral`` (∫_0^t0 a² dt
    [m²/s³]) and ``cost`` (``sqrt(integral / T)``, T the scenario's stop time) [m/s²]."""
    from scipy.integrate import solve_ivp  # lazy: scipy.integrate only for the start study

    sc = _scenario(name, root)
    loop = closed_loop.build(sc)
    pp, vp, road = loop.pp, loop.vp, loop.road
    x0 = plant.initial_state(pp)
    T = sc.stop_time - sc.start_time
    out = {}
    for label, v in (
        ("full flow", vp.u_L),
        ("at u_L", valve.applied_voltage(vp.u_L, vp)),
        ("valve shut", 0.0),
    ):

        def accel(t, x, v=v):
            z_r, zdot_r = road(t)
            return plant.outputs(t, x[:5], (valve.mass_flow(v, x[4], vp), z_r, zdot_r), pp)[5]

        def rhs(t, x, v=v):
            z_r, zdot_r = road(t)
            dx = plant.rhs(t, x[:5], (valve.mass_flow(v, x[4], vp), z_r, zdot_r), pp)
            return [*dx, accel(t, x) ** 2]

        def zero(t, x):
            return accel(t, x)

        zero.terminal, zero.direction = True, 1.0
        t_start = sc.start_time
        sol = solve_ivp(rhs, (t_start, t_start + 1.0), [*x0, 0.0], method="DOP853", rtol=1e-11,
                        atol=[1e-12, 1e-11, 1e-12, 1e-11, 1e-4, 1e-14], events=zero, max_step=1e-4)  # fmt: skip
        if not sol.t_events[0].size:
            raise RuntimeError(f"{name}: the body acceleration does not reach zero within 1 s at {v} V")
        integral = float(sol.y_events[0][0][5])
        out[label] = {
            "voltage": float(v),
            "flow": valve.mass_flow(v, x0[4], vp),
            "a0": accel(t_start, [*x0, 0.0]),
            "t0": float(sol.t_events[0][0]) - t_start,
            "integral": integral,
            "cost": math.sqrt(integral / T),
        }
    return out


# --- the tables ---------------------------------------------------------------------------------------------


def _pct(x: float) -> str:
    return f"{100.0 * x:.2f} %" if x < 10.0 else f"{100.0 * x:.1e} %".replace("e+", "e")


def _delta(x: float, live: float) -> str:
    return f"{x:.4f} ({100.0 * (x / live - 1.0):+.1f} %)".replace("-", "−")


def rms_table(studies: dict) -> str:
    """scenario -> ``measure`` result: the RMS body acceleration of each variant, as a Markdown table."""
    lines = [
        "| scenario | horizon | live | all frozen | `theta_2, theta_3` frozen | `theta_G` frozen "
        "| `theta_G` without leakage |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, study in studies.items():
        for horizon, r in study.items():
            live = r["rms"]["live"]
            cells = [
                _delta(r["rms"][k], live)
                for k in ("frozen", "theta23 frozen", "thetaG frozen", "thetaG no leakage")
            ]
            lines.append(f"| {name} | {horizon:g} s | {live:.4f} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def theta_table(studies: dict) -> str:
    """scenario -> ``measure`` result: ``|theta_G|`` against pure leakage and the guard, as a Markdown table."""
    lines = [
        "| scenario | horizon | `abs theta_G` moved, live | live from pure leakage | moved without leakage "
        "| guard active, live | guard first on | guard active after that |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, study in studies.items():
        for horizon, r in study.items():
            on, after = r["guard_on"]["live"], r["guard_after_on"]["live"]
            lines.append(
                f"| {name} | {horizon:g} s | {_pct(r['moved']['live'])} | {_pct(r['leakage_deviation'])} "
                f"| {_pct(r['moved']['thetaG no leakage'])} | {_pct(r['guard_fraction']['live'])} "
                f"| {'—' if on is None else f'{on:.3f} s'} | {'—' if after is None else _pct(after)} |"
            )
    return "\n".join(lines)


def start_table(result: dict) -> str:
    """``start`` result, as a Markdown table."""
    lines = [
        "| spool voltage | flow at t = 0 | a(0) | a first zero | ∫a² dt to then | RMS over 10 s, start alone |",
        "|---|---|---|---|---|---|",
    ]
    for label, r in result.items():
        lines.append(
            f"| {r['voltage']:.2f} V ({label}) | {r['flow']:.3f} kg/s | {r['a0']:.2f} m/s² "
            f"| {1e3 * r['t0']:.1f} ms | {r['integral']:.4f} m²/s³ | {r['cost']:.3f} m/s² |".replace("-", "−")
        )
    return "\n".join(lines)


def tables(root: Path = ROOT) -> dict[str, str]:
    """Every block of ``PAGE``, measured now: block name -> table."""
    studies = {label: measure(n, root, gains=g) for label, (n, g) in SCENARIOS.items()}
    return {
        "adaptation-rms": rms_table(studies),
        "adaptation-theta": theta_table(studies),
        "start-cost": start_table(start("paper-sine", root)),
    }


def block(name: str) -> re.Pattern:
    return doc_tables.block(name, prefix="")


def render(text: str, tables: dict[str, str]) -> str:
    """``text`` with each block of ``tables`` (name -> table) replaced."""
    return doc_tables.render(text, tables, prefix="")


def main(argv=None) -> int:
    root = Path.cwd()
    page = root / PAGE
    text = page.read_text()
    new = render(text, tables(root))
    if new != text:
        page.write_text(new)
    print(f"{PAGE}: {'updated' if new != text else 'current'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
