"""Fuzzing: bad scenario files, mutated URDFs, bad array arguments and damaged result files
reach only `pegasus.errors` exceptions (with a message), or succeed; never another type.

Budgets are bounded for CI (see docs/reliability.md). Set PEGASUS_FUZZ_EXAMPLES=N to run every
property with N examples (the release run), e.g.

    PEGASUS_FUZZ_EXAMPLES=2000 python -m pytest tests/test_fuzz.py -p no:cacheprovider -s

The number of inputs tried per kind is printed at the end of the module (visible with -s).
"""

from __future__ import annotations

import collections
import copy
import os
import subprocess
import sys
import tempfile
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from conftest import stderr_lines
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pegasus.errors import PegasusError
from pegasus.scenario import Scenario, build, paper_scenario, run_scenario

ENV_EXAMPLES = int(os.environ.get("PEGASUS_FUZZ_EXAMPLES", "0") or 0)
URDF_TEXT = (Path(__file__).resolve().parents[1] / "urdf" / "pegasus.urdf").read_text()
BASE = paper_scenario().to_dict()
TRIED: collections.Counter[str] = collections.Counter()
OUTCOMES: collections.Counter[str] = collections.Counter()


def budget(n: int) -> settings:
    """Hypothesis settings: ``n`` examples (or PEGASUS_FUZZ_EXAMPLES), no deadline."""
    return settings(
        max_examples=ENV_EXAMPLES or n,
        deadline=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    )


@pytest.fixture(scope="module", autouse=True)
def _report_counts():
    yield
    print("\nfuzz inputs tried per kind:", dict(sorted(TRIED.items())))
    print("fuzz outcomes:", dict(sorted(OUTCOMES.items())))


def only_pegasus_errors(kind: str, fn, *args):
    """Call ``fn``; a PegasusError with a message is fine, any other exception fails."""
    TRIED[kind] += 1
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            out = fn(*args)
    except PegasusError as exc:
        OUTCOMES[f"{kind}:{type(exc).__name__}"] += 1
        assert str(exc).strip(), f"{type(exc).__name__} with an empty message"
        return None
    except Exception as exc:  # the bug class this module hunts
        pytest.fail(f"{kind}: {type(exc).__name__} escaped (not a PegasusError): {exc!r}")
    OUTCOMES[f"{kind}:ok"] += 1
    return out


# ------------------------------------------------------------------------------ scenarios
NASTY_FLOATS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, -1.0, 1e308, -1e308, 5e-324, 1e-300, 1e12, -1e12, 1e6]),
)
LEAF = st.one_of(
    NASTY_FLOATS,
    st.integers(min_value=-(2**70), max_value=2**70),
    st.booleans(),
    st.text(max_size=8),
    st.sampled_from(["smc", "pd", "full", "output", "urdf", "pegasus", "ur5", "nonlinear"]),
)
VALUE = st.recursive(
    LEAF,
    lambda inner: st.lists(inner, max_size=5) | st.dictionaries(st.text(max_size=5), inner),
    max_leaves=8,
)
SECTIONS = sorted(k for k, v in BASE.items() if isinstance(v, dict))
KEYS = sorted({(s, k) for s in SECTIONS for k in BASE[s]})


@st.composite
def mutated_scenario_dicts(draw) -> dict:
    """The paper scenario's dict with keys set to nasty values, removed or added."""
    d = copy.deepcopy(BASE)
    for _ in range(draw(st.integers(1, 4))):
        op = draw(st.sampled_from(["set", "set", "set", "drop_key", "drop_section", "add", "top"]))
        if op == "set":
            sec, key = draw(st.sampled_from(KEYS))
            if isinstance(d.get(sec), dict):
                d[sec][key] = draw(VALUE)
        elif op == "drop_key":
            sec, key = draw(st.sampled_from(KEYS))
            if isinstance(d.get(sec), dict):
                d[sec].pop(key, None)
        elif op == "drop_section":
            d.pop(draw(st.sampled_from(SECTIONS)), None)
        elif op == "add":
            sec = draw(st.sampled_from([*SECTIONS, "bogus"]))
            if isinstance(d.setdefault(sec, {}), dict):
                d[sec][draw(st.sampled_from(["bogus", "lambda_", "x0", "q"]))] = draw(VALUE)
        else:
            d[draw(st.sampled_from([*d, "extra"]))] = draw(VALUE)
    return d


