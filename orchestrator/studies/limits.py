"""Physical limits of the quarter car, read from a run's recorded outputs as typed events: the wheel leaves
the road, the suspension travels beyond its bump or rebound stop, the bellow pressure leaves its range.

The model's equations know none of these limits (a linear tire pulls on the road, the travel has no end
stop, the bellow takes any pressure), so a run that crosses one is not wrong numerically but describes a car
that cannot exist. Each limit is counted over the recorded samples:

    wheel_lift_off          RTF >= 1: the tire force F_t/((m_s + m_u) g) takes the whole static load, the
                            wheel's load on the road is zero or less (the linear tire would pull on it)
    bump_stop_exceeded      z_s - z_u < -bump_stop: compressed beyond the bump stop
    rebound_stop_exceeded   z_s - z_u > rebound_stop: extended beyond the rebound stop
    bellow_pressure_low     P < P_min: the bellow below ambient (the valve exhausts to P_atm, no lower)
    bellow_pressure_high    P > P_max: the bellow above the supply (the valve fills to P_s, no higher)

Settings, a scenario's ``[limits]`` table (``strict`` is the engine's): ``bump_stop`` and ``rebound_stop``
[m], travel from the ride height to each stop, default the plant's stroke ``z_M`` (0.04 m, which also
normalises RSD, so a stop is RSD = -1 or +1); ``P_min`` and ``P_max`` [Pa], default the plant's ``P_atm``
and the valve's supply ``P_s`` (101325 Pa and 20 bar); ``inf`` switches a limit off. They are warnings;
``strict = true`` (or ``pneucosim run --strict``) makes them faults that fail the run.

They are study-level settings, not plant parameters: the FMUs' equations do not use them (a parameter that
changes nothing would sit in every model description and C layout), they judge recorded results the same way
for the co-simulation and the monolithic reference, and their defaults follow the scenario's effective
``z_M``, ``P_atm`` and ``P_s``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from types import SimpleNamespace

import numpy as np

from ...fmus.models.plant import PlantParams
from ...fmus.models.valve import ValveParams
from ..engine.recorder import blocks

#: (event, metrics.json key of its count, what it is) of every limit, in the order reports list them
KINDS = (
    ("wheel_lift_off", "lift_off_samples", "the wheel's load on the road at or below zero (RTF >= 1)"),
    ("bump_stop_exceeded", "bump_stop_samples", "compressed beyond the bump stop"),
    ("rebound_stop_exceeded", "rebound_stop_samples", "extended beyond the rebound stop"),
    ("bellow_pressure_low", "pressure_low_samples", "bellow pressure below P_min"),
    ("bellow_pressure_high", "pressure_high_samples", "bellow pressure above P_max"),
)
EVENTS = tuple(k[0] for k in KINDS)
COUNT_KEYS = tuple(k[1] for k in KINDS)
#: short names of the events for a table cell
SHORT = {
    "wheel_lift_off": "lift-off",
    "bump_stop_exceeded": "bump stop",
    "rebound_stop_exceeded": "rebound stop",
    "bellow_pressure_low": "P low",
    "bellow_pressure_high": "P high",
}
#: the extremes the counts come with (metrics.json keys)
EXTREMES = ("max_compression", "max_extension", "min_bellow_pressure", "max_bellow_pressure")
#: the keys of a scenario's [limits] table this module reads (``strict`` is the engine's)
SETTINGS = ("bump_stop", "rebound_stop", "P_min", "P_max")
#: the model whose instance the limits are of, and the one whose supply pressure is P_max's default
PLANT_MODEL, VALVE_MODEL = "PneumaticQuarterCar", "ProportionalValve"


@dataclass(frozen=True)
class Limits:
    """The effective limits of one plant instance (``metadata.json``'s ``limits``)."""

    instance: str
    z_M: float  #: the plant's stroke [m] (RSD = (z_s - z_u)/z_M, for a run that records RSD only)
    bump_stop: float  #: [m], travel from ride height, compression
    rebound_stop: float  #: [m], travel from ride height, extension
    P_min: float  #: [Pa]
    P_max: float  #: [Pa]
    strict: bool = False

    def as_dict(self) -> dict:
        return {k: (None if isinstance(v, float) and math.isinf(v) else v) for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, d: dict | None) -> Limits | None:
        """``as_dict``'s inverse (None -> inf: a limit switched off); None for no limits."""
        if not d:
            return None
        values = {k: d.get(k) for k in cls.__dataclass_fields__}
        for k in SETTINGS:
            values[k] = math.inf if values[k] is None else float(values[k])
        values["strict"] = bool(values["strict"])
        return cls(**values)


def problems(user: dict) -> list[str]:
    """What is wrong with a scenario's ``[limits]`` table (``strict`` is checked by the engine)."""
    out = []
    for k, v in user.items():
        if k == "strict":
            continue
        if k not in SETTINGS:
            out.append(f"limits.{k}: unknown key (allowed: {', '.join(SETTINGS + ('strict',))})")
        elif isinstance(v, bool) or not isinstance(v, (int, float)) or math.isnan(v) or not v > 0:
            out.append(f"limits.{k} = {v!r}: must be a number > 0 (inf: no limit)")
    lo, hi = user.get("P_min"), user.get("P_max")
    if not out and lo is not None and hi is not None and not lo < hi:
        out.append(f"limits.P_min = {lo!r}: must be below limits.P_max = {hi!r}")
    return out


def settings(user: dict, models: dict, params: dict) -> tuple[dict, list[str]]:
    """``(limits, problems)``: the effective limits of the system's plant (``Limits.as_dict``; ``{}`` where
    the system has no PneumaticQuarterCar) from the scenario's ``[limits]`` over the defaults of the
    effective ``z_M``, ``P_atm`` and the valve's ``P_s``. ``models``: instance -> model name; ``params``:
    instance -> effective parameters, as the schema typed them (it validates them: not again here)."""
    found = problems(user)
    plants = [i for i, m in models.items() if m == PLANT_MODEL]
    if not plants:
        named = [k for k in user if k != "strict"]
        return {}, found or [f"limits.{k}: the system has no {PLANT_MODEL} to limit" for k in named]
    if found:
        return {}, found
    valves = [i for i, m in models.items() if m == VALVE_MODEL]
    pp = _effective(PlantParams, params.get(plants[0], {}))
    vp = _effective(ValveParams, params.get(valves[0], {}) if len(valves) == 1 else {})
    return of(user, pp, vp, plants[0]).as_dict(), []


def _effective(cls, values: dict):
    """The fields of ``cls`` (a parameter dataclass) that the limits read: its defaults under ``values``."""
    return SimpleNamespace(**{f.name: values.get(f.name, f.default) for f in fields(cls)})


def of(user: dict, pp, vp, instance: str) -> Limits:
    """The limits of plant ``pp`` (PlantParams) fed by valve ``vp`` (ValveParams) under ``user``'s settings."""
    get = lambda k, default: float(user.get(k, default))  # noqa: E731
    return Limits(
        instance=instance,
        z_M=pp.z_M,
        bump_stop=get("bump_stop", pp.z_M),
        rebound_stop=get("rebound_stop", pp.z_M),
        P_min=get("P_min", pp.P_atm),
        P_max=get("P_max", vp.P_s),
        strict=bool(user.get("strict", False)),
    )


class Counter:
    """The limits' counts over recorded samples that come a block of rows at a time (``feed`` each, in
    order, then ``events`` or ``metrics``). A block is ``{name: array}`` with ``"time"`` among the names."""

    def __init__(self, limits: Limits | dict):
        self.limits = limits if isinstance(limits, Limits) else Limits.from_dict(limits)
        inst = self.limits.instance
        self.names = ("time", *(f"{inst}.{v}" for v in ("z_s", "z_u", "RSD", "RTF", "P")))
        self.samples = 0
        self._seen: set = set()
        self._count = dict.fromkeys(EVENTS, 0)
        self._first: dict = {}
        self._last: dict = {}
        self._peak: dict = {}
        self._extreme: dict = {}

    def _signal(self, block: dict, name: str):
        return block.get(f"{self.limits.instance}.{name}")

    def _travel(self, block: dict):
        """``z_s - z_u`` [m]: from the displacements where recorded, else from RSD."""
        zs, zu = self._signal(block, "z_s"), self._signal(block, "z_u")
        if zs is not None and zu is not None:
            return zs - zu
        rsd = self._signal(block, "RSD")
        return None if rsd is None else rsd * self.limits.z_M

    def feed(self, block: dict) -> None:
        t = block.get("time")
        if t is None or not len(t):
            return
        self.samples += len(t)
        lim = self.limits
        travel, rtf, p = self._travel(block), self._signal(block, "RTF"), self._signal(block, "P")
        checks = []
        if rtf is not None:
            checks.append(("wheel_lift_off", rtf >= 1.0, rtf, max))
        if travel is not None:
            checks += [("bump_stop_exceeded", travel < -lim.bump_stop, -travel, max),
                       ("rebound_stop_exceeded", travel > lim.rebound_stop, travel, max)]  # fmt: skip
            self._extreme_of("max_compression", float(np.max(-travel)), max)
            self._extreme_of("max_extension", float(np.max(travel)), max)
        if p is not None:
            checks += [("bellow_pressure_low", p < lim.P_min, p, min),
                       ("bellow_pressure_high", p > lim.P_max, p, max)]  # fmt: skip
            self._extreme_of("min_bellow_pressure", float(np.min(p)), min)
            self._extreme_of("max_bellow_pressure", float(np.max(p)), max)
        for event, hit, value, worst in checks:
            self._seen.add(event)
            n = int(np.count_nonzero(hit))
            if not n:
                continue
            idx = np.flatnonzero(hit)
            self._count[event] += n
            self._first.setdefault(event, float(t[idx[0]]))
            self._last[event] = float(t[idx[-1]])
            peak = float(worst(value[idx]))
            self._peak[event] = worst(self._peak.get(event, peak), peak)

    def _extreme_of(self, key: str, value: float, worst) -> None:
        self._extreme[key] = worst(self._extreme.get(key, value), value)

    def metrics(self) -> dict:
        """The counts (of the limits whose signal was recorded) and the extremes, by their metrics.json keys."""
        out = {key: self._count[e] for e, key, _ in KINDS if e in self._seen}
        out.update(self._extreme)
        return out

    def events(self) -> list[dict]:
        """Each limit reached, typed like the controller's events: instance, first and last time, count of
        recorded samples (and of all of them), the worst value and the limit; ``severity`` is "warning"
        (the engine makes it "fault" under ``strict``)."""
        lim, out = self.limits, []
        limit = {"wheel_lift_off": (1.0, "-", "RTF"), "bump_stop_exceeded": (lim.bump_stop, "m", "compression"),
                 "rebound_stop_exceeded": (lim.rebound_stop, "m", "extension"),
                 "bellow_pressure_low": (lim.P_min, "Pa", "P"), "bellow_pressure_high": (lim.P_max, "Pa", "P")}  # fmt: skip
        for event, _, what in KINDS:
            if not self._count[event]:
                continue
            value, unit, quantity = limit[event]
            out.append(
                {
                    "event": event,
                    "instance": lim.instance,
                    "first_time": self._first[event],
                    "last_time": self._last[event],
                    "count": self._count[event],
                    "samples": self.samples,
                    "peak": self._peak[event],
                    "limit": value,
                    "unit": unit,
                    "severity": "warning",
                    "note": f"recorded samples {what} (worst {quantity} {self._peak[event]:.4g} {unit}, "
                    f"limit {value:.4g} {unit})",
                }
            )
        return out


def events(signals, limits: dict) -> list[dict]:
    """The limit events of recorded ``signals`` (a dict or a ``ResultsFile``: one pass, a block of rows at a
    time); none without limits."""
    if not limits:
        return []
    counter = Counter(limits)
    for block in blocks(signals, counter.names):
        counter.feed(block)
    return counter.events()


def cell(m: dict) -> str:
    """The limit events of a run's metrics in a table cell: "none", or each with its count and fraction of
    the recorded samples; "—" where nothing was counted."""
    counts = [(e, m.get(key)) for e, key, _ in KINDS]
    if all(v is None for _, v in counts):
        return "—"
    n = m.get("samples") or 0
    hits = [f"{SHORT[e]} {v} ({100.0 * v / n:.1f} %)" if n else f"{SHORT[e]} {v}" for e, v in counts if v]
    return "; ".join(hits) or "none"
