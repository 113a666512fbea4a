"""``medrue compensate``: any list of targets as a program of the calibrated robot, with its U.

TARGETS.csv (docs/CAMPAIGN.md, "Programs"): ``pose, x, y, z`` and optionally ``gamma`` (the
wrist roll, degrees; default: the campaign's ``iso.gamma``): where the SMR centre should go, in
Φ_W (mm), in the order the robot visits them from home. PROGRAM.csv: ``pose, cmd_x, cmd_y,
cmd_z, q1 … q6, U``, the commands (the calibrated inverse kinematics, the guide's backlash
compensated for this visiting order) and U, the radius (mm) that holds the physical SMR centre
with 95 % probability when the robot runs the program (calib.uncertainty.budget). Targets
outside the volume the campaign measured are named in a comment line, and their U is larger.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from calib.campaign.units import UM_PER_MM
from calib.files import write_text
from calib.kinematics import UnreachableError, inverse
from calib.limits import COVERAGE
from calib.messages import quote

if TYPE_CHECKING:
    from calib.model import Model
    from calib.uncertainty import Budget

__all__ = [
    "PROGRAM_COLUMNS",
    "Calibration",
    "CompensateError",
    "Program",
    "compensate",
    "read_targets",
    "write_program",
]

#: the columns of TARGETS.csv: required, then optional
TARGET_COLUMNS = ("pose", "x", "y", "z")
OPTIONAL_COLUMNS = ("gamma",)
#: the columns of PROGRAM.csv
PROGRAM_COLUMNS = ("pose", "cmd_x", "cmd_y", "cmd_z", "q1", "q2", "q3", "q4", "q5", "q6", "U")
#: decimals written: the controller's (joints), 0.1 µm (positions and U)
JOINT_DECIMALS = 6
LENGTH_DECIMALS = 4


@dataclass(frozen=True)
class Calibration:
    """What a program of the calibrated robot needs: the calibrated model, its uncertainty budget
    (with the parameters' covariance) and its table, and where the model and the budget come from
    (``path sha256 …``, for the program's comment lines). :func:`calib.store.calibration.read_calibration`
    reads one from a results folder."""

    model: Model
    budget: Budget
    budget_table: pd.DataFrame
    sources: dict[str, str]


class CompensateError(ValueError):
    """A targets file or a results folder that cannot make a program; the message says which and where."""


@dataclass(frozen=True)
class Targets:
    """The targets of a TARGETS.csv, in its order: ``pose (n,)``, ``p_W (n, 3)`` (mm), ``gamma
    (n,)`` (deg, NaN where not given), and the line of each in the file."""

    pose: np.ndarray
    p_W: np.ndarray
    gamma: np.ndarray
    line: np.ndarray
    name: str


def _number(text: str, name: str, column: str, line: int) -> float:
    try:
        value = float(text)
    except ValueError:
        raise CompensateError(f"{name} line {line}: column {column!r}: not a number: {quote(text)}") from None
    if not math.isfinite(value):
        raise CompensateError(f"{name} line {line}: column {column!r}: not a finite number: {quote(text)}")
    return value


def read_targets(path: str | Path) -> Targets:
    """The targets of a TARGETS.csv (``,`` and ``.``, a header row, ``#`` comment lines).

    Raises
    ------
    CompensateError
        A missing or unknown column, a value that is not a finite number, a pose that is not
        a whole number or comes twice, or no target at all: naming the file and the line.
    """
    path = Path(path)
    name = path.name
    try:
        # utf-8-sig: a spreadsheet's "CSV UTF-8" starts with a byte-order mark, which is no column name
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise CompensateError(f"{name}: cannot be read ({exc})") from None
    rows = [
        (k, row) for k, row in enumerate(csv.reader(io.StringIO(text)), start=1) if row and not row[0].startswith("#")
    ]
    if not rows:
        raise CompensateError(f"{name}: no header row (expected {', '.join(TARGET_COLUMNS)})")
    header_line, header = rows[0]
    header = [h.strip() for h in header]
    missing = [c for c in TARGET_COLUMNS if c not in header]
    unknown = [h for h in header if h not in TARGET_COLUMNS + OPTIONAL_COLUMNS]
    if missing or unknown:
        what = []
        if missing:
            what.append(f"missing column(s) {', '.join(missing)}")
        if unknown:
            what.append(f"unknown column(s) {', '.join(quote(u) for u in unknown)}")
        hint = ""
        if len(header) == 1 and any(d in header[0] for d in ";\t"):  # another delimiter: one column
            hint = "; the fields are separated by ',' (and '.' is the decimal mark)"
        raise CompensateError(
            f"{name} line {header_line}: {'; '.join(what)} (expected {', '.join(TARGET_COLUMNS)} and optionally "
            f"gamma{hint})"
        )
    index = {c: header.index(c) for c in header}
    pose, p, gamma, lines = [], [], [], []
    seen: dict[int, int] = {}
    for line, row in rows[1:]:
        if len(row) != len(header):
            raise CompensateError(f"{name} line {line}: {len(row)} fields, the header has {len(header)}")
        value = _number(row[index["pose"]], name, "pose", line)
        if value != int(value):
            raise CompensateError(f"{name} line {line}: column 'pose': not a whole number: {quote(row[index['pose']])}")
        number = int(value)
        if number in seen:
            raise CompensateError(f"{name} line {line}: pose {number} again (first on line {seen[number]})")
        seen[number] = line
        pose.append(number)
        p.append([_number(row[index[c]], name, c, line) for c in ("x", "y", "z")])
        gamma.append(_number(row[index["gamma"]], name, "gamma", line) if "gamma" in index else math.nan)
        lines.append(line)
    if not pose:
        raise CompensateError(f"{name}: no target (a header row and no data)")
    return Targets(np.array(pose), np.array(p, dtype=float), np.array(gamma, dtype=float), np.array(lines), name)


@dataclass(frozen=True)
class Program:
    """A compensated program: its ``table`` (:data:`PROGRAM_COLUMNS`), which targets are
    ``extrapolated`` (outside the measured volume), and what it was made from (for its header)."""

    table: pd.DataFrame
    extrapolated: np.ndarray
    sources: dict[str, str]


def _unreachable(model, targets: Targets, gamma: np.ndarray, exc: UnreachableError) -> CompensateError:
    """The first target the model cannot reach, named by file, line and pose."""
    for k in range(len(targets.pose)):
        try:
            inverse(model, targets.p_W[k], float(gamma[k]))
        except UnreachableError as one:
            why = str(one).split("unreachable: ", 1)[-1]
            where = np.round(targets.p_W[k], 3).tolist()
            return CompensateError(
                f"{targets.name} line {targets.line[k]}: pose {targets.pose[k]}: target {where} mm (Φ_W, "
                f"gamma {gamma[k]:g}°) cannot be reached by the calibrated robot: {why}"
            )
    return CompensateError(str(exc))


def compensate(calibration: Calibration, targets: Targets) -> Program:
    """The program of ``targets`` for the calibrated robot (:func:`calib.store.calibration.read_calibration`
    reads it from a ``results/<campaign>`` folder).

    Raises
    ------
    CompensateError
        A target the robot cannot reach.
    """
    from calib.iso.program import target_program
    from calib.uncertainty import position_uncertainty

    model, rows = calibration.model, calibration.budget_table.set_index("term")
    default_gamma = float(rows.loc["gamma", "value"]) if "gamma" in rows.index else 180.0
    gamma = np.where(np.isfinite(targets.gamma), targets.gamma, default_gamma)
    labels = [f"{targets.name} line {line} (pose {pose})" for line, pose in zip(targets.line, targets.pose)]
    try:
        made = target_program(model, targets.p_W, gamma, labels, float(model.home["q1"]), targets.pose)
    except UnreachableError as exc:
        raise _unreachable(model, targets, gamma, exc) from None
    U, extrapolated = position_uncertainty(calibration.budget, model, made.q_ik, targets.p_W, made.s)
    out = made.table.copy()
    out["U"] = U
    return Program(out[list(PROGRAM_COLUMNS)], np.asarray(extrapolated), dict(calibration.sources))


def _format(value: float, decimals: int) -> str:
    return f"{value:.{decimals}f}"


def program_text(program: Program, targets_name: str, created: str) -> str:
    """PROGRAM.csv's text: comment lines (what it was made from, what U means, the extrapolated
    targets), the header, one row per target."""
    t = program.table
    header = [
        f"# medrue compensate {targets_name}, {created}",
        f"# calibrated model: {program.sources['model']}",
        f"# uncertainty budget: {program.sources['budget']}",
        f"# mm and degrees, positions in the world frame; U: the radius (mm) that holds the physical SMR centre "
        f"with {COVERAGE:.0%} probability when the robot runs this program from home",
        "# q1 is compensated for the guide's backlash, for this visiting order",
    ]
    out = t["pose"][program.extrapolated].tolist()
    if out:
        header.append(
            "# extrapolated (outside the volume the campaign measured; their U is larger): pose "
            + ", ".join(str(p) for p in out)
        )
    lines = [*header, ",".join(PROGRAM_COLUMNS)]
    for row in t.itertuples(index=False):
        cells = [str(int(row.pose))]
        cells += [_format(getattr(row, c), LENGTH_DECIMALS) for c in ("cmd_x", "cmd_y", "cmd_z")]
        cells += [_format(getattr(row, f"q{j}"), JOINT_DECIMALS) for j in range(1, 7)]
        cells.append(_format(row.U, LENGTH_DECIMALS))
        lines.append(",".join(cells))
    return "\n".join(lines) + "\n"


def write_program(program: Program, path: str | Path, targets_name: str, created: str) -> Path:
    """Write PROGRAM.csv atomically (nothing is written if anything fails)."""
    return write_text(program_text(program, targets_name, created), path)


def summary(program: Program) -> Sequence[str]:
    """The lines ``medrue compensate`` prints: how many targets, U's range, the extrapolated."""
    U = program.table["U"].to_numpy(dtype=float)
    lines = [
        f"{len(U)} targets: U {UM_PER_MM * U.min():.1f} – {UM_PER_MM * U.max():.1f} µm "
        f"(median {UM_PER_MM * float(np.median(U)):.1f} µm)"
    ]
    n_out = int(program.extrapolated.sum())
    if n_out:
        lines.append(f"{n_out} outside the volume the campaign measured (extrapolated: larger U, named in the file)")
    return lines
