"""calib.iso.acceptance: the verdict on the after-calibration ISO figures, and campaign.yaml's
``acceptance`` limits as the campaign loader checks them."""

from __future__ import annotations

import math
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
import yaml

from calib.campaign import CampaignError, load_config
from calib.iso.acceptance import (
    DEFAULT_LIMITS,
    METRICS,
    MetricCheck,
    Verdict,
    acceptance_limits,
    acceptance_rule,
    copied_runs,
    stale_runs,
    verdict,
    worst,
)

FIXTURE = Path(__file__).resolve().parents[1] / "raw" / "fixture"
NAN = float("nan")


def iso_table(apa: list[float], rpa: list[float], rp: list[float]) -> pd.DataFrame:
    """An ISO table of three points (RPA has no value at P1, as in iso/<model>.parquet)."""
    points = [f"P{i + 1}" for i in range(len(apa))]
    return pd.DataFrame({"point": points, "APA": apa, "RPA": rpa, "RP": rp}, dtype=object).astype(
        {"APA": float, "RPA": float, "RP": float}
    )


def test_the_defaults_are_0_05_mm_each() -> None:
    assert DEFAULT_LIMITS == {"max_APA": 0.05, "max_RPA": 0.05, "max_RP": 0.05}
    assert acceptance_limits(None) == acceptance_limits({}) == DEFAULT_LIMITS
    assert acceptance_limits({"max_RP": 0.02}) == {"max_APA": 0.05, "max_RPA": 0.05, "max_RP": 0.02}


def test_worst_is_the_largest_finite_value_per_metric() -> None:
    t = iso_table([0.010, 0.030, 0.020], [NAN, 0.004, 0.007], [0.011, 0.009, 0.012])
    assert worst(t) == {"APA": 0.030, "RPA": 0.007, "RP": 0.012}
    assert math.isnan(worst(iso_table([0.1] * 3, [NAN] * 3, [0.1] * 3))["RPA"])


# (APA, RPA, RP of three points, limits) -> status and, per metric, (worst value, limit, ok)
CASES: dict[str, tuple[tuple[list[float], list[float], list[float]], dict, str, list[tuple]]] = {
    "every metric within the defaults": (
        ([0.004, 0.002, 0.003], [NAN, 0.006, 0.001], [0.026, 0.032, 0.019]),
        {},
        "PASS",
        [("APA", 0.004, 0.05, True), ("RPA", 0.006, 0.05, True), ("RP", 0.032, 0.05, True)],
    ),
    "a value equal to its limit passes (the simple rule has no guard band)": (
        ([0.05, 0.01, 0.01], [NAN, 0.05, 0.01], [0.05, 0.01, 0.01]),
        {},
        "PASS",
        [("APA", 0.05, 0.05, True), ("RPA", 0.05, 0.05, True), ("RP", 0.05, 0.05, True)],
    ),
    "the largest APA over its limit, the others within": (
        ([0.004, 0.051, 0.003], [NAN, 0.006, 0.001], [0.026, 0.032, 0.019]),
        {},
        "FAIL",
        [("APA", 0.051, 0.05, False), ("RPA", 0.006, 0.05, True), ("RP", 0.032, 0.05, True)],
    ),
    "a tiny RP limit from campaign.yaml": (
        ([0.004, 0.002, 0.003], [NAN, 0.006, 0.001], [0.026, 0.032, 0.019]),
        {"max_RP": 0.03},
        "FAIL",
        [("APA", 0.004, 0.05, True), ("RPA", 0.006, 0.05, True), ("RP", 0.032, 0.03, False)],
    ),
    "RPA not measured (one point only): pending": (
        ([0.004, 0.002, 0.003], [NAN, NAN, NAN], [0.026, 0.032, 0.019]),
        {"max_APA": 0.01},
        "PENDING",
        [("APA", 0.004, 0.01, True), ("RPA", NAN, 0.05, None), ("RP", 0.032, 0.05, True)],
    ),
    "a failure is a failure even with a metric not measured": (
        ([0.004, 0.2, 0.003], [NAN, NAN, NAN], [0.026, 0.032, 0.019]),
        {},
        "FAIL",
        [("APA", 0.2, 0.05, False), ("RPA", NAN, 0.05, None), ("RP", 0.032, 0.05, True)],
    ),
}


@pytest.mark.parametrize(("columns", "limits", "status", "checks"), CASES.values(), ids=CASES.keys())
def test_simple_rule_table(columns, limits: dict, status: str, checks: list[tuple]) -> None:
    v = verdict(iso_table(*columns), limits, "simple")
    assert v.status == status
    assert [c.metric for c in v.checks] == list(METRICS)
    for got, (metric, value, limit, ok) in zip(v.checks, checks):
        assert isinstance(got, MetricCheck) and (got.metric, got.limit, got.ok) == (metric, limit, ok)
        assert got.value == value or (math.isnan(value) and math.isnan(got.value))


