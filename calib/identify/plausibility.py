"""Plausibility checks: numbers that cannot be this robot stop the run before a model is written.

A wrong declaration (the order of ``targets.world``, ``units.length``) or a mirrored frame
does not make the fits fail: it makes them succeed on the wrong geometry. These checks
compare what was identified with the nominal model within bounds that can be configured,
and say what the likely cause is.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from calib.campaign import pose_rows
from calib.model import Model
from calib.params import BY_NAME
from calib.settings import DEFAULTS

#: how far an identified value may be from nominal, per group and unit (mm, deg): the settings
#: schema's defaults of ``plausible:`` (calib.settings), which the workflow's config overrides
DEFAULT_BOUNDS: dict[str, float] = dict(DEFAULTS.plausible)
_GROUP_KEY = {1: "world", 2: "offsets", 3: "assembly", 4: "lengths", 5: "tool", 6: "backlash"}
#: the guide's tracker travel over its q1 travel must be 1 within this
GUIDE_RATIO_TOLERANCE = 0.02
#: measured over expected size, as a wrong unit makes it, and how it reads
_FACTORS = {
    1e-3: "metres read as millimetres",
    1000.0: "millimetres read as metres",
    1 / 25.4: "inches read as millimetres",
    25.4: "millimetres read as inches",
    1 / 39.37: "inches read as metres",
    39.37: "metres read as inches",
}


class PlausibilityError(ValueError):
    """Identified values that cannot be this robot's."""


@dataclass(frozen=True)
class Bounds:
    """Allowed distance from nominal per group and unit (see :data:`DEFAULT_BOUNDS`)."""

    values: Mapping[str, float] = field(default_factory=lambda: dict(DEFAULT_BOUNDS))

    @classmethod
    def from_config(cls, config: Mapping[str, float] | None) -> Bounds:
        unknown = sorted(set(config or {}) - set(DEFAULT_BOUNDS))
        if unknown:
            raise ValueError(f"plausible: unknown bound(s) {unknown} (known: {', '.join(DEFAULT_BOUNDS)})")
        return cls({**DEFAULT_BOUNDS, **(config or {})})

    def of(self, name: str) -> float:
        spec = BY_NAME[name]
        return self.values[f"{_GROUP_KEY[spec.group]}_{spec.unit}"]


def unit_hint(ratio: float) -> str:
    """`` (a factor of 0.001: metres read as millimetres?)`` when ``ratio`` (measured over
    expected size) is a unit factor, else empty."""
    return _factor_hint(ratio)


def _factor_hint(ratio: float) -> str:
    for factor, words in _FACTORS.items():
        if abs(ratio / factor - 1.0) < 0.05:
            return f" (a factor of {factor:g}: {words}?)"
    return ""


def check_guide_travel(table: pd.DataFrame, length_unit: str) -> None:
    """The SMR on the carriage must travel as far as the commanded q1 (both in mm by now).

    A tracker export in another unit than the controller log (``units.length`` applies to
    both) shows as a ratio far from 1.
    """
    rows = pose_rows(table)
    q1 = rows["q1"].to_numpy(dtype=float)
    p = rows[["x", "y", "z"]].to_numpy(dtype=float)
    if len(rows) < 2 or np.ptp(q1) == 0:
        return
    # slope of the SMR position against q1, by least squares: its norm is mm per mm
    A = np.column_stack([np.ones_like(q1), q1 - q1.mean()])
    slope = np.linalg.lstsq(A, p, rcond=None)[0][1]
    ratio = float(np.linalg.norm(slope))
    if abs(ratio - 1.0) > GUIDE_RATIO_TOLERANCE:
        travel, q_travel = float(ratio * np.ptp(q1)), float(np.ptp(q1))
        raise PlausibilityError(
            f"world/guide.tracker.csv: the SMR on the carriage moved {travel:.4g} while q1 moved {q_travel:.4g} "
            f"(in units.length = {length_unit}, both converted to mm): "
            f"a ratio of {ratio:.4g}, not 1{_factor_hint(ratio)}"
            ". The tracker export and the controller log are not in the same unit: check the tracker software's "
            "export unit against units.length in campaign.yaml"
        )


