"""The compiled kernels (fmus/numerics/native) against the Python modules they repeat: the same bits, every path.

Each test forces each path (``native.select`` in this process, ``PNEUCOSIM_KERNELS`` in a subprocess and in
the FMUs it loads) and compares exactly: no tolerance, since the chattering loop would grow any difference.
"""

from __future__ import annotations

import hashlib
import os
import random
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
from pneucosim import controller as ctl
from pneucosim.controller import core, endstop, variants
from pneucosim.fmus.models import plant, valve
from pneucosim.fmus.numerics import native
from pneucosim.fmus.wrappers import builder
from pneucosim.orchestrator.engine import scenario
from pneucosim.orchestrator.studies import metrics, reference

from tests import same_bits

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = sorted(p for p in (ROOT / "scenarios").glob("*.toml") if not p.name.startswith("sweep-"))


@pytest.fixture
def both_paths():
    """Run the body with ``native.select(mode)``; the process's mode is put back afterwards."""
    before = native.mode()
    if native.library() is None and shutil.which(os.environ.get("CC") or "cc") is None:
        pytest.skip(f"no C compiler on this machine: the kernels cannot be built ({native.describe()})")
    assert native.library() is not None, f"the kernels do not load here: {native.describe()}"
    yield native.select
    native.select(before)


def _states(variant: str, rng: random.Random, n: int, **changes):
    """``n`` controller states, measurements and times around the variant's initial state (``changes``: to
    the default gains)."""
    g = ctl.ControllerGains(variant=variant, **changes)
    s0 = core.init(g, (0.05, 0.0, 0.0, 0.0, 0.0), 0.0)
    for _ in range(n):
        scale = 1e-3 if rng.random() < 0.5 else 1.0  # small ones keep the LQR inside the valve's range
        y = tuple(scale * rng.uniform(-0.1, 0.1) for _ in range(4)) + (
            9.81 + scale * rng.uniform(-20.0, 20.0),
        )
        x = tuple(a + rng.gauss(0.0, 1e-2 * (1.0 + abs(a))) for a in s0.x)
        counters = (rng.randrange(100), rng.uniform(0, 1), rng.randrange(100), rng.uniform(0, 1))
        yield g, ctl.ControllerState(x, *counters), y, rng.uniform(0.0, 10.0)


#: the end-stop supervisor on, with thresholds inside the travel ``_states`` draws (up to 0.2 m): both sides
#: override the command, and clip it at u_L
ENDSTOP = {"endstop_bump": 0.03, "endstop_rebound": 0.02}


@pytest.mark.parametrize("changes", [{}, ENDSTOP], ids=["", "end stop"])
@pytest.mark.parametrize("variant", ctl.VARIANTS)
def test_controller_kernel_gives_the_python_bits(variant, changes, both_paths):
    rng = random.Random(f"kernels-{variant}")
    overridden = 0
    for g, state, y, t in _states(variant, rng, 300, **changes):
        own = variants.of(g).command(state.x, y, t, g)[0]
        overridden += endstop.supervise(own, y, g) != own
        got = {}
        for mode in ("python", "native"):
            both_paths(mode)
            new = core.advance(state, y, t, 1e-3, g)
            got[mode] = (
                new,
                core.outputs(new, y, t, g),
                core.continuous(state.x, y, t, g),
                core.step(state, y, t, 1e-3, g),
                core.flags(state, y, t, g),
            )
        assert got["native"] == got["python"], (variant, state, y, t)
    assert (overridden > 50) == bool(changes), overridden


