"""Model files in the ``nominal.yaml`` layout, and the immutable :class:`Model`.

Model files and ``campaign.yaml`` are read with the same guarded YAML reader
(:func:`read_yaml_file`, :func:`parse_yaml`), because both come from outside the pipeline:

* the file must be a regular file (not a folder, FIFO, device), readable, UTF-8, and at most
  :data:`MAX_MODEL_BYTES` (1 MB) for a model file; nothing is read before these checks;
* YAML aliases and anchors (``&a`` / ``*a``) are refused: a 1 KB file of nested aliases
  expands to gigabytes (the "billion laughs"), and neither file format needs them;
* nesting deeper than :data:`MAX_YAML_DEPTH` (20) is refused (no ``RecursionError``);
* a key that appears twice, or a key that is a list or mapping, is refused (PyYAML would
  keep the last value, or fail with a ``TypeError``).

Every such problem is a :class:`FileProblem` (a ``ValueError``) with the 1-based line where
there is one; :func:`load_model` words it as a :class:`ModelError` naming the file.
"""

from __future__ import annotations

import errno
import io
import os
import stat
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import yaml

from calib.error_maps import ErrorMaps, MapsError, maps_from_dict, maps_to_dict
from calib.files import write_text
from calib.messages import quote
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


#: Largest model file read, in bytes (the nominal model is about 1 KB).
MAX_MODEL_BYTES = 1_000_000
#: Deepest nesting of mappings and lists in a YAML input file (model files have 3 levels,
#: campaign.yaml 4).
MAX_YAML_DEPTH = 20


class ModelError(ValueError):
    """A model file that does not follow the ``nominal.yaml`` layout."""


class FileProblem(ValueError):
    """What is wrong with one input file, worded without the file's name (the caller adds it).

    Attributes
    ----------
    problem : str
        The problem, e.g. ``"is a folder, not a file"``.
    line : int or None
        1-based line of the problem, where there is one.
    """

    def __init__(self, problem: str, line: int | None = None) -> None:
        super().__init__(problem)
        self.problem, self.line = problem, line


# --------------------------------------------------------------------------------------
# Guarded reading of input files
# --------------------------------------------------------------------------------------


def _os_problem(exc: OSError) -> str:
    if exc.errno == errno.ENOENT:
        return "not found"
    if exc.errno in (errno.EACCES, errno.EPERM):
        return "cannot be read (permission denied)"
    if exc.errno == errno.ELOOP:
        return "is a symbolic link; copy the file into the campaign folder instead"
    if exc.errno == errno.EISDIR:
        return "is a folder, not a file"
    return f"cannot be read ({exc.strerror or type(exc).__name__})"


def open_input(path: str | os.PathLike[str], max_bytes: int, *, follow_symlinks: bool = True) -> io.BufferedReader:
    """Open an input file for binary reading, after checking what it is and how big.

    The file is opened without blocking (a FIFO cannot hang the reader) and then checked on
    the open descriptor: it must be a regular file of at most ``max_bytes`` bytes. With
    ``follow_symlinks`` False a symbolic link is refused.

    Raises
    ------
    FileProblem
        "not found", "is a folder, not a file", "is not a regular file …", "cannot be read
        (permission denied)", "is a symbolic link …", "is <n> bytes, more than the limit …".
    """
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0)
    if not follow_symlinks:
        if os.path.islink(path):
            raise FileProblem(_os_problem(OSError(errno.ELOOP, "symbolic link")))
        flags |= getattr(os, "O_NOFOLLOW", 0)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        raise FileProblem(_os_problem(exc)) from None
    try:
        info = os.fstat(fd)
        if stat.S_ISDIR(info.st_mode):
            raise FileProblem("is a folder, not a file")
        if not stat.S_ISREG(info.st_mode):
            raise FileProblem("is not a regular file (a FIFO, socket or device); copy the data into a file")
        if info.st_size > max_bytes:
            raise FileProblem(f"is {info.st_size:,} bytes, more than the limit of {max_bytes:,} bytes")
        if hasattr(os, "set_blocking"):
            os.set_blocking(fd, True)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


def read_input_bytes(path: str | os.PathLike[str], max_bytes: int, *, follow_symlinks: bool = True) -> bytes:
    """The bytes of an input file checked by :func:`open_input` (never more than ``max_bytes``)."""
    with open_input(path, max_bytes, follow_symlinks=follow_symlinks) as f:
        try:
            data = f.read(max_bytes + 1)
        except OSError as exc:
            raise FileProblem(_os_problem(exc)) from None
    if len(data) > max_bytes:  # it grew after the check
        raise FileProblem(f"is more than the limit of {max_bytes:,} bytes")
    return data


