"""Build the pneucosim FMUs with pythonfmu, each bundling exactly the pure modules it needs.

``build(out_dir)`` writes one ``<Model>.fmu`` per entry of ``FMUS``; ``ensure_built(out_dir)`` rebuilds only
when the sources an FMU bundles changed (a content hash is kept beside the FMUs in ``sources.json``).
"""

from __future__ import annotations

import hashlib
import json
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_OUT = ROOT / "fmus" / "build"

#: FMI capability flags written into every modelDescription.xml
OPTIONS = {"needsExecutionTool": False, "canGetAndSetFMUstate": True, "canSerializeFMUstate": True}


@dataclass(frozen=True)
class FmuSpec:
    """One FMU: its model name, wrapper script and the pure modules (package-relative paths) it bundles."""

    model: str
    script: str
    modules: tuple[str, ...]

    def sources(self) -> list[Path]:
        return [ROOT / self.script] + [ROOT / m for m in self.modules]


CONTROLLER_MODULES = (
    "__init__",
    "params",
    "fuzzy",
    "ppf",
    "command_filter",
    "observer",
    "proposed",
    "baselines",
    "core",
)
_BASE = ("fmus/__init__.py", "fmus/validation.py", "fmus/slavebase.py")
FMUS = (
    FmuSpec(
        "PneumaticQuarterCar",
        "fmus/pneumatic_quarter_car_fmu.py",
        _BASE + ("fmus/integrators.py", "fmus/plant.py"),
    ),
    FmuSpec("ProportionalValve", "fmus/proportional_valve_fmu.py", _BASE + ("fmus/valve.py",)),
    FmuSpec("RoadProfile", "fmus/road_profile_fmu.py", _BASE + ("fmus/road.py",)),
    FmuSpec(
        "AdaptiveFuzzyController",
        "fmus/adaptive_fuzzy_controller_fmu.py",
        _BASE + ("fmus/integrators.py",) + tuple(f"controller/{m}.py" for m in CONTROLLER_MODULES),
    ),
)


def _digest(spec: FmuSpec) -> str:
    h = hashlib.sha256()
    for path in spec.sources():
        h.update(path.relative_to(ROOT).as_posix().encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def pythonfmu_builder():
    """pythonfmu's ``FmuBuilder`` from the installed package.

    A pythonfmu FMU loaded into this process puts its own resources folder (which bundles a copy of
    pythonfmu without the binaries) first on ``sys.path``; if pythonfmu was first imported through it, the
    builder would pack FMUs without binaries. Such a stale import is dropped and pythonfmu re-imported.
    """
    import sys

    mod = sys.modules.get("pythonfmu")
    if mod is not None and not (Path(mod.__file__).parent / "resources" / "binaries").is_dir():
        for name in [n for n in sys.modules if n == "pythonfmu" or n.startswith("pythonfmu.")]:
            del sys.modules[name]
        bundled = str(Path(mod.__file__).parent.parent)
        sys.path[:] = [p for p in sys.path if p != bundled]
    from pythonfmu.builder import FmuBuilder

    return FmuBuilder


def build_one(spec: FmuSpec, out_dir: Path) -> Path:
    """Build one FMU into ``out_dir`` and return its path."""
    FmuBuilder = pythonfmu_builder()

    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="pneucosim_stage_") as tmp:
        stage = Path(tmp)
        for module in spec.modules:
            target = stage / module
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / module, target)
        packages = sorted({stage / Path(m).parts[0] for m in spec.modules})
        fmu = FmuBuilder.build_FMU(
            ROOT / spec.script, dest=out_dir / f"{spec.model}.fmu", project_files=packages, **OPTIONS
        )
    return Path(fmu)


def build(out_dir: Path | None = None, *, only: tuple[str, ...] | None = None) -> list[Path]:
    """Build every FMU (or those named in ``only``) into ``out_dir`` and record their source hashes."""
    out_dir = Path(out_dir or DEFAULT_OUT)
    specs = [s for s in FMUS if only is None or s.model in only]
    written = [build_one(spec, out_dir) for spec in specs]
    _write_hashes(out_dir, {spec.model: _digest(spec) for spec in specs})
    return written


def _read_hashes(out_dir: Path) -> dict:
    try:
        return json.loads((out_dir / "sources.json").read_text())
    except (OSError, ValueError):
        return {}


def _write_hashes(out_dir: Path, new: dict) -> None:
    hashes = _read_hashes(out_dir)
    hashes.update(new)
    (out_dir / "sources.json").write_text(json.dumps(hashes, indent=1, sort_keys=True))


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
