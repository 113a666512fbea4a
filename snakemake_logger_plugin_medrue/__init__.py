"""A quiet terminal for the calibration workflow: one line per stage, errors in full.

Snakemake's own output prints ~15 lines per job (its input, output, log, reason, …): about
550 lines for one campaign, in which the stage that is running and an error are hard to see.
With ``--logger medrue`` (what ``medrue run`` and the scripts pass) a run prints::

    [ 1/36] ingest      fixture  world/nests
    [ 2/36] ingest      fixture  world/plate
    …
    [36/36] all
    36 of 36 steps done in 23 s

A failed job prints the project's message (file, line, what is wrong) and one line naming
the stage, its wildcards and its log, without Snakemake's internals: no stack lines, no
exception headers, no ``message: None`` nor the job's input list (:func:`clean_error`).
Warnings (a rejected outlier, a stale file removed) and everything a dry run prints come
through as Snakemake words them. The workflow's own summary at the end (before → after,
verdict, where the report is) is printed by the Snakefile's ``onsuccess`` and ``onerror``
handlers; a run with nothing to do calls the functions given to :func:`on_nothing_to_do`
(the Snakefile's summary), since Snakemake calls neither handler then.

Snakemake finds this module by its name (``snakemake_logger_plugin_<name>``) on ``sys.path``:
it is installed with the ``calib`` package, and a checkout's root holds it.
"""

from __future__ import annotations

import logging
import re
import sys
import time
from collections.abc import Callable
from typing import Any

from snakemake_interface_logger_plugins.base import LogHandlerBase
from snakemake_interface_logger_plugins.common import LogEvent

__all__ = ["LogHandler", "clean_error", "job_line", "on_nothing_to_do"]

#: the Snakemake messages (no event, level INFO) still worth a line
_KEPT_INFO = ("Nothing to be done", "Complete log")
#: Snakemake's words around an error that say nothing the run's summary does not
_NOISE = (
    "Exiting because a job execution failed. Look above for error messages",
    "At least one job did not complete successfully.",
)
_STACK_LINE = re.compile(r'^\s*File ".*", line \d+')
#: "RuleException:", "WorkflowError:", "StageError in file "…", line 18:", "Error in stage ingest:"
_HEADER = re.compile(r"^(\w+:|\w+ in (file|line) .*:|Error in stage \w+:)$")
_NOTHING_TO_DO: list[Callable[[], None]] = []


def on_nothing_to_do(function: Callable[[], None]) -> None:
    """Call ``function`` after a run that found nothing to do (the logger sees Snakemake's
    "Nothing to be done" of a real run, not of a dry run)."""
    _NOTHING_TO_DO.append(function)


def clean_error(text: str) -> str:
    r"""An error as Snakemake formats it, without its internals: stack lines, exception
    headers and Snakemake's closing words go; the project's message stays, after ``error:``.

    >>> clean_error('''RuleException:
    ... StageError in file "/w/rules/ingest.smk", line 18:
    ... Error in stage ingest:
    ... raw/c/joints/m2_q4.tracker.csv line 8: column 'x': not a number: 'abc'
    ...   File "/w/rules/ingest.smk", line 18, in __rule_ingest
    ...   File "/w/calib/runtime/runner.py", line 294, in run_script''')
    "error: raw/c/joints/m2_q4.tracker.csv line 8: column 'x': not a number: 'abc'"
    >>> clean_error("WorkflowError:\nAt least one job did not complete successfully.")
    ''
    """
    kept = [
        line
        for line in text.splitlines()
        if line.strip()
        and not _STACK_LINE.match(line)
        and not _HEADER.match(line.strip())
        and line.strip() not in _NOISE
    ]
    if not kept:
        return ""
    return "\n".join([f"error: {kept[0]}", *kept[1:]])


def job_line(n: int, total: int | None, rule: str, wildcards: dict[str, Any] | None) -> str:
    """``[ 3/36] world       fixture``: the job's number, its rule and its wildcards' values.

    >>> job_line(3, 36, "axes", {"c": "fixture", "key": "joints/m1_q2"})
    '[ 3/36] axes        fixture  joints/m1_q2'
    >>> job_line(1, None, "all", {})
    '[1] all'
    """
    width = len(str(total)) if total else 1
    head = f"[{n:>{width}}/{total}]" if total else f"[{n}]"
    values = "  ".join(str(v) for v in (wildcards or {}).values())
    return f"{head} {rule:<11} {values}".rstrip() if values else f"{head} {rule}"


