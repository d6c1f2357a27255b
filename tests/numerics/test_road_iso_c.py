"""``fmus/numerics/native/road_iso.c`` gives, bit for bit, the ISO 8608 coefficients ``Road.__init__`` draws with numpy.

The C file mirrors numpy's SeedSequence, PCG64 and ``Generator.uniform`` and road.py's scalar arithmetic; it
is compiled here with ``cc`` and the flags it is meant for, and its packed array compared byte for byte with
``Road.iso_packed``. The seeding and the raw PCG64 stream are checked on their own too, to tell which stage
went wrong when the packed arrays differ.
"""

from __future__ import annotations

import ctypes
import random
import shutil
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pneucosim.fmus.models import road

SOURCE = Path(__file__).resolve().parents[2] / "fmus" / "numerics" / "native" / "road_iso.c"
CFLAGS = ["-O2", "-std=c99", "-ffp-contract=off", "-fno-fast-math"]

EDGE_SEEDS = [0, 1, 8608, 2**32 - 1, 2**32, 2**63 - 1]
_draw = random.Random(1)
SEEDS = EDGE_SEEDS + [_draw.randrange(2**63) for _ in range(20)]
CLASSES = tuple(road.ISO8608_GD0)  # "A".."H"
N_HARMONICS = (1, 7, 2000)
SPEEDS = (16.6667, 20 / 3.6)


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    if shutil.which("cc") is None:
        pytest.skip("no C compiler (cc)")
    suffix = ".dylib" if sys.platform == "darwin" else ".so"
    out = tmp_path_factory.mktemp("road_iso") / f"libroad_iso{suffix}"
    cmd = ["cc", *CFLAGS, "-Wall", "-Wextra", "-shared", "-fPIC", "-o", str(out), str(SOURCE), "-lm"]
    done = subprocess.run(cmd, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "warning" not in done.stderr, done.stderr
    so = ctypes.CDLL(str(out))
    so.pnc_road_iso_coefficients.restype = ctypes.c_int
    so.pnc_road_iso_coefficients.argtypes = [ctypes.c_ulonglong, ctypes.c_int] + [ctypes.c_double] * 4
    so.pnc_road_iso_coefficients.argtypes += [ctypes.POINTER(ctypes.c_double)]
    so.pnc_road_iso_seed_state.restype = None
    so.pnc_road_iso_seed_state.argtypes = [ctypes.c_ulonglong, ctypes.POINTER(ctypes.c_uint64)]
    so.pnc_road_iso_pcg64_raw.restype = None
    so.pnc_road_iso_pcg64_raw.argtypes = [ctypes.c_ulonglong, ctypes.c_int, ctypes.POINTER(ctypes.c_uint64)]
    return so


def c_packed(lib, p: road.RoadParams) -> bytes:
    n = p.n_harmonics
    buf = (ctypes.c_double * (2 + 4 * n))()
    rc = lib.pnc_road_iso_coefficients(
        p.seed, n, p.n_min, p.n_max, road.ISO8608_GD0[p.iso_class], p.speed, buf
    )
    assert rc == 0
    return bytes(buf)


def first_difference(got: bytes, want: bytes, n: int) -> str:
    """Where two packed arrays first differ, named by field: the failure message."""
    a = struct.unpack(f"{len(got) // 8}d", got)
    b = struct.unpack(f"{len(want) // 8}d", want)
    if len(a) != len(b):
        return f"lengths differ: {len(a)} != {len(b)}"
    names = ["n", "offset"] + [f"{f}[{i}]" for f in ("amp", "amp_omega", "omega", "phase") for i in range(n)]
    for name, x, y in zip(names, a, b):
        if struct.pack("d", x) != struct.pack("d", y):
            return f"{name}: C {x!r} != road.py {y!r}"
    return "no difference"


@pytest.mark.parametrize("seed", SEEDS)
def test_seed_sequence_and_pcg64_stream(lib, seed):
    state = (ctypes.c_uint64 * 4)()
    lib.pnc_road_iso_seed_state(seed, state)
    assert list(state) == np.random.SeedSequence(seed).generate_state(4, np.uint64).tolist()
    raw = (ctypes.c_uint64 * 10)()
    lib.pnc_road_iso_pcg64_raw(seed, 10, raw)
    assert list(raw) == np.random.PCG64(seed).random_raw(10).tolist()


@pytest.mark.parametrize("k, seed", list(enumerate(SEEDS)))
def test_packed_coefficients_are_road_py_bits(lib, k, seed):
    j = 0
    for n in N_HARMONICS:
        for speed in SPEEDS:
            iso_class = CLASSES[(k + j) % len(CLASSES)]  # every class comes up across the seeds
            j += 1
            p = road.RoadParams(kind="iso8608", iso_class=iso_class, seed=seed, speed=speed, n_harmonics=n)
            want = bytes(road.Road(p).iso_packed)
            got = c_packed(lib, p)
            assert got == want, f"{p}: {first_difference(got, want, n)}"


@pytest.mark.parametrize("iso_class", CLASSES)
def test_every_class_and_other_bands(lib, iso_class):
    for n_min, n_max in ((0.011, 2.83), (0.05, 10.0)):
        p = road.RoadParams(
            kind="iso8608",
            iso_class=iso_class,
            seed=8608,
            speed=30.0,
            n_harmonics=500,
            n_min=n_min,
            n_max=n_max,
        )
        want = bytes(road.Road(p).iso_packed)
        got = c_packed(lib, p)
        assert got == want, f"{p}: {first_difference(got, want, p.n_harmonics)}"


@pytest.mark.parametrize("n", [0, -1])
def test_n_below_one_is_refused(lib, n):
    buf = (ctypes.c_double * 6)(*[7.0] * 6)
    assert lib.pnc_road_iso_coefficients(8608, n, 0.011, 2.83, road.ISO8608_GD0["B"], 16.6667, buf) == -1
    assert list(buf) == [7.0] * 6  # nothing written
