"""Campaign folders built from scratch for the reader's tests: the files, every session kind,
any units and export format, and the small edits the tests make to them."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import yaml

from calib import campaign as cp

NOMINAL_YAML = """\
robot: MedRUE
units: {length: mm, angle: deg}
world: {x: -110.0, y: -136.0, z: 30.0, gamma: 0.0, beta: 0.0, alpha: 0.0}
mechanisms:
  m1: {y_O: -158.0, z_O: 308.0, theta: 150.0, l0: 150.0, l1: 400.0, l2: 520.0, l3: 400.0, l4: 520.0,
       qa_offset: 0.0, qc_offset: 0.0, d_e: 0.0, d_f: 60.0}
  m2: {y_O: -158.0, z_O: 308.0, theta: 150.0, l0: 150.0, l1: 400.0, l2: 520.0, l3: 400.0, l4: 520.0,
       qa_offset: 0.0, qc_offset: 0.0, d_e: 250.0, d_f: 190.0}
tool: {q1_offset: 0.0, q6_offset: 0.0, d_fw: 65.0, smr: [0.0, 0.0, 60.0]}
home: {q1: 0.0, q2: -20.0, q3: -45.0, q4: -20.0, q5: -45.0, q6: 0.0}
"""
HOME = {"q1": 0.0, "q2": -20.0, "q3": -45.0, "q4": -20.0, "q5": -45.0, "q6": 0.0}

CONFIG = {
    "robot": "MedRUE",
    "model": "nominal.yaml",
    "units": {"length": "mm", "angle": "deg"},
    "smr_diameter": 38.1,
    "tracker": {"make": "FARO", "model": "ION", "serial": "IO-1234"},
    "tracker_export": {"delimiter": ",", "decimal": "."},
    "targets": {
        "world": ["PW1", "PW2", "PW3"],
        "plate": "PLATE*",
        "origin": "ORIGIN",
        "base": "SMR_BASE",
        "tool": "SMR_TOOL",
    },
    "nests": {
        "m1": {
            "L11": ["M1N1", "M1N2", "M1N3"],
            "L12": ["M1N4"],
            "L13": ["M1N5", "M1N6", "M1N7"],
            "L14": ["M1N8", "M1N9", "M1N10"],
        },
        "m2": {"L21": ["N1", "N2", "N3"], "L22": ["N4"], "L23": ["N5", "N6", "N7"], "L24": ["N8", "N9", "N10"]},
    },
    "iso": {"centre": [15.0, -3.7, 106.6], "half_size": [150.0, 60.0, 40.0]},
}

LENGTH_COLUMNS = {"x", "y", "z", "sigma", "q1", "cmd_x", "cmd_y", "cmd_z"}
ANGLE_COLUMNS = {"q2", "q3", "q4", "q5", "q6"}
TRACKER_HEADER = ["pose", "target", "x", "y", "z", "sigma", "time"]
# The sweep's export lists its columns in another order: columns are found by name.
SWEEP_HEADER = ["target", "time", "z", "pose", "sigma", "x", "y"]


def _shots(targets_per_pose: list[list[str]], seed: int) -> list[dict]:
    """Tracker rows (mm) for poses 1, 2, …, each shooting the given targets."""
    rng = np.random.default_rng(seed)
    rows = []
    for pose, targets in enumerate(targets_per_pose, start=1):
        for target in targets:
            x, y, z = np.round(rng.uniform(-900.0, 900.0, 3), 6)
            rows.append(
                {
                    "pose": pose,
                    "target": target,
                    "x": x,
                    "y": y,
                    "z": z,
                    "sigma": round(float(rng.uniform(0.005, 0.02)), 6),
                    "time": f"2025-03-01T10:{len(rows) // 60:02d}:{len(rows) % 60:02d}",
                }
            )
    return rows


def _log(n_poses: int, **moving) -> list[dict]:
    """Controller rows (mm, deg): home, with the given joints set per pose by a function."""
    return [{"pose": p, **HOME, **{q: f(p) for q, f in moving.items()}} for p in range(1, n_poses + 1)]


def _iso_log() -> list[dict]:
    rows = _log(4, q1=lambda p: 10.0 * p, q2=lambda p: -25.0 + p, q6=lambda p: 180.0 - p)
    for row, point in zip(rows, ["P9", "P1", "P8", "P1"]):
        row.update(cycle=1, point=point, cmd_x=15.0 + row["pose"], cmd_y=-3.7, cmd_z=106.6 - row["pose"])
    return rows


# Canonical campaign content in mm and degrees: session key -> (tracker rows, log rows or None).
SESSIONS = {
    # 3 world nests × 5 shots, numbered by a plain counter (static session)
    "world/nests": ([{**r, "pose": i} for i, r in enumerate(_shots([["PW1", "PW2", "PW3"]] * 5, 1), start=1)], None),
    "world/plate": (
        [{**r, "pose": i} for i, r in enumerate(_shots([[f"PLATE{k:02d}"] for k in range(1, 9)], 2), start=1)],
        None,
    ),
    "world/origin": (_shots([["ORIGIN"]] * 5, 3), None),
    "world/guide": (_shots([["SMR_BASE"]] * 5, 4), _log(5, q1=lambda p: -300.0 + 150.0 * (p - 1))),
    # 5 poses × 3 nests: the data rows are lines 4 … 18; line 17 is pose 5, target N2
    "joints/m2_q4": (_shots([["N1", "N2", "N8"]] * 5, 5), _log(5, q4=lambda p: -20.0 + 2.0 * (p - 1))),
    "links/m1": (
        _shots([["M1N1", "M1N4", "M1N8"]] * 3, 6),
        _log(3, q2=lambda p: -20.0 + 10.0 * (p - 1), q3=lambda p: -45.0 - 10.0 * (p - 1)),
    ),
    "iso/nominal/s01": (_shots([["SMR_TOOL"]] * 4, 7), _iso_log()),
}


def _format(value, column: str, length: str, angle: str, decimal: str, digits: int | None = None) -> str:
    """One cell in the file's units: full precision, or ``digits`` decimals as a controller writes."""
    if isinstance(value, str) or column in ("pose", "cycle"):
        return str(value)
    if column in LENGTH_COLUMNS:
        value = value / cp.LENGTH_TO_MM[length]
    elif column in ANGLE_COLUMNS and angle == "rad":
        value = math.radians(value)
    text = repr(float(value)) if digits is None else f"{value:.{digits}f}"
    return text.replace(".", decimal)


