"""Robot histories: calib.history on hand-computed values and by Monte Carlo, the simulator's
``history`` command, and the workflow on a simulated history with one planted drift."""

from __future__ import annotations

import hashlib
import math
import re
import subprocess
import sys
from collections import Counter
from datetime import datetime
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from calib import artifact
from calib import history as H
from calib.campaign import load_config
from calib.iso.acceptance import FAIL, INCONCLUSIVE, PASS, PENDING
from calib.model import load_model
from calib.simulate.history import campaign_truths, drift_fractions, folder_name, parse_drift
from calib.store.paths import MAX_SLUG, serial_slug
from tests.support.paths import NOMINAL_PATH, ROOT
from tests.support.workflow import clone, make_project, ok, planned, snakemake

NOMINAL = NOMINAL_PATH
TIMEOUT = 1500


def params(rows: list[tuple[str, float, float]], unit: str = "mm", group: int = 4) -> pd.DataFrame:
    """A parameter table of (name, identified, std) rows."""
    return pd.DataFrame(
        {
            "parameter": [r[0] for r in rows],
            "group": group,
            "unit": unit,
            "nominal": 0.0,
            "identified": [r[1] for r in rows],
            "std": [r[2] for r in rows],
            "method": "test",
        }
    )


def record(
    name: str, day: int | None, rows: list[tuple[str, float, float]], verdict: str = PENDING
) -> H.CampaignRecord:
    date = datetime(2027, 1, day) if day is not None else None
    return H.CampaignRecord(name, date, params(rows), verdict=verdict)


# --------------------------------------------------------------------------------------
# calib.history on hand-computed values
# --------------------------------------------------------------------------------------


def test_changes_against_the_combined_sigma() -> None:
    # σ_c = hypot(0.003, 0.004) = 0.005: l_12 moves 0.027 = 5.4 σ_c (> 5.25), l_13 0.026 = 5.2 σ_c
    a = record("a", 1, [("l_12", 520.000, 0.003), ("l_13", 400.000, 0.003), ("d_fw", 65.0, math.nan)])
    b = record("b", 2, [("l_12", 520.027, 0.004), ("l_13", 399.974, 0.004), ("d_fw", 65.0, math.nan)])
    d = H.changes([a, b]).set_index("parameter")
    assert list(d.index) == ["l_12", "l_13", "d_fw"]
    np.testing.assert_allclose(d.loc[["l_12", "l_13"], "delta"], [0.027, -0.026], atol=1e-12)
    np.testing.assert_allclose(d.loc[["l_12", "l_13"], "sigma_c"], [0.005, 0.005], rtol=1e-12)
    np.testing.assert_allclose(d.loc[["l_12", "l_13"], "z"], [5.4, -5.2], rtol=1e-9)
    assert d["significant"].tolist() == [True, False, False]
    assert math.isnan(d.at["d_fw", "sigma_c"]) and math.isnan(d.at["d_fw", "z"])  # held: not tested
    assert (d["from_campaign"] == "a").all() and (d["to_campaign"] == "b").all()
    assert d.at["l_12", "from_date"] == "2027-01-01T00:00:00" and d.at["l_12", "to_date"] == "2027-01-02T00:00:00"
    assert H.THRESHOLD == pytest.approx(5.25)


def test_changes_pair_successive_campaigns_only_and_skip_missing_parameters() -> None:
    a = record("a", 1, [("x", 0.0, 0.01), ("only_a", 1.0, 0.01)])
    b = record("b", 2, [("x", 0.1, 0.01)])
    c = record("c", 3, [("x", 0.1, 0.01)])
    d = H.changes([a, b, c])
    assert list(zip(d["parameter"], d["from_campaign"], d["to_campaign"])) == [("x", "a", "b"), ("x", "b", "c")]
    np.testing.assert_allclose(d["z"], [0.1 / math.hypot(0.01, 0.01), 0.0], rtol=1e-12)
    assert d["significant"].tolist() == [True, False]
    assert H.changes([a]).empty and list(H.changes([a]).columns) == list(H.CHANGE_UNITS)


