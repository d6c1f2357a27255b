"""Every co-simulation algorithm ``master.algorithm`` names: fixed-step Jacobi (multi-rate and input
extrapolation are its options), Gauss-Seidel, and the adaptive step with rollback. Each is built from the
scenario, runs the same way and says what it cannot be combined with (``master.Algorithm``)."""

from __future__ import annotations

from .adaptive import AdaptiveJacobi
from .fixed_step import GaussSeidel, Jacobi

ALGORITHMS = {cls.name: cls for cls in (Jacobi, GaussSeidel, AdaptiveJacobi)}