def _write_csv(
    path: Path,
    header: list[str],
    rows: list[dict],
    *,
    comments: list[str],
    delimiter: str = ",",
    units: tuple[str, str] = ("mm", "deg"),
    decimal: str = ".",
    mid_comment_after: int | None = None,
    digits: int | None = None,
) -> None:
    lines = [f"# {c}" for c in comments] + [delimiter.join(header)]
    for k, row in enumerate(rows):
        if k == mid_comment_after:
            lines.append("# tracker re-levelled")
        lines.append(delimiter.join(_format(row[c], c, *units, decimal, digits) for c in header))
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def make_campaign(
    root: Path,
    *,
    length: str = "mm",
    angle: str = "deg",
    delimiter: str = ",",
    decimal: str = ".",
    digits: int | None = None,
) -> Path:
    """Write a minimal valid campaign folder holding :data:`SESSIONS` in the given units.

    ``digits``: decimals of every number in the files (default: full ``repr`` precision).
    """
    root.mkdir(parents=True, exist_ok=True)
    config = {
        **CONFIG,
        "units": {"length": length, "angle": angle},
        "tracker_export": {"delimiter": delimiter, "decimal": decimal},
        "smr_diameter": 38.1 / cp.LENGTH_TO_MM[length],
    }
    (root / "campaign.yaml").write_text(yaml.safe_dump(config, sort_keys=False), encoding="utf-8")
    (root / "nominal.yaml").write_text(NOMINAL_YAML, encoding="utf-8")
    for key, (shots, log) in SESSIONS.items():
        header = SWEEP_HEADER if key.startswith("joints/") else TRACKER_HEADER
        _write_csv(
            root / f"{key}.tracker.csv",
            header,
            shots,
            comments=["FARO ION IO-1234", "T = 20.1 °C"],
            delimiter=delimiter,
            units=(length, angle),
            decimal=decimal,
            mid_comment_after=2 if key.startswith("iso/") else None,
            digits=digits,
        )
        if log is not None:
            _write_csv(root / f"{key}.robot.csv", list(log[0]), log, comments=[], units=(length, angle), digits=digits)
    return root


def _lines(path: Path) -> list[str]:
    return path.read_text(encoding="utf-8").split("\n")


def _set_field(path: Path, line: int, column: str, value: str, delimiter: str = ",") -> None:
    """Set one cell of a CSV file (``line`` is the 1-based physical line)."""
    lines = _lines(path)
    header_line = next(i for i, text in enumerate(lines) if not text.startswith("#"))
    index = lines[header_line].split(delimiter).index(column)
    fields = lines[line - 1].split(delimiter)
    fields[index] = value
    lines[line - 1] = delimiter.join(fields)
    path.write_text("\n".join(lines), encoding="utf-8")


def _rewrite_columns(path: Path, *, drop: tuple[str, ...] = (), add: dict[str, str] | None = None) -> None:
    """Drop columns from a ``,`` CSV file and/or add columns (name -> value of every row)."""
    add = add or {}
    lines = _lines(path)
    header_line = next(i for i, text in enumerate(lines) if not text.startswith("#"))
    header = lines[header_line].split(",")
    keep = [i for i, c in enumerate(header) if c not in drop]
    out = []
    for i, text in enumerate(lines):
        if text.startswith("#") or not text:
            out.append(text)
            continue
        fields = [text.split(",")[k] for k in keep]
        fields += list(add) if i == header_line else list(add.values())
        out.append(",".join(fields))
    path.write_text("\n".join(out), encoding="utf-8")


def _append(path: Path, text: str) -> None:
    path.write_text(path.read_text(encoding="utf-8") + text + "\n", encoding="utf-8")


def _copy_line(path: Path, line: int) -> None:
    _append(path, _lines(path)[line - 1])


def _edit_config(folder: Path, edit) -> None:
    config = yaml.safe_load((folder / "campaign.yaml").read_text())
    edit(config)
    (folder / "campaign.yaml").write_text(yaml.safe_dump(config, sort_keys=False))


def _rename(folder: Path, old: str, new: str) -> None:
    for suffix in (".tracker.csv", ".robot.csv"):
        (folder / f"{old}{suffix}").rename(folder / f"{new}{suffix}")


SWEEP = "joints/m2_q4.tracker.csv"
SWEEP_LOG = "joints/m2_q4.robot.csv"