def test_series_bands_are_two_sigma() -> None:
    s = H.series([record("a", 1, [("x", 1.0, 0.1)]), record("b", 2, [("x", 2.0, math.nan)])])
    assert s["lower"].iloc[0] == pytest.approx(0.8) and s["upper"].iloc[0] == pytest.approx(1.2)
    assert math.isnan(s["lower"].iloc[1])
    assert s["index"].tolist() == [0, 1] and s["campaign"].tolist() == ["a", "b"]


def test_campaigns_are_ordered_by_first_shot_undated_last() -> None:
    recs = [record("z", None, []), record("late", 20, []), record("early", 3, []), record("a", None, [])]
    assert [r.name for r in H.order(recs)] == ["early", "late", "a", "z"]


@pytest.mark.parametrize(
    ("times", "first"),
    [
        (["2027-01-02T08:00:00", "2027-01-01T09:30:00", ""], datetime(2027, 1, 1, 9, 30)),
        (["2027-01-01T10:00:00+02:00", "2027-01-01T09:00:00"], datetime(2027, 1, 1, 8, 0)),
        (["", ""], None),
        ([], None),
    ],
)
def test_first_shot(times: list[str], first: datetime | None) -> None:
    assert H.first_shot(times) == first


def test_accuracy_table_and_verdicts() -> None:
    a = H.CampaignRecord(
        "a",
        datetime(2027, 1, 1),
        params([]),
        iso_nominal={"APA": 30.0, "RPA": 8.0, "RP": 0.02},
        iso_calibrated={"APA": 0.01, "RPA": 0.02, "RP": 0.03},
        verdict=PASS,
    )
    b = H.CampaignRecord("b", None, params([]))
    acc = H.accuracy([a, b])
    assert list(acc.columns) == list(H.ACCURACY_UNITS)
    assert acc.loc[0, ["APA_nominal", "APA_calibrated", "RP_calibrated"]].tolist() == [30.0, 0.01, 0.03]
    assert math.isnan(acc.loc[1, "APA_calibrated"]) and acc["verdict"].tolist() == [PASS, PENDING]
    assert acc["date"].tolist() == ["2027-01-01T00:00:00", ""]


def _acc(*verdicts: str) -> pd.DataFrame:
    return pd.DataFrame({"campaign": [f"c{i + 1}" for i in range(len(verdicts))], "verdict": list(verdicts)})


def test_recalibrate_on_a_significant_drift_naming_it() -> None:
    a = record("c1", 1, [("l_12", 520.000, 0.003), ("l_13", 400.0, 0.003)])
    b = record("c2", 2, [("l_12", 520.100, 0.004), ("l_13", 400.0, 0.004)])
    decision = H.recalibration(H.changes([a, b]), _acc(PASS, PASS))
    assert decision == H.Decision(H.RECALIBRATE, ("l_12 changed by +0.1000 mm from c1 to c2: 20.0 σ_c > 5.25 σ_c",))


def test_recalibrate_when_the_last_campaign_fails() -> None:
    a, b = record("c1", 1, [("x", 1.0, 0.01)]), record("c2", 2, [("x", 1.0, 0.01)])
    decision = H.recalibration(H.changes([a, b]), _acc(PASS, FAIL))
    assert decision == H.Decision(H.RECALIBRATE, ("the last campaign c2 FAILs its acceptance limits",))


@pytest.mark.parametrize(
    ("verdicts", "reasons"),
    [
        (
            (FAIL, PASS),
            (
                "no significant drift: every one of 1 changes is within 5.25 σ_c",
                "the last campaign c2 PASSes its acceptance limits",
            ),
        ),
        (
            (PASS, PENDING),
            (
                "no significant drift: every one of 1 changes is within 5.25 σ_c",
                "the last campaign c2's acceptance is PENDING (no after-calibration ISO run of its current model)",
            ),
        ),
        (
            (PASS, INCONCLUSIVE),
            (
                "no significant drift: every one of 1 changes is within 5.25 σ_c",
                "the last campaign c2's acceptance is INCONCLUSIVE (a figure within its U of its limit)",
            ),
        ),
    ],
)
def test_stable_says_why(verdicts: tuple[str, str], reasons: tuple[str, ...]) -> None:
    a, b = record("c1", 1, [("x", 1.0, 0.01)]), record("c2", 2, [("x", 1.05, 0.01)])  # 3.5 σ_c: within
    assert H.recalibration(H.changes([a, b]), _acc(*verdicts)) == H.Decision(H.STABLE, reasons)


