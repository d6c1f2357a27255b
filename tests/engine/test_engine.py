"""The engine is generic: it runs a system of FMUs that are not pneucosim's, in a process that never imports
pneucosim's models, controller, builder or domain; and its faults are typed, not read from messages."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from pneucosim.fmus.wrappers.builder import build_script

pytestmark = pytest.mark.integration
ROOT = Path(__file__).resolve().parents[2]

SSD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" version="1.0" name="foreign">
  <ssd:System name="foreign">
    <ssd:Elements>
      <ssd:Component name="source" source="{ramp}"/>
      <ssd:Component name="sum" source="{integrator}"/>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="source" startConnector="y" endElement="sum" endConnector="u"/>
    </ssd:Connections>
  </ssd:System>
</ssd:SystemStructureDescription>
"""

CHILD = """
import json, sys
from pneucosim.orchestrator.engine import cosimulation as engine, scenario
sc = scenario.load(sys.argv[1])
r = engine.simulate(sc)
ours = [m for m in sys.modules if m.startswith("pneucosim.")]
print(json.dumps({"complete": r.complete, "x": [float(v) for v in r.signals["sum.x"]],
                  "y": [float(v) for v in r.signals["source.y"]], "modules": ours,
                  "events": r.metadata["events"]}))
"""


@pytest.fixture(scope="module")
def foreign(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("foreign")
    fmus = {
        name: build_script(ROOT / "tests" / "foreign_fmus" / f"{name}_fmu.py", out / f"{name}.fmu")
        for name in ("ramp", "integrator")
    }
    (out / "foreign.ssd").write_text(SSD.format(**{k: v.as_posix() for k, v in fmus.items()}))
    return out


def _scenario(folder: Path, name: str, params: str, *, variables='["source.y", "sum.x"]') -> Path:
    path = folder / f"{name}.toml"
    named = f"variables = {variables}\n" if variables else ""
    path.write_text(
        'system = "foreign.ssd"\n[experiment]\nstop_time = 1.0\n[master]\nstep = 0.01\n'
        f"[output]\ninterval = 0.01\n{named}{params}"
    )
    return path


def test_the_engine_runs_foreign_fmus_without_pneucosims_models(foreign):
    sc = _scenario(foreign, "ramp", "[parameters.source]\nslope = 2\n")
    proc = subprocess.run(
        [sys.executable, "-c", CHILD, str(sc)], capture_output=True, text=True, timeout=120, cwd=foreign
    )
    assert proc.returncode == 0, proc.stderr
    got = json.loads(proc.stdout)
    assert got["complete"] and got["events"] == []
    # Jacobi: the integrator sees y(t_k) = 2 t_k over each step of h = 0.01: x_n = 2 h^2 n (n - 1) / 2
    h = 0.01
    assert got["y"][:3] == [0.0, 2 * h, 2 * 2 * h]
    for n in (1, 10, 100):
        assert got["x"][n] == pytest.approx(h * h * n * (n - 1), rel=1e-12)
    # nothing of the models, the controller, the builder, the kernels or the studies (pneucosim's domain)
    domain = (
        "controller",
        "fmus.models.plant",
        "fmus.models.valve",
        "fmus.models.road",
        "fmus.wrappers.builder",
        "fmus.numerics.native",
        "orchestrator.studies",
    )
    loaded = {m.removeprefix("pneucosim.") for m in got["modules"]}
    assert not [m for m in loaded if m.startswith(domain)], sorted(loaded)
    assert any(m.startswith("orchestrator.engine.") for m in loaded)


def test_a_scenario_that_names_no_outputs_records_every_output_of_its_components(foreign):
    """Once the engine's default was pneucosim's 27 outputs, and such a scenario of other FMUs failed with
    "'road.z_r' names no component"."""
    from pneucosim.orchestrator.engine import cosimulation as engine
    from pneucosim.orchestrator.engine import scenario

    sc = scenario.load(_scenario(foreign, "all", "[parameters.source]\nslope = 2\n", variables=None))
    assert sc.record == ("source.y", "sum.x")  # the components in the system's order
    r = engine.simulate(sc)
    assert r.complete and list(r.signals) == ["time", "source.y", "sum.x"]
    h = 0.01
    assert r.signals["sum.x"][10] == pytest.approx(h * h * 10 * 9, rel=1e-12)


def test_the_generic_default_is_every_real_output_in_system_and_model_description_order():
    from types import SimpleNamespace as NS

    from pneucosim.orchestrator.engine.domain import GENERIC

    def md(model, *variables):
        return NS(modelName=model, modelVariables=[NS(name=n, causality=c, type=t) for n, c, t in variables])

    system = NS(components=[NS(name="b"), NS(name="a")])
    mds = {
        "a": md("A", ("y2", "output", "Real"), ("p", "parameter", "Real"), ("y1", "output", "Real")),
        "b": md("B", ("u", "input", "Real"), ("n", "output", "Integer"), ("z", "output", "Real")),
    }
    assert GENERIC.record(system, mds) == ("b.z", "a.y2", "a.y1")


def test_a_study_section_that_no_study_of_the_domain_reads_is_an_unknown_key(foreign):
    """The engine keeps a table it does not read as it is (a study's); the generic domain has no studies."""
    from pneucosim.orchestrator.engine import cosimulation as engine
    from pneucosim.orchestrator.engine import scenario
    from pneucosim.orchestrator.engine.errors import ScenarioError

    sc = scenario.load(_scenario(foreign, "study", "[regress]\nsteps = [1e-2, 5e-3]\n"))
    assert sc.studies == {"regress": {"steps": [1e-2, 5e-3]}}
    with pytest.raises(ScenarioError) as info:
        engine.load_system(sc)
    assert info.value.problems == [
        "regress: unknown key (allowed: description, experiment, limits, master, name, output, parameters, system)"
    ]


def test_the_engine_checks_parameters_by_the_model_description_types(foreign):
    from pneucosim.orchestrator.engine import cosimulation as engine
    from pneucosim.orchestrator.engine import scenario
    from pneucosim.orchestrator.engine.errors import ScenarioError

    sc = scenario.load(_scenario(foreign, "bad", '[parameters.source]\nslope = "steep"\nnosuch = 1.0\n'))
    with pytest.raises(ScenarioError) as info:
        engine.load_system(sc)
    problems = " ".join(info.value.problems)
    assert "parameters.source.slope = 'steep': must be Real" in problems
    assert "parameters.source.nosuch: Ramp has no parameter 'nosuch'" in problems


def test_the_generic_domain_refuses_an_integer_an_fmi_integer_cannot_hold():
    from types import SimpleNamespace

    from pneucosim.orchestrator.engine.domain import GENERIC

    variables = {"n": SimpleNamespace(type="Integer")}
    assert GENERIC.schema.coerce("M", variables, {"n": 2**31 - 1}, "parameters.m") == ({"n": 2**31 - 1}, [])
    out, problems = GENERIC.schema.coerce("M", variables, {"n": 2**31}, "parameters.m")
    assert out == {} and problems == [
        "parameters.m.n = 2147483648: must fit an FMI Integer, -2147483648 to 2147483647"
    ]


def test_observers_beside_the_recorder_see_its_points_and_open_the_events(foreign):
    """An observer handed to ``simulate`` is bound to the recorded outputs' entries of Y and the recorder's
    interval, sees the points the recorder keeps, and its events come first in the run's events."""
    from pneucosim.orchestrator.engine import cosimulation as engine
    from pneucosim.orchestrator.engine import scenario

    class Seen:
        def bind(self, slots, every):
            self.slots, self.every, self.rows = dict(slots), every, []

        def observe(self, n, t, Y):
            if n % self.every == 0:
                self.rows.append((t, float(Y[self.slots["sum.x"]])))

        def events(self):
            return [{"event": "seen", "rows": len(self.rows)}]

    sc = scenario.load(_scenario(foreign, "all", "", variables=None))
    seen = Seen()
    r = engine.simulate(sc.with_changes(output_interval=2 * sc.step), observers=(seen,))
    assert r.complete and list(seen.slots) == ["source.y", "sum.x"] and seen.every == 2
    assert [t for t, _ in seen.rows] == list(r.signals["time"])
    assert [x for _, x in seen.rows] == list(r.signals["sum.x"])
    assert r.metadata["events"][0] == {"event": "seen", "rows": len(r.signals["time"])}
