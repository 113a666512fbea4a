"""Stages in processes forked from a fork server (calib.runtime.runner.use_processes), as a run on
more than one core runs them: the job as the script sees it, failures, one BLAS thread."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest
from snakemake.iocontainers import Namedlist

from calib.runtime import runner as stages
from calib.runtime.runner import JobList, StageCrash, StageError, _plain, run_script

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def processes() -> Iterator[None]:
    stages.use_processes()
    assert stages._READY.wait(timeout=120), "the fork server did not get ready"
    yield
    stages.use_processes(False)


def _script(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "job.py"
    path.write_text(body, encoding="utf-8")
    return path


def _named(items: dict[str, object]) -> Namedlist:
    """A Snakemake named list as a run: block has them (input, output, params)."""
    return Namedlist(fromdict=items)


def test_plain_keeps_what_a_script_reads_of_a_named_list() -> None:
    # as a job's input is: one flat list, a name for one item or for a range of them
    named = Namedlist(["a.parquet", "s1.parquet", "s2.parquet", "n.yaml"])
    named._set_name("session", 0)
    named._set_name("stations", 1, 3)
    named._set_name("nominal", 3)
    job = _plain(named)
    assert isinstance(job, JobList) and job.session == "a.parquet" and type(job.session) is str
    assert job.stations == ["s1.parquet", "s2.parquet"] and job["nominal"] == "n.yaml"
    assert job.get("nests") is None and job.get("nominal") == "n.yaml"
    assert list(job) == ["a.parquet", "s1.parquet", "s2.parquet", "n.yaml"] and job[0] == "a.parquet"
    assert job.keys() == ["session", "stations", "nominal"]


def test_a_job_runs_in_another_process_with_the_job_as_its_snakemake_object(processes: None, tmp_path: Path) -> None:
    out = tmp_path / "out.txt"
    script = _script(
        tmp_path,
        "import os\nfrom pathlib import Path\nfrom threadpoolctl import threadpool_info\n"
        "blas = sorted({lib['num_threads'] for lib in threadpool_info() if lib['user_api'] == 'blas'})\n"
        "Path(snakemake.output.text).write_text(\n"
        "    f'{os.getpid()} {snakemake.input.session} {snakemake.input[\"model\"]} {snakemake.params.x} '\n"
        "    f'{snakemake.wildcards.c} {snakemake.log[0]} {blas}')\n",
    )
    run_script(
        script,
        _named({"session": "a.parquet", "model": "n.yaml"}),
        _named({"text": str(out)}),
        _named({"x": {"k": [1, 2]}}),
        _named({"c": "fixture"}),
        Namedlist(["job.log"]),
    )
    pid, *rest = out.read_text().split(" ", 1)
    assert int(pid) != os.getpid()
    assert rest == ["a.parquet n.yaml {'k': [1, 2]} fixture job.log [1]"]


def test_a_stage_process_holds_none_of_the_runs_pipes(processes: None, tmp_path: Path) -> None:
    # the fork server and its children have /dev/null for stdin, stdout and stderr: a server
    # still importing when a run ends must not keep a caller reading the run's output waiting
    out = tmp_path / "fds.txt"
    script = _script(
        tmp_path,
        "import os\nfrom pathlib import Path\n"
        "Path(snakemake.output[0]).write_text(' '.join(os.readlink(f'/proc/self/fd/{fd}') for fd in (0, 1, 2)))\n",
    )
    run_script(script, _named({}), Namedlist([str(out)]))
    assert out.read_text() == " ".join([os.devnull] * 3)
    assert os.readlink("/proc/self/fd/1") != os.devnull  # and this process's own are back


def test_a_stage_failure_in_a_process_is_a_stage_error_with_its_message(processes: None, tmp_path: Path) -> None:
    log = tmp_path / "demo.log"
    script = _script(
        tmp_path,
        "from calib.runtime.stage_log import stage\n@stage('demo')\ndef demo():\n"
        "    raise ValueError('raw/x/joints/m1_q2.tracker.csv line 13: column \\'z\\': not a number')\n"
        f"demo(log={str(log)!r})\n",
    )
    with pytest.raises(StageError) as raised:
        run_script(script)
    assert str(raised.value) == "Error in stage demo:\nraw/x/joints/m1_q2.tracker.csv line 13: column 'z': not a number"
    assert "Traceback (most recent call last)" in log.read_text(encoding="utf-8")


def test_a_bug_in_a_process_comes_back_with_its_traceback(processes: None, tmp_path: Path) -> None:
    with pytest.raises(StageCrash) as raised:
        run_script(_script(tmp_path, "def f():\n    return {}['missing']\nf()\n"))
    message = str(raised.value)
    assert message.startswith("job.py failed:\nTraceback (most recent call last):")
    assert message.rstrip().endswith("KeyError: 'missing'") and "line 2, in f" in message


def test_a_process_that_dies_is_named_with_its_exit_code(processes: None, tmp_path: Path) -> None:
    with pytest.raises(StageCrash) as raised:
        run_script(_script(tmp_path, "import os\nos._exit(3)\n"))
    assert str(raised.value) == (
        "the process of job.py ended with exit code 3 before it finished (killed, or out of memory?)"
    )


@pytest.mark.parametrize("code", ["raise SystemExit(0)", "pass"])
def test_a_clean_exit_in_a_process_is_success(processes: None, tmp_path: Path, code: str) -> None:
    assert run_script(_script(tmp_path, code + "\n")) is None


@pytest.mark.parametrize(("thread_slot", "here"), [(True, True), (False, False)])
def test_while_the_server_imports_only_a_job_that_may_take_the_thread_slot_runs_here(
    processes: None, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, thread_slot: bool, here: bool
) -> None:
    # the server as a run finds it at its first jobs: started, its imports not done for 0.5 s
    import threading
    import time

    ready, settled = threading.Event(), threading.Event()
    monkeypatch.setattr(stages, "_READY", ready)
    monkeypatch.setattr(stages, "_SETTLED", settled)
    timer = threading.Timer(0.5, lambda: (ready.set(), settled.set()))
    timer.start()
    out = tmp_path / "pid.txt"
    body = "import os\nfrom pathlib import Path\nPath(snakemake.output[0]).write_text(str(os.getpid()))\n"
    script = _script(tmp_path, body)
    start = time.monotonic()
    run_script(script, output=[str(out)], thread_slot=thread_slot)
    waited = time.monotonic() - start
    timer.join()
    assert (int(out.read_text()) == os.getpid()) is here
    # the recording's kind waits for the server; a job of the critical path does not
    assert (waited >= 0.5) is (not here)