@pytest.mark.parametrize("variant", ctl.VARIANTS)
def test_the_stepper_an_fmu_holds_is_the_functions_step_for_step(variant, both_paths):
    g = ctl.ControllerGains(variant=variant)
    rng = random.Random(f"stepper-{variant}")
    ys = [tuple(rng.uniform(-0.05, 0.05) for _ in range(4)) + (rng.uniform(-5, 5),) for _ in range(60)]
    trace = {}
    for mode in ("python", "native"):
        both_paths(mode)
        state = core.init(g, ys[0], 0.0)
        stepper, got = ctl.Stepper(g, state), []
        for k, y in enumerate(ys):
            t = k * 1e-3
            state = core.advance(state, y, t, 1e-3, g)
            stepper.advance(y, t, 1e-3)
            assert stepper.outputs(y, t + 1e-3) == core.outputs(state, y, t + 1e-3, g)
            got.append(stepper.state)
        assert got[-1] == state
        trace[mode] = got
    assert trace["native"] == trace["python"]


def test_a_non_finite_controller_state_raises_the_python_error_and_keeps_the_state(both_paths):
    g = ctl.ControllerGains(omegaG=1e300)
    x = list(core.init(g, (0.05, 0, 0, 0, 0), 0.0).x)
    x[48:51] = [1e300, 1e300, 1e300]
    state = ctl.ControllerState(tuple(x))
    messages = []
    for mode in ("python", "native"):
        both_paths(mode)
        stepper = ctl.Stepper(g, state)
        with pytest.raises(ArithmeticError) as err:
            stepper.advance((0.05, 0.0, 0.0, 0.0, 0.0), 0.0, 1e-3)
        assert stepper.state == state
        messages.append(str(err.value))
    assert messages[0] == messages[1] and "non-finite" in messages[0]


def test_guard_and_ppf_counters_agree_when_they_count(both_paths):
    """States far from the bounds: the PPF violation and guard counters move, alike on both paths."""
    g = ctl.ControllerGains(lambda_0=0.01, lambda_inf=0.001)
    x = list(core.init(g, (0.05, 0, 0, 0, 0), 0.0).x)
    x[48:51] = [-1.0, -1.0, -1.0]  # theta_G^T S_G < guard: the guard is active
    state, y = ctl.ControllerState(tuple(x)), (0.05, 0.0, 0.0, 0.0, 0.0)
    got = []
    for mode in ("python", "native"):
        both_paths(mode)
        got.append(core.advance(state, y, 1.0, 1e-3, g))
    assert got[0] == got[1]
    assert got[0].ppf_violations == 4 and got[0].guard_active == 4


def test_plant_kernel_gives_the_python_bits(both_paths):
    rng = random.Random("kernels-plant")
    p = plant.PlantParams()
    for _ in range(500):
        x = [rng.uniform(-0.05, 0.05), rng.uniform(-1, 1), rng.uniform(-0.02, 0.02), rng.uniform(-1, 1)]
        x.append(rng.uniform(1e5, 5e5))
        u = [rng.uniform(-0.2, 0.2), rng.uniform(-0.02, 0.02), rng.uniform(-0.2, 0.2)]
        t = rng.uniform(0.0, 10.0)
        got = []
        for mode in ("python", "native"):
            both_paths(mode)
            got.append(plant.advance(t, x, 1e-3, u, p))
        assert got[0] == got[1]


def test_a_collapse_inside_the_kernel_raises_the_python_error(both_paths):
    """The kernel hands a step it cannot finish back to Python, whose message says what happened."""
    p = plant.PlantParams()
    x = [-0.17, -50.0, 0.0, 0.0, 2e5]
    messages = []
    for mode in ("python", "native"):
        both_paths(mode)
        with pytest.raises(ArithmeticError) as err:
            plant.advance(0.0, x, 1e-3, [0.0, 0.0, 0.0], p)
        messages.append(str(err.value))
    assert messages[0] == messages[1] and "bellow collapsed" in messages[0]


