"""The corpus of bad campaigns (tests/support/corpus.py): what the check says, and the real workflow.

Every case folder is raw/fixture with exactly one defect.

Every case caught by the readers (stage "dag" or "ingest") must be named, with its file and
line or key, by ``medrue check`` (:func:`calib.runtime.cli.campaign_problems`, in this process): the
check runs the readers the workflow runs when it builds the DAG and in the ingest jobs.

The cases of :data:`THROUGH_THE_WORKFLOW` (one or more of each kind: campaign.yaml, model
file, layout, session file; the hostile bytes; every semantic fault, which only the later
stages see) are also run as a user runs them,
``python -m snakemake --cores 1 [target] --config campaign=<folder>``, in a throw-away copy
of the project (tests.support.workflow.make_project), and must:

* exit non-zero;
* say what its case table entry expects (the file and the line or key);
* print no Python traceback and no raw control character;
* leave no calibrated model, no report, no output of the session at fault, no temporary file;
* leave its campaign folder exactly as it was (every file hashed before and after).

Cases caught when the DAG is built run the default target (nothing runs: ~2 s each); cases
caught by an ingest job run that one job's output (and the world/nests ingest it needs);
semantic faults that only a later check can see run everything. The runs share two project
copies, two at a time. (Every case ran through the workflow until 2026-12: 58 runs, about
four minutes of the CI's two cores, for messages the readers word the same either way.)
Semantic faults the pipeline does not catch yet are strict xfails: they flip when the
checks land. The last test prints the share of cases that stop with their message.
"""

from __future__ import annotations

import hashlib
import os
import queue
import re
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from calib.runtime.cli import campaign_problems
from tests.support.corpus import CASES, FIXTURE, Case, make_corpus
from tests.support.workflow import make_project, snakemake

pytestmark = pytest.mark.slow

WORKERS = 2
TIMEOUT = 600
TRACEBACK = "Traceback (most recent call last)"
# What a terminal would act on (snakemake itself writes no colour codes when not on a tty).
RAW_CONTROL = re.compile("[\x00-\x08\x0b-\x1f\x7f-\x9f\u202a-\u202e\u2066-\u2069]")
TARGET_SHARE = 0.90
WALL: dict[str, float] = {}
#: the cases run through the workflow besides every "late" one: the first of each kind, those
#: whose bytes are hostile to a terminal or a reader, and the one the check words otherwise
THROUGH_THE_WORKFLOW = frozenset(
    {
        "yaml-syntax",
        "yaml-alias-bomb",
        "yaml-world-not-shot",  # the check lists the ISO shots that name that nest first
        "model-not-a-number",
        "layout-control-char-name",
        "layout-symlinked-folder",
        "csv-non-number",
        "csv-binary-garbage",
        "csv-escape-in-header",
        "csv-too-many-lines",
    }
)
#: the reader cases whose check output words the defect otherwise (the run's is asserted)
CHECK_WORDS_OTHERWISE = frozenset({"yaml-world-not-shot"})
RUN_CASES = [c for c in CASES if c.stage == "late" or c.id in THROUGH_THE_WORKFLOW]
CHECK_CASES = [c for c in CASES if c.stage != "late" and c.id not in CHECK_WORDS_OTHERWISE]


def tree_hashes(folder: Path) -> dict[str, str]:
    """Every entry below ``folder``: SHA-256 of files, the target of symbolic links, "dir" for folders."""
    out: dict[str, str] = {}
    for directory, dirs, files in os.walk(folder, followlinks=False):
        for name in sorted(dirs + files):
            path = Path(directory, name)
            rel = path.relative_to(folder).as_posix()
            if path.is_symlink():
                out[rel] = "link:" + os.readlink(path)
            elif path.is_dir():
                out[rel] = "dir"
            else:
                digest = hashlib.sha256()
                with open(path, "rb") as f:
                    while block := f.read(1 << 20):
                        digest.update(block)
                out[rel] = digest.hexdigest()
    return out


@dataclass
class Run:
    case: Case
    folder: Path
    returncode: int
    output: str
    seconds: float
    before: dict[str, str]
    after: dict[str, str]
    project: Path = Path()
    written: list[str] = field(default_factory=list)  # files under results/<id>/ and reports/<id>/
    temporary: list[str] = field(default_factory=list)

    def fragments(self) -> list[str]:
        return [f.replace("{c}", self.folder.as_posix()) for f in self.case.fragments]

    def stopped_with_message(self) -> bool:
        return self.returncode != 0 and all(f in self.output for f in self.fragments())


def _run(case: Case, folder: Path, projects: queue.Queue) -> Run:
    project = projects.get()
    try:
        before = tree_hashes(folder)
        start = time.perf_counter()
        done = snakemake(project, *case.target, campaign=folder, cores=1, timeout=TIMEOUT)
        seconds = time.perf_counter() - start
        written = [
            p.relative_to(project).as_posix()
            for sub in ("results", "reports")
            for p in sorted((project / sub / case.id).rglob("*"))
            if p.is_file()
        ]
        temporary = [
            p.relative_to(project).as_posix()
            for sub in ("results", "reports")
            for p in (project / sub).rglob("*")
            if ".tmp" in p.name
        ]
        return Run(
            case,
            folder,
            done.returncode,
            done.stdout + done.stderr,
            seconds,
            before,
            tree_hashes(folder),
            project,
            written,
            temporary,
        )
    finally:
        projects.put(project)