def decode_utf8(data: bytes) -> str:
    """``data`` as UTF-8 text (a leading byte-order mark dropped); FileProblem with the line if not."""
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise FileProblem(f"not UTF-8 text (byte 0x{data[exc.start]:02x}); save the file as UTF-8", line) from None


class _Refused(yaml.MarkedYAMLError):
    """A YAML construct the guarded loader does not accept (not a syntax error)."""


class GuardedLoader(yaml.SafeLoader):
    """SafeLoader without aliases and anchors, nesting limited, duplicate keys refused.

    ``what`` (set by :func:`parse_yaml`) names the file kind in the messages.
    """

    what = "this file"

    def __init__(self, stream: Any) -> None:
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        event = self.peek_event()
        kind = "alias *" if isinstance(event, yaml.AliasEvent) else "anchor &"
        if isinstance(event, yaml.AliasEvent) or getattr(event, "anchor", None) is not None:
            raise _Refused(
                problem=f"{kind}{str(event.anchor)[:40]}: anchors and aliases are not allowed in "
                f"{self.what}; write the value out in full",
                problem_mark=event.start_mark,
            )
        if isinstance(event, (yaml.SequenceStartEvent, yaml.MappingStartEvent)):
            self._depth += 1
            try:
                if self._depth > MAX_YAML_DEPTH:
                    raise _Refused(
                        problem=f"nested more than {MAX_YAML_DEPTH} levels deep (no {self.what} needs that many)",
                        problem_mark=event.start_mark,  # type: ignore[arg-type]  # libyaml's Mark
                    )
                return super().compose_node(parent, index)
            finally:
                self._depth -= 1
        return super().compose_node(parent, index)

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict:
        seen: dict[Any, int] = {}
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                raise _Refused(
                    problem=f"merge keys (<<) are not allowed in {self.what}", problem_mark=key_node.start_mark
                )
            key = self.construct_object(key_node, deep=True)
            line = key_node.start_mark.line + 1
            try:
                first = seen.get(key)
            except TypeError:  # a list or mapping as a key
                raise _Refused(problem="a key must be text or a number", problem_mark=key_node.start_mark) from None
            if first is not None:
                raise _Refused(
                    problem=f"duplicate key {quote(key)} (first on line {first})", problem_mark=key_node.start_mark
                )
            seen[key] = line
        return super().construct_mapping(node, deep=deep)


GuardedLoader.add_constructor(  # type: ignore[type-var]  # the stubs do not know SafeConstructor subclasses
    yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, GuardedLoader.construct_yaml_map
)
# A date (`calibration_due: 2027-05-01`) stays the text it is written as: no file of the project
# needs a date object, and a schema can check text where it could not check a datetime.date.
GuardedLoader.yaml_implicit_resolvers = {
    first: [(tag, regexp) for tag, regexp in resolvers if tag != "tag:yaml.org,2002:timestamp"]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}


def parse_yaml(text: str, what: str) -> Any:
    """Parse YAML ``text`` with :class:`GuardedLoader`; ``what`` names the file kind in messages.

    Raises
    ------
    FileProblem
        ``"line <n>: …"`` is not in the text; ``line`` holds it. Syntax errors start with
        "not valid YAML: "; aliases, anchors, merge keys, deep nesting and duplicate keys
        have their own words.
    """
    loader_class = type("Loader", (GuardedLoader,), {"what": what})
    loader = None
    try:
        loader = loader_class(text)
        return loader.get_single_data()
    except _Refused as exc:
        mark = exc.problem_mark
        raise FileProblem(str(exc.problem), mark.line + 1 if mark is not None else None) from None
    except yaml.reader.ReaderError as exc:  # a control character: no mark, a position
        line = text.count("\n", 0, exc.position) + 1
        raise FileProblem(
            f"not valid YAML: control character #x{exc.character:04x} (a binary file, or a text editor's stray byte)",
            line,
        ) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        problem = getattr(exc, "problem", None) or type(exc).__name__
        context = getattr(exc, "context", None)
        words = f"{problem} ({context})" if context else str(problem)
        raise FileProblem(f"not valid YAML: {words}", mark.line + 1 if mark is not None else None) from None
    except (RecursionError, MemoryError):  # cannot happen within the limits; never a traceback
        raise FileProblem(f"too large or too deeply nested to read (no {what} needs that)") from None
    finally:
        if loader is not None:
            loader.dispose()


