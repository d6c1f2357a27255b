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


def build_script(script: Path, dest: Path, **options) -> Path:
    """Build any pythonfmu script into ``dest`` (an ``.fmu`` path) in a fresh interpreter (see ``build``)."""
    import json
    import subprocess
    import sys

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
        raise RuntimeError(f"building {script} failed:\n{proc.stderr[-4000:]}")
    return Path(dest)


def build_one(spec: FmuSpec, out_dir: Path) -> Path:
    """Build one FMU into ``out_dir`` and return its path (in this interpreter: see ``build``)."""
    from pythonfmu.builder import FmuBuilder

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
    """Build every FMU (or those named in ``only``) into ``out_dir`` and record their source hashes.

    The build runs in a fresh interpreter: once an FMU has been loaded into a process, its bundled copies
    of pythonfmu and of the wrapper modules shadow the installed ones there, and pythonfmu's builder would
    not recognise the wrapper classes (or would pack FMUs without binaries).
    """
    import subprocess
    import sys

    out_dir = Path(out_dir or DEFAULT_OUT)
    specs = [s for s in FMUS if only is None or s.model in only]
    proc = subprocess.run(
        [sys.executable, "-m", "fmus.builder", str(out_dir), *[s.model for s in specs]],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    if proc.returncode != 0:
        raise RuntimeError(f"building the FMUs failed:\n{proc.stderr[-4000:]}")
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


if __name__ == "__main__":
    import sys

    _build_here(Path(sys.argv[1]), sys.argv[2:] or [s.model for s in FMUS])
