"""Build the pneucosim FMUs: the table of FMUs (``FMUS``: each one's wrapper and the modules it bundles) and
the build's entry points. What an FMU's package holds, under a name of its own, and how its archive is
written: ``staging``.

``build(out_dir)`` writes one ``<Model>.fmu`` per entry of ``FMUS``; ``ensure_built(out_dir)`` rebuilds only
when the sources an FMU bundles changed (the tags are kept beside the FMUs in ``sources.json``).
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from ..numerics import native
from . import documentation, staging

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_OUT = ROOT / "fmus" / "build"


@dataclass(frozen=True)
class FmuSpec:
    """One FMU: its model (class) name, wrapper module, the modules it bundles and the host packages it needs."""

    model: str
    #: the wrapper module, a path relative to the repository root
    wrapper: str
    #: every other module it bundles (repository-relative paths)
    modules: tuple[str, ...]
    #: Python packages the host must provide besides the standard library
    needs: tuple[str, ...] = ()
    #: bundles the compiled model kernels (``fmus/numerics/native``) for the build platform
    native: bool = False

    def sources(self) -> list[Path]:
        return [ROOT / m for m in (self.wrapper, *self.modules)]


CONTROLLER_MODULES = (
    "__init__",
    "params",
    "fuzzy",
    "ppf",
    "command_filter",
    "observer",
    "proposed",
    "baselines",
    "lqr",
    "endstop",
    "variants",
    "kernels",
    "stepper",
    "core",
)
_BASE = (
    "fmus/numerics/validation.py",
    "fmus/wrappers/pythonfmu_exit.py",
    "fmus/wrappers/slavebase.py",
    "fmus/wrappers/units.py",
)
_NATIVE = (
    "fmus/numerics/native/__init__.py",
    "fmus/numerics/native/cache.py",
    "fmus/numerics/native/kernels.c",
    *(f"fmus/numerics/native/kernels_{part}.c" for part in ("laws", "controller", "plant", "reference")),
    "fmus/numerics/native/layout.h",
)
FMUS = (
    FmuSpec(
        "PneumaticQuarterCar",
        "fmus/wrappers/pneumatic_quarter_car_fmu.py",
        _BASE + _NATIVE + ("fmus/numerics/integrators.py", "fmus/models/plant.py"),
        native=True,
    ),
    FmuSpec(
        "ProportionalValve", "fmus/wrappers/proportional_valve_fmu.py", _BASE + ("fmus/models/valve.py",)
    ),
    FmuSpec(
        "RoadProfile",
        "fmus/wrappers/road_profile_fmu.py",
        _BASE + _NATIVE + ("fmus/models/road.py",),
        native=True,
        needs=("numpy",),
    ),
    FmuSpec(
        "AdaptiveFuzzyController",
        "fmus/wrappers/adaptive_fuzzy_controller_fmu.py",
        _BASE
        + _NATIVE
        + ("fmus/numerics/integrators.py",)
        + tuple(f"controller/{m}.py" for m in CONTROLLER_MODULES),
        native=True,
    ),
)


class BuildFailed(RuntimeError):
    """Building an FMU failed (pythonfmu's builder, in its own interpreter): the message holds its stderr."""


def _digest(spec: FmuSpec) -> str:
    h = hashlib.sha256(spec.model.encode())
    for name, content in sorted(staging.bundle(spec).items()):
        h.update(b"\0" + name.encode() + b"\0" + content)
    return h.hexdigest()


def package_name(spec: FmuSpec, tag: str) -> str:
    """The FMU's own package name: model and build tag (a valid, lower-case Python identifier)."""
    return f"pneucosim_{spec.model.lower()}_{tag}"


def build_one(spec: FmuSpec, out_dir: Path) -> Path:
    """Build one FMU into ``out_dir`` and return its path (in this interpreter: see ``build``)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    tag = _digest(spec)[:12]
    dest = out_dir / f"{spec.model}.fmu"
    with tempfile.TemporaryDirectory(prefix="pneucosim_stage_") as tmp:
        stage = Path(tmp)
        slave = staging.stage_resources(spec, stage, package_name(spec, tag), tag)
        xml = staging.model_description(stage, slave, spec)
        html = documentation.render(spec, xml, sys.modules[slave])
        # a name of its own: two processes building the same out_dir at once (two commands' ensure_built)
        # wrote one shared .fmu.partial together, and one of them moved the interleaved archive into place
        fd, partial = tempfile.mkstemp(prefix=f".{spec.model}-", suffix=".fmu.partial", dir=out_dir)
        os.close(fd)
        try:
            staging.write_archive(Path(partial), xml, html, stage, spec)
            os.chmod(partial, 0o644)
            os.replace(partial, dest)
        finally:
            if os.path.exists(partial):
                os.remove(partial)
    return dest


def build_script(script: Path, dest: Path, **options) -> Path:
    """Build any pythonfmu script into ``dest`` (an ``.fmu`` path) with pythonfmu's own builder, in a fresh
    interpreter (see ``build``): for FMUs that are not pneucosim's (tests, benchmarks)."""
    code = (
        "import json, sys; from pythonfmu.builder import FmuBuilder; "
        "print(FmuBuilder.build_FMU(sys.argv[1], dest=sys.argv[2], **json.loads(sys.argv[3])))"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code, str(script), str(dest), json.dumps(options)],
        capture_output=True,
        text=True,
        cwd=Path(script).parent,
    )
    if proc.returncode != 0:
        raise BuildFailed(f"building {script} failed:\n{proc.stderr[-4000:]}")
    return Path(dest)


