"""Ride-comfort, handling and control-effort metrics of a run, and the ISO 2631-1 W_k weighting.

W_k (vertical whole-body vibration, ISO 2631-1:1997 Annex A) is the product of a band limitation (2nd-order
high-pass at f1 = 0.4 Hz and low-pass at f2 = 100 Hz, Q = 1/sqrt(2)), an acceleration-velocity transition
(f3 = f4 = 12.5 Hz, Q4 = 0.63) and an upward step (f5 = 2.37 Hz, Q5 = 0.91, f6 = 3.35 Hz, Q6 = 0.91):

    H_h = s^2/(s^2 + w1 s/Q1 + w1^2)        H_l = w2^2/(s^2 + w2 s/Q2 + w2^2)
    H_t = (s + w3) w4^2 / ((s^2 + w4 s/Q4 + w4^2) w3)
    H_s = (s^2 + w5 s/Q5 + w5^2) / (s^2 + w6 s/Q6 + w6^2)

The weighted RMS applies the filter to the recorded acceleration (bilinear transform at the recording rate).
"""

from __future__ import annotations

import math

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
)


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
    costs a second to import, most of a short run's command."""
    y = [float(v) for v in np.asarray(acc, dtype=float)]
    for b, a in wk_sections():
        b0, b1, b2, a1, a2 = _bilinear(b, a, fs)
        z1 = z2 = 0.0
        for i, x in enumerate(y):
            out = b0 * x + z1
            z1 = b1 * x - a1 * out + z2
            z2 = b2 * x - a2 * out
            y[i] = out
    return np.array(y)


def rms(x) -> float:
    x = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(x * x))) if x.size else float("nan")


def settling_time(t: np.ndarray, x: np.ndarray, band: float) -> float | None:
    """First time after which ``|x|`` stays below ``band`` to the end; None if it never settles."""
    outside = np.nonzero(np.abs(x) >= band)[0]
    if outside.size == 0:
        return float(t[0])
    last = outside[-1]
    return None if last + 1 >= len(t) else float(t[last + 1])


def compute(signals: dict, *, transient: float = 2.0, settle_band: float = 1e-3) -> dict:
    """Metrics of one run (None where the signal was not recorded or the run is empty)."""
    t = signals["time"]
    out = {}
    get = signals.get
    acc, rsd, rtf, u = get("plant.zddot_s"), get("plant.RSD"), get("plant.RTF"), get("controller.u")
    ua, zs = get("valve.u_applied"), get("plant.z_s")
    if t.size == 0:
        return {"samples": 0}
    after = t >= transient
    if acc is not None:
        out["rms_acceleration"] = rms(acc)
        out["rms_acceleration_after_2s"] = rms(acc[after])
        fs = 1.0 / (t[1] - t[0]) if t.size > 1 else float("nan")
        if t.size > 16 and fs >= 2 * 80.0:
            out["wk_rms_acceleration"] = rms(wk_filter(acc, fs))
            out["wk_rms_acceleration_after_2s"] = rms(wk_filter(acc, fs)[after])
    if rsd is not None:
        out["max_abs_rsd"] = float(np.max(np.abs(rsd)))
    if rtf is not None:
        out["max_rtf"] = float(np.max(np.abs(rtf)))
    if u is not None:
        out["rms_command"] = rms(u)
        out["max_abs_command"] = float(np.max(np.abs(u)))
    if ua is not None:
        out["rms_applied_voltage"] = rms(ua)
        out["max_abs_applied_voltage"] = float(np.max(np.abs(ua)))
    if zs is not None:
        out["settling_time"] = settling_time(t, zs, settle_band)
    for name, key in (
        ("controller.ppf_violations", "ppf_violations"),
        ("controller.guard_active", "guard_active"),
    ):
        if name in signals:
            out[key] = int(signals[name][-1])
    e1, lo, hi = get("controller.e1"), get("controller.ppf_lower"), get("controller.ppf_upper")
    if e1 is not None and lo is not None and hi is not None:
        out["ppf_violations_sampled"] = int(np.count_nonzero((e1 <= lo) | (e1 >= hi)))
    out["samples"] = int(t.size)
    out["duration"] = float(t[-1] - t[0])
    return out