def _like(draw, v):
    """A value of the same TOML type as ``v`` but extreme (negative, zero, huge, resized)."""
    if isinstance(v, bool):
        return draw(st.booleans())
    if isinstance(v, int):
        return draw(st.sampled_from([-1, 0, 1, 2**63 - 1, -(2**63), v]))
    if isinstance(v, float):
        return draw(
            st.sampled_from([-1.0, 0.0, -0.0, 1e308, -1e308, 5e-324, 1e-12, 1e12, 720.0, v])
        )
    if isinstance(v, list):
        n = draw(st.sampled_from([len(v), len(v), 0, 1, 2, len(v) + 1]))
        proto = v[0] if v else 0.0
        return [_like(draw, proto) for _ in range(n)]
    if isinstance(v, str):
        return draw(st.sampled_from([v, "", "x", "full", "smc", "accel", "none", "nonlinear"]))
    return v


@st.composite
def extreme_scenario_dicts(draw) -> dict:
    """Well-typed scenarios with extreme values: they pass parsing and reach `build`."""
    d = copy.deepcopy(BASE)
    for _ in range(draw(st.integers(1, 3))):
        sec, key = draw(st.sampled_from(KEYS))
        d[sec][key] = _like(draw, d[sec][key])
    if draw(st.integers(0, 4)) == 0:  # optional keys absent from the paper scenario
        d["hinf"]["gamma"] = _like(draw, 300.0)
    if draw(st.integers(0, 4)) == 0:
        d["wall"]["point_m"] = _like(draw, [0.45, 0.0, 0.0])
        d["wall"]["normal"] = _like(draw, [-1.0, 0.0, 0.0])
    if draw(st.integers(0, 4)) == 0:
        d["reference"]["q_d_deg"] = _like(draw, [0.0, 53.0, 0.0])
    return d


def _from_dict_and_build(d: dict) -> None:
    scenario = Scenario.from_dict(d)
    text = scenario.to_toml()
    assert Scenario.from_toml_text(text) == scenario, "to_toml does not round-trip"
    build(scenario)


@budget(100)
@given(mutated_scenario_dicts())
def test_fuzz_scenario_dicts(d):
    only_pegasus_errors("scenario-dict", _from_dict_and_build, d)


@budget(60)
@given(extreme_scenario_dicts())
def test_fuzz_scenario_extreme_values(d):
    only_pegasus_errors("scenario-extreme", _from_dict_and_build, d)


TOML_TOKENS = [
    "nan",
    "inf",
    "-inf",
    "1e999",
    "-1",
    "0",
    '"x"',
    "[]",
    "[nan, nan, nan]",
    "true",
    "{}",
    "99999999999999999999",
    "[1, 2, 3, 4]",
    '""',
    "[[1]]",
    "1979-05-27T07:32:00Z",
]


@st.composite
def mutated_toml_texts(draw) -> str:
    lines = paper_scenario().to_toml().splitlines()
    for _ in range(draw(st.integers(1, 4))):
        i = draw(st.integers(0, len(lines) - 1))
        op = draw(st.sampled_from(["value", "value", "drop", "dup", "garbage", "header"]))
        if op == "value" and "=" in lines[i]:
            key = lines[i].split("=", 1)[0]
            lines[i] = f"{key}= {draw(st.sampled_from(TOML_TOKENS))}"
        elif op == "drop":
            del lines[i]
        elif op == "dup":
            lines.insert(i, lines[i])
        elif op == "garbage":
            lines.insert(i, draw(st.text(max_size=20)))
        else:
            lines.insert(i, f"[{draw(st.sampled_from([*SECTIONS, 'bogus', 'wall.x']))}]")
        if not lines:
            break
    text = "\n".join(lines)
    if draw(st.booleans()) and text:
        text = text[: draw(st.integers(0, len(text)))]
    return text


def _toml_and_build(text: str) -> None:
    build(Scenario.from_toml_text(text))


@budget(100)
@given(mutated_toml_texts())
def test_fuzz_scenario_toml_text(text):
    only_pegasus_errors("scenario-toml", _toml_and_build, text)


def _shrink_run(d: dict) -> None:
    s = Scenario.from_dict(d)
    run_scenario(s, duration=0.05)


