"""FMUs that do nothing, with the paper loop's exact interfaces: the floor of the FMI calls themselves
(doStep + get/set through pythonfmu and ctypes) for ``bench_master``."""

from __future__ import annotations

import tempfile
from pathlib import Path

TEMPLATE = '''from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Real


class {cls}(Fmi2Slave):
    """Does nothing: same inputs and outputs as {model}."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name in {inputs!r}:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.input))
        for name in {outputs!r}:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.output, initial=Fmi2Initial.exact))

    def to_xml(self, model_options=None):
        root = super().to_xml(model_options or {{}})
        for unknown in root.iter("Unknown"):  # outputs depend on no input: no algebraic loop
            unknown.set("dependencies", "")
        return root

    def do_step(self, current_time, step_size):
        return True

# pythonfmu's loader re-runs this module at every fmi2Instantiate and then drops one reference too many to its
# namespace; one reference per run, held by nothing, keeps the count at or above its holders (fmus/wrappers/staging.py)
import ctypes  # noqa: E402

ctypes.pythonapi.Py_IncRef(ctypes.py_object(globals()))
'''


def build(out: Path) -> dict[str, Path]:
    """Build one null FMU per pneucosim FMU into ``out``; model name -> path."""
    from pneucosim.fmus.wrappers.adaptive_fuzzy_controller_fmu import AdaptiveFuzzyController
    from pneucosim.fmus.wrappers.builder import build_script
    from pneucosim.fmus.wrappers.pneumatic_quarter_car_fmu import PneumaticQuarterCar
    from pneucosim.fmus.wrappers.proportional_valve_fmu import ProportionalValve
    from pneucosim.fmus.wrappers.road_profile_fmu import RoadProfile

    paths = {}
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        for cls in (RoadProfile, PneumaticQuarterCar, AdaptiveFuzzyController, ProportionalValve):
            name = f"Null{cls.__name__}"
            script = Path(tmp) / f"null_{cls.__name__.lower()}_fmu.py"
            script.write_text(
                TEMPLATE.format(
                    cls=name, model=cls.__name__, inputs=list(cls.INPUTS), outputs=list(cls.OUTPUTS)
                )
            )
            paths[cls.__name__] = build_script(script, out / f"{name}.fmu", needsExecutionTool=False)
    return paths
