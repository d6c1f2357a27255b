"""The controller variants as objects: each law says what its state is, what it commands, how its state moves
and what it counts; ``core`` drives any of them the same way. ``REGISTRY`` lists them in the order of
``params.VARIANTS``, whose index is the variant's code in the compiled kernels (``kernels.c``).

A variant's measurement ``y`` is ``(z_s, zdot_s, z_u, zdot_u, x5)`` (``core.measurement``); the proposed
controller reads only ``y[0]``. What a variant counts, per RK4 sub-step at its start: the PPF bound (40)
broken (``violated``) and the ``theta_G`` guard active (``guarded``).
"""

from __future__ import annotations

import math

from ..fmus.numerics.integrators import rk4_step
from . import baselines, fuzzy, lqr, proposed
from .params import ControllerGains


class Variant:
    """A law without state that commands nothing: the passive car (valve shut)."""

    name = "passive"
    n_states = 0
    #: reads the full state (and so shows it as its estimates); the proposed controller reads z_s only
    full_state = False

    def initial_state(self, y, t: float, g: ControllerGains) -> list[float]:
        return [0.0] * self.n_states

    def command(self, x, y, t: float, g: ControllerGains):
        """``(u, violated, guarded, law)`` at one instant (``law``: the signals ``diagnostics`` reads)."""
        return 0.0, False, False, None

    def continuous(self, x, y, t: float, g: ControllerGains):
        """``(u, dx/dt)``: the variant as a continuous-time system (the monolithic reference)."""
        return self.command(x, y, t, g)[0], []

    def substep(self, x, y, t: float, h: float, g: ControllerGains):
        """One RK4 sub-step of ``h`` from ``t`` with ``y`` held: ``(x, violated, guarded)`` (flags at its start)."""
        return x, False, False

    def diagnostics(self, x, y, law):
        """``(xhat_1, xhat_2, xhat_5)``, the norms of ``theta_2, theta_3, theta_G`` and ``ghat``."""
        xh = (y[0], y[1], y[4]) if self.full_state else (0.0, 0.0, 0.0)
        return xh, [0.0, 0.0, 0.0], 0.0


class Proposed(Variant):
    """The adaptive fuzzy output-feedback controller (``proposed.py``)."""

    name = "proposed"
    n_states = proposed.N_STATES

    def initial_state(self, y, t, g):
        return proposed.initial_state(y[0], t, g)

    def command(self, x, y, t, g):
        law = proposed.Law(x, y[0], t, g)
        return law.u, law.violated, law.guarded, law

    def continuous(self, x, y, t, g):
        law = proposed.Law(x, y[0], t, g)
        return law.u, proposed.derivatives(x, law, g)

    def substep(self, x, y, t, h, g):
        # the first RK4 stage's signals are the sub-step's start: its event flags are counted there
        law = proposed.Law(x, y[0], t, g)
        k1 = proposed.derivatives(x, law, g)
        return rk4_step(proposed.rhs, t, x, h, y, g, k1=k1), law.violated, law.guarded

    def diagnostics(self, x, y, law):
        norms = [math.sqrt(fuzzy.dot(x[s], x[s])) for s in (proposed.TH2, proposed.TH3, proposed.THG)]
        return x[proposed.XH], norms, law.ghat


class Backstepping(Variant):
    """Traditional backstepping (``use_ppf`` False) or Back-PPF: static laws on the full state."""

    full_state = True

    def __init__(self, name: str, use_ppf: bool):
        self.name, self.use_ppf = name, use_ppf

    def command(self, x, y, t, g):
        u, violated = baselines.backstepping_law(y, t, g, use_ppf=self.use_ppf)
        return u, violated, False, None

    def substep(self, x, y, t, h, g):
        return x, baselines.backstepping_law(y, t, g, use_ppf=self.use_ppf)[1], False


class BackCfc(Variant):
    """Command-filtered backstepping with compensation (``baselines.py``)."""

    name = "back_cfc"
    n_states = baselines.CFC_STATES
    full_state = True

    def initial_state(self, y, t, g):
        return baselines.cfc_initial_state(y, g)

    def command(self, x, y, t, g):
        return baselines.CfcLaw(x, y, g).u, False, False, None

    def continuous(self, x, y, t, g):
        law = baselines.CfcLaw(x, y, g)
        return law.u, baselines.cfc_derivatives(x, law, g)

    def substep(self, x, y, t, h, g):
        return rk4_step(baselines.cfc_rhs, t, x, h, y, g), False, False


class Lqr(Variant):
    """The full-state LQR with an integral of ``z_s`` (``lqr.py``)."""

    name = "lqr"
    n_states = lqr.N_STATES
    full_state = True

    def command(self, x, y, t, g):
        return lqr.law(x, y, g), False, False, None

    def continuous(self, x, y, t, g):
        return lqr.law(x, y, g), lqr.rhs(t, x, y, g)

    def substep(self, x, y, t, h, g):
        return rk4_step(lqr.rhs, t, x, h, y, g), False, False


REGISTRY = {
    v.name: v
    for v in (
        Proposed(),
        Variant(),
        Backstepping("backstepping", use_ppf=False),
        BackCfc(),
        Backstepping("back_ppf", use_ppf=True),
        Lqr(),
    )
}


def of(g: ControllerGains) -> Variant:
    """The variant ``g`` names."""
    return REGISTRY[g.variant]