@pytest.mark.slow
@settings(max_examples=ENV_EXAMPLES // 20 or 6, deadline=None)
@given(
    st.fixed_dictionaries(
        {
            "stiffness": st.floats(100.0, 1e5),
            "x0": st.floats(0.40, 0.50),
            "lam": st.floats(5.0, 80.0),
            "kind": st.sampled_from(["smc-hinf", "smc", "computed-torque", "pd"]),
            "mode": st.sampled_from(["output", "full"]),
            "rate": st.sampled_from([250.0, 500.0, 1000.0, 2000.0]),
        }
    )
)
def test_fuzz_valid_mutants_simulate(p):
    """A handful of valid mutants, simulated for 0.05 s: a result or a PegasusError."""
    d = copy.deepcopy(BASE)
    d["wall"]["stiffness_N_m"] = p["stiffness"]
    d["wall"]["x0_m"] = p["x0"]
    d["controller"]["lambda"] = [p["lam"]] * 3
    d["controller"]["kind"] = p["kind"]
    d["controller"]["mode"] = p["mode"]
    d["simulation"]["control_rate_hz"] = p["rate"]
    only_pegasus_errors("scenario-simulate", _shrink_run, d)


# ------------------------------------------------------------------------------ URDFs
NASTY_ATTRS = [
    "-1",
    "0",
    "nan",
    "inf",
    "-inf",
    "1e308",
    "1e400",
    "abc",
    "",
    "1 2",
    "0 0 0",
    "nan 0 0",
    "1 1 1",
    "-0.5 2 3",
    "-1e-3",
    "10",
]
JOINT_TYPES = ["revolute", "prismatic", "continuous", "fixed", "floating", "planar", "bogus", ""]
LINK_NAMES = ["nope", "base_link", "waist_link", "link1", "link2", "spring_tip"]


@st.composite
def mutated_urdfs(draw) -> str:
    root = ET.fromstring(URDF_TEXT)
    for _ in range(draw(st.integers(1, 4))):
        elements = list(root.iter())
        op = draw(
            st.sampled_from(
                ["drop", "attr", "type", "parent", "dup_joint", "dup_link", "inertia", "cycle"]
            )
        )
        el = elements[draw(st.integers(0, len(elements) - 1))]
        joints = root.findall("joint")
        if op == "drop" and el is not root:
            for parent in root.iter():
                if el in list(parent):
                    parent.remove(el)
                    break
        elif op == "attr" and el.attrib:
            el.set(draw(st.sampled_from(sorted(el.attrib))), draw(st.sampled_from(NASTY_ATTRS)))
        elif op == "type" and joints:
            draw(st.sampled_from(joints)).set("type", draw(st.sampled_from(JOINT_TYPES)))
        elif op == "parent" and joints:
            tag = draw(st.sampled_from(["parent", "child"]))
            end = draw(st.sampled_from(joints)).find(tag)
            if end is not None:
                end.set("link", draw(st.sampled_from(LINK_NAMES)))
        elif op == "dup_joint" and joints:
            dup = copy.deepcopy(draw(st.sampled_from(joints)))
            dup.set("name", dup.get("name", "") + draw(st.sampled_from(["", "_2"])))
            root.append(dup)
        elif op == "dup_link":
            root.append(copy.deepcopy(draw(st.sampled_from(root.findall("link") or [root]))))
        elif op == "inertia":
            tags = [e for e in root.iter() if e.tag in ("mass", "inertia")]
            if tags:
                e = draw(st.sampled_from(tags))
                if e.attrib:
                    e.set(
                        draw(st.sampled_from(sorted(e.attrib))),
                        draw(st.sampled_from(["-0.1", "0", "-1e-3", "1e9", "nan", "2", "-2"])),
                    )
        elif op == "cycle" and len(joints) >= 2:
            # make the first joint's parent the last joint's child: a loop, no root
            first, last = joints[0], joints[-1]
            p, c = first.find("parent"), last.find("child")
            if p is not None and c is not None:
                p.set("link", c.get("link", ""))
    text = ET.tostring(root, encoding="unicode")
    if draw(st.integers(0, 9)) == 0:
        text = text[: draw(st.integers(0, len(text)))]
    return text


_TMP = tempfile.TemporaryDirectory(prefix="pegasus-fuzz-")


def _load_and_use(text: str) -> None:
    from pegasus.dynamics import RobotModel

    path = Path(_TMP.name) / "fuzz.urdf"
    path.write_text(text)
    robot = RobotModel.from_urdf(path, "spring_tip")
    q = robot.neutral()
    outputs = [
        robot.mass_matrix(q),
        robot.gravity_torque(q),
        robot.tip_position(q),
        robot.forward_dynamics(q, np.zeros(robot.n), np.zeros(robot.n)),
    ]
    for out in outputs:  # an accepted model must have finite dynamics
        assert np.all(np.isfinite(out)), "accepted URDF gives non-finite dynamics"


@budget(150)
@given(mutated_urdfs())
def test_fuzz_urdf(text):
    only_pegasus_errors("urdf", _load_and_use, text)


@budget(40)
@given(st.binary(max_size=300) | st.text(max_size=300))
def test_fuzz_urdf_garbage(blob):
    text = blob.decode("latin-1") if isinstance(blob, bytes) else blob
    only_pegasus_errors("urdf-garbage", _load_and_use, "<robot name='x'>" + text)


# ------------------------------------------------------------------------------ arrays
ARRAY_LIKE = st.one_of(
    st.integers(0, 5).flatmap(
        lambda k: st.lists(NASTY_FLOATS, min_size=k, max_size=k).map(np.array)
    ),
    st.sampled_from([(3, 1), (1, 3), (2, 3), (3, 3), (0,), ()]).map(
        lambda shape: np.full(shape, 0.1)
    ),
    st.lists(st.floats(-4, 4), min_size=3, max_size=3),
    st.sampled_from([None, "abc", ["a", "b", "c"], [1, [2, 3]], {"q": 1}, object(), 1.0]),
)
METHODS = [
    ("mass_matrix", 1),
    ("coriolis_matrix", 2),
    ("gravity_torque", 1),
    ("nonlinear_effects", 2),
    ("inverse_dynamics", 3),
    ("forward_dynamics", 3),
    ("kinetic_energy", 2),
    ("potential_energy", 1),
    ("tip_position", 1),
    ("tip_jacobian", 1),
    ("tip_velocity", 2),
    ("to_urdf_coordinates", 1),
    ("from_urdf_coordinates", 1),
    ("summary", 1),
]


@budget(150)
@given(st.sampled_from(METHODS), st.lists(ARRAY_LIKE, min_size=3, max_size=3))
def test_fuzz_robot_model_arrays(pegasus_robot_session, method, args):
    name, arity = method
    fn = getattr(pegasus_robot_session, name)
    only_pegasus_errors("robot-arrays", fn, *args[:arity])


@budget(40)
@given(ARRAY_LIKE, ARRAY_LIKE)
def test_fuzz_forward_dynamics_tip_force(pegasus_robot_session, q, f):
    only_pegasus_errors(
        "robot-arrays", pegasus_robot_session.forward_dynamics, q, [0, 0, 0], [0, 0, 0], f
    )


@pytest.fixture(scope="module")
def pegasus_robot_session():
    import pegasus

    return pegasus.load_pegasus()


# ------------------------------------------------------------------------------ result files
@pytest.fixture(scope="module")
def result_bytes() -> bytes:
    import pegasus
    from pegasus.results import save_result

    robot = pegasus.load_pegasus()
    res = pegasus.simulate(
        robot,
        q0=[0.0, 1.2, 1.2],
        duration=0.05,
        wall=pegasus.Wall.paper(0.45, 1000.0),
        control_rate=200.0,
    )
    path = Path(_TMP.name) / "good.npz"
    save_result(res, path)
    return path.read_bytes()


@budget(80)
@given(st.data())
def test_fuzz_result_files(result_bytes, data):
    from pegasus.results import load_result

    raw = bytearray(result_bytes)
    op = data.draw(st.sampled_from(["truncate", "flip", "splice"]))
    if op == "truncate":
        raw = raw[: data.draw(st.integers(0, len(raw) - 1))]
    elif op == "flip":
        for _ in range(data.draw(st.integers(1, 8))):
            i = data.draw(st.integers(0, len(raw) - 1))
            raw[i] ^= data.draw(st.integers(1, 255))
    else:
        i = data.draw(st.integers(0, len(raw)))
        raw[i:i] = data.draw(st.binary(min_size=1, max_size=64))
    path = Path(_TMP.name) / "bad.npz"
    path.write_bytes(bytes(raw))
    only_pegasus_errors("result-file", load_result, path)


HEADER_KEYS = ["format", "format_version", "n_rows", "n_joints", "n_events", "control_rate",
               "status", "telemetry_keys", "metadata", "metadata_array_keys", "robot", "wall",
               "info", "seed"]
HEADER_VALUES = st.one_of(
    st.none(), st.booleans(), NASTY_FLOATS, st.integers(-(2**70), 2**70),
    st.text(max_size=12), st.lists(st.integers(-3, 3), max_size=3),
    st.dictionaries(st.text(max_size=4), st.integers(), max_size=2),
    st.sampled_from(["ok\x1b[31m", "diverged", "pegasus-result", "a\nb"]),
)
BAD_ARRAYS = st.one_of(
    st.just(np.float64(1.0)), st.just(np.zeros(0)), st.just(np.zeros((2, 2, 2, 2, 2))),
    st.just(np.array([1 + 2j])), st.just(np.array(["x", "y"])), st.just(np.array([True])),
    st.just(np.zeros(7, dtype=np.int8)), st.just(np.full(3, np.nan)),
    st.just(np.zeros((1000, 3))),
)


def _npy(arr) -> bytes:
    import io

    buf = io.BytesIO()
    np.save(buf, arr, allow_pickle=True)
    return buf.getvalue()


@budget(80)
@given(st.data())
def test_fuzz_result_structure(result_bytes, data):
    """Crafted result archives: header keys set to other values or dropped, members
    dropped, duplicated, replaced by arrays of other shapes or dtypes (object arrays, which
    need pickles, among them), or added. Loaded or a PegasusError; loaded means consistent."""
    import io
    import json
    import zipfile

    from pegasus.results import HEADER_KEY, load_result

    with zipfile.ZipFile(io.BytesIO(result_bytes)) as z:
        members = {i.filename: z.read(i) for i in z.infolist()}
    header = json.loads(str(np.load(io.BytesIO(members[HEADER_KEY + ".npy"]))))
    for _ in range(data.draw(st.integers(0, 3))):
        key = data.draw(st.sampled_from(HEADER_KEYS))
        if data.draw(st.booleans()):
            header.pop(key, None)
        else:
            header[key] = data.draw(HEADER_VALUES)
    members[HEADER_KEY + ".npy"] = _npy(np.array(json.dumps(header)))
    names = sorted(m for m in members if m != HEADER_KEY + ".npy")
    dup = None
    for _ in range(data.draw(st.integers(0, 3))):
        op = data.draw(st.sampled_from(["drop", "replace", "add", "duplicate", "object"]))
        name = data.draw(st.sampled_from(names))
        if op == "drop":
            members.pop(name, None)
        elif op == "replace":
            members[name] = _npy(data.draw(BAD_ARRAYS))
        elif op == "add":
            members[data.draw(st.sampled_from(["extra.npy", "telemetry_99.npy", "x.txt"]))] = (
                _npy(data.draw(BAD_ARRAYS)))
        elif op == "object":
            members[name] = _npy(np.array([{"a": 1}, None], dtype=object))
        else:
            dup = name
    path = Path(_TMP.name) / "crafted.npz"
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for name, blob in members.items():
            z.writestr(name, blob)
        if dup is not None and dup in members:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # zipfile warns about the duplicate name
                z.writestr(dup, members[dup])
    res = only_pegasus_errors("result-structure", load_result, path)
    if res is not None:
        n = len(res.t)
        assert res.q.shape == (n, res.robot.n) and res.control_rate > 0
        assert res.status in ("ok", "diverged") and np.all(np.isfinite(res.t))


# ------------------------------------------------------------------------------ sweep specs
SPEC_FIELDS = ["controller.beta", "controller.lambda", "wall.stiffness_N_m", "wall.x0_m",
               "initial.q_deg", "reference.force_N", "reference.posture_weight",
               "robot.locked_joints", "simulation.control_rate_hz", "nope.field", "controller"]
SPEC_VALUES = st.one_of(
    VALUE,
    st.lists(st.one_of(NASTY_FLOATS, st.integers(-5, 5)), min_size=0, max_size=4),
    st.fixed_dictionaries(
        {"low": st.one_of(NASTY_FLOATS, st.integers(-3, 3)),
         "high": st.one_of(NASTY_FLOATS, st.integers(-3, 3))},
        optional={"num": st.one_of(st.integers(-2, 10**15), st.just(10**400), NASTY_FLOATS),
                  "size": st.integers(-1, 5), "log": st.one_of(st.booleans(), st.integers()),
                  "integer": st.booleans(), "bogus": st.integers()}),
)


@st.composite
def mutated_sweep_specs(draw) -> dict:
    sweep = {}
    for key, val in (("kind", st.sampled_from(["grid", "random", "other", 3])),
                     ("samples", st.one_of(st.integers(-2, 10**15), st.just(10**400),
                                           NASTY_FLOATS, st.text(max_size=3))),
                     ("seed", st.one_of(st.integers(-5, 2**70), NASTY_FLOATS)),
                     ("duration_s", st.one_of(NASTY_FLOATS, st.booleans(), st.integers())),
                     ("controller", st.sampled_from(["pd", "smc", "bogus", ""])),
                     ("mode", st.sampled_from(["output", "full", "x"])),
                     ("base", st.sampled_from(["paper", "ur5", "nope", "../../etc/passwd"])),
                     ("bogus", st.integers())):
        if draw(st.integers(0, 3)) == 0:
            sweep[key] = draw(val)
    params = {draw(st.sampled_from(SPEC_FIELDS)): draw(SPEC_VALUES)
              for _ in range(draw(st.integers(0, 3)))}
    if draw(st.booleans()):  # half the specs start from a valid axis, so some are accepted
        sweep.pop("bogus", None)
        params["controller.beta"] = draw(st.lists(st.floats(0.1, 5.0), min_size=1, max_size=4))
    spec: dict = {"sweep": sweep, "parameters": params}
    if draw(st.booleans()):
        spec["overrides"] = {draw(st.sampled_from(SPEC_FIELDS)): draw(VALUE)}
    if draw(st.integers(0, 5)) == 0:
        spec[draw(st.sampled_from(["extra", "sweep", "parameters"]))] = draw(VALUE)
    return spec


@budget(100)
@given(mutated_sweep_specs())
def test_fuzz_sweep_specs(d):
    """Sweep specs with nasty values (10^400 samples, NaN ranges, unknown fields, ...):
    accepted or a PegasusError, within a second; accepted means bounded and applicable."""
    import itertools
    import time

    from pegasus.study._rows import MAX_RUNS
    from pegasus.study.sweep import SweepSpec

    t = time.perf_counter()
    spec = only_pegasus_errors("sweep-spec", SweepSpec.from_dict, d)
    assert time.perf_counter() - t < 5.0
    if spec is not None:
        assert 1 <= spec.count() <= MAX_RUNS
        for p in itertools.islice(spec.iter_points(), 3):
            only_pegasus_errors("sweep-spec-point", lambda p=p: spec.scenario.replace(**p.params))


# ------------------------------------------------------------------------------ CLI
BAD_SCENARIOS = {
    "nan.toml": "[wall]\nstiffness_N_m = nan\n",
    "unknown.toml": "[controller]\nkind = 'smc'\ngainz = [1, 2, 3]\n",
    "type.toml": "[simulation]\nduration_s = 'ten'\n",
    "truncated.toml": paper_scenario().to_toml()[:300],
    "seed.toml": "[disturbances]\nw0_std_rad = 1e-4\nw0_seed = -3\n",
}


def _bad_urdf_scenario(tmp: Path) -> Path:
    """A scenario whose URDF passes pegasus's checks but urdfdom rejects, printing to fd 2."""
    urdf2 = tmp / "bad2.urdf"
    limit = '<limit lower="-3.1416" upper="3.1416" effort="20" velocity="6"/>'
    assert limit in URDF_TEXT
    urdf2.write_text(URDF_TEXT.replace(limit, "", 1))  # urdfdom: a revolute joint needs limits
    toml = tmp / "urdf.toml"
    toml.write_text(
        f"[robot]\nmodel = 'urdf'\nurdf = '{urdf2}'\ntip_frame = 'spring_tip'\n"
        "[reference]\nq_d_deg = [0.0, 50.0, 0.0]\n"
    )
    return toml


@pytest.mark.slow
def test_cli_never_prints_a_traceback(tmp_path):
    paths = []
    for name, text in BAD_SCENARIOS.items():
        p = tmp_path / name
        p.write_text(text)
        paths.append(p)
    paths.append(_bad_urdf_scenario(tmp_path))
    for p in paths:
        TRIED["cli"] += 1
        proc = subprocess.run(
            [sys.executable, "-m", "pegasus.cli", "simulate", str(p), "--duration", "0.05"],
            capture_output=True,
            text=True,
            timeout=120,
        )
        lines = stderr_lines(proc.stderr)
        assert proc.returncode != 0, p.name
        assert "Traceback" not in proc.stderr, proc.stderr
        assert len(lines) == 1 and lines[0].startswith("pegasus: error:"), (p.name, proc.stderr)
