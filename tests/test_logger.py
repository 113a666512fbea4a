"""The quiet terminal (``--logger medrue``): one line per job, errors and warnings in full."""

from __future__ import annotations

import logging
from types import SimpleNamespace

import pytest
from snakemake_interface_logger_plugins.common import LogEvent

from snakemake_logger_plugin_medrue import LogHandler, job_line


def _handler(dryrun: bool = False) -> LogHandler:
    return LogHandler(SimpleNamespace(dryrun=dryrun, quiet=set(), show_failed_logs=False), None)


def _record(level: int = logging.INFO, msg: str = "", **extra) -> logging.LogRecord:
    record = logging.LogRecord("snakemake", level, __file__, 1, msg, None, None)
    record.__dict__.update(extra)
    return record


@pytest.mark.parametrize(
    ("n", "total", "rule", "wildcards", "line"),
    [
        (3, 36, "axes", {"c": "fixture", "key": "joints/m1_q2"}, "[ 3/36] axes        fixture  joints/m1_q2"),
        (12, 120, "world", {"c": "x"}, "[ 12/120] world       x"),
        (1, None, "all", {}, "[1] all"),
    ],
)
def test_job_line(n, total, rule, wildcards, line) -> None:
    assert job_line(n, total, rule, wildcards) == line


def test_a_run_prints_one_line_per_job_and_the_end(capsys: pytest.CaptureFixture[str]) -> None:
    h = _handler()
    records = [
        _record(msg="Building DAG of jobs..."),
        _record(msg="Job stats: …", event=LogEvent.RUN_INFO, stats={"ingest": 1, "world": 1, "total": 2}),
        _record(event=LogEvent.JOB_INFO, rule_name="ingest", wildcards={"c": "fx", "key": "world/nests"}),
        _record(event=LogEvent.PROGRESS, done=1, total=2),
        _record(event=LogEvent.JOB_INFO, rule_name="world", wildcards={"c": "fx"}),
        _record(logging.WARNING, "outlier left out: world/nests.tracker.csv line 7"),
        _record(event=LogEvent.PROGRESS, done=2, total=2),
        _record(msg="Complete log(s): .snakemake/log/x.log"),
    ]
    for r in records:
        h.emit(r)
    lines = capsys.readouterr().err.splitlines()
    assert lines[:3] == [
        "[1/2] ingest      fx  world/nests",
        "[2/2] world       fx",
        "outlier left out: world/nests.tracker.csv line 7",
    ]
    assert lines[3].startswith("2 of 2 steps done in ") and lines[3].endswith(" s")
    assert lines[4] == "Complete log(s): .snakemake/log/x.log"
    assert len(lines) == 5


def test_errors_come_through_without_snakemakes_internals(capsys: pytest.CaptureFixture[str]) -> None:
    h = _handler()
    h.emit(_record(logging.ERROR, "WorkflowError:\ncampaign raw/x is not valid:\nraw/x/campaign.yaml: unknown key"))
    h.emit(
        _record(
            logging.ERROR,
            'RuleException:\nStageError in file "/w/ingest.smk", line 18:\nError in stage ingest:\n'
            "raw/x/joints/m2_q4.tracker.csv line 8: column 'x': not a number: 'abc'\n"
            '  File "/w/ingest.smk", line 18, in __rule_ingest\n  File "/w/calib/runtime/runner.py", line 294',
        )
    )
    h.emit(_record(logging.ERROR, "Exiting because a job execution failed. Look above for error messages"))
    h.emit(_record(logging.ERROR, "WorkflowError:\nAt least one job did not complete successfully."))
    assert capsys.readouterr().err.splitlines() == [
        "error: campaign raw/x is not valid:",
        "raw/x/campaign.yaml: unknown key",
        "error: raw/x/joints/m2_q4.tracker.csv line 8: column 'x': not a number: 'abc'",
    ]


def test_a_failed_job_is_one_line_with_its_stage_and_log(capsys: pytest.CaptureFixture[str]) -> None:
    h = _handler()
    h.emit(
        _record(
            msg="", event=LogEvent.JOB_INFO, jobid=7, rule_name="ingest", wildcards={"c": "x", "key": "joints/m2_q4"}
        )
    )
    h.emit(
        _record(
            logging.ERROR,
            event=LogEvent.JOB_ERROR,
            jobid=7,
            rule_name="ingest",
            rule_msg=None,
            log=["logs/x/ingest/joints/m2_q4.log"],
            input=["raw/x/joints/m2_q4.tracker.csv"],
        )
    )
    assert capsys.readouterr().err.splitlines() == [
        "[1] ingest      x  joints/m2_q4",
        "failed: ingest  x  joints/m2_q4 (log: logs/x/ingest/joints/m2_q4.log)",
    ]


def test_nothing_to_do_calls_the_summary(capsys: pytest.CaptureFixture[str], monkeypatch) -> None:
    import snakemake_logger_plugin_medrue as plugin

    monkeypatch.setattr(plugin, "_NOTHING_TO_DO", [])
    plugin.on_nothing_to_do(lambda: print("x: PASS  max APA 1.000 → 0.004 mm"))
    _handler().emit(_record(msg="Nothing to be done (all requested files are present and up to date)."))
    captured = capsys.readouterr()
    assert captured.err.splitlines() == ["Nothing to be done (all requested files are present and up to date)."]
    assert captured.out.splitlines() == ["x: PASS  max APA 1.000 → 0.004 mm"]


def test_a_dry_run_prints_what_snakemake_prints(capsys: pytest.CaptureFixture[str]) -> None:
    h = _handler(dryrun=True)
    h.emit(_record(msg="Job stats:\njob  count\n", event=LogEvent.RUN_INFO, stats={"total": 3}))
    h.emit(_record(msg="This was a dry-run (flag -n)."))
    assert capsys.readouterr().err.splitlines() == ["Job stats:", "job  count", "This was a dry-run (flag -n)."]
