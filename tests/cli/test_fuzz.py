"""Fuzzing every file a user writes: scenario TOML and SSD systems (and sweep files, in test_sweep). Each
generated case must end in a clear error naming the file and exit status 2, or be valid (exit 0): never a
traceback, never a hang. 1000 cases per format."""

from __future__ import annotations

import contextlib
import io
import json
import math
import re
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pneucosim.orchestrator.cli import main

pytestmark = pytest.mark.integration
ROOT = Path(__file__).resolve().parents[2]
BUILD = (ROOT / "fmus" / "build").as_posix()
# on top of the session's fixed, database-free profile (conftest.py): the same 1000 cases every run
CASES = settings(max_examples=1000, suppress_health_check=list(HealthCheck))


def toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        text = repr(v)
        return text if any(c in text for c in ".en") else text + ".0"
    if isinstance(v, str):
        return json.dumps(v)  # JSON string escapes are valid TOML basic-string escapes
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{toml_key(k)} = {toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


def toml_key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k)


def to_toml(d: dict, prefix: str = "") -> str:
    scalars = {k: v for k, v in d.items() if not isinstance(v, dict) or not v or prefix.count(".") >= 1}
    tables = {k: v for k, v in d.items() if k not in scalars}
    lines = [f"{toml_key(k)} = {toml_value(v)}" for k, v in scalars.items()]
    for k, v in tables.items():
        name = f"{prefix}{toml_key(k)}"
        lines += ["", f"[{name}]", to_toml(v, name + ".")]
    return "\n".join(lines)


BASE = {
    "description": "fuzz",
    "system": "loop.ssd",
    "experiment": {"start_time": 0.0, "stop_time": 0.01},
    "master": {"algorithm": "jacobi", "step": 1e-3},
    "output": {"interval": 1e-3, "variables": ["plant.z_s", "controller.u"]},
    "parameters": {"plant": {"dm_s": 0.0}, "controller": {"variant": "proposed"}, "road": {"kind": "sine"}},
}
PATHS = [
    (),
    ("experiment",),
    ("master",),
    ("output",),
    ("parameters",),
    ("parameters", "plant"),
    ("parameters", "controller"),
    ("parameters", "road"),
]
junk = st.one_of(
    st.integers(-(10**6), 10**6),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12),
    st.booleans(),
    st.lists(st.integers(-3, 3), max_size=3),
    st.builds(dict),  # a fresh table per draw: a shared {} would be mutated by later draws
    st.sampled_from(
        [
            "plant.nothing",
            "tyre.z",
            "jacobi",
            "gauss-seidel",
            "sine",
            "iso8608",
            "B",
            "back_cfc",
            "m_s0",
            -1.0,
            0.0,
            1e300,
            1e-300,
        ]
    ),
)
keys = st.one_of(
    st.sampled_from(
        [
            "name",
            "system",
            "stop_time",
            "start_time",
            "step",
            "algorithm",
            "interval",
            "variables",
            "m_s0",
            "variant",
            "kind",
            "rho_m",
            "tau_min",
            "lambda_inf",
            "plant",
            "tyre",
            "step_timeout",
            "initial_exchange",
            "seed",
            "bogus",
        ]
    ),
    st.text(min_size=1, max_size=8),
)


@st.composite
def scenarios(draw):
    d = json.loads(json.dumps(BASE))
    for _ in range(draw(st.integers(1, 4))):
        path = draw(st.sampled_from(PATHS))
        table = d
        for p in path:
            table = table.setdefault(p, {}) if isinstance(table, dict) else {}
        if not isinstance(table, dict):
            continue
        action = draw(st.sampled_from(["set", "delete", "add"]))
        if action == "delete" and table:
            table.pop(draw(st.sampled_from(sorted(table))))
        elif action == "set" and table:
            table[draw(st.sampled_from(sorted(table)))] = draw(junk)
        else:
            table[draw(keys)] = draw(junk)
    return to_toml(d)


