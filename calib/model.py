"""Model files in the ``nominal.yaml`` layout, and the immutable :class:`Model`."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, Mapping

import yaml

from calib.params import BY_NAME, NAMES, PARAMETERS

JOINTS = ("q1", "q2", "q3", "q4", "q5", "q6")
#: keys a model file may leave out, with the value they then take: files written before the
#: backlash was modelled have no tool.q1_backlash, which means "not compensated"
OPTIONAL = {("tool", "q1_backlash"): 0.0}
_MECH_KEYS = ("y_O", "z_O", "theta", "l0", "l1", "l2", "l3", "l4", "qa_offset", "qc_offset", "d_e", "d_f")
_LAYOUT: dict[str, Any] = {
    "robot": None,
    "units": {"length": None, "angle": None},
    "world": {k: None for k in ("x", "y", "z", "gamma", "beta", "alpha")},
    "mechanisms": {m: {k: None for k in _MECH_KEYS} for m in ("m1", "m2")},
    "tool": {"q1_offset": None, "q6_offset": None, "d_fw": None, "smr": None, "q1_backlash": None},
    "home": {q: None for q in JOINTS},
}


class ModelError(ValueError):
    """A model file that does not follow the ``nominal.yaml`` layout."""


@dataclass(frozen=True)
class Model:
    """Kinematic parameters of one MedRUE robot (mm, deg).

    Attributes
    ----------
    values : flat parameter name (MODEL.md) -> value.
    home : joint name ``q1`` … ``q6`` -> home value (q1 mm, others deg).
    robot : robot name from the file.
    """

    values: Mapping[str, float]
    home: Mapping[str, float]
    robot: str = "MedRUE"
    source: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        missing = [n for n in NAMES if n not in self.values]
        unknown = [n for n in self.values if n not in BY_NAME]
        if missing or unknown:
            raise ModelError(f"model parameters: missing {missing}, unknown {unknown}")
        object.__setattr__(self, "values", MappingProxyType({n: float(self.values[n]) for n in NAMES}))
        object.__setattr__(self, "home", MappingProxyType({q: float(self.home[q]) for q in JOINTS}))

    def __getitem__(self, name: str) -> float:
        return self.values[name]

    def replace(self, **updates: float) -> "Model":
        """A copy with some flat parameters changed; unknown names are an error."""
        bad = [n for n in updates if n not in BY_NAME]
        if bad:
            raise ModelError(f"unknown parameter(s) {bad}")
        return Model({**self.values, **updates}, self.home, self.robot)

    def home_vector(self) -> "list[float]":
        """Home joint values in the order q1 … q6."""
        return [self.home[q] for q in JOINTS]

    def to_dict(self) -> dict[str, Any]:
        """The nested model-file layout of ``nominal.yaml``."""
        out: dict[str, Any] = {
            "robot": self.robot,
            "units": {"length": "mm", "angle": "deg"},
            "world": dict.fromkeys(_LAYOUT["world"], 0.0),
            "mechanisms": {m: dict.fromkeys(_MECH_KEYS, 0.0) for m in ("m1", "m2")},
            "tool": {"q1_offset": 0.0, "q6_offset": 0.0, "d_fw": 0.0, "smr": [0.0, 0.0, 0.0], "q1_backlash": 0.0},
        }
        for spec in PARAMETERS:
            node: Any = out
            for key in spec.path[:-1]:
                node = node[key]
            node[spec.path[-1]] = self.values[spec.name]
        out["home"] = dict(self.home)
        return out

    @classmethod
    def from_dict(cls, data: Any, source: str = "model") -> "Model":
        """Build from the nested layout, refusing missing and unknown keys by name."""
        data = _with_optional(data)
        _check_layout(data, _LAYOUT, source, "")
        units = data["units"]
        if units != {"length": "mm", "angle": "deg"}:
            raise ModelError(f"{source}: units must be {{length: mm, angle: deg}}, got {units}")
        smr = data["tool"]["smr"]
        if not (isinstance(smr, list) and len(smr) == 3):
            raise ModelError(f"{source}: tool.smr must be a list of 3 numbers, got {smr!r}")
        values = {}
        for spec in PARAMETERS:
            node = data
            for key in spec.path:
                node = node[key]
            values[spec.name] = _number(node, source, ".".join(map(str, spec.path)))
        home = {q: _number(data["home"][q], source, f"home.{q}") for q in JOINTS}
        return cls(values, home, str(data["robot"]), source)


def _with_optional(data: Any) -> Any:
    """``data`` with the :data:`OPTIONAL` keys filled where their parent mapping exists."""
    if not isinstance(data, dict):
        return data
    out = dict(data)
    for path, default in OPTIONAL.items():
        parent = out.get(path[0])
        if isinstance(parent, dict) and path[1] not in parent:
            out[path[0]] = {**parent, path[1]: default}
    return out


def _number(value: Any, source: str, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ModelError(f"{source}: {key} must be a number, got {value!r}")
    if value != value or value in (float("inf"), float("-inf")):
        raise ModelError(f"{source}: {key} must be finite, got {value!r}")
    if key == "tool.q1_backlash" and value < 0:
        raise ModelError(f"{source}: {key} is a lost motion and cannot be negative, got {value!r}")
    return float(value)


def _check_layout(data: Any, layout: dict[str, Any], source: str, prefix: str) -> None:
    where = prefix.rstrip(".") or "top level"
    if not isinstance(data, dict):
        raise ModelError(f"{source}: {where} must be a mapping, got {type(data).__name__}")
    missing = [k for k in layout if k not in data]
    if missing:
        raise ModelError(f"{source}: missing key '{prefix}{missing[0]}'")
    unknown = [k for k in data if k not in layout]
    if unknown:
        raise ModelError(f"{source}: unknown key '{prefix}{unknown[0]}'")
    for key, sub in layout.items():
        if isinstance(sub, dict):
            _check_layout(data[key], sub, source, f"{prefix}{key}.")


def load_model(path: str | os.PathLike[str]) -> Model:
    """Read and validate a model file.

    Raises
    ------
    ModelError
        If the file is missing, not YAML, or a key is missing, unknown or not a number.
    """
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ModelError(f"{path}: model file not found") from None
    except yaml.YAMLError as exc:
        raise ModelError(f"{path}: not valid YAML: {exc}") from None
    return Model.from_dict(data, str(path))


def dump_model(model: Model, header: str = "") -> str:
    """The model file text, in the ``nominal.yaml`` layout (full float precision)."""
    d = model.to_dict()

    def flow(mapping: Mapping[str, Any]) -> str:
        return "{" + ", ".join(f"{k}: {_fmt(v)}" for k, v in mapping.items()) + "}"

    lines = [f"# {line}" for line in header.splitlines()]
    lines += [f"robot: {d['robot']}", "units: {length: mm, angle: deg}", "world:"]
    lines += [f"  {k}: {_fmt(v)}" for k, v in d["world"].items()]
    lines.append("mechanisms:")
    lines += [f"  {m}: {flow(d['mechanisms'][m])}" for m in ("m1", "m2")]
    lines.append("tool:")
    lines += [f"  {k}: {_fmt(v)}" for k, v in d["tool"].items()]
    lines.append(f"home: {flow(d['home'])}")
    return "\n".join(lines) + "\n"


def _fmt(value: Any) -> str:
    if isinstance(value, list):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    text = repr(float(value))
    if "e" in text and "." not in text:  # PyYAML (YAML 1.1) reads '1e-05' as a string
        mantissa, exponent = text.split("e")
        text = f"{mantissa}.0e{exponent}"
    return text


def save_model(model: Model, path: str | os.PathLike[str], header: str = "") -> None:
    """Write a model file atomically (temporary file, then rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(dump_model(model, header))
    tmp.replace(path)
