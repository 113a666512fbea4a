"""Model files (nominal.yaml layout), the Model class and the flat parameter table."""

from __future__ import annotations

import copy
import math
import re
from pathlib import Path

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from calib.model import JOINTS, Model, ModelError, dump_model, load_model, save_model
from calib.params import BY_NAME, GROUP_NAMES, NAMES, PARAMETERS, names_in_group

NOMINAL = Path(__file__).resolve().parents[1] / "raw" / "nominal.yaml"  # a copy of the spec's nominal.yaml
MODEL_MD = Path(__file__).resolve().parents[1] / "docs" / "MODEL.md"


@pytest.fixture(scope="module")
def nominal() -> Model:
    return load_model(NOMINAL)


@pytest.fixture(scope="module")
def nominal_dict() -> dict:
    return yaml.safe_load(NOMINAL.read_text())


# --------------------------------------------------------------------------- loading


def test_load_nominal_values(nominal: Model) -> None:
    v = nominal.values
    assert len(v) == 37
    assert nominal.robot == "MedRUE"
    assert (v["x_W"], v["y_W"], v["z_W"]) == (-110.0, -136.0, 30.0)
    assert (v["gamma_W"], v["beta_W"], v["alpha_W"]) == (0.0, 0.0, 0.0)
    for i in (1, 2):
        assert (v[f"y_O{i}"], v[f"z_O{i}"], v[f"theta_{i}"]) == (-158.0, 308.0, 150.0)
        assert [v[f"l_{i}{j}"] for j in range(5)] == [150.0, 400.0, 520.0, 400.0, 520.0]
    assert [v[n] for n in ("dq2", "dq3", "dq4", "dq5", "dq1", "dq6")] == [0.0] * 6
    assert (v["d_e1"], v["d_f1"], v["d_e2"], v["d_f2"]) == (0.0, 60.0, 250.0, 190.0)
    assert v["d_fw"] == 65.0
    assert (v["smr_x"], v["smr_y"], v["smr_z"]) == (0.0, 0.0, 60.0)
    assert v["b_q1"] == 0.0
    assert dict(nominal.home) == {"q1": 0.0, "q2": -20.0, "q3": -45.0, "q4": -20.0, "q5": -45.0, "q6": 0.0}
    assert nominal.home_vector() == [0.0, -20.0, -45.0, -20.0, -45.0, 0.0]
    assert nominal["l_11"] == 400.0
    assert all(isinstance(x, float) for x in v.values())


def test_flat_values_follow_nested_paths(nominal: Model, nominal_dict: dict) -> None:
    for spec in PARAMETERS:
        node = nominal_dict
        for key in spec.path:
            node = node[key]
        assert nominal[spec.name] == node, spec.name


def test_model_is_immutable(nominal: Model) -> None:
    with pytest.raises(TypeError):
        nominal.values["l_11"] = 1.0  # type: ignore[index]
    with pytest.raises(TypeError):
        nominal.home["q1"] = 1.0  # type: ignore[index]
    with pytest.raises(AttributeError):
        nominal.robot = "other"  # type: ignore[misc]


# --------------------------------------------------------------------------- round trip


def _assert_same(a: Model, b: Model) -> None:
    assert list(b.values) == list(NAMES)
    for name in NAMES:  # exact, bit for bit (repr of floats)
        assert b[name] == a[name] and math.copysign(1, b[name]) == math.copysign(1, a[name]), name
    assert dict(b.home) == dict(a.home)
    assert b.robot == a.robot
    assert a == b


def test_save_load_round_trip_exact(nominal: Model, tmp_path: Path) -> None:
    # awkward values: non-terminating decimals, tiny and huge magnitudes, negative zero
    odd = {n: (k + 1) / 7.0 * (-1) ** k for k, n in enumerate(NAMES)}
    odd.update(dq2=1e-05, dq3=-3e-300, dq4=1e16, dq5=-0.0, smr_y=5e-324)
    model = Model(odd, {q: 0.1 * (j + 1) / 3 for j, q in enumerate(JOINTS)}, "MedRUE")
    for m in (nominal, model):
        path = tmp_path / "sub" / "model.yaml"
        save_model(m, path, header="calibrated model\nsecond line")
        text = path.read_text()
        assert text.startswith("# calibrated model\n# second line\n")
        assert not path.with_name(path.name + ".tmp").exists()
        _assert_same(m, load_model(path))


