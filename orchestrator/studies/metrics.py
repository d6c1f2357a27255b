"""Ride-comfort, handling and control-effort metrics of a run, and the ISO 2631-1 W_k weighting.

W_k (vertical whole-body vibration, ISO 2631-1:1997 Annex A) is the product of a band limitation (2nd-order
high-pass at f1 = 0.4 Hz and low-pass at f2 = 100 Hz, Q = 1/sqrt(2)), an acceleration-velocity transition
(f3 = f4 = 12.5 Hz, Q4 = 0.63) and an upward step (f5 = 2.37 Hz, Q5 = 0.91, f6 = 3.35 Hz, Q6 = 0.91):

    H_h = s^2/(s^2 + w1 s/Q1 + w1^2)        H_l = w2^2/(s^2 + w2 s/Q2 + w2^2)
    H_t = (s + w3) w4^2 / ((s^2 + w4 s/Q4 + w4^2) w3)
    H_s = (s^2 + w5 s/Q5 + w5^2) / (s^2 + w6 s/Q6 + w6^2)

The weighted RMS applies the filter to the recorded acceleration (bilinear transform at the recording rate).

With the run's physical limits (``metadata.json``'s ``limits``: ``limits.py``), the counts of recorded
samples beyond each (wheel lift-off, bump and rebound stop, bellow pressure low and high) and the extremes
of travel and pressure come too, reduced block by block like the maxima.

``METRICS`` says how every report shows a metric: its label, its unit and whether a reduction against the
passive car means anything; ``reduction`` and ``REDUCTION_RULE`` are the one sign convention of every table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

WK = {
    "f1": 0.4,
    "f2": 100.0,
    "Q1": 1 / math.sqrt(2),
    "Q2": 1 / math.sqrt(2),
    "f3": 12.5,
    "f4": 12.5,
    "Q4": 0.63,
    "f5": 2.37,
    "Q5": 0.91,
    "f6": 3.35,
    "Q6": 0.91,
}


#: every metric ``compute`` can return (sweeps may collect any of them)
NAMES = (
    "rms_acceleration",
    "rms_acceleration_after_2s",
    "wk_rms_acceleration",
    "wk_rms_acceleration_after_2s",
    "max_abs_rsd",
    "max_rtf",
    "rms_command",
    "max_abs_command",
    "rms_applied_voltage",
    "max_abs_applied_voltage",
    "settling_time",
    "ppf_violations",
    "guard_active",
    "ppf_violations_sampled",
    "samples",
    "duration",
    # with the run's limits (``compute(..., limits=...)``)
    "lift_off_samples",
    "bump_stop_samples",
    "rebound_stop_samples",
    "pressure_low_samples",
    "pressure_high_samples",
    "max_compression",
    "max_extension",
    "min_bellow_pressure",
    "max_bellow_pressure",
)


@dataclass(frozen=True)
class Metric:
    """How a report shows one metric."""

    label: str  #: what it is, for people
    short: str  #: its column title in a wide table
    unit: str  #: SI unit, ``-`` for a ratio, ``count`` for an event count
    #: lower is better (ride comfort, handling), so a reduction against the passive car is shown
    lower_is_better: bool = False


#: every metric a report shows: those of ``compute`` (``NAMES``) and the few ``compare`` adds
METRICS = {
    "rms_acceleration": Metric("RMS body acceleration", "RMS acc.", "m/s²", True),
    "rms_acceleration_after_2s": Metric(
        "RMS body acceleration after t = 2 s", "RMS acc. t>2 s", "m/s²", True
    ),
    "wk_rms_acceleration": Metric(
        "RMS body acceleration, ISO 2631-1 W_k weighted", "W_k RMS acc.", "m/s²", True
    ),
    "wk_rms_acceleration_after_2s": Metric(
        "RMS body acceleration, W_k weighted, after t = 2 s", "W_k RMS acc. t>2 s", "m/s²", True
    ),
    "max_abs_rsd": Metric("max abs relative suspension deflection (RSD)", "max abs RSD", "-", True),
    "max_abs_rsd_after_2s": Metric("max abs RSD after t = 2 s", "max abs RSD t>2 s", "-", True),
    "max_rtf": Metric("max abs relative tire force (RTF)", "max RTF", "-", True),
    "max_rtf_after_2s": Metric("max abs RTF after t = 2 s", "max RTF t>2 s", "-", True),
    "rms_command": Metric("RMS control command u", "RMS u", "V"),
    "max_abs_command": Metric("max abs control command u", "max abs u", "V"),
    "rms_applied_voltage": Metric("RMS voltage the valve applies", "RMS u applied", "V"),
    "max_abs_applied_voltage": Metric("max abs voltage the valve applies", "max abs u applied", "V"),
    "settling_time": Metric("settling time (abs z_s < 1 mm for good)", "abs z_s < 1 mm from", "s"),
    "ppf_violations": Metric("PPF bound broken", "PPF violations", "count"),
    "guard_active": Metric("theta_G guard active", "theta_G guard active", "count"),
    "ppf_violations_sampled": Metric("samples outside the PPF bounds", "samples outside PPF", "count"),
    "lift_off_samples": Metric("samples with the wheel lifted off (RTF >= 1)", "lift-off", "count"),
    "bump_stop_samples": Metric("samples compressed beyond the bump stop", "beyond bump stop", "count"),
    "rebound_stop_samples": Metric(
        "samples extended beyond the rebound stop", "beyond rebound stop", "count"
    ),
    "pressure_low_samples": Metric("samples with the bellow pressure below P_min", "P < P_min", "count"),
    "pressure_high_samples": Metric("samples with the bellow pressure above P_max", "P > P_max", "count"),
    "max_compression": Metric("max compression from ride height (z_u - z_s)", "max compression", "m"),
    "max_extension": Metric("max extension from ride height (z_s - z_u)", "max extension", "m"),
    "min_bellow_pressure": Metric("min absolute bellow pressure", "min P", "Pa"),
    "max_bellow_pressure": Metric("max absolute bellow pressure", "max P", "Pa"),
    "limit_events": Metric("physical limits reached (recorded samples)", "limits reached", "count"),
    "samples": Metric("recorded samples", "samples", "count"),
    "duration": Metric("recorded duration", "duration", "s"),
    "reduction_vs_passive": Metric(
        "reduction of RMS body acceleration vs passive", "reduction vs passive", "%"
    ),
}

#: the one sign convention of every report's table, stated in its header
REDUCTION_RULE = (
    "reduction vs passive [%] = 100 · (1 − value / passive value): positive means lower than the passive car, "
    "which is better for these metrics; negative means higher (worse)"
)


def reduction(value: float | None, passive: float | None) -> float | None:
    """``100 (1 - value / passive)`` [%]: positive where ``value`` is lower than the passive car's; None where
    either is missing or the passive value is zero (nothing to reduce)."""
    if value is None or not passive:
        return None
    return 100.0 * (1.0 - value / passive)


def wk_sections() -> list[tuple[list[float], list[float]]]:
    """The four analog sections ``(b, a)`` of W_k, each ``b_0 s^2 + b_1 s + b_2`` over ``a_0 s^2 + ...``."""
    w = {k: 2 * math.pi * v for k, v in WK.items() if k.startswith("f")}
    p = WK
    return [
        ([1.0, 0.0, 0.0], [1.0, w["f1"] / p["Q1"], w["f1"] ** 2]),
        ([0.0, 0.0, w["f2"] ** 2], [1.0, w["f2"] / p["Q2"], w["f2"] ** 2]),
        ([0.0, w["f4"] ** 2 / w["f3"], w["f4"] ** 2], [1.0, w["f4"] / p["Q4"], w["f4"] ** 2]),
        ([1.0, w["f5"] / p["Q5"], w["f5"] ** 2], [1.0, w["f6"] / p["Q6"], w["f6"] ** 2]),
    ]


def wk_gain(f) -> np.ndarray:
    """|W_k| at frequencies ``f`` [Hz]."""
    s = 2j * np.pi * np.atleast_1d(np.asarray(f, dtype=float))
    h = np.ones_like(s)
    for b, a in wk_sections():
        h = h * np.polyval(b, s) / np.polyval(a, s)
    return np.abs(h)


def _bilinear(b, a, fs: float) -> tuple[float, ...]:
    """One second-order section, ``s = 2 fs (1 - 1/z)/(1 + 1/z)``: ``(b0, b1, b2, a1, a2)`` with ``a0 = 1``."""
    k = 2.0 * fs
    kk = k * k
    num = (b[0] * kk + b[1] * k + b[2], 2.0 * (b[2] - b[0] * kk), b[0] * kk - b[1] * k + b[2])
    den = (a[0] * kk + a[1] * k + a[2], 2.0 * (a[2] - a[0] * kk), a[0] * kk - a[1] * k + a[2])
    return num[0] / den[0], num[1] / den[0], num[2] / den[0], den[1] / den[0], den[2] / den[0]


def wk_filter(acc: np.ndarray, fs: float) -> np.ndarray:
    """Acceleration weighted by W_k, sampled at ``fs`` [Hz]: the four sections, each bilinear-transformed,
    in cascade (direct form II transposed, from rest). Plain numpy and Python: ``scipy.signal`` alone
    costs a second to import, most of a short run's command. The recursion runs over Python floats a block
    of samples at a time (the same operations in the same order as over the whole signal at once), so that a
    long signal costs one array, not a list of Python floats."""
    y = np.array(acc, dtype=float)
    for b, a in wk_sections():
        b0, b1, b2, a1, a2 = (float(c) for c in _bilinear(b, a, fs))
        z1 = z2 = 0.0
        for start in range(0, y.size, _WK_BLOCK):
            seg = y[start : start + _WK_BLOCK].tolist()
            for i, x in enumerate(seg):
                out = b0 * x + z1
                z1 = b1 * x - a1 * out + z2
                z2 = b2 * x - a2 * out
                seg[i] = out
            y[start : start + _WK_BLOCK] = seg
    return y


#: samples ``wk_filter`` turns into Python floats at once
_WK_BLOCK = 1 << 16


def rms(x) -> float:
    x = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(x * x))) if x.size else float("nan")


#: ``settling_time``'s band on abs z_s [m]
SETTLE_BAND = 1e-3
#: how long a signal must stay inside the band before the run ends for a report to call it settled [s]: one
#: period of the paper's 1 Hz road; the Table 2 limit cycle passes through the band about every 0.5 s
SETTLE_HOLD = 1.0


def settling_time(t: np.ndarray, x: np.ndarray, band: float) -> float | None:
    """First time after which ``|x|`` stays below ``band`` to the end; None if it never settles.

    This is the last entry into the band, however late: a limit cycle that crosses zero 27 ms before the end
    of a 10 s run gives 9.973 s. Reports show ``settled`` instead, which asks for ``SETTLE_HOLD`` inside the
    band before the end; ``metrics.json`` keeps this value as it was.
    """
    outside = np.nonzero(np.abs(x) >= band)[0]
    if outside.size == 0:
        return float(t[0])
    last = outside[-1]
    return None if last + 1 >= len(t) else float(t[last + 1])


def settled(settling, end_time: float | None, hold: float = SETTLE_HOLD) -> float | None:
    """The settling time a report shows: ``settling`` (``settling_time``'s value) where the signal then stays
    inside the band for at least ``hold`` [s] before the run ends at ``end_time`` [s]; None ("never") where it
    never enters the band for good or enters it too late to show that it stays."""
    if settling is None or end_time is None or end_time - settling < hold:
        return None
    return settling


#: the signals ``compute`` reads
SIGNALS = (
    "time",
    "plant.zddot_s",
    "plant.RSD",
    "plant.RTF",
    "controller.u",
    "valve.u_applied",
    "plant.z_s",
    "controller.ppf_violations",
    "controller.guard_active",
    "controller.e1",
    "controller.ppf_lower",
    "controller.ppf_upper",
)
#: the metrics' signals whose whole array a metric needs (the RMS sums); the others reduce block by block
_WHOLE = ("plant.zddot_s", "controller.u", "valve.u_applied")
_MAX_ABS = (("plant.RSD", "max_abs_rsd"), ("plant.RTF", "max_rtf"), ("controller.u", "max_abs_command"),
            ("valve.u_applied", "max_abs_applied_voltage"))  # fmt: skip
_COUNTERS = (("controller.ppf_violations", "ppf_violations"), ("controller.guard_active", "guard_active"))


def compute(signals, *, transient: float = 2.0, settle_band: float = SETTLE_BAND, limits=None) -> dict:
    """Metrics of one run (None where the signal was not recorded or the run is empty). ``signals``: a dict
    of arrays, or a ``ResultsFile`` (engine/recorder.py), read a block of rows at a time. ``limits``: the
    run's physical limits (``metadata["limits"]``), whose counts and extremes then come too."""
    from ..engine.recorder import blocks

    stream = Stream(transient=transient, settle_band=settle_band, limits=limits)
    for block in blocks(signals, stream.names):
        stream.feed(block)
    return stream.result()


class Stream:
    """``compute``'s metrics of signals that come a block of rows at a time (``feed`` each, in order, then
    ``result``), bit for bit what ``compute`` gives of the whole arrays: the RMS of acceleration, command and
    applied voltage keep their whole signals (numpy's sum depends on the array), the maxima, counts, settling
    time and span reduce as they come. Each block is a dict ``{name: array}`` with the same names, ``"time"``
    among them. ``samples``, ``first_time`` and ``last_time`` say what has come so far. With ``limits``
    (``metadata["limits"]``) a ``limits.Counter`` counts the physical limits too; ``names``: the signals
    to feed."""

    def __init__(self, *, transient: float = 2.0, settle_band: float = SETTLE_BAND, limits=None):
        from .limits import Counter

        self.transient, self.settle_band = transient, settle_band
        self._limits = Counter(limits) if limits else None
        self.names = tuple(dict.fromkeys(SIGNALS + (self._limits.names if self._limits else ())))
        self.samples = 0
        self.first_time = self.last_time = None  #: numpy scalars, as the arrays hold them
        self._second_time = None
        self._names: set = set()
        self._whole: dict = {n: [] for n in _WHOLE}
        self._after: list = []
        self._max: dict = {n: [] for n, _ in _MAX_ABS}
        self._last: dict = {}
        self._sampled = 0
        self._ever_outside = self._pending = False
        self._settle = None

    def feed(self, block: dict) -> None:
        t = block["time"]
        if not len(t):
            return
        self._names |= set(block)
        if self.first_time is None:
            self.first_time = t[0]
        if self._second_time is None and self.samples + len(t) > 1:
            self._second_time = t[1 - self.samples]
        self.samples += len(t)
        self.last_time = t[-1]
        self._after.append(t >= self.transient)
        for n in _WHOLE:
            if n in block:
                self._whole[n].append(block[n])
        for n, _ in _MAX_ABS:
            if n in block:
                self._max[n].append(np.max(np.abs(block[n])))
        zs = block.get("plant.z_s")
        if zs is not None:
            if self._pending:  # the sample after the last one outside the band
                self._settle, self._pending = t[0], False
            outside = np.nonzero(np.abs(zs) >= self.settle_band)[0]
            if outside.size:
                self._ever_outside = True
                last = outside[-1]
                self._pending = last + 1 >= len(t)
                self._settle = None if self._pending else t[last + 1]
        for n, _ in _COUNTERS:
            if n in block:
                self._last[n] = block[n][-1]
        e1, lo, hi = (
            block.get("controller.e1"),
            block.get("controller.ppf_lower"),
            block.get("controller.ppf_upper"),
        )
        if e1 is not None and lo is not None and hi is not None:
            self._sampled += int(np.count_nonzero((e1 <= lo) | (e1 >= hi)))
        if self._limits is not None:
            self._limits.feed(block)

    def _array(self, parts: list) -> np.ndarray:
        return parts[0] if len(parts) == 1 else np.concatenate(parts)

    def result(self) -> dict:
        if not self.samples:
            return {"samples": 0}
        out, has = {}, self._names.__contains__
        after = self._array(self._after)
        if has("plant.zddot_s"):
            acc = self._array(self._whole["plant.zddot_s"])
            out["rms_acceleration"] = rms(acc)
            out["rms_acceleration_after_2s"] = rms(acc[after])
            fs = 1.0 / (self._second_time - self.first_time) if self.samples > 1 else float("nan")
            if self.samples > 16 and fs >= 2 * 80.0:
                weighted = wk_filter(acc, fs)
                out["wk_rms_acceleration"] = rms(weighted)
                out["wk_rms_acceleration_after_2s"] = rms(weighted[after])
                del weighted
            del acc
        for n, key in _MAX_ABS[:2]:
            if has(n):
                out[key] = float(np.max(np.array(self._max[n])))
        for n, rms_key, max_key in (("controller.u", "rms_command", "max_abs_command"),
                                    ("valve.u_applied", "rms_applied_voltage", "max_abs_applied_voltage")):  # fmt: skip
            if has(n):
                out[rms_key] = rms(self._array(self._whole[n]))
                out[max_key] = float(np.max(np.array(self._max[n])))
        if has("plant.z_s"):
            if not self._ever_outside:
                out["settling_time"] = float(self.first_time)
            else:
                out["settling_time"] = None if self._pending else float(self._settle)
        for n, key in _COUNTERS:
            if has(n):
                out[key] = int(self._last[n])
        if has("controller.e1") and has("controller.ppf_lower") and has("controller.ppf_upper"):
            out["ppf_violations_sampled"] = self._sampled
        if self._limits is not None:
            out.update(self._limits.metrics())
        out["samples"] = int(self.samples)
        out["duration"] = float(self.last_time - self.first_time)
        return out