@pytest.mark.parametrize(
    "tau, x5_source, changes",
    [(0.0, "pressure", {}), (0.01, "pressure", {}), (0.0, "plant", {}), (0.0, "pressure", ENDSTOP)],
)
@pytest.mark.parametrize("variant", ctl.VARIANTS)
def test_reference_rhs_gives_the_python_bits(variant, tau, x5_source, changes, both_paths):
    both_paths("native")
    loop = reference.ClosedLoop(
        plant.PlantParams(),
        valve.ValveParams(tau=tau),
        reference.road.RoadParams(),
        ctl.ControllerGains(variant=variant, x5_source=x5_source, **changes),
        {r: r for r in reference.ROLES.values()},
    )
    rng = random.Random(f"rhs-{variant}-{tau}")
    X0 = np.array(loop.initial(0.0))
    for _ in range(200):
        X = X0 + rng.gauss(0.0, 1e-3) * (1.0 + np.abs(X0))
        X[5] = rng.uniform(-12.0, 12.0)
        if changes:  # travel and its rate on both sides of both stops' thresholds
            X[2], X[3] = X[0] + rng.uniform(-0.06, 0.06), X[1] + rng.uniform(-1.0, 1.0)
        t = rng.uniform(0.0, 10.0)
        assert list(loop.rhs(t, X)) == list(np.asarray(loop.python_rhs(t, X), dtype=float))


def test_reference_through_scipy_is_bit_identical_both_ways(both_paths):
    """``solve_ivp`` over the compiled right-hand side and over the Python one: the same bits."""
    sc = scenario.load(ROOT / "scenarios" / "paper-sine.toml").with_changes(stop_time=2.0)
    runs = {}
    for mode in ("python", "native"):
        both_paths(mode)
        runs[mode] = reference.simulate(sc, tolerances=reference.Tolerances(integrator="scipy"))
        assert runs[mode].metadata["reference"]["rhs"] == mode
    assert (
        runs["native"].metadata["reference"]["rhs_calls"] == runs["python"].metadata["reference"]["rhs_calls"]
    )
    for name, values in runs["python"].signals.items():
        assert np.array_equal(runs["native"].signals[name], values), name


def test_the_native_integrator_carries_scipys_dop853_tableau():
    from pneucosim.fmus.numerics.native import dop853_tableau as ours
    from scipy.integrate._ivp import dop853_coefficients as scipys

    for name in ("A", "B", "C", "E3", "E5", "D"):
        assert list(getattr(ours, name)) == list(np.ravel(getattr(scipys, name))), name


def _both_integrators(name: str, stop: float):
    sc = scenario.load(ROOT / "scenarios" / f"{name}.toml").with_changes(stop_time=stop)
    runs = {
        i: reference.simulate(sc, tolerances=reference.Tolerances(integrator=i)) for i in ("native", "scipy")
    }
    assert runs["native"].metadata["reference"]["integrator"] == "pneucosim kernels"
    assert runs["scipy"].metadata["reference"]["integrator"] == "scipy solve_ivp"
    return runs


def test_the_native_integrator_is_scipys_dop853_to_rounding_on_a_smooth_loop():
    """The passive loop has no switching: the two DOP853 differ only in the order of their sums."""
    runs = _both_integrators("paper-sine-passive", 10.0)
    nfev = [r.metadata["reference"]["rhs_calls"] for r in runs.values()]
    assert nfev[0] == nfev[1]  # the same steps, accepted and rejected
    for name, values in runs["scipy"].signals.items():
        scale = np.max(np.abs(values)) or 1.0
        assert np.max(np.abs(runs["native"].signals[name] - values)) <= 1e-13 * scale, name


def test_the_native_integrator_agrees_with_scipy_where_the_valve_chatters():
    """Where the command saturates like a relay, rounding moves switching instants: the solutions part at
    the level the tolerance allows, the ride metrics agree (measured 1.1e-6; bar 1e-5)."""
    runs = _both_integrators("paper-sine", 10.0)
    a, b = (metrics.compute(r.signals) for r in (runs["native"], runs["scipy"]))
    for k in ("rms_acceleration", "wk_rms_acceleration", "max_abs_rsd", "max_rtf", "rms_applied_voltage"):
        assert a[k] == pytest.approx(b[k], rel=1e-5), k