@pytest.fixture(scope="module")
def fixture_hashes() -> dict[str, str]:
    return tree_hashes(FIXTURE)


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory, fixture_hashes) -> dict[str, Run]:
    """Every case of :data:`RUN_CASES` run once (two at a time, each in its own project copy), slowest first."""
    root = tmp_path_factory.mktemp("corpus")
    folders = make_corpus(root / "cases")
    assert tree_hashes(FIXTURE) == fixture_hashes  # making the corpus only read raw/fixture
    projects: queue.Queue = queue.Queue()
    for k in range(WORKERS):
        projects.put(make_project(root / f"project{k}"))
    order = sorted(RUN_CASES, key=lambda c: {"late": 0, "ingest": 1, "dag": 2}[c.stage])
    start = time.perf_counter()
    with ThreadPoolExecutor(WORKERS) as pool:
        futures = {c.id: pool.submit(_run, c, folders[c.id], projects) for c in order}
        done = {key: future.result() for key, future in futures.items()}
    WALL["seconds"] = time.perf_counter() - start
    dump = os.environ.get("CORPUS_OUTPUT")  # a folder to keep every case's output in, to read
    if dump:
        Path(dump).mkdir(parents=True, exist_ok=True)
        for key, run in done.items():
            Path(dump, f"{key}.txt").write_text(f"exit {run.returncode}, {run.seconds:.1f} s\n{run.output}")
    return done


def _param(case: Case):
    marks = [pytest.mark.xfail(strict=True, reason=case.xfail)] if case.xfail else []
    return pytest.param(case, id=case.id, marks=marks)


def test_the_corpus_is_large_and_every_case_has_one_defect() -> None:
    assert len(CASES) >= 45
    assert len({c.id for c in CASES}) == len(CASES)
    for case in CASES:
        assert case.expected == "stop" and case.stage in ("dag", "ingest", "late") and case.fragments
        assert case.where in ("line", "key", "entry")
        assert (case.session is not None) == (case.stage == "ingest"), case.id
        assert case.xfail is None or case.stage == "late", "only semantic faults may be not yet detected"


@pytest.fixture(scope="module")
def checked(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[str, dict[str, str], dict[str, str]]]:
    """case id -> (what ``medrue check`` prints for it, its folder's tree before, after)."""
    folders = make_corpus(tmp_path_factory.mktemp("corpus-check") / "cases")
    out = {}
    for case in CHECK_CASES:
        before = tree_hashes(folders[case.id])
        text = "\n".join(campaign_problems(folders[case.id]))
        out[case.id] = (text.replace(folders[case.id].as_posix(), "{c}"), before, tree_hashes(folders[case.id]))
    return out


@pytest.mark.parametrize("case", CHECK_CASES, ids=[c.id for c in CHECK_CASES])
def test_the_check_names_the_defect(case: Case, checked) -> None:
    text, before, after = checked[case.id]
    for fragment in case.fragments:
        assert fragment in text, f"{case.id}: {fragment!r} not in what medrue check prints:\n{text[-3000:]}"
    assert TRACEBACK not in text
    assert not RAW_CONTROL.search(text), repr(RAW_CONTROL.search(text).group())
    assert after == before, "the campaign folder changed"


@pytest.mark.parametrize("case", [_param(c) for c in RUN_CASES])
def test_bad_campaign_stops_with_its_message(case: Case, runs: dict[str, Run]) -> None:
    run = runs[case.id]
    tail = run.output[-4000:]
    assert run.returncode != 0, f"{case.id}: the pipeline finished (exit 0)\n{tail}"
    for fragment in run.fragments():
        assert fragment in run.output, f"{case.id}: {fragment!r} not in the output:\n{tail}"
    assert TRACEBACK not in run.output, tail
    assert not RAW_CONTROL.search(run.output), repr(RAW_CONTROL.search(run.output).group())
    made = [p for p in run.written if p.endswith(("calibrated.yaml", "report.html", "campaign.rrd"))]
    assert not made, made
    if case.stage == "dag":  # stopped before any job: nothing left behind, not even results/<name>/
        assert not run.written and not (run.project / "results" / case.id).exists(), run.written
    if case.session:
        assert not [p for p in run.written if p.startswith(f"results/{case.id}/ingest/{case.session}.")], run.written
    assert not run.temporary, run.temporary
    assert run.after == run.before, "the campaign folder changed"


def test_raw_fixture_is_unchanged(runs: dict[str, Run], fixture_hashes) -> None:
    assert tree_hashes(FIXTURE) == fixture_hashes


def test_share_of_cases_stopped_with_file_and_line_or_key(runs: dict[str, Run], checked, capsys) -> None:
    """The share over the whole corpus: a reader case counts by the check when it is not run."""

    def named(case: Case) -> bool:
        if case.id in runs:
            return runs[case.id].stopped_with_message()
        return all(f in checked[case.id][0] for f in case.fragments)

    stopped = [c for c in CASES if named(c)]
    share = len(stopped) / len(CASES)

    def outcome(c: Case) -> str:
        if named(c):
            return "stopped with its message" if c.id in runs else "named by the check"
        return "NOT DETECTED YET (xfail)" if c.xfail else "FAILED"

    def seconds(c: Case) -> str:
        return f"{runs[c.id].seconds:6.1f} s" if c.id in runs else "   —    "

    rows = [f"{c.id:32} {c.stage:6} {seconds(c)}  {outcome(c)}" for c in CASES]
    by_where = {where: sum(c.where == where for c in stopped) for where in ("line", "key", "entry")}
    with capsys.disabled():
        print("\n" + "\n".join(rows))
        print(
            f"corpus: {len(stopped)} of {len(CASES)} cases ({share:.0%}) stop with a message naming the file and "
            f"the line ({by_where['line']}), the key ({by_where['key']}) or the entry itself ({by_where['entry']}); "
            f"{sum(bool(c.xfail) for c in CASES)} semantic fault(s) not detected yet; "
            f"wall time {WALL.get('seconds', 0.0):.0f} s"
        )
    assert share >= TARGET_SHARE
