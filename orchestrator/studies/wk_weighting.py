"""The ISO 2631-1 W_k weighting of vertical whole-body vibration (ISO 2631-1:1997 Annex A).

W_k is the product of a band limitation (2nd-order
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