def test_one_campaign_is_stable_with_nothing_to_judge() -> None:
    decision = H.recalibration(H.changes([record("c1", 1, [("x", 1.0, 0.01)])]), _acc(PASS))
    assert decision.status == H.STABLE and decision.reasons[0] == "one campaign: no change to judge yet"


@pytest.mark.parametrize(
    ("serial", "slug"),
    [
        ("MR-0001", "MR-0001"),
        ("SN.42_b", "SN.42_b"),
        ("MR 0001", "MR_0001-e42262a4"),
        ("../../etc/passwd", "etc_passwd-" + hashlib.sha256(b"../../etc/passwd").hexdigest()[:8]),
        ("-rf", "rf-" + hashlib.sha256(b"-rf").hexdigest()[:8]),
        ("<script>", "script-" + hashlib.sha256(b"<script>").hexdigest()[:8]),
        ("ロボット", "robot-" + hashlib.sha256("ロボット".encode()).hexdigest()[:8]),
    ],
)
def test_serial_slug_is_a_safe_file_name(serial: str, slug: str) -> None:
    assert serial_slug(serial) == slug
    assert "/" not in slug and not slug.startswith((".", "-")) and len(slug) <= MAX_SLUG + 9


def test_serial_slugs_keep_serials_apart() -> None:
    serials = ["MR 1", "MR_1", "MR/1", "MR:1", "x" * 100, "x" * 101]
    slugs = [serial_slug(s) for s in serials]
    assert len(set(slugs)) == len(serials)


# --------------------------------------------------------------------------------------
# The threshold's false-alarm rate, by Monte Carlo
# --------------------------------------------------------------------------------------

PARAMETERS = 37


def _monte_carlo(n_campaigns: int, scatter: float, k: float, histories: int, seed: int) -> float:
    """Share of stable-robot histories with at least one significant change, by combined_z."""
    rng = np.random.default_rng(seed)
    sigma = rng.uniform(0.001, 0.02, size=(histories, 1, PARAMETERS)) * np.ones((1, n_campaigns, 1))
    sigma *= rng.uniform(0.8, 1.25, size=sigma.shape)  # each campaign reports its own σ
    x = 100.0 + scatter * sigma * rng.standard_normal(sigma.shape)  # the truth never moves
    *_, significant = H.combined_z(x[:, :-1], sigma[:, :-1], x[:, 1:], sigma[:, 1:], k)
    return float(significant.any(axis=(1, 2)).mean())


@pytest.mark.parametrize(
    ("scatter", "k"),
    [(1.0, H.DRIFT_K), (H.SCATTER, H.THRESHOLD)],
    ids=["honest sigma, k", "scatter 1.5 sigma, threshold"],
)
def test_false_alarm_rate_of_a_pair_of_campaigns(scatter: float, k: float) -> None:
    """1.7 % of stable pairs raise any alarm over 37 parameters: with the reported σ honest and
    DRIFT_K, and with a scatter SCATTER times the reported σ and THRESHOLD."""
    n = 200_000
    expected = H.false_alarm_rate(PARAMETERS)
    assert expected == pytest.approx(0.01707, abs=1e-5)
    got = _monte_carlo(2, scatter, k, n, seed=1)
    assert abs(got - expected) < 4 * math.sqrt(expected * (1 - expected) / n), (got, expected)


def test_false_alarm_rate_of_a_four_campaign_history() -> None:
    """111 tests: below the Bonferroni bound 111·p (successive changes share a campaign) and
    near the independent-tests rate 5.0 %."""
    n = 100_000
    got = _monte_carlo(4, H.SCATTER, H.THRESHOLD, n, seed=2)
    p = H.false_alarm_rate(1)
    assert 0.85 * H.false_alarm_rate(3 * PARAMETERS) < got < 3 * PARAMETERS * p, got


