"""The files of ``medrue plan`` (docs/CAMPAIGN.md, "Programs"; docs/PLANNING.md).

``PLAN/<session key>.program.csv`` per robot session, ``PLAN/plan.json`` (the predicted σ of
every parameter, the predicted U-map, the sessions and their shots) and ``PLAN/README.md``, the
sheet the people who measure follow: per session, its program, what to shoot at each pose,
the reference shots and how long it takes.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from calib.artifact import code_version
from calib.campaign import key_folder, key_joint, key_mechanism
from calib.files import write_text
from calib.limits import COVERAGE
from calib.plan.design import DESIGN_NAMES
from calib.plan.make import Augment, Plan
from calib.plan.programs import ORIGIN_SHOTS, REFERENCE_REPEATS, SHOT_SECONDS, sweep_nests
from calib.simulate.writer import format_table

__all__ = ["PLAN_FILE", "SHEET_FILE", "program_path", "session_shots", "write_augment", "write_plan"]

PLAN_FILE = "plan.json"
SHEET_FILE = "README.md"
#: plate spots the sheet asks for (the reference design: 12–20 spread over the plate)
PLATE_SPOTS = 16


def program_path(plan: Path, key: str) -> Path:
    """``PLAN/<session key>.program.csv``."""
    return plan / f"{key}.program.csv"


def session_shots(key: str, config: Mapping[str, Any]) -> list[str]:
    """What is shot at each pose of robot session ``key`` (campaign.yaml's names)."""
    targets, nests = config["targets"], config["nests"]
    folder, mech = key_folder(key), key_mechanism(key)
    if key == "world/guide":
        return [str(targets["base"])]
    if folder == "joints" and mech is not None:
        joint = key_joint(key)
        if joint is not None:
            return sweep_nests(nests[mech], mech, joint)
    if folder == "links" and mech is not None:
        return [str(n) for link in nests[mech].values() for n in link]
    return [str(targets["tool"])]


def _sessions(plan: Plan) -> list[dict[str, Any]]:
    world = [str(n) for n in plan.config["targets"]["world"]]
    reference = REFERENCE_REPEATS * len(world) * 2
    rows: list[dict[str, Any]] = [
        {"session": "world/nests", "program": None, "poses": 0, "shoot": world,
         "shots": plan.world_shots * len(world), "reference_shots": 0},
        {"session": "world/plate", "program": None, "poses": 0,
         "shoot": [f"{plan.config['targets']['plate']} ({PLATE_SPOTS} spots over the plate, 12–20)"],
         "shots": PLATE_SPOTS, "reference_shots": reference},
        {"session": "world/origin", "program": None, "poses": 0, "shoot": [str(plan.config["targets"]["origin"])],
         "shots": ORIGIN_SHOTS, "reference_shots": reference},
    ]  # fmt: skip
    for key, table in plan.programs.items():
        shoot = session_shots(key, plan.config)
        rows.append(
            {
                "session": key,
                "program": program_path(Path(), key).as_posix(),
                "poses": len(table),
                "shoot": shoot,
                "shots": len(table) * len(shoot),
                "reference_shots": reference,
            }
        )
    for row in rows:
        row["minutes"] = round((row["shots"] + row["reference_shots"]) * SHOT_SECONDS / 60.0, 1)
    return rows


def plan_record(plan: Plan, sessions: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """The content of ``plan.json``."""
    p = plan.prediction.parameters
    box = plan.prediction.u_map
    regions = {
        region: {"U_max": float(rows["U"].max()), "U_mean": float(rows["U"].mean()), "points": len(rows)}
        for region, rows in box.groupby("region", sort=False)
    }
    return {
        "campaign": plan.name,
        "code_version": code_version(),
        "units": {"length": "mm", "angle": "deg"},
        "parameters": {
            str(r.parameter): {"std": float(r.std), "unit": str(r.unit), "group": int(r.group)}
            for r in p.itertuples(index=False)
        },
        "predicted_u": {
            "coverage": COVERAGE,
            "regions": regions,
            "map": [
                {"region": str(r.region), "x": r.x, "y": r.y, "z": r.z, "U": r.U}
                for r in box[["region", "x", "y", "z", "U"]].itertuples(index=False)
            ],
        },
        "design": {
            "tool_poses": len(plan.design.poses.q),
            "tool_half_box_mm": None if plan.tool_half_box is None else [round(v, 3) for v in plan.tool_half_box],
            "criterion": "I-optimal: the mean variance of the SMR over the ISO box, greedy from "
            "assemblable candidates (docs/PLANNING.md)",
            "parameters": list(DESIGN_NAMES),
            "linear_U_max_parameters": {"selected": plan.selected_u, "random": plan.random_u},
            "approach_directions": {"up": int((plan.design.s > 0).sum()), "down": int((plan.design.s < 0).sum())},
        },
        "sessions": list(sessions),
        "total_shots": int(sum(s["shots"] + s["reference_shots"] for s in sessions)),
        "duration_hours": round(sum(s["minutes"] for s in sessions) / 60.0, 2),
        "notes": list(plan.notes),
        "world_nest_shots": plan.world_shots,
        "advice": None
        if plan.advice is None
        else {"world_nest_shots": plan.advice[0], "U_max_iso_box": plan.advice[1]},
        "assumptions": {
            "tracker": "2–4 m from the ISO box, noise from campaign.yaml tracker.mpe (default ±(15 µm + 6 µm/m))",
            "nests": "where the reference design puts them (docs/CAMPAIGN.md)",
            "robot": "exactly the nominal model, the simulator's repeatability; what a real robot does "
            "outside its model is not predicted",
            "shot_seconds": SHOT_SECONDS,
        },
    }


def _um(value: float | None) -> str:
    return "–" if value is None else f"{value * 1000:.1f} µm"


def _fmt_std(value: float, unit: str) -> str:
    return f"{value * 1000:.1f} µm" if unit == "mm" else f"{value * 1000:.2f} mdeg"


def plan_sheet(plan: Plan, sessions: Sequence[Mapping[str, Any]], record: Mapping[str, Any]) -> str:
    """``README.md``: the sheet to measure by."""
    world = ", ".join(str(n) for n in plan.config["targets"]["world"])
    lines = [
        f"# Measurement plan: {plan.name}",
        "",
        f"Made by `medrue plan` ({record['code_version']}). Lengths in mm, angles in degrees, positions in the "
        "world frame. Measure the sessions in this order; run each program from home, rows in order.",
        "",
        f"**Reference shots**: every session but world/nests starts and ends with {world}, "
        f"{REFERENCE_REPEATS} shots each, with the `pose` cell empty.",
        "",
        "| # | session | program | poses | shoot at each pose | shots | minutes |",
        "|---|---|---|---|---|---|---|",
    ]
    for i, s in enumerate(sessions, 1):
        program = f"`{s['program']}`" if s["program"] else "(static: no robot program)"
        total = s["shots"] + s["reference_shots"]
        lines.append(
            f"| {i} | {s['session']} | {program} | {s['poses'] or '–'} | {', '.join(s['shoot'])} | {total} "
            f"| {s['minutes']} |"
        )
    lines += [
        "",
        f"In all {record['total_shots']} shots, about {record['duration_hours']} h of shooting "
        f"({SHOT_SECONDS} s per shot, the robot's moves included).",
        "",
    ]
    if plan.notes:
        lines += ["**Notes**", "", *(f"- {n}" for n in plan.notes), ""]
    if plan.advice is not None:
        shots, u = plan.advice
        minutes = (shots - plan.world_shots) * len(plan.config["targets"]["world"]) * SHOT_SECONDS / 60
        lines += [
            f"**Advice**: the world frame, which the world nests' shots define, is most of U. With {shots} shots of "
            f"each world nest instead of {plan.world_shots} ({minutes:.0f} minutes more), U over the ISO box is "
            f"predicted to be up to {_um(u)} (`medrue plan --world-shots {shots}`).",
            "",
        ]
    regions = record["predicted_u"]["regions"]
    lines += [
        "## What it will achieve",
        "",
        "Predicted by measuring this plan on a simulated robot that is exactly the nominal model and "
        "identifying it as the pipeline does (docs/PLANNING.md).",
        "",
        *(f"- U (95 %) over {'the ' if r == 'ISO box' else ''}{r}: up to {v['U_max'] * 1000:.1f} µm, "
          f"{v['U_mean'] * 1000:.1f} µm on average" for r, v in regions.items()),
        f"- tool poses chosen for their information: {record['design']['tool_poses']} "
        f"(q1 approached {record['design']['approach_directions']['up']} times from below, "
        f"{record['design']['approach_directions']['down']} from above); by the design's linear model their "
        f"parameters' U is up to {_um(plan.selected_u)} over the ISO box, against {_um(plan.random_u)} for as many "
        "poses drawn at random",
        "",
        "| parameter | group | predicted σ |",
        "|---|---|---|",
        *(f"| {n} | {v['group']} | {_fmt_std(v['std'], v['unit'])} |" for n, v in record["parameters"].items()),
        "",
    ]  # fmt: skip
    return "\n".join(lines)


def write_plan(plan: Plan, out: Path) -> dict[str, Any]:
    """Write every file of ``plan`` under ``out`` (each one whole or not at all, plan.json last);
    returns what plan.json holds."""
    out = Path(out)
    for key, table in plan.programs.items():
        path = program_path(out, key)
        path.parent.mkdir(parents=True, exist_ok=True)
        write_text(format_table(table), path)
    sessions = _sessions(plan)
    record = plan_record(plan, sessions)
    write_text(plan_sheet(plan, sessions, record), out / SHEET_FILE)
    write_text(json.dumps(record, indent=1, ensure_ascii=False) + "\n", out / PLAN_FILE)
    return record


def write_augment(augment: Augment, out: Path) -> list[Path]:
    """``PLAN/tool/ee<k>.program.csv``, ``plan.json`` and ``README.md`` of ``medrue plan --augment``."""
    out = Path(out)
    path = program_path(out, augment.key)
    path.parent.mkdir(parents=True, exist_ok=True)
    n = len(augment.program)
    record = {
        "campaign": augment.name,
        "code_version": code_version(),
        "augment": {
            "session": augment.key,
            "program": program_path(Path(), augment.key).as_posix(),
            "poses": n,
            "measured_tool_poses": augment.measured,
            "U_max_parameters_before": augment.u_before,
            "U_max_parameters_after": augment.u_after,
        },
    }
    sheet = "\n".join(
        [
            f"# Extra tool poses: {augment.name}",
            "",
            f"Measure `{augment.key}.program.csv` from home, one shot of the tool SMR per pose, with the "
            "reference shots at its start and end, and add it to the campaign folder as "
            f"`{augment.key}.tracker.csv` and `{augment.key}.robot.csv`.",
            "",
            f"Predicted worst U over the ISO box of the parameters' part: {augment.u_before * 1000:.1f} µm "
            f"with the {augment.measured} tool poses measured, {augment.u_after * 1000:.1f} µm with these {n} more "
            f"({(1 - augment.u_after / augment.u_before) * 100:.0f} % less). What no tool pose reduces, the world "
            "frame's definition by the shots of the world nests, is kept as the run has it; it is most of U "
            "(docs/PLANNING.md).",
            "",
        ]
    )
    return [
        write_text(format_table(augment.program), path),
        write_text(json.dumps(record, indent=1, ensure_ascii=False) + "\n", out / PLAN_FILE),
        write_text(sheet, out / SHEET_FILE),
    ]
