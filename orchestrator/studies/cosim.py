"""pneucosim's co-simulation runs: the generic engine (``engine/cosimulation.py``) with what pneucosim knows of its own
FMUs handed in as its ``Domain`` (their parameter schema, ``models.SCHEMA``: each model's dataclass, which
validates a scenario's values once, before anything loads; the default outputs; the quarter car's physical
limits, ``limits.py``; the kernels' versions), the controller's event counters as an observer beside the
recorder (``counter_events.py``), and the build of its FMUs run before (``prepare_fmus``: the engine builds
nothing).

``load``, ``load_system``, ``check_scenario`` and ``simulate`` are the engine's with that domain, the FMUs
built first (``build``); ``RunResult`` is the engine's own.
"""

from __future__ import annotations

import re

from ...fmus.numerics import native
from ..engine import cosimulation as engine
from ..engine import domain, loading
from ..engine import scenario as scenario_file
from ..engine.cosimulation import RunResult
from ..engine.errors import ScenarioError
from ..engine.scenario import Scenario
from ..engine.system import SystemDescription, read_system
from . import limits as _limits
from . import models, regress_section
from .counter_events import CounterEvents

#: what a pneucosim FMU logs when it initialises: ``<instance>: kernels native (lib...)`` (pythonfmu, see
#: fmus/wrappers/slavebase.py) or ``<instance>: native FMU (C kernels, no Python)`` (fmus/wrappers/fmu.c)
KERNEL_LINE = re.compile(r": kernels (.+)$|: native FMU \((.+)\)$")


def prepare_fmus(system: SystemDescription) -> list:
    """Build pneucosim's own FMUs, pythonfmu or native, if the system uses them and they are missing or stale."""
    from ...fmus.wrappers import builder, native_build  # lazy: the builders (50 ms) only where FMUs are built

    folders = {c.source.parent for c in system.components}
    if native_build.DEFAULT_OUT.resolve() in folders:
        native_build.ensure_built()
    if builder.DEFAULT_OUT.resolve() in folders:
        return builder.ensure_built()[1]
    return []


class PneucosimDomain(domain.Domain):
    """What pneucosim knows of its four FMUs; other components are checked as the engine checks any."""

    schema = models.SCHEMA

    STUDIES = (regress_section.NAME,)

    def study_problems(self, name, table, system, mds):
        return regress_section.problems(table, system, mds)

    def recorded(self, model, outputs):
        """Of pneucosim's models the outputs ``models.RECORD`` names; of any other, every one."""
        if model in models.RECORD:
            return [name for name in models.RECORD[model] if name in outputs]
        return super().recorded(model, outputs)

    def limits(self, settings, models, params):
        """The quarter car's physical limits (``limits.settings``): stops, pressure range, lift-off."""
        return _limits.settings(settings, models, params)

    def limit_events(self, signals, limits):
        return _limits.events(signals, limits)

    def system_hint(self):
        from ...fmus.wrappers import builder  # lazy: as in prepare_fmus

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
        import scipy  # lazy: its version only, read when a run writes its metadata

        # this process's model kernels (the reference, in-process runs); each FMU loads those it bundles
        out = {"scipy": scipy.__version__, "kernels": native.describe()}
        try:
            from importlib.metadata import version  # lazy: 15 ms, for a run's metadata only

            out["pneucosim"] = version("pneucosim")
            out["pythonfmu"] = version("pythonfmu")
        except Exception:
            pass
        return out


DOMAIN = PneucosimDomain()


def versions() -> dict:
    return domain.versions(DOMAIN)


def _prepare_file(path) -> None:
    """``prepare_fmus`` for the system of the scenario file at ``path`` (a file with problems: of what is
    valid of it); nothing where its system cannot be read (loading the file says why)."""
    try:
        system = scenario_file.load(path, domain=DOMAIN).system
    except ScenarioError as exc:
        partial = getattr(exc, "partial", None)
        if partial is None or not partial.system.is_file():
            return
        system = partial.system
    try:
        prepare_fmus(read_system(system))
    except ScenarioError:
        return


def load(path, *, build: bool = True) -> Scenario:
    """``engine.scenario.load`` with pneucosim's domain: a file that names no outputs records the paper
    loop's (``models.RECORD``); ``build``: its FMUs built first where missing or stale."""
    if build:
        _prepare_file(path)
    return scenario_file.load(path, domain=DOMAIN)


def load_system(scenario: Scenario, *, build: bool = True):
    """``engine.load_system`` with pneucosim's domain; ``build``: the FMUs built first where missing or stale."""
    if build:
        prepare_fmus(read_system(scenario.system))
    return engine.load_system(scenario, domain=DOMAIN)


def check_scenario(path, *, build: bool = True):
    """``(scenario, system, model descriptions, parameters)`` of the scenario file at ``path``, every problem
    of the file and against its FMUs listed at once (``engine.loading.check_scenario``); ``build``: the
    FMUs built first."""
    if build:
        _prepare_file(path)
    return loading.check_scenario(path, domain=DOMAIN)


def simulate(scenario: Scenario, *, build: bool = True, **kwargs) -> RunResult:
    """``engine.simulate`` with pneucosim's domain and the controller's events (``out_dir``, ``stop``,
    ``progress``); ``build``: the FMUs built first where missing or stale."""
    if build:
        prepare_fmus(read_system(scenario.system))
    return engine.simulate(scenario, domain=DOMAIN, observers=(CounterEvents(),), **kwargs)