def test_dump_keeps_nominal_layout(nominal: Model, nominal_dict: dict) -> None:
    assert yaml.safe_load(dump_model(nominal)) == nominal_dict
    assert nominal.to_dict() == nominal_dict


_finite = st.floats(allow_nan=False, allow_infinity=False)


@settings(max_examples=200, deadline=None)
@given(values=st.lists(_finite, min_size=37, max_size=37), home=st.lists(_finite, min_size=6, max_size=6))
def test_dump_load_round_trip_any_floats(values: list[float], home: list[float]) -> None:
    values[NAMES.index("b_q1")] = abs(values[NAMES.index("b_q1")])  # a lost motion is ≥ 0
    model = Model(dict(zip(NAMES, values)), dict(zip(JOINTS, home)))
    _assert_same(model, Model.from_dict(yaml.safe_load(dump_model(model))))


# --------------------------------------------------------------------------- broken files


def _set(d: dict, path: str, value: object) -> None:
    *parents, last = path.split(".")
    for key in parents:
        d = d[key]
    d[last] = value


def _delete(d: dict, path: str) -> None:
    *parents, last = path.split(".")
    for key in parents:
        d = d[key]
    del d[last]


BROKEN = [  # id, edit of the nominal dict, key named in the message, word in the message
    ("missing-l3", lambda d: _delete(d, "mechanisms.m2.l3"), "mechanisms.m2.l3", "missing"),
    ("missing-home-q6", lambda d: _delete(d, "home.q6"), "home.q6", "missing"),
    ("missing-tool", lambda d: _delete(d, "tool"), "tool", "missing"),
    ("missing-units-angle", lambda d: _delete(d, "units.angle"), "units.angle", "missing"),
    ("missing-robot", lambda d: _delete(d, "robot"), "robot", "missing"),
    ("unknown-smrr", lambda d: _set(d, "tool.smrr", [0, 0, 60]), "tool.smrr", "unknown"),
    ("unknown-top", lambda d: _set(d, "extra", 1), "extra", "unknown"),
    ("unknown-m3", lambda d: _set(d, "mechanisms.m3", {}), "mechanisms.m3", "unknown"),
    ("unknown-world-key", lambda d: _set(d, "world.delta", 0.0), "world.delta", "unknown"),
    ("string-l2", lambda d: _set(d, "mechanisms.m1.l2", "520 mm"), "mechanisms.m1.l2", "number"),
    ("bool-x", lambda d: _set(d, "world.x", True), "world.x", "number"),
    ("null-home", lambda d: _set(d, "home.q2", None), "home.q2", "number"),
    ("list-d_fw", lambda d: _set(d, "tool.d_fw", [65.0]), "tool.d_fw", "number"),
    ("nan-gamma", lambda d: _set(d, "world.gamma", float("nan")), "world.gamma", "finite"),
    ("inf-l0", lambda d: _set(d, "mechanisms.m2.l0", float("inf")), "mechanisms.m2.l0", "finite"),
    ("units-m", lambda d: _set(d, "units.length", "m"), "units", "mm"),
    ("units-rad", lambda d: _set(d, "units.angle", "rad"), "units", "deg"),
    ("smr-2", lambda d: _set(d, "tool.smr", [0.0, 60.0]), "tool.smr", "3"),
    ("smr-4", lambda d: _set(d, "tool.smr", [0.0, 0.0, 60.0, 1.0]), "tool.smr", "3"),
    ("smr-scalar", lambda d: _set(d, "tool.smr", 60.0), "tool.smr", "3"),
    ("smr-string", lambda d: _set(d, "tool.smr", [0.0, "a", 60.0]), "tool.smr", "number"),
    ("world-not-mapping", lambda d: _set(d, "world", 5), "world", "mapping"),
]