@pytest.mark.parametrize(("drift", "expected"), [(8.0, 0.96662), (5.25, 0.5), (2.0, 0.01513)])
def test_power_against_a_drift(drift: float, expected: float) -> None:
    """A drift of ``drift`` σ_c under a scatter of 1.5 σ_c is flagged with probability
    P(|N(drift, 1.5)| > 5.25): Φ(1.833) = 0.9666 for 8, one half at the threshold, 0.0151 for 2."""
    phi = lambda t: 0.5 * math.erfc(-t / math.sqrt(2.0))  # noqa: E731
    exact = phi((drift - H.THRESHOLD) / H.SCATTER) + phi((-H.THRESHOLD - drift) / H.SCATTER)
    assert exact == pytest.approx(expected, abs=5e-5)
    n = 100_000
    rng = np.random.default_rng(3)
    sigma = np.full(n, 0.004)
    sigma_c = math.hypot(0.004, 0.004)
    before, after = 50.0 + H.SCATTER * sigma_c / math.sqrt(2) * rng.standard_normal((2, n))
    *_, significant = H.combined_z(before, sigma, after + drift * sigma_c, sigma)
    assert abs(significant.mean() - exact) < 4 * math.sqrt(exact * (1 - exact) / n)


# --------------------------------------------------------------------------------------
# The simulator's history
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("n", "mode", "at", "fractions"),
    [
        (4, "step", 3, [0.0, 0.0, 1.0, 1.0]),
        (4, "step", 1, [1.0, 1.0, 1.0, 1.0]),
        (4, "linear", 3, [0.0, 1 / 3, 2 / 3, 1.0]),
        (1, "linear", 1, [0.0]),
    ],
)
def test_drift_fractions(n: int, mode: str, at: int, fractions: list[float]) -> None:
    assert drift_fractions(n, mode, at) == pytest.approx(fractions)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("l_12", "drift 'l_12': expected NAME=DELTA, e.g. l_12=0.1"),
        ("l_99=0.1", "drift 'l_99=0.1': no model parameter 'l_99'"),
        ("l_12=abc", "drift 'l_12=abc': 'abc' is not a number"),
        ("l_12=inf", "drift 'l_12=inf': the change must be finite"),
    ],
)
def test_parse_drift_errors(text: str, message: str) -> None:
    with pytest.raises(ValueError) as err:
        parse_drift(text)
    assert str(err.value) == message


def test_campaign_truths_add_the_drift_progressively_or_as_a_step() -> None:
    truth = load_model(NOMINAL)
    step = campaign_truths(truth, {"l_12": 0.1}, 4)  # the step at n // 2 + 1 = 3
    assert [m["l_12"] - truth["l_12"] for m in step] == pytest.approx([0.0, 0.0, 0.1, 0.1])
    linear = campaign_truths(truth, {"l_12": 0.3, "dq2": -0.03}, 4, "linear")
    assert [m["l_12"] - truth["l_12"] for m in linear] == pytest.approx([0.0, 0.1, 0.2, 0.3])
    assert linear[-1]["dq2"] - truth["dq2"] == pytest.approx(-0.03)
    assert all(m["l_13"] == truth["l_13"] for m in linear)