def build(out_dir: Path | None = None, *, only: tuple[str, ...] | None = None) -> list[Path]:
    """Build every FMU (or those named in ``only``) into ``out_dir`` and record their source hashes.

    The build runs in a fresh interpreter: a process that has loaded an FMU holds that FMU's modules, and
    importing a wrapper to write its model description must find the staged copy, not those.
    """
    out_dir = Path(out_dir or DEFAULT_OUT)
    specs = [s for s in FMUS if only is None or s.model in only]
    if native.mode() == "native":
        native.library()  # PNEUCOSIM_KERNELS=native and no kernels: say so here (KernelError), not in the build
    proc = subprocess.run(
        [sys.executable, "-m", "pneucosim.fmus.wrappers.builder", str(out_dir), *[s.model for s in specs]],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    if proc.returncode != 0:
        raise BuildFailed(f"building the FMUs failed:\n{proc.stderr[-4000:]}")
    for line in proc.stderr.splitlines():  # the build's warnings (no compiled kernels) reach the user
        if line.startswith("warning:"):
            print(line, file=sys.stderr)
    return [out_dir / f"{s.model}.fmu" for s in specs]


def _build_here(out_dir: Path, models: list[str]) -> None:
    specs = [s for s in FMUS if s.model in models]
    for spec in specs:
        build_one(spec, out_dir)
    _write_hashes(out_dir, {spec.model: _digest(spec) for spec in specs})


def _read_hashes(out_dir: Path) -> dict:
    try:
        return json.loads((out_dir / "sources.json").read_text())
    except (OSError, ValueError):
        return {}


def _write_hashes(out_dir: Path, new: dict) -> None:
    hashes = _read_hashes(out_dir)
    hashes.update(new)
    fd, tmp = tempfile.mkstemp(prefix=".sources-", suffix=".json", dir=out_dir)
    with os.fdopen(fd, "w") as f:  # whole or not at all: a concurrent ensure_built reads it
        f.write(json.dumps(hashes, indent=1, sort_keys=True))
    os.chmod(tmp, 0o644)
    os.replace(tmp, out_dir / "sources.json")


def ensure_built(out_dir: Path | None = None) -> tuple[dict[str, Path], list[Path]]:
    """Build the FMUs that are missing or whose sources changed.

    Returns
    -------
    fmus : dict
        model name -> FMU path, for every FMU.
    rebuilt : list of Path
        The FMUs that were (re)built now.
    """
    out_dir = Path(out_dir or DEFAULT_OUT)
    hashes = _read_hashes(out_dir)
    stale = tuple(
        s.model
        for s in FMUS
        if not (out_dir / f"{s.model}.fmu").exists() or hashes.get(s.model) != _digest(s)
    )
    rebuilt = build(out_dir, only=stale) if stale else []
    return {s.model: out_dir / f"{s.model}.fmu" for s in FMUS}, rebuilt


if __name__ == "__main__":
    _build_here(Path(sys.argv[1]), sys.argv[2:] or [s.model for s in FMUS])
