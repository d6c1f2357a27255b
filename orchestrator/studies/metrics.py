"""Ride-comfort, handling and control-effort metrics of a run: ``compute`` of whole signals, ``Stream`` of
signals that come a block of rows at a time, bit for bit the same. The W_k weighted RMS is that of
``wk_weighting.py``; how a report shows each metric is ``metric_labels.py``'s.

With the run's physical limits (``metadata.json``'s ``limits``: ``limits.py``), the counts of recorded
samples beyond each (wheel lift-off, bump and rebound stop, bellow pressure low and high) and the extremes
of travel and pressure come too, reduced block by block like the maxima.
"""

from __future__ import annotations

import numpy as np

from ..engine.recorder import blocks
from .limits import Counter
from .wk_weighting import wk_filter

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
