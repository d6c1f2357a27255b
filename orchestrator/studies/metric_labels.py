"""How every report shows a metric (``METRICS``: its label, its unit and whether a reduction against the
passive car means anything), and ``reduction`` and ``REDUCTION_RULE``, the one sign convention of every
table."""

from __future__ import annotations

from dataclasses import dataclass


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
