"""pneucosim's co-simulation runs: the generic engine (``engine/cosimulation.py``) with what pneucosim knows of its own
FMUs handed in as its ``Domain``: their parameter classes and Table 2's per-variant defaults (validated
before anything loads), the build before a run, the controller's event counters, the quarter car's physical
limits (``limits.py``), the kernels' versions.

``simulate`` and ``load_system`` are the engine's with that domain; ``RunResult``, ``Cosimulation`` and
``make_algorithm`` are the engine's own.
"""

from __future__ import annotations

import re

import numpy as np

from ..engine import cosimulation as engine
from ..engine import domain, recorder
from ..engine import scenario as scenario_file
from ..engine.cosimulation import Cosimulation, RunResult, make_algorithm  # noqa: F401 (this module's interface)
from ..engine.scenario import Scenario
from ..engine.system import SystemDescription
from . import limits as _limits
from . import models, regress_section

#: the controller's counters (any instance's) -> the event they name
_COUNTERS = (("ppf_violations", "ppf_bound_violated"), ("guard_active", "thetaG_guard_active"))
#: what a pneucosim FMU logs when it initialises: ``<instance>: kernels native (lib...)`` (pythonfmu, see
#: fmus/slavebase.py) or ``<instance>: native FMU (C kernels, no Python)`` (fmus/native/fmu.c)
KERNEL_LINE = re.compile(r": kernels (.+)$|: native FMU \((.+)\)$")


def prepare_fmus(system: SystemDescription) -> list:
    """Build pneucosim's own FMUs, pythonfmu or native, if the system uses them and they are missing or stale."""
    from ...fmus import builder, native_build

    folders = {c.source.parent for c in system.components}
    if native_build.DEFAULT_OUT.resolve() in folders:
        native_build.ensure_built()
    if builder.DEFAULT_OUT.resolve() in folders:
        return builder.ensure_built()[1]
    return []


class PneucosimDomain(domain.Domain):
    """What pneucosim knows of its four FMUs; other components are checked as the engine checks any."""

    def prepare(self, system):
        prepare_fmus(system)

    STUDIES = (regress_section.NAME,)

    def study_problems(self, name, table, system, mds):
        return regress_section.problems(table, system, mds)

    def recorded(self, model, outputs):
        """Of pneucosim's models the outputs ``models.RECORD`` names; of any other, every one."""
        if model in models.RECORD:
            return [name for name in models.RECORD[model] if name in outputs]
        return super().recorded(model, outputs)

    def coerce(self, model, variables, values, where):
        if model in models.PARAMS:
            return models.coerce(model, values, where)
        return super().coerce(model, variables, values, where)

    def events(self, signals):
        """The controller's PPF-bound violations and theta_G guard activity (first time and count). Only the
        counters and the time are read (``signals`` may be a ``ResultsFile``: one pass over those columns)."""
        counters = [n for n in signals if dict(_COUNTERS).get(n.rpartition(".")[2])]
        if not counters:
            return []
        cols = recorder.columns(signals, ["time", *counters])
        out, t = [], cols.get("time")
        for name in counters:
            counter = cols[name]
            inst, _, var = name.rpartition(".")
            event = dict(_COUNTERS).get(var)
            if event and len(counter) and counter[-1] > 0:
                first = int(np.argmax(counter > 0))
                out.append(
                    {
                        "event": event,
                        "instance": inst,
                        "first_time": float(t[first]),
                        "count": int(counter[-1]),
                        "note": "controller sub-steps that started in this condition",
                    }
                )
        return out

    def limits(self, settings, models, params):
        """The quarter car's physical limits (``limits.settings``): stops, pressure range, lift-off."""
        return _limits.settings(settings, models, params)

    def limit_events(self, signals, limits):
        return _limits.events(signals, limits)

    def system_hint(self):
        from ...fmus import builder

        shipped = builder.DEFAULT_OUT.parent.parent / "scenarios" / "paper-loop.ssd"
        return f' (the shipped one: system = "{shipped}")' if shipped.is_file() else ""

    def initialized(self, logs):
        """``kernels``: which path each instance computes with, as its FMU logged it (a pythonfmu FMU names
        its compiled kernels or the reason it runs Python; a native FMU is C throughout). An instance that
        said nothing (the valve, which has no kernels; a foreign FMU) is left out."""
        kernels = {}
        for name, lines in logs.items():
            for line in lines:
                found = KERNEL_LINE.search(line)
                if found:
                    kernels[name] = found.group(1) or f"native FMU ({found.group(2)})"
        return {"kernels": kernels} if kernels else {}

    def versions(self):
        import scipy

        from ...fmus import native

        # this process's model kernels (the reference, in-process runs); each FMU loads those it bundles
        out = {"scipy": scipy.__version__, "kernels": native.describe()}
        try:
            from importlib.metadata import version

            out["pneucosim"] = version("pneucosim")
            out["pythonfmu"] = version("pythonfmu")
        except Exception:
            pass
        return out


DOMAIN = PneucosimDomain()


def versions() -> dict:
    return domain.versions(DOMAIN)


def load(path, *, build: bool = True) -> Scenario:
    """``engine.scenario.load`` with pneucosim's domain: a file that names no outputs records the paper
    loop's (``models.RECORD``); ``build``: its FMUs built first where missing or stale."""
    return scenario_file.load(path, domain=DOMAIN, build=build)


def load_system(scenario: Scenario, *, build: bool = True):
    """``engine.load_system`` with pneucosim's domain."""
    return engine.load_system(scenario, domain=DOMAIN, build=build)


def check_scenario(path, *, build: bool = True):
    """``(scenario, system, model descriptions, parameters)`` of the scenario file at ``path``, every problem
    of the file and against its FMUs listed at once (``engine.loading.check_scenario``)."""
    from ..engine.loading import check_scenario as check

    return check(path, domain=DOMAIN, build=build)


def simulate(scenario: Scenario, **kwargs) -> RunResult:
    """``engine.simulate`` with pneucosim's domain (``out_dir``, ``stop``, ``progress``, ``build``, ``hook``)."""
    return engine.simulate(scenario, domain=DOMAIN, **kwargs)
