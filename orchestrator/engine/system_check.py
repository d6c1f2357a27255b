"""A system description checked against its FMUs' model descriptions: every connection joins an output to
an input of type Real, every binding names a parameter, and no loop of direct feedthrough runs through the
connections (pneucosim has no algebraic-loop solver)."""

from __future__ import annotations

from .errors import ScenarioError
from .system import SystemDescription


def check_against_fmus(system: SystemDescription, model_descriptions: dict) -> None:
    """Check every connection and binding against the FMUs' model descriptions; raise listing all problems."""
    problems = []
    for conn in system.connections:
        for comp, var, want in ((conn.src, conn.src_var, "output"), (conn.dst, conn.dst_var, "input")):
            variables = {v.name: v for v in model_descriptions[comp].modelVariables}
            v = variables.get(var)
            if v is None:
                allowed = ", ".join(n for n, x in variables.items() if x.causality == want)
                problems.append(f"connection {conn}: {comp} has no variable {var!r} ({want}s: {allowed})")
            elif v.causality != want:
                problems.append(f"connection {conn}: {comp}.{var} is a {v.causality}, not an {want}")
            elif v.type != "Real":
                problems.append(
                    f"connection {conn}: {comp}.{var} is {v.type}; only Real connections are supported"
                )
    for comp in system.components:
        variables = {v.name: v for v in model_descriptions[comp.name].modelVariables}
        for name in comp.parameters:
            v = variables.get(name)
            if v is None or v.causality != "parameter":
                problems.append(
                    f"component {comp.name}: parameter binding {name!r} names no parameter of "
                    f"{model_descriptions[comp.name].modelName}"
                )
    if not problems:
        cycle = algebraic_loop(system, model_descriptions)
        if cycle:
            problems.append(
                "algebraic loop of direct feedthrough: " + " -> ".join(cycle) + " (pneucosim has no "
                "algebraic-loop solver; break the loop with a component whose output depends on its "
                "state only)"
            )
    if problems:
        raise ScenarioError(system.path, problems)


def algebraic_loop(system: SystemDescription, model_descriptions: dict) -> list[str] | None:
    """A cycle of connections and direct feedthrough (``ModelStructure/Outputs`` dependencies; an output that
    declares none depends on every input), as ``comp.var`` names, or None."""
    graph: dict = {}
    for conn in system.connections:
        graph.setdefault((conn.src, conn.src_var), []).append((conn.dst, conn.dst_var))
    for comp in system.components:
        md = model_descriptions[comp.name]
        inputs = [v.name for v in md.modelVariables if v.causality == "input"]
        for unknown in md.outputs:
            deps = inputs if unknown.dependencies is None else [d.name for d in unknown.dependencies]
            for d in deps:
                graph.setdefault((comp.name, d), []).append((comp.name, unknown.variable.name))
    state, stack = {}, []

    def visit(node):
        state[node] = 1
        stack.append(node)
        for nxt in graph.get(node, ()):
            if state.get(nxt) == 1:
                cycle = stack[stack.index(nxt) :] + [nxt]
                return [f"{c}.{v}" for c, v in cycle]
            if nxt not in state:
                found = visit(nxt)
                if found:
                    return found
        stack.pop()
        state[node] = 2
        return None

    for node in list(graph):
        if node not in state:
            found = visit(node)
            if found:
                return found
    return None