@pytest.mark.parametrize("edit, key, word", [b[1:] for b in BROKEN], ids=[b[0] for b in BROKEN])
def test_broken_file_names_the_key(nominal_dict: dict, tmp_path: Path, edit, key: str, word: str) -> None:
    data = copy.deepcopy(nominal_dict)
    edit(data)
    path = tmp_path / "broken.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ModelError) as exc:
        load_model(path)
    msg = str(exc.value)
    assert key in msg and word in msg, msg
    assert str(path) in msg


def test_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "nope.yaml"
    with pytest.raises(ModelError, match="not found") as exc:
        load_model(path)
    assert str(path) in str(exc.value)


@pytest.mark.parametrize("text", ["world: {x: 1\n", "a: b: c\n", "robot: [MedRUE\n", "\tkey: 1\n"])
def test_invalid_yaml(tmp_path: Path, text: str) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ModelError, match="not valid YAML") as exc:
        load_model(path)
    assert str(path) in str(exc.value)


@pytest.mark.parametrize("text", ["", "# only a comment\n", "- 1\n- 2\n", "42\n"])
def test_not_a_mapping(tmp_path: Path, text: str) -> None:
    path = tmp_path / "empty.yaml"
    path.write_text(text)
    with pytest.raises(ModelError, match="top level"):
        load_model(path)


# --------------------------------------------------------------------------- Model API


def test_replace(nominal: Model) -> None:
    m = nominal.replace(l_11=401.5, dq6=0.2)
    assert m["l_11"] == 401.5 and m["dq6"] == 0.2
    assert nominal["l_11"] == 400.0 and nominal["dq6"] == 0.0
    assert all(m[n] == nominal[n] for n in NAMES if n not in ("l_11", "dq6"))
    assert dict(m.home) == dict(nominal.home) and m.robot == nominal.robot
    assert m != nominal and nominal.replace() == nominal


def test_replace_unknown_name(nominal: Model) -> None:
    with pytest.raises(ModelError, match="l_15"):
        nominal.replace(l_15=1.0)
    with pytest.raises(ModelError, match="smr"):
        nominal.replace(l_11=1.0, smr=[0, 0, 1])


def test_constructor_refuses_missing_and_unknown() -> None:
    values = dict.fromkeys(NAMES, 0.0)
    home = dict.fromkeys(JOINTS, 0.0)
    del values["l_24"]
    with pytest.raises(ModelError, match="l_24"):
        Model(values, home)
    with pytest.raises(ModelError, match="l_25"):
        Model({**dict.fromkeys(NAMES, 0.0), "l_25": 1.0}, home)


# --------------------------------------------------------------------------- flat table (MODEL.md)

MODEL_MD_GROUPS = {
    1: "x_W y_W z_W gamma_W beta_W alpha_W",
    2: "dq2 dq3 dq4 dq5",
    3: "y_O1 z_O1 y_O2 z_O2 theta_1 theta_2",
    4: "l_10 l_11 l_12 l_13 l_14 l_20 l_21 l_22 l_23 l_24",
    5: "d_e1 d_e2 d_f1 d_f2 d_fw dq1 dq6 smr_x smr_y smr_z",
    6: "b_q1",
}
DEG = {"gamma_W", "beta_W", "alpha_W", "dq2", "dq3", "dq4", "dq5", "theta_1", "theta_2", "dq6"}
PATHS = {  # MODEL.md's "Mapping" paragraph
    **{
        f"{a}_W": ("world", w)
        for a, w in (("x", "x"), ("y", "y"), ("z", "z"), ("gamma", "gamma"), ("beta", "beta"), ("alpha", "alpha"))
    },
    "dq2": ("mechanisms", "m1", "qa_offset"),
    "dq3": ("mechanisms", "m1", "qc_offset"),
    "dq4": ("mechanisms", "m2", "qa_offset"),
    "dq5": ("mechanisms", "m2", "qc_offset"),
    **{f"y_O{i}": ("mechanisms", f"m{i}", "y_O") for i in (1, 2)},
    **{f"z_O{i}": ("mechanisms", f"m{i}", "z_O") for i in (1, 2)},
    **{f"theta_{i}": ("mechanisms", f"m{i}", "theta") for i in (1, 2)},
    **{f"l_{i}{j}": ("mechanisms", f"m{i}", f"l{j}") for i in (1, 2) for j in range(5)},
    **{f"d_e{i}": ("mechanisms", f"m{i}", "d_e") for i in (1, 2)},
    **{f"d_f{i}": ("mechanisms", f"m{i}", "d_f") for i in (1, 2)},
    "dq1": ("tool", "q1_offset"),
    "dq6": ("tool", "q6_offset"),
    "d_fw": ("tool", "d_fw"),
    "smr_x": ("tool", "smr", 0),
    "smr_y": ("tool", "smr", 1),
    "smr_z": ("tool", "smr", 2),
    "b_q1": ("tool", "q1_backlash"),
}


