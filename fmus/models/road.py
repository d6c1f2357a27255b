"""Road profiles seen by the tire: the paper's sine, a cosine bump, and ISO 8608 random roads.

Each profile gives ``z_r(t)`` [m] and ``zdot_r(t)`` [m/s]. ISO 8608 roads are a sum of harmonics with the
class's displacement PSD ``G_d(n) = G_d(n0) * (n/n0)**-2`` (n0 = 0.1 cycle/m), amplitudes
``sqrt(2*G_d(n_i)*dn)``, spatial frequencies jittered inside equal bins and random phases drawn from a
seeded generator, so a seed gives the same road on every machine. The profile starts at ``z_r(0) = 0``.

Same bits on every CPU: the harmonics are evaluated one by one with the C library's ``cos`` and ``sin``
and summed in index order (``_iso_sum`` here, ``pnc_road_iso`` in ``fmus/numerics/native/kernels.c``), never with a
numpy dot product or array ufunc: those go through OpenBLAS kernels and SIMD variants that numpy picks by
CPU at run time, and round differently on another machine.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..numerics import native
from ..numerics.validation import ParameterError, check_fields, param, require

KINDS = ("sine", "bump", "iso8608", "flat")
#: ISO 8608 class -> geometric mean of G_d(n0) [m^3]
ISO8608_GD0 = {c: 16e-6 * 4**i for i, c in enumerate("ABCDEFGH")}
ISO8608_N0 = 0.1  #: reference spatial frequency [cycle/m]


@dataclass(frozen=True)
class RoadParams:
    """Road profile parameters. SI units; the vehicle speed is in m/s (20 km/h = 5.5556 m/s)."""

    kind: str = param("sine", '"sine", "bump", "iso8608" or "flat"')
    amplitude: float = param(0.02, "sine amplitude [m]")
    frequency: float = param(1.0, "sine frequency [Hz]")
    bump_height: float = param(0.05, "cosine bump height [m]")
    bump_length: float = param(2.0, "cosine bump length along the road [m]")
    bump_start: float = param(0.5, "time at which the tire reaches the bump [s]")
    speed: float = param(16.6667, "vehicle speed for bump and ISO 8608 roads [m/s]")
    iso_class: str = param("B", "ISO 8608 road class A..H")
    seed: int = param(8608, "seed of the random phases of an ISO 8608 road")
    n_harmonics: int = param(2000, "number of harmonics of an ISO 8608 road")
    n_min: float = param(0.011, "lowest spatial frequency of an ISO 8608 road [cycle/m]")
    n_max: float = param(2.83, "highest spatial frequency of an ISO 8608 road [cycle/m]")

    #: field -> rule (validation.check_fields), read by the C layout generator too (fmus/wrappers/layout.py)
    RULES: ClassVar[dict] = {
        "kind": ("choice", KINDS),
        "amplitude": ("finite",),
        "frequency": ("nonneg",),
        "bump_height": ("finite",),
        "bump_length": ("pos",),
        "bump_start": ("nonneg",),
        "speed": ("pos",),
        "iso_class": ("choice", tuple(ISO8608_GD0)),
        "seed": ("range", 0, 2**63 - 1),
        "n_harmonics": ("range", 1, 100000),
        "n_min": ("pos",),
        "n_max": ("pos",),
    }

    def __post_init__(self):
        check_fields(self, self.RULES)
        problems = []
        require(
            problems,
            self.n_max > self.n_min,
            f"RoadParams.n_max = {self.n_max!r}: must exceed n_min = {self.n_min!r}",
        )
        require(
            problems,
            float(self.seed).is_integer() and float(self.n_harmonics).is_integer(),
            f"RoadParams.seed = {self.seed!r}, n_harmonics = {self.n_harmonics!r}: must be integers",
        )
        if problems:
            raise ParameterError(problems)


def iso8608_psd(n, iso_class: str):
    """ISO 8608 displacement PSD ``G_d(n)`` [m^3] of a class at spatial frequency ``n`` [cycle/m]."""
    return ISO8608_GD0[iso_class] * (np.asarray(n, dtype=float) / ISO8608_N0) ** -2.0


def _iso_sum(coef, arg_w, arg_phase, t: float, fn=math.cos) -> float:
    """``sum coef_i fn(w_i t + phase_i)``, added one term at a time in index order from 0.0, with the C
    library's ``fn``: the same bits on any CPU. C twin: ``pnc_road_iso`` (cos: its first sum, sin: its second).

    The products and sums of arrays are numpy's, elementwise, each rounded once (no fused multiply-add);
    ``np.add.accumulate`` adds strictly in order. Not numpy's ``cos`` of an array (SIMD variants chosen by
    CPU) nor a dot product (BLAS, likewise): the module docstring says why."""
    arg = arg_w * t + arg_phase
    terms = np.empty(len(arg) + 1)
    terms[0] = 0.0
    terms[1:] = coef * np.fromiter(map(fn, arg.tolist()), float, len(arg))
    return float(np.add.accumulate(terms)[-1])


class Road:
    """A road profile, ready to evaluate; ISO 8608 harmonics are drawn once, here.

    Parameters
    ----------
    p : RoadParams
    """

    def __init__(self, p: RoadParams):
        self.p = p
        if p.kind == "iso8608":
            # scalar arithmetic on purpose (module docstring): numpy's array power and cos are CPU-dispatched
            rng = np.random.Generator(np.random.PCG64(int(p.seed)))
            n = int(p.n_harmonics)
            dn = (p.n_max - p.n_min) / n
            jitter = rng.uniform(0.0, 1.0, n).tolist()
            freqs = [p.n_min + (i + jitter[i]) * dn for i in range(n)]
            gd0 = ISO8608_GD0[p.iso_class]
            self._amp = [math.sqrt(2.0 * (gd0 * (f / ISO8608_N0) ** -2.0) * dn) for f in freqs]
            self._phase = rng.uniform(0.0, 2.0 * math.pi, n).tolist()
            self._omega = [2.0 * math.pi * f * p.speed for f in freqs]  # temporal angular frequency [rad/s]
            self._amp_omega = [a * w for a, w in zip(self._amp, self._omega)]
            self._amp, self._amp_omega, self._omega, self._phase = (
                np.array(v) for v in (self._amp, self._amp_omega, self._omega, self._phase)
            )
            self._offset = _iso_sum(self._amp, np.zeros(n), self._phase, 0.0)
            #: the packed coefficients as the kernel takes them (``pnc_road_iso``)
            self.iso_packed = native.doubles(
                np.concatenate(
                    ([float(n), self._offset], self._amp, self._amp_omega, self._omega, self._phase)
                )
            )
            self._native_z = native.doubles([0.0, 0.0])

    def __call__(self, t: float) -> tuple[float, float]:
        """``(z_r, zdot_r)`` at time ``t`` [s]."""
        p = self.p
        if p.kind == "sine":
            w = 2.0 * math.pi * p.frequency
            return p.amplitude * math.sin(w * t), p.amplitude * w * math.cos(w * t)
        if p.kind == "bump":
            s = p.speed * (t - p.bump_start)
            if s <= 0.0 or s >= p.bump_length:
                return 0.0, 0.0
            k = 2.0 * math.pi / p.bump_length
            return 0.5 * p.bump_height * (
                1.0 - math.cos(k * s)
            ), 0.5 * p.bump_height * k * p.speed * math.sin(k * s)
        if p.kind == "iso8608":
            lib = native.library()
            if lib is not None:
                z = self._native_z
                lib.pnc_road_iso(self.iso_packed, t, z)
                return z[0], z[1]
            z = _iso_sum(self._amp, self._omega, self._phase, t) - self._offset
            return z, -_iso_sum(self._amp_omega, self._omega, self._phase, t, math.sin)
        return 0.0, 0.0