def _run(sc: Path, mode: str, out: Path) -> bytes:
    env = {**os.environ, "PNEUCOSIM_KERNELS": mode}
    proc = subprocess.run(
        [sys.executable, "-m", "pneucosim.orchestrator.cli", "run", str(sc), "--out", str(out), "--quiet"],
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
    )
    assert proc.returncode == 0, proc.stderr
    return (out / "results.csv").read_bytes()


@pytest.mark.integration
def test_every_shipped_scenario_is_bit_identical_both_ways(tmp_path):
    """``pneucosim run`` of each shipped scenario, its FMUs computing natively and in Python."""
    builder.ensure_built()
    jobs = [(sc, mode) for sc in SHIPPED for mode in ("python", "native")]
    with ThreadPoolExecutor(max_workers=2) as pool:
        csv = dict(zip(jobs, pool.map(lambda j: _run(j[0], j[1], tmp_path / f"{j[0].stem}-{j[1]}"), jobs)))
    different = [sc.name for sc in SHIPPED if csv[sc, "python"] != csv[sc, "native"]]
    assert not different
    assert len(SHIPPED) >= 10
    # and both are the recorded outputs, wherever the one platform dependency (glibc's libm) is the same
    if same_bits.platform_gap() is None:
        now = {sc.stem: hashlib.sha256(csv[sc, "native"]).hexdigest() for sc in SHIPPED}
        moved = [k for k, sha in same_bits.recorded()["results_csv_sha256"].items() if now.get(k) != sha]
        assert not moved, f"results.csv differs from the recorded outputs: {moved}"


def test_the_kernel_mode_is_checked_before_any_work(tmp_path):
    env = {**os.environ, "PNEUCOSIM_KERNELS": "fortran"}
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "pneucosim.orchestrator.cli",
            "run",
            "scenarios/paper-sine.toml",
            "--out",
            str(tmp_path / "o"),
        ],
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
    )
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "PNEUCOSIM_KERNELS = 'fortran': must be one of auto, native, python" in proc.stderr
    assert not (tmp_path / "o").exists()


def test_fmus_bundle_the_kernels_for_this_platform(fmu_dir):
    import zipfile

    for model, expect in (  # every FMU: the valve's equations are simple enough for Python
        ("AdaptiveFuzzyController", True),
        ("PneumaticQuarterCar", True),
        ("RoadProfile", True),  # its ISO 8608 sums (pnc_road_iso)
    ):
        names = zipfile.ZipFile(fmu_dir / f"{model}.fmu").namelist()
        libs = [
            n for n in names if f"/fmus/numerics/native/{native.platform_tag()}/{native.library_name()}" in n
        ]
        assert bool(libs) is expect, model


@pytest.mark.integration
def test_a_build_without_a_c_compiler_says_so_and_strict_fails(tmp_path):
    """With an empty kernel cache and no C compiler, ``pneucosim build`` warns that the FMUs will compute in
    Python (several times slower), and ``--strict`` exits 1 before building anything."""
    env = {**os.environ, "CC": str(tmp_path / "no-such-cc"), "XDG_CACHE_HOME": str(tmp_path / "cache")}
    proc = subprocess.run(
        [sys.executable, "-m", "pneucosim.orchestrator.cli", "build", "--out", str(tmp_path / "fmus")],
        capture_output=True, text=True, env=env, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "warning: FMUs built without compiled kernels (they will run in Python)" in proc.stderr
    assert "Traceback" not in proc.stderr
    import zipfile

    names = zipfile.ZipFile(tmp_path / "fmus" / "PneumaticQuarterCar.fmu").namelist()
    assert not [n for n in names if "/fmus/numerics/native/" in n and n.endswith(native.cache.SUFFIX)]
    proc = subprocess.run(
        [sys.executable, "-m", "pneucosim.orchestrator.cli", "build", "--strict", "--out", str(tmp_path / "s")],
        capture_output=True, text=True, env=env, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 1
    assert "--strict: the compiled kernels cannot be built" in proc.stderr
    assert not list((tmp_path / "s").glob("*.fmu"))
