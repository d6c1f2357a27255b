"""Same bits on every CPU: the recorded outputs under CPU kernels forced through the environment.

numpy's OpenBLAS picks its kernels by CPU at run time (``OPENBLAS_CORETYPE`` forces one), numpy's ufuncs
dispatch to SIMD variants by CPU (``NPY_DISABLE_CPU_FEATURES`` turns them off) and glibc picks string and
math variants by CPU (``GLIBC_TUNABLES=glibc.cpu.hwcaps=-…`` hides a feature). Each environment below makes
this machine compute as another CPU would; every recorded output must come out byte for byte.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
from pneucosim.fmus.models import road

from tests import same_bits

ROOT = Path(__file__).resolve().parents[2]


def _numpy_features() -> tuple[list[str], list[str]]:
    """numpy's optional (dispatched) CPU features that this CPU has: all, and the AVX-512 ones."""
    try:
        from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
    except ImportError:  # numpy < 2
        from numpy.core._multiarray_umath import __cpu_dispatch__, __cpu_features__
    have = [f for f in __cpu_dispatch__ if __cpu_features__.get(f)]
    return have, [f for f in have if "512" in f or f == "X86_V4"]


def _environments() -> dict[str, dict[str, str]]:
    every, avx512 = _numpy_features()
    envs = {
        # the oldest OpenBLAS kernel (SSE3) and numpy without any SIMD variant
        "Prescott, no numpy SIMD": {
            "OPENBLAS_CORETYPE": "Prescott",
            "NPY_DISABLE_CPU_FEATURES": ",".join(every),
        },
        # an AVX2 CPU without AVX-512 (the AMD EPYC on which the recorded hashes once failed)
        "SandyBridge, no AVX-512": {
            "OPENBLAS_CORETYPE": "SandyBridge",
            "NPY_DISABLE_CPU_FEATURES": ",".join(avx512),
            "GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX512F,-AVX512VL,-AVX512BW,-AVX512DQ,-AVX512CD",
        },
    }
    for env in envs.values():
        if not env["NPY_DISABLE_CPU_FEATURES"]:
            del env["NPY_DISABLE_CPU_FEATURES"]  # numpy refuses an empty list on some versions
    return envs


def _digests(env: dict, out: Path, only: str = "all") -> dict:
    full = {**os.environ, **env, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run(
        [sys.executable, "-m", "tests.same_bits", str(out), only],
        cwd=ROOT, env=full, capture_output=True, text=True, timeout=900,
    )  # fmt: skip
    assert proc.returncode == 0, f"{env}: rc {proc.returncode}\n{proc.stderr[-3000:]}"
    return json.loads(proc.stdout.splitlines()[-1])


_PROBE = """
import numpy as np, sys
from pneucosim.fmus.models import road
r = road.Road(road.RoadParams(kind="iso8608", iso_class="D", seed=3))
rng = np.random.default_rng(0)
a, b = rng.uniform(-1, 1, 2000), rng.uniform(-50, 50, 2000)
print(repr([r(t) for t in (0.0, 0.0137, 1.5, 7.77, 123.4)]), float(a @ np.cos(b)))
"""


def test_the_iso_road_and_only_the_road_ignores_the_forced_kernels():
    """The road's values are the same under every environment, while a numpy dot product of cosines (what the
    road summed with before) moves: so the environments do force other kernels, and the road does not care."""
    runs = {}
    for name, env in {"default": {}, **_environments()}.items():
        proc = subprocess.run(
            [sys.executable, "-c", _PROBE],
            env={**os.environ, **env},
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert proc.returncode == 0, proc.stderr
        runs[name] = proc.stdout.rsplit(" ", 1)
    values = {name: v[0] for name, v in runs.items()}
    assert len(set(values.values())) == 1, values
    # two forced kernels, so that the check holds whatever this process's environment forces already
    dots = {name: v[1] for name, v in runs.items()}
    assert dots["Prescott, no numpy SIMD"] != dots["SandyBridge, no AVX-512"], (
        "OPENBLAS_CORETYPE had no effect"
    )


def test_the_iso_road_is_summed_in_index_order():
    """The road is a plain sum of its harmonics, term after term (no pairwise or BLAS order)."""
    r = road.Road(road.RoadParams(kind="iso8608", n_harmonics=50, seed=5))
    t = 0.731
    z = 0.0
    for a, w, ph in zip(r._amp, r._omega, r._phase):
        z += a * math.cos(w * t + ph)
    zdot = 0.0
    for a, w, ph in zip(r._amp, r._omega, r._phase):
        zdot += (a * w) * math.sin(w * t + ph)
    assert r(t) == (z - r._offset, -zdot)


@pytest.mark.integration
@pytest.mark.slow
def test_every_recorded_output_is_the_same_under_forced_cpu_kernels(tmp_path):
    """Every shipped scenario's results.csv, the shipped sweep's table and a short tuning's log, under two
    forced environments at once (one process each); both equal the recording where the platform's libm is
    the recording's, else each other and this process's default environment."""
    envs = _environments()
    with ThreadPoolExecutor(max_workers=2) as pool:
        jobs = [(env, tmp_path / f"env{i}") for i, env in enumerate(envs.values())]
        got = dict(zip(envs, pool.map(lambda job: _digests(*job), jobs)))
    gap = same_bits.platform_gap()
    if gap is None:
        want = same_bits.recorded()
        want = {k: want[k] for k in next(iter(got.values()))}
    else:
        want = _digests({}, tmp_path / "default")
    for name, digests in got.items():
        for kind, table in want.items():
            moved = sorted(k for k, sha in table.items() if digests[kind].get(k) != sha)
            assert not moved, f"{name} ({gap or 'recorded digests'}): {kind} moved for {moved}"


@pytest.mark.integration
def test_the_short_tuning_log_is_the_recorded_one(tmp_path):
    """The tuning part of the recording in this process's own environment (the scenarios and the sweep are
    checked against it by ``test_kernels`` and ``test_sweep``)."""
    if same_bits.platform_gap() is not None:
        pytest.skip(f"recorded on another platform: {same_bits.platform_gap()}")
    got = same_bits.digests(tmp_path, only="tune")
    assert (
        got["tuning_log_sha256_without_wall_time"]
        == same_bits.recorded()["tuning_log_sha256_without_wall_time"]
    )