def with_u(table: pd.DataFrame, u_apa: list[float], u_rpa: list[float], u_rp: list[float]) -> pd.DataFrame:
    """``table`` with the U_* columns (k = 2, mm) of an ISO table of kind v2."""
    return table.assign(U_APA=u_apa, U_RPA=u_rpa, U_RP=u_rp)


THREE = ([0.004, 0.002, 0.003], [NAN, 0.006, 0.001], [0.026, 0.032, 0.019])
U_THREE = ([0.030, 0.031, 0.029], [NAN, 0.016, 0.016], [0.004, 0.006, 0.003])

# (limits, status, per metric (state, deciding point, value, U))
GUARDED: dict[str, tuple[dict, str, list[tuple]]] = {
    "value + U within every limit": (
        {},
        "PASS",
        [("PASS", "P1", 0.004, 0.030), ("PASS", "P2", 0.006, 0.016), ("PASS", "P2", 0.032, 0.006)],
    ),
    # 0.004 + 0.030 > 0.03 at P1 (the largest value + U), 0.004 − 0.030 < 0.03: the measurement cannot tell
    "APA within its limit but not by U": (
        {"max_APA": 0.03},
        "INCONCLUSIVE",
        [("INCONCLUSIVE", "P1", 0.004, 0.030), ("PASS", "P2", 0.006, 0.016), ("PASS", "P2", 0.032, 0.006)],
    ),
    # RP − U = 0.026 > 0.025 at P2: over the limit beyond doubt
    "RP over its limit by more than U": (
        {"max_RP": 0.025},
        "FAIL",
        [("PASS", "P1", 0.004, 0.030), ("PASS", "P2", 0.006, 0.016), ("FAIL", "P2", 0.032, 0.006)],
    ),
    # over by less than U: inconclusive, not a fail (ILAC-G8's guarded acceptance and rejection)
    "RP over its limit by less than U": (
        {"max_RP": 0.03},
        "INCONCLUSIVE",
        [("PASS", "P1", 0.004, 0.030), ("PASS", "P2", 0.006, 0.016), ("INCONCLUSIVE", "P2", 0.032, 0.006)],
    ),
    "a fail outweighs an inconclusive": (
        {"max_APA": 0.03, "max_RP": 0.025},
        "FAIL",
        [("INCONCLUSIVE", "P1", 0.004, 0.030), ("PASS", "P2", 0.006, 0.016), ("FAIL", "P2", 0.032, 0.006)],
    ),
}


@pytest.mark.parametrize(("limits", "status", "checks"), GUARDED.values(), ids=GUARDED.keys())
def test_guarded_rule_table(limits: dict, status: str, checks: list[tuple]) -> None:
    v = verdict(with_u(iso_table(*THREE), *U_THREE), limits, "guarded")
    assert (v.status, v.rule, v.reason) == (status, "guarded", "")
    assert [(c.state, c.point, c.value, c.U) for c in v.checks] == checks
    # the simple rule passes the same figures whenever the values alone are within the limits
    simple = verdict(with_u(iso_table(*THREE), *U_THREE), limits, "simple")
    assert simple.status == ("FAIL" if limits.get("max_RP", 1) < 0.032 else "PASS")


def test_guarded_rule_without_u_cannot_pass() -> None:
    v = verdict(iso_table(*THREE), {}, "guarded")
    assert v.status == "INCONCLUSIVE" and [c.state for c in v.checks] == ["INCONCLUSIVE"] * 3
    assert verdict(iso_table(*THREE), {"max_RP": 0.03}, "guarded").status == "FAIL"  # over the limit all the same


def test_a_run_of_another_program_is_pending_whatever_the_figures() -> None:
    v = verdict(with_u(iso_table(*THREE), *U_THREE), {}, "guarded", stale=["iso/calibrated/s01"])
    assert v.status == "PENDING" and [c.state for c in v.checks] == ["PASS"] * 3
    assert v.reason == (
        "iso/calibrated/s01: measured with another program than the current iso_program_calibrated.csv "
        "(the calibrated model has changed since): run the current program and measure it again"
    )


def test_the_verdict_table_round_trips() -> None:
    v = verdict(with_u(iso_table(*THREE), *U_THREE), {"max_APA": 0.03}, "guarded")
    back = Verdict.from_table(v.to_table())
    assert (back.status, back.rule, back.reason) == (v.status, v.rule, v.reason)
    for a, b in zip(back.checks, v.checks, strict=True):
        fields = ("metric", "state", "point", "limit", "value", "U")
        assert [getattr(a, f) for f in fields] == [getattr(b, f) for f in fields]