def _world_cause(table: pd.DataFrame, nominal: Model) -> str:
    """The likely cause of a world frame far from nominal."""
    v = table.set_index("parameter")["identified"]
    angles = [abs(((float(v[n]) + 180.0) % 360.0) - 180.0) for n in ("gamma_W", "beta_W", "alpha_W")]
    if max(angles) > 45.0:
        # x_0 is the guide's direction of increasing q1: a q1 of the other sign turns it about z_0
        q1_sign = (
            "; or is q1 logged with the opposite sign (x_0 is the direction in which the carriage moves as q1 "
            "grows, world/guide.robot.csv)?"
            if angles[2] > 135.0 and max(angles[:2]) < 45.0
            else ""
        )
        # z_W is x_W × y_W of the nests, z_0 the plate's normal towards the robot: a tracker
        # export with one axis negated (a left-handed frame) turns them apart by 180° about x or y
        mirrored = (
            "; or is the tracker's export mirrored (one of x, y, z negated, a left-handed frame)?"
            if max(angles[:2]) > 135.0
            else ""
        )
        return (
            f"the world frame is turned by {max(angles):.0f}° against the nominal one: are the world nests listed "
            "in targets.world of campaign.yaml in the order PW1, PW2, PW3 (PW3 the origin, PW1 on +x_W, PW2 on the "
            "+y_W side)? "
            f"Two swapped nests also mirror the frame{q1_sign}{mirrored}"
        )
    o = np.array([float(v[n]) for n in ("x_W", "y_W", "z_W")])
    o_nom = np.array([nominal[n] for n in ("x_W", "y_W", "z_W")])
    if np.linalg.norm(o) > 0 and np.linalg.norm(o_nom) > 0:
        hint = _factor_hint(float(np.linalg.norm(o) / np.linalg.norm(o_nom)))
        if hint:
            return f"the robot's base is at {np.round(o, 3).tolist()} in Φ_W{hint}: check units.length"
    return (
        "the robot stands elsewhere against the world nests than the nominal model says: are the world nests "
        "where the nominal model expects them, and is the nominal model this robot's?"
    )


def check_parameters(table: pd.DataFrame, nominal: Model, bounds: Bounds = Bounds()) -> None:
    """Every identified parameter (a ``parameters`` table) within its bound of nominal.

    Raises
    ------
    PlausibilityError
        Naming each parameter out of bounds, its value, nominal and bound, and the likely
        cause (the order of targets.world, a mirrored frame, units).
    """
    lines, groups = [], set()
    for r in table.itertuples(index=False):
        name = str(r.parameter)
        if name not in BY_NAME or not np.isfinite(float(r.identified)):
            continue
        bound = bounds.of(name)
        off = float(r.identified) - float(r.nominal)
        if BY_NAME[name].unit == "deg":
            off = ((off + 180.0) % 360.0) - 180.0
        if abs(off) > bound:
            groups.add(BY_NAME[name].group)
            lines.append(
                f"{name} = {float(r.identified):.4f} {r.unit}, nominal {float(r.nominal):.4f}: "
                f"{off:+.4f} {r.unit} off (bound ±{bound:g})"
            )
    if not lines:
        return
    if 1 in groups:
        cause = _world_cause(table, nominal)
    elif 4 in groups:
        ratios = [
            float(r.identified) / float(r.nominal)
            for r in table.itertuples(index=False)
            if BY_NAME.get(str(r.parameter)) and BY_NAME[str(r.parameter)].group == 4 and float(r.nominal)
        ]
        hint = _factor_hint(float(np.median(ratios))) if ratios else ""
        cause = (
            f"link lengths far from nominal{hint}: check units.length, and that every nest is listed under the "
            "link it is fixed to"
            if hint
            else "is every nest listed under the link it is fixed to, and is the nominal model this robot's?"
        )
    else:
        cause = "is every nest listed under the link it is fixed to, and is the nominal model this robot's?"
    raise PlausibilityError(
        "identified values that cannot be this robot's (bounds: `plausible:` in "
        "config/config.yaml):\n" + "\n".join(lines) + f"\nLikely cause: {cause}"
    )