class LogHandler(LogHandlerBase):
    """Writes the concise lines to stderr; everything else as Snakemake's default formatter."""

    def __post_init__(self) -> None:
        from snakemake.logging import DefaultFormatter

        # Snakemake's own formatter words errors, warnings and a dry run's plan as users know them
        self._full = DefaultFormatter(
            getattr(self.common_settings, "quiet", None), getattr(self.common_settings, "show_failed_logs", False)
        )
        self._started = 0
        self._total: int | None = None
        self._done = 0
        self._t0 = time.monotonic()
        self._dryrun = bool(getattr(self.common_settings, "dryrun", False))
        self._jobs: dict[Any, tuple[str, dict[str, Any]]] = {}

    def _write(self, text: str) -> None:
        if text:
            sys.stderr.write(text.rstrip("\n") + "\n")
            sys.stderr.flush()

    def emit(self, record: logging.LogRecord) -> None:
        try:
            self._write(self._line(record))
        except Exception:  # a log line must never stop the workflow
            self.handleError(record)

    def _line(self, record: logging.LogRecord) -> str:
        event = getattr(record, "event", None)
        if event == LogEvent.RUN_INFO and isinstance(record.__dict__.get("stats"), dict):
            self._total = int(record.__dict__["stats"].get("total", 0)) or None
        if event == LogEvent.WORKFLOW_STARTED or (event == LogEvent.RUN_INFO and not self._dryrun):
            return ""
        if self._dryrun or (
            record.levelno >= logging.WARNING
            and event not in (LogEvent.JOB_ERROR, LogEvent.ERROR)
            and not (event is None and record.levelno >= logging.ERROR)
        ):
            return self._full.format(record)
        if event == LogEvent.JOB_INFO:
            self._started += 1
            rule, wildcards = record.__dict__.get("rule_name", "?"), _wildcards(record)
            self._jobs[record.__dict__.get("jobid")] = (rule, wildcards)
            return job_line(self._started, self._total, rule, wildcards)
        if event == LogEvent.JOB_ERROR:
            return self._job_error(record)
        if event in (LogEvent.ERROR, None) and record.levelno >= logging.ERROR:
            return clean_error(record.getMessage())
        if event == LogEvent.PROGRESS:
            self._done, self._total = int(record.__dict__["done"]), int(record.__dict__["total"])
            if self._done == self._total:
                return f"{self._done} of {self._total} steps done in {time.monotonic() - self._t0:.0f} s"
            return ""
        if event in (LogEvent.JOB_ERROR, LogEvent.GROUP_ERROR, LogEvent.ERROR):
            return self._full.format(record)
        if event is None:
            message = record.getMessage()
            if message.startswith("Nothing to be done") and _NOTHING_TO_DO:
                self._write(message)
                for function in _NOTHING_TO_DO:
                    function()
                sys.stdout.flush()
                return ""
            return message if message.startswith(_KEPT_INFO) else ""
        return ""

    def _job_error(self, record: logging.LogRecord) -> str:
        """``failed: ingest  fixture  joints/m2_q4 (log: logs/…)``: which job, where to look."""
        rule, wildcards = self._jobs.get(record.__dict__.get("jobid"), (record.__dict__.get("rule_name", "?"), {}))
        values = "  ".join(str(v) for v in wildcards.values())
        logs = ", ".join(str(p) for p in record.__dict__.get("log") or ())
        return f"failed: {rule}  {values}".rstrip() + (f" (log: {logs})" if logs else "")

    @property
    def writes_to_stream(self) -> bool:
        return True

    @property
    def writes_to_file(self) -> bool:
        return False

    @property
    def has_filter(self) -> bool:
        return False

    @property
    def has_formatter(self) -> bool:
        return True

    @property
    def needs_rulegraph(self) -> bool:
        return False


def _wildcards(record: logging.LogRecord) -> dict[str, Any]:
    wildcards = record.__dict__.get("wildcards") or {}
    return dict(wildcards.items()) if hasattr(wildcards, "items") else {}
