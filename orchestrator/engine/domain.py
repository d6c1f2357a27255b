"""What the engine is told about the models it runs (``Domain``): their parameter schema (``Schema``: the
effective values and their types, checked once, before anything loads), the outputs recorded where a
scenario names none, the study sections and limits it checks, versions for ``metadata.json``. The default,
``GENERIC``, knows nothing (it records every output); ``cosim.PneucosimDomain`` is pneucosim's.

Two roles are not the domain's: making the FMUs ready is the caller's, before ``simulate`` (pneucosim's
``cosim.simulate`` builds its own); events read from the outputs as a run goes are observers beside the
recorder (``simulate``'s ``observers``)."""

from __future__ import annotations

import platform

import fmpy
import numpy as np

from .system import SystemDescription

#: a model description's variable types -> the Python type a parameter value must have
_TYPES = {"Real": float, "Integer": int, "Boolean": bool, "String": str, "Enumeration": int}


class Schema:
    """The parameters of a system's components: their effective values and their types. This one knows only
    the model descriptions: values are checked against their variables' types."""

    def parameters(self, model: str, bound: dict, overrides: dict) -> dict:
        """The effective parameters of a component: its SSD bindings, then the scenario's overrides."""
        return {**bound, **overrides}

    def coerce(self, model: str, variables: dict, values: dict, where: str) -> tuple[dict, list[str]]:
        """``values`` converted to the parameters' types, and the problems found (each named ``where.key``).
        ``variables``: the component's model variables by name."""
        out, problems = {}, []
        for k, v in values.items():
            kind = _TYPES.get(variables[k].type, float)
            if kind is float and isinstance(v, (int, float)) and not isinstance(v, bool):
                out[k] = float(v)
            elif kind is int and isinstance(v, int) and not isinstance(v, bool):
                if not -(2**31) <= v < 2**31:  # fmi2Integer is a C int: a larger value would wrap
                    problems.append(
                        f"{where}.{k} = {v!r}: must fit an FMI Integer, -2147483648 to 2147483647"
                    )
                    continue
                out[k] = v
            elif isinstance(v, kind):
                out[k] = v
            else:
                problems.append(f"{where}.{k} = {v!r}: must be {variables[k].type}")
        return out, problems


class Domain:
    """What the engine is told about the models it runs. This one knows nothing: parameters are checked
    against the model description's types (``Schema``), every output is recorded by default, no study
    section is read, no limit is known."""

    #: the components' parameters (``loading.load_system`` asks it, once per component)
    schema: Schema = Schema()

    #: the scenario file's study sections this domain's studies read (``[regress]``): the engine keeps each
    #: as it is (``Scenario.studies``) and has ``study_problems`` check it; any other is an unknown key
    STUDIES: tuple[str, ...] = ()

    def study_problems(self, name: str, table: dict, system: SystemDescription, mds: dict) -> list[str]:
        """What is wrong with the study section ``[name]`` (one of ``STUDIES``) of a scenario of ``system``
        (``mds``: instance -> model description), each problem naming its key."""
        return []

    def record(self, system: SystemDescription, mds: dict) -> tuple[str, ...]:
        """What a scenario that leaves out ``output.variables`` records: per component, in the system's order,
        the outputs ``recorded`` picks of its Real outputs (the recorder's kind). ``mds``: instance -> its
        model description."""
        out = []
        for c in system.components:
            md = mds[c.name]
            outputs = [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
            out += [f"{c.name}.{name}" for name in self.recorded(md.modelName, outputs)]
        return tuple(out)

    def recorded(self, model: str, outputs: list[str]) -> list[str]:
        """The outputs of a component of ``model`` recorded by default, of its Real ``outputs`` (in the order
        of its model description): every one."""
        return list(outputs)

    def limits(self, settings: dict, models: dict, params: dict) -> tuple[dict, list[str]]:
        """``(limits, problems)``: the effective settings of the limit events (physical limits of the models,
        read from recorded outputs; ``{}``: none) from a scenario's ``[limits]`` table ``settings``, and
        what is wrong with it. ``models``: instance -> model name; ``params``: instance -> effective
        parameters. ``strict`` is the engine's; this domain knows no other setting."""
        return {}, [f"limits.{k}: unknown key (these models have no limits; allowed: strict)"
                    for k in settings if k != "strict"]  # fmt: skip

    def limit_events(self, signals, limits: dict) -> list[dict]:
        """The limit events of a run's recorded outputs under ``limits`` (``Domain.limits``'s), each a typed
        record with ``"severity": "warning"`` (a strict scenario makes them faults)."""
        return []

    def system_hint(self) -> str:
        """Appended to the message about FMUs an SSD names but that are not there: where the system that has
        them is (``""``: nothing known)."""
        return ""

    def initialized(self, logs: dict[str, list[str]]) -> dict:
        """Entries for ``metadata.json`` read from what each instance logged up to the end of its
        initialisation (instance name -> its log lines, ``"fmi2OK: ..."``)."""
        return {}

    def versions(self) -> dict:
        return {}


GENERIC = Domain()


def versions(domain: Domain = GENERIC) -> dict:
    out = {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "fmpy": fmpy.__version__,
        "machine": platform.machine(),
        "system": platform.system(),
    }
    out.update(domain.versions())
    return out
