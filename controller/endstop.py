"""The end-stop supervisor: the last word on every variant's command, near the bump and rebound stops.

A controller that holds the body still lets the suspension take the road: on a bump higher than the stroke
it vents the bellow while the wheel rises and drives the suspension onto its bump stop, where the passive
car, whose spring lifts the body, stays clear of it (docs/tuning.md, "The paper road against the bump
stop"). The supervisor predicts the travel ``endstop_horizon`` ahead from the measured travel and its rate,
and where the prediction passes a stop's threshold it overrides the command toward the side that opens the
stop again::

    c = z_u - z_s                      (compression from ride height; -c is extension)
    p = c + endstop_horizon * max(dc/dt, 0)
    p > endstop_bump:    u = min(max(u, 0) + endstop_gain * (p - endstop_bump), u_L)      (fill, never vent)
    p' = -c + endstop_horizon * max(-dc/dt, 0)
    p' > endstop_rebound: u = max(min(u, 0) - endstop_gain * (p' - endstop_rebound), -u_L)  (vent, never fill)

A threshold of 0 turns its side off (the default: the command is the variant's own, to the bit). The
supervisor reads the wheel's position and velocity (``y[2]``, ``y[3]``), a suspension-travel sensor, also
for the proposed controller, whose law reads ``z_s`` only; it has no state, and the variant's own states
move as without it (the law does not learn that its command was overridden).

The compiled kernels repeat it as the static ``endstop`` (fmus/numerics/native/kernels_controller.c), where
they give the command (``pnc_controller_continuous``, ``pnc_controller_outputs``, the reference's loop).
"""

from __future__ import annotations

from .params import ControllerGains


def supervise(u: float, y, g: ControllerGains) -> float:
    """The command [V] that reaches the valve: the variant's ``u`` for measurement ``y``
    ``(z_s, zdot_s, z_u, zdot_u, x5)``, overridden near a stop."""
    if g.endstop_bump > 0.0:
        p = (y[2] - y[0]) + g.endstop_horizon * max(y[3] - y[1], 0.0)
        if p > g.endstop_bump:
            return min(max(u, 0.0) + g.endstop_gain * (p - g.endstop_bump), g.valve_u_L)
    if g.endstop_rebound > 0.0:
        p = (y[0] - y[2]) + g.endstop_horizon * max(y[1] - y[3], 0.0)
        if p > g.endstop_rebound:
            return max(min(u, 0.0) - g.endstop_gain * (p - g.endstop_rebound), -g.valve_u_L)
    return u
