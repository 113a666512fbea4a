"""Stages as the workflow runs them: in threads of one process (calib.runtime.runner.run_script).

Each job's log holds its own stage's lines only, however the threads interleave; a stage's
clean failure becomes a StageError with its message and no traceback; a bug propagates.
"""

from __future__ import annotations

import itertools
import logging
import os
import threading
import warnings
from pathlib import Path

import pytest

from calib.runtime import runner as stages
from calib.runtime.runner import StageError, run_script
from calib.runtime.stage_log import stage as _stage

LINES = 20


def _interleaved(barrier: threading.Barrier, tag: str) -> str:
    log = logging.getLogger(f"calib.test.{tag}")
    for i in range(LINES):
        barrier.wait(timeout=10)  # both stages are at line i together
        log.info("%s line %d", tag, i)
        if i == LINES // 2:
            warnings.warn(f"{tag} warning", UserWarning, stacklevel=1)
    return tag


def test_stages_in_threads_each_write_only_their_own_lines(tmp_path: Path) -> None:
    barrier = threading.Barrier(2)
    logs = {tag: tmp_path / f"{tag}.log" for tag in ("alpha", "beta")}
    stage = _stage("demo")(_interleaved)
    results: dict[str, str] = {}

    def job(tag: str) -> None:
        results[tag] = stage(barrier, tag, log=logs[tag])

    threads = [threading.Thread(target=job, args=(tag,)) for tag in logs]
    for t in threads:
        t.start()
    # the scheduling thread's own records (Snakemake's, anything else) go to no stage's log
    logging.getLogger("snakemake.logging").warning("snakemake line")
    logging.getLogger("calib.other").warning("main thread line")
    for t in threads:
        t.join(timeout=30)
    assert results == {"alpha": "alpha", "beta": "beta"}
    for tag, other in (("alpha", "beta"), ("beta", "alpha")):
        text = logs[tag].read_text(encoding="utf-8")
        assert [line.split(" ", 2)[2] for line in text.splitlines() if " line " in line] == [
            f"{tag} line {i}" for i in range(LINES)
        ]
        assert f"{tag} warning" in text
        assert other not in text
        assert "snakemake line" not in text and "main thread line" not in text
        assert text.count("stage demo, calib ") == 1 and text.count("stage demo done in ") == 1


def _script(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "job.py"
    path.write_text(body, encoding="utf-8")
    return path


def test_run_script_gives_the_script_the_job_as_its_snakemake_object(tmp_path: Path) -> None:
    out = tmp_path / "out.txt"
    script = _script(
        tmp_path,
        "from pathlib import Path\n"
        "Path(snakemake.output[0]).write_text(f'{snakemake.input[0]} {snakemake.params.x} {snakemake.wildcards.c}')\n",
    )
    params = type("Params", (), {"x": 7})()
    wildcards = type("Wildcards", (), {"c": "fixture"})()
    run_script(script, ["a.parquet"], [str(out)], params, wildcards, [])
    assert out.read_text() == "a.parquet 7 fixture"


@pytest.mark.parametrize("code", ["raise SystemExit(0)", "raise SystemExit(None)", "pass"])
def test_run_script_takes_a_clean_exit_as_success(tmp_path: Path, code: str) -> None:
    assert run_script(_script(tmp_path, code + "\n")) is None


def test_a_stage_failure_becomes_a_stage_error_with_its_message_only(tmp_path: Path) -> None:
    log = tmp_path / "demo.log"
    script = _script(
        tmp_path,
        "from calib.runtime.stage_log import stage\n"
        "@stage('demo')\n"
        "def demo():\n"
        "    raise ValueError('raw/x/joints/m1_q2.tracker.csv line 13: column \\'z\\': not a number')\n"
        f"demo(log={str(log)!r})\n",
    )
    with pytest.raises(StageError) as raised:
        run_script(script)
    assert str(raised.value) == "Error in stage demo:\nraw/x/joints/m1_q2.tracker.csv line 13: column 'z': not a number"
    assert raised.value.__cause__ is None and raised.value.__suppress_context__
    text = log.read_text(encoding="utf-8")
    assert "stage demo failed:" in text and "Traceback (most recent call last)" in text  # the log has it


def test_a_bug_in_a_stage_propagates_with_its_traceback(tmp_path: Path) -> None:
    log = tmp_path / "demo.log"
    script = _script(
        tmp_path,
        "from calib.runtime.stage_log import stage\n"
        "@stage('demo')\n"
        "def demo():\n"
        "    return {}['missing']\n"
        f"demo(log={str(log)!r})\n",
    )
    with pytest.raises(KeyError, match="missing"):
        run_script(script)
    assert "KeyError: 'missing'" in log.read_text(encoding="utf-8")


def test_jobs_run_with_one_blas_thread(tmp_path: Path) -> None:
    from threadpoolctl import threadpool_info

    run_script(_script(tmp_path, "pass\n"))
    blas = [lib for lib in threadpool_info() if lib["user_api"] == "blas"]
    assert len(blas) >= 2, blas  # numpy's and scipy's own OpenBLAS
    assert {lib["num_threads"] for lib in blas} == {1}
    assert stages._one_blas_thread.cache_info().currsize == 1


def test_while_the_fork_server_imports_one_job_at_a_time_runs_here(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # the server is starting (processes chosen, neither ready nor failed): each job runs in this
    # process, the next one only when the one before is done, and nothing of PRELOAD is imported
    monkeypatch.setattr(stages, "_PROCESSES", object())
    monkeypatch.setattr(stages, "_SETTLED", threading.Event())
    monkeypatch.setattr(stages, "_READY", threading.Event())
    imported = []
    monkeypatch.setattr(stages, "_import_stage_modules", lambda: imported.append(1))
    script = tmp_path / "job.py"
    script.write_text(
        "import os, time\nfrom pathlib import Path\nstart = time.monotonic()\ntime.sleep(0.2)\n"
        "Path(snakemake.output[0]).write_text(f'{os.getpid()} {start} {time.monotonic()}')\n",
        encoding="utf-8",
    )
    outs = [tmp_path / f"out{k}.txt" for k in range(3)]
    threads = [threading.Thread(target=run_script, args=(script, [], [str(o)])) for o in outs]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=30)
    runs = sorted(tuple(map(float, o.read_text().split())) for o in outs)
    assert {int(pid) for pid, _, _ in runs} == {os.getpid()}
    assert all(later[1] >= earlier[2] for earlier, later in itertools.pairwise(runs))  # one at a time
    assert imported == []


def test_a_server_that_failed_leaves_the_jobs_to_threads(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    settled = threading.Event()
    settled.set()  # settled, and not ready: its imports raised
    monkeypatch.setattr(stages, "_PROCESSES", object())
    monkeypatch.setattr(stages, "_SETTLED", settled)
    monkeypatch.setattr(stages, "_READY", threading.Event())
    out = tmp_path / "out.txt"
    script = tmp_path / "job.py"
    script.write_text("import os\nfrom pathlib import Path\nPath(snakemake.output[0]).write_text(str(os.getpid()))\n")
    run_script(script, [], [str(out)])
    assert out.read_text() == str(os.getpid())