@pytest.mark.slow
def test_history_command_writes_dated_campaigns_of_one_serial(tmp_path: Path) -> None:
    cmd = [sys.executable, "-m", "calib.simulate", "history", "--out", str(tmp_path), "--serial", 'MR "7"/b']
    cmd += ["--campaigns", "2", "--seed", "5", "--drift", "l_12=0.1", "--iso-cycles", "2", "--no-calibrated"]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    folders = sorted(p.name for p in tmp_path.iterdir())
    assert folders == [folder_name('MR "7"/b', 0), folder_name('MR "7"/b', 1)] == ["MR_7_b-c01", "MR_7_b-c02"]
    firsts = []
    for name in folders:
        config = load_config(tmp_path / name)
        assert config["robot_serial"] == 'MR "7"/b' and config["name"] == name and config["iso"]["cycles"] == 2
        assert not (tmp_path / name / "iso" / "calibrated").exists()
        nests = pd.read_csv(tmp_path / name / "world" / "nests.tracker.csv", comment="#")
        firsts.append(datetime.fromisoformat(nests["time"].iloc[0]))
    assert firsts == [datetime(2026, 11, 2, 8, 0), datetime(2027, 2, 1, 8, 0)]  # 91 days apart
    # same geometry, fresh noise: the same nests shot, not the same numbers
    a, b = (pd.read_csv(tmp_path / n / "world" / "nests.tracker.csv", comment="#") for n in folders)
    assert a["target"].tolist() == b["target"].tolist()
    diff = (a[["x", "y", "z"]] - b[["x", "y", "z"]]).abs().to_numpy()
    assert 0 < diff.max() < 0.1  # world nests do not drift: only the noise differs


@pytest.mark.slow
def test_history_command_refuses_a_bad_drift(tmp_path: Path) -> None:
    cmd = [sys.executable, "-m", "calib.simulate", "history", "--out", str(tmp_path), "--serial", "S"]
    cmd += ["--seed", "5", "--drift", "l_99=1"]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert done.returncode == 2 and "drift 'l_99=1': no model parameter 'l_99'" in done.stderr
    assert not any(tmp_path.iterdir())


# --------------------------------------------------------------------------------------
# The workflow on a simulated history: a 0.1 mm step in l_12 at the third of four campaigns
# --------------------------------------------------------------------------------------

SERIAL = "MR-0042"
DRIFT = 0.1


