"""The flat parameter table of docs/MODEL.md: names, groups, units and model-file paths."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ParamSpec:
    """One kinematic parameter.

    Attributes
    ----------
    name : flat name used in every table (``parameters.parquet``).
    group : 1 world, 2 joint offsets, 3 assembly, 4 link lengths, 5 tool and carriage, 6 joint backlash.
    unit : ``"mm"`` or ``"deg"``.
    path : keys into the nested model file layout (``nominal.yaml``); an int indexes a list.
    """

    name: str
    group: int
    unit: str
    path: tuple[str | int, ...]


GROUP_NAMES = {
    1: "world",
    2: "joint offsets",
    3: "assembly",
    4: "link lengths",
    5: "tool and carriage",
    6: "joint backlash",
}
#: groups the direct method measures; 5 and 6 come from the end-effector sessions
DIRECT_GROUPS = (1, 2, 3, 4)
END_EFFECTOR_GROUPS = (5, 6)


def _mech(name: str, i: int, key: str, group: int, unit: str) -> ParamSpec:
    return ParamSpec(name.format(i=i), group, unit, ("mechanisms", f"m{i}", key))


def _build() -> tuple[ParamSpec, ...]:
    """The parameters in the order of docs/MODEL.md's table."""
    specs = [
        ParamSpec("x_W", 1, "mm", ("world", "x")),
        ParamSpec("y_W", 1, "mm", ("world", "y")),
        ParamSpec("z_W", 1, "mm", ("world", "z")),
        ParamSpec("gamma_W", 1, "deg", ("world", "gamma")),
        ParamSpec("beta_W", 1, "deg", ("world", "beta")),
        ParamSpec("alpha_W", 1, "deg", ("world", "alpha")),
        ParamSpec("dq2", 2, "deg", ("mechanisms", "m1", "qa_offset")),
        ParamSpec("dq3", 2, "deg", ("mechanisms", "m1", "qc_offset")),
        ParamSpec("dq4", 2, "deg", ("mechanisms", "m2", "qa_offset")),
        ParamSpec("dq5", 2, "deg", ("mechanisms", "m2", "qc_offset")),
    ]
    for i in (1, 2):
        specs += [_mech("y_O{i}", i, "y_O", 3, "mm"), _mech("z_O{i}", i, "z_O", 3, "mm")]
    specs += [_mech("theta_{i}", i, "theta", 3, "deg") for i in (1, 2)]
    specs += [_mech(f"l_{{i}}{j}", i, f"l{j}", 4, "mm") for i in (1, 2) for j in range(5)]
    specs += [_mech("d_e{i}", i, "d_e", 5, "mm") for i in (1, 2)]
    specs += [_mech("d_f{i}", i, "d_f", 5, "mm") for i in (1, 2)]
    specs += [
        ParamSpec("d_fw", 5, "mm", ("tool", "d_fw")),
        ParamSpec("dq1", 5, "mm", ("tool", "q1_offset")),
        ParamSpec("dq6", 5, "deg", ("tool", "q6_offset")),
        ParamSpec("smr_x", 5, "mm", ("tool", "smr", 0)),
        ParamSpec("smr_y", 5, "mm", ("tool", "smr", 1)),
        ParamSpec("smr_z", 5, "mm", ("tool", "smr", 2)),
        ParamSpec("b_q1", 6, "mm", ("tool", "q1_backlash")),
    ]
    return tuple(specs)


PARAMETERS: tuple[ParamSpec, ...] = _build()
BY_NAME: dict[str, ParamSpec] = {p.name: p for p in PARAMETERS}
NAMES: tuple[str, ...] = tuple(p.name for p in PARAMETERS)


def names_in_group(group: int) -> list[str]:
    """Flat names of one group, in table order."""
    return [p.name for p in PARAMETERS if p.group == group]