@dataclass(frozen=True)
class Model:
    """Kinematic parameters of one MedRUE robot (mm, deg).

    Attributes
    ----------
    values : flat parameter name (docs/MODEL.md) -> value.
    home : joint name ``q1`` … ``q6`` -> home value (q1 mm, others deg).
    robot : robot name from the file.
    maps : the errors outside the geometric parameters (:mod:`calib.error_maps`); none by default.
    """

    values: Mapping[str, float]
    home: Mapping[str, float]
    robot: str = "MedRUE"
    source: str = field(default="", compare=False)
    maps: ErrorMaps = field(default_factory=ErrorMaps)

    def __post_init__(self) -> None:
        missing = [n for n in NAMES if n not in self.values]
        unknown = [n for n in self.values if n not in BY_NAME]
        if missing or unknown:
            raise ModelError(f"model parameters: missing {missing}, unknown {unknown}")
        object.__setattr__(self, "values", MappingProxyType({n: float(self.values[n]) for n in NAMES}))
        object.__setattr__(self, "home", MappingProxyType({q: float(self.home[q]) for q in JOINTS}))

    def __getitem__(self, name: str) -> float:
        return self.values[name]

    def replace(self, **updates: float) -> Model:
        """A copy with some flat parameters changed; unknown names are an error."""
        bad = [n for n in updates if n not in BY_NAME]
        if bad:
            raise ModelError(f"unknown parameter(s) {bad}")
        return Model({**self.values, **updates}, self.home, self.robot, maps=self.maps)

    def with_maps(self, maps: ErrorMaps) -> Model:
        """A copy with other error maps (the same 37 parameters)."""
        return Model(self.values, self.home, self.robot, self.source, maps)

    def home_vector(self) -> list[float]:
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
        if not self.maps.empty:
            out["error_maps"] = maps_to_dict(self.maps)
        return out

    @classmethod
    def from_dict(cls, data: Any, source: str = "model") -> Model:
        """Build from the nested layout, refusing missing and unknown keys by name."""
        data = _with_optional(data)
        maps = ErrorMaps()
        if isinstance(data, dict) and "error_maps" in data:
            data = dict(data)
            try:
                maps = maps_from_dict(data.pop("error_maps"))
            except MapsError as exc:
                raise ModelError(f"{source}: {exc}") from None
        _check_layout(data, _LAYOUT, source, "")
        units = data["units"]
        if units != {"length": "mm", "angle": "deg"}:
            shown = "{" + ", ".join(f"{k}: {quote(v)}" for k, v in units.items()) + "}"
            raise ModelError(f"{source}: units must be {{length: mm, angle: deg}}, got {shown}")
        smr = data["tool"]["smr"]
        if not (isinstance(smr, list) and len(smr) == 3):
            raise ModelError(f"{source}: tool.smr must be a list of 3 numbers, got {quote(smr)}")
        values = {}
        for spec in PARAMETERS:
            node = data
            for key in spec.path:
                node = node[key]
            values[spec.name] = _number(node, source, ".".join(map(str, spec.path)))
        home = {q: _number(data["home"][q], source, f"home.{q}") for q in JOINTS}
        return cls(values, home, str(data["robot"]), source, maps)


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
        raise ModelError(f"{source}: {key} must be a number, got {quote(value)}")
    if value != value or value in (float("inf"), float("-inf")):
        raise ModelError(f"{source}: {key} must be finite, got {quote(value)}")
    if key == "tool.q1_backlash" and value < 0:
        raise ModelError(f"{source}: {key} is a lost motion and cannot be negative, got {quote(value)}")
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
        raise ModelError(f"{source}: unknown key {quote(prefix + str(unknown[0]))}")
    for key, sub in layout.items():
        if isinstance(sub, dict):
            _check_layout(data[key], sub, source, f"{prefix}{key}.")


def load_model(path: str | os.PathLike[str]) -> Model:
    """Read and validate a model file (at most :data:`MAX_MODEL_BYTES`, guarded YAML).

    Raises
    ------
    ModelError
        ``<path>[ line <n>]: <problem>`` if the file is missing, not a regular file, unreadable,
        too large, not UTF-8, not YAML (or uses aliases, anchors, deep nesting, a duplicate
        key), or a key is missing, unknown or not a number.
    """
    path = Path(path)
    try:
        data = parse_yaml(decode_utf8(read_input_bytes(path, MAX_MODEL_BYTES)), "a model file")
    except FileProblem as exc:
        where = f"{path} line {exc.line}" if exc.line is not None else str(path)
        problem = "model file not found" if exc.problem == "not found" else exc.problem
        raise ModelError(f"{where}: {problem}") from None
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
    if "error_maps" in d:
        m = d["error_maps"]
        lines += ['# errors outside the 37 parameters (docs/MODEL.md, "Error maps"): zero at home', "error_maps:"]
        lines += [f"  version: {m['version']}", f"  guide: {flow(m['guide'])}", "  joints:"]
        lines += [f"    {j}: {flow(jm)}" for j, jm in m["joints"].items()]
        if not m["joints"]:
            lines[-1] = "  joints: {}"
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
    """Write a model file atomically (:func:`calib.files.write_text`)."""
    write_text(dump_model(model, header), path)