@pytest.fixture(scope="module")
def history_project(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A project with three campaigns of robot MR-0042 (ISO runs of 2 cycles, no calibrated
    run: the history's subject is the parameters), run once by the whole workflow."""
    project = tmp_path_factory.mktemp("history")
    make_project(project, campaign=False)
    cmd = [sys.executable, "-m", "calib.simulate", "history", "--out", str(project / "raw"), "--serial", SERIAL]
    cmd += ["--campaigns", "3", "--seed", "42", "--drift", f"l_12={DRIFT}", "--step-at", "3"]
    cmd += ["--iso-cycles", "2", "--no-calibrated"]
    sim = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert sim.returncode == 0, sim.stderr
    run = snakemake(project, campaign=False, timeout=TIMEOUT)
    assert run.returncode == 0, (run.stdout + run.stderr)[-6000:]
    (project / "run.log").write_text(run.stdout + run.stderr)
    return project


@pytest.mark.slow
def test_history_flags_the_planted_drift_and_nothing_else(history_project: Path) -> None:
    drift = artifact.read_table(history_project / "results" / "fleet" / f"{SERIAL}.drift.parquet")
    pairs = [("MR-0042-c01", "MR-0042-c02"), ("MR-0042-c02", "MR-0042-c03")]
    assert sorted(set(zip(drift["from_campaign"], drift["to_campaign"]))) == pairs
    flagged = drift[drift["significant"]]
    assert list(zip(flagged["parameter"], flagged["from_campaign"], flagged["to_campaign"])) == [
        ("l_12", "MR-0042-c02", "MR-0042-c03")
    ], drift.sort_values("z", key=abs).tail(5).to_string()
    # the step measured within its uncertainty (3σ_c) of what was planted
    (row,) = flagged.itertuples()
    assert abs(row.delta - DRIFT) < 3 * row.sigma_c, (row.delta, row.sigma_c)
    assert artifact.read_provenance(history_project / "results" / "fleet" / f"{SERIAL}.drift.parquet")["params"][
        "threshold"
    ] == pytest.approx(H.THRESHOLD)


@pytest.mark.slow
def test_history_page_and_index(history_project: Path) -> None:
    page = (history_project / "reports" / "robots" / f"{SERIAL}.html").read_text()
    assert "Robot history: MR-0042" in page and "RECALIBRATE" in page
    assert re.search(r"l_12 changed by \+0\.\d{4} mm from MR-0042-c02 to MR-0042-c03: \d+\.\d σ_c &gt; 5\.25 σ_c", page)
    assert "<script src" not in page and page.count("Plotly.newPlot") == 2  # plotly inlined once, 2 figures
    index = (history_project / "reports" / "index.html").read_text()
    for c in range(1, 4):
        assert f'<a href="MR-0042-c0{c}/report.html">MR-0042-c0{c}</a>' in index
    assert '<a href="robots/MR-0042.html" class="warn">recalibrate</a>' in index
    accuracy = artifact.read_table(history_project / "results" / "fleet" / f"{SERIAL}.accuracy.parquet")
    assert accuracy["campaign"].tolist() == [f"MR-0042-c0{c}" for c in range(1, 4)]
    assert accuracy["verdict"].tolist() == [PENDING] * 3  # no calibrated run simulated
    assert (accuracy["APA_nominal"] > 1.0).all()  # the nominal model is mm off


@pytest.mark.slow
def test_a_run_of_one_campaign_keeps_the_history_and_the_index_whole(history_project: Path, tmp_path: Path) -> None:
    project = clone(history_project, tmp_path / "project")
    one = Path("raw", "MR-0042-c02")  # as the fleet run found it (raw_dir), relative to the project
    assert planned(snakemake(project, "-n", campaign=one)) == Counter()  # nothing to do: all current
    # the fleet's pages gone: the run of one campaign makes them again, from all three
    (project / "reports" / "index.html").unlink()
    (project / "results" / "fleet" / f"{SERIAL}.accuracy.parquet").unlink()
    ok(snakemake(project, campaign=one))
    accuracy = artifact.read_table(project / "results" / "fleet" / f"{SERIAL}.accuracy.parquet")
    assert accuracy["campaign"].tolist() == [f"MR-0042-c0{c}" for c in range(1, 4)]
    index = (project / "reports" / "index.html").read_text()
    for c in range(1, 4):
        assert f'<a href="MR-0042-c0{c}/report.html">MR-0042-c0{c}</a>' in index
    # and the fleet, unchanged, plans nothing; nor does the one campaign again
    assert planned(snakemake(project, "-n", campaign=False)) == Counter()
    assert planned(snakemake(project, "-n", campaign=one)) == Counter()


def test_a_campaign_record_takes_the_verdict_stage_s_verdict(tmp_path, fixture_result) -> None:
    """The history states the verdict the campaign's report states, never a simple one of its own:
    a run of another model's program is PENDING, a figure within its U of a limit INCONCLUSIVE."""
    from calib.iso.acceptance import acceptance_limits, verdict
    from calib.report.history import CampaignFiles, campaign_record
    from tests.support.results import write_results

    inputs = write_results(fixture_result, tmp_path / "results")
    after = pd.read_parquet(tmp_path / "results" / "iso" / "calibrated.parquet")
    worst = after.loc[after["APA"].idxmax()]
    # a limit between APA and APA + U: the guarded rule cannot pass it, a simple comparison would
    limits = acceptance_limits({"max_APA": float(worst["APA"] + worst["U_APA"] / 2)})
    files = {
        "name": "fixture",
        "parameters": str(tmp_path / "results" / "model" / "parameters.parquet"),
        "iso": {"calibrated": str(tmp_path / "results" / "iso" / "calibrated.parquet")},
        "sessions": [str(p) for p in inputs["ingest"][:1]],
        "acceptance": {"max_APA": limits["max_APA"]},
        "report": "report.html",
        "verdict": str(tmp_path / "verdict.parquet"),
    }
    for stated, stale in ((INCONCLUSIVE, ()), (PENDING, ("iso/calibrated/s01",))):
        verdict(after, limits, stale=stale).to_table().to_parquet(tmp_path / "verdict.parquet")
        assert verdict(after, limits, "simple").status == PASS
        assert campaign_record(CampaignFiles.from_dict(files)).verdict == stated
    (tmp_path / "verdict.parquet").unlink()  # no verdict stage's table: none is stated
    assert campaign_record(CampaignFiles.from_dict(files)).verdict == PENDING