def _check(tmp: Path, text: str) -> None:
    path = tmp / "s.toml"
    path.write_text(text)
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(["check", str(path)])
    assert code in (0, 2), (code, text, err.getvalue())
    if code == 2:
        named = str(path) in err.getvalue() or str(tmp / "loop.ssd") in err.getvalue()
        assert named and "Traceback" not in err.getvalue(), (text, err.getvalue())


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("fuzz")
    (tmp / "loop.ssd").write_text(
        (ROOT / "scenarios" / "paper-loop.ssd").read_text().replace("../fmus/build", BUILD)
    )
    return tmp


@CASES
@given(text=st.one_of(scenarios(), st.text(max_size=200), scenarios().map(lambda t: t[: len(t) // 2])))
def test_scenario_files(workdir, text):
    _check(workdir, text)


SSD_TEXT = (ROOT / "scenarios" / "paper-loop.ssd").read_text().replace("../fmus/build", BUILD)
CONNECTION = (
    '      <ssd:Connection startElement="{}" startConnector="{}" endElement="{}" endConnector="{}"/>\n'
)
NAMES = ["road", "plant", "controller", "valve", "ghost", ""]
VARS = ["z_s", "u", "mdot", "P", "z_r", "x5", "nothing", "RSD"]


@st.composite
def systems(draw):
    text = SSD_TEXT
    for _ in range(draw(st.integers(1, 3))):
        action = draw(
            st.sampled_from(
                [
                    "truncate",
                    "drop_component",
                    "retarget",
                    "loop",
                    "duplicate",
                    "source",
                    "garbage",
                    "transform",
                    "nested",
                    "connect",
                ]
            )
        )
        if action == "truncate":
            text = text[: draw(st.integers(0, len(text)))]
        elif action == "drop_component":
            name = draw(st.sampled_from(NAMES[:4]))
            text = re.sub(rf'<ssd:Component name="{name}".*?</ssd:Component>', "", text, flags=re.S)
        elif action == "retarget":
            attr = draw(st.sampled_from(["startElement", "startConnector", "endElement", "endConnector"]))
            text = text.replace(f'{attr}="', f'{attr}="{draw(st.sampled_from(NAMES + VARS))}', 1)
        elif action == "loop":  # direct feedthrough back into itself: u depends on z_s, mdot on u
            text = text.replace(
                "</ssd:Connections>",
                CONNECTION.format(
                    *draw(
                        st.sampled_from(
                            [("controller", "u", "controller", "z_s"), ("valve", "mdot", "valve", "u")]
                        )
                    )
                )
                + "</ssd:Connections>",
            )
        elif action == "duplicate":
            text = text.replace(
                "</ssd:Connections>", CONNECTION.format("road", "z_r", "plant", "z_r") + "</ssd:Connections>"
            )
        elif action == "source":
            text = text.replace(
                "RoadProfile.fmu", draw(st.sampled_from(["Missing.fmu", "", "../x.fmu", "a b.fmu"]))
            )
        elif action == "garbage":
            i = draw(st.integers(0, len(text)))
            text = text[:i] + draw(st.text(max_size=5)) + text[i:]
        elif action == "transform":
            text = text.replace(
                'endConnector="z_r"/>',
                'endConnector="z_r"><ssd:LinearTransformation factor="2"/></ssd:Connection>',
                1,
            )
        elif action == "nested":
            text = text.replace("<ssd:Elements>", '<ssd:Elements><ssd:System name="inner"/>', 1)
        else:
            text = text.replace(
                "</ssd:Connections>",
                CONNECTION.format(
                    draw(st.sampled_from(NAMES)),
                    draw(st.sampled_from(VARS)),
                    draw(st.sampled_from(NAMES)),
                    draw(st.sampled_from(VARS)),
                )
                + "</ssd:Connections>",
            )
    return text


@CASES
@given(ssd=systems())
def test_system_files(workdir, ssd):
    (workdir / "loop.ssd").write_text(ssd)
    try:
        _check(workdir, to_toml(BASE))
    finally:
        (workdir / "loop.ssd").write_text(SSD_TEXT)