def test_flat_table_matches_model_md() -> None:
    assert len(PARAMETERS) == len(NAMES) == len(set(NAMES)) == 37
    assert set(GROUP_NAMES) == set(MODEL_MD_GROUPS)
    for group, names in MODEL_MD_GROUPS.items():
        assert set(names_in_group(group)) == set(names.split()), group
        assert len(names_in_group(group)) == len(names.split())
    assert sum(len(n.split()) for n in MODEL_MD_GROUPS.values()) == 37
    for spec in PARAMETERS:
        assert BY_NAME[spec.name] is spec
        assert spec.unit == ("deg" if spec.name in DEG else "mm"), spec.name
        assert spec.path == PATHS[spec.name], spec.name
    assert set(PATHS) == set(NAMES)


def test_a_model_without_backlash_still_loads(tmp_path: Path) -> None:
    """Model files written before the backlash was modelled have no tool.q1_backlash: 0."""
    old = tmp_path / "old.yaml"
    old.write_text("".join(line for line in NOMINAL.read_text().splitlines(keepends=True) if "q1_backlash" not in line))
    model = load_model(old)
    assert model["b_q1"] == 0.0
    assert model == load_model(NOMINAL)
    assert "q1_backlash: 0.0" in dump_model(model)


def test_negative_backlash_is_refused(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(NOMINAL.read_text().replace("q1_backlash: 0.0", "q1_backlash: -0.05"))
    with pytest.raises(
        ModelError,
        match=r"bad.yaml: tool.q1_backlash is a lost motion and cannot be negative, "
        r"got -0.05",
    ):
        load_model(bad)


#: the rows of docs/MODEL.md's parameter table: | `name` | group | unit | `model file` | symbol | nominal | paper |
_MODEL_MD_ROW = re.compile(r"^\| `(\w+)` \| [^|]+ \| (mm|deg) \| `([\w.\[\]]+)`[^|]* \| [^|]+ \| ([−\d.]+) \|")


def _model_md_rows() -> dict[str, tuple[str, tuple, float]]:
    """flat name -> (unit, path in the model file, nominal value) as docs/MODEL.md tabulates them."""
    rows = {}
    for line in MODEL_MD.read_text(encoding="utf-8").splitlines():
        m = _MODEL_MD_ROW.match(line)
        if m:
            name, unit, where, value = m.groups()
            path = tuple(int(p) if p.isdigit() else p for p in re.split(r"[.\[\]]+", where) if p)
            rows[name] = (unit, path, float(value.replace("−", "-")))
    return rows


def test_the_nominal_model_is_the_one_model_md_and_params_describe(nominal: Model, nominal_dict: dict) -> None:
    """raw/nominal.yaml, docs/MODEL.md's table (unit, place in the file, nominal value) and
    calib.params agree on every parameter."""
    rows = _model_md_rows()
    assert set(rows) == set(NAMES)
    for name, (unit, path, value) in rows.items():
        assert (BY_NAME[name].unit, BY_NAME[name].path) == (unit, path), name
        assert nominal[name] == value, name
        node = nominal_dict
        for key in path:
            node = node.get(key, 0.0) if key == "q1_backlash" else node[key]  # optional, 0 if absent
        assert node == value, name


# Beside a copy of the specification (not in every checkout), raw/nominal.yaml must be its
# nominal.yaml. Defined only then, so that a checkout without it shows no skipped test.
SPEC_NOMINAL = Path(__file__).resolve().parents[2] / "shared" / "spec" / "nominal.yaml"
if SPEC_NOMINAL.is_file():

    def test_the_repository_copy_is_the_spec_nominal() -> None:
        assert load_model(NOMINAL) == load_model(SPEC_NOMINAL)