def test_stale_runs_compare_the_commanded_joints() -> None:
    program = pd.DataFrame({"pose": [1, 2], **{f"q{j}": [float(j), 10.0 + j] for j in range(1, 7)}})
    run = program.assign(reference=False, kind="iso", target="TOOL")
    moved = run.assign(q3=run["q3"] + 1e-5)  # 10 µm on q3: another calibrated model's program
    within = run.assign(q3=run["q3"] + 1e-6)  # the controller's rounding
    assert stale_runs(program, {"a": run, "b": moved, "c": within, "d": run[run["pose"] == 1]}) == ["b"]
    assert stale_runs(program, {"e": run.assign(pose=[1, 3])}) == ["e"]  # a pose the program has not


def test_a_copy_of_the_before_calibration_run_is_pending_naming_both() -> None:
    v = verdict(with_u(iso_table(*THREE), *U_THREE), {}, "guarded", copied={"iso/calibrated/s01": "iso/nominal/s01"})
    assert v.status == "PENDING" and v.reason == (
        "iso/calibrated/s01 holds the shots of iso/nominal/s01, shot for shot: no tracker measures a run twice "
        "alike, so the before-calibration run's export was copied in place of the after-calibration one's: measure "
        "the current program's run"
    )


def test_copied_runs_are_those_equal_shot_for_shot() -> None:
    rng = np.random.default_rng(5)
    xyz = rng.normal(0.0, 100.0, (12, 3))
    run = pd.DataFrame({"pose": np.arange(1, 13), "reference": False, "x": xyz[:, 0], "y": xyz[:, 1], "z": xyz[:, 2]})
    remeasured = run.assign(x=run["x"] + rng.normal(0.0, 0.005, 12))  # the same poses measured again
    reference = pd.concat([run, run.iloc[:2].assign(pose=-1, reference=True, x=0.0)])  # its reference shots aside
    before = {"iso/nominal/s01": reference}
    assert copied_runs({"iso/calibrated/s01": run, "iso/calibrated/s02": remeasured}, before) == {
        "iso/calibrated/s01": "iso/nominal/s01"
    }
    assert copied_runs({"iso/calibrated/s01": run.iloc[:6]}, before) == {}  # part of it: another run


@pytest.mark.parametrize("iso_after", [None, iso_table([], [], [])], ids=["no run", "empty table"])
def test_no_after_calibration_run_is_pending(iso_after) -> None:
    v = verdict(iso_after, {"max_APA": 1.0})
    assert (v.status, v.checks) == ("PENDING", ())


# --------------------------------------------------------------------------- campaign.yaml


def _campaign(tmp_path: Path, acceptance: Any) -> Path:
    """raw/fixture's campaign.yaml (and model) with ``acceptance`` set (left out if None)."""
    folder = tmp_path / "c"
    folder.mkdir()
    shutil.copy(FIXTURE / "nominal.yaml", folder / "nominal.yaml")
    data = yaml.safe_load((FIXTURE / "campaign.yaml").read_text(encoding="utf-8"))
    if acceptance is not None:
        data["acceptance"] = acceptance
    (folder / "campaign.yaml").write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return folder


@pytest.mark.parametrize(
    ("acceptance", "loaded"),
    [
        (None, {}),
        ({}, {}),
        ({"max_APA": 0.02}, {"max_APA": 0.02}),
        ({"max_APA": 0.1, "max_RPA": 0.08, "max_RP": 1}, {"max_APA": 0.1, "max_RPA": 0.08, "max_RP": 1}),
        ({"rule": "simple"}, {"rule": "simple"}),
    ],
)
def test_the_schema_accepts_limits(tmp_path: Path, acceptance, loaded: dict) -> None:
    config = load_config(_campaign(tmp_path, acceptance))
    assert config["acceptance"] == loaded
    limits = {k: v for k, v in loaded.items() if k != "rule"}
    assert acceptance_limits(config["acceptance"]) == {**DEFAULT_LIMITS, **limits}
    assert acceptance_rule(config["acceptance"]) == loaded.get("rule", "guarded")


@pytest.mark.parametrize(
    ("acceptance", "problems"),
    [
        ({"max_APA": 0}, ["campaign.yaml: acceptance.max_APA: must be > 0, got 0"]),
        ({"max_RP": -0.01}, ["campaign.yaml: acceptance.max_RP: must be > 0, got -0.01"]),
        ({"max_RPA": "0.05"}, ["campaign.yaml: acceptance.max_RPA: expected a number, got '0.05'"]),
        (
            {"maxAPA": 0.05},
            ["campaign.yaml: unknown key 'maxAPA' in acceptance (did you mean 'max_APA'?)"],
        ),
        (0.05, ["campaign.yaml: acceptance: expected a mapping, got 0.05"]),
        ({"rule": "strict"}, ["campaign.yaml: acceptance.rule: 'strict' is not one of guarded, simple"]),
    ],
)
def test_the_schema_refuses_bad_limits_with_the_loaders_message(tmp_path: Path, acceptance, problems) -> None:
    with pytest.raises(CampaignError) as info:
        load_config(_campaign(tmp_path, acceptance))
    assert info.value.problems == problems
