"""calib.runtime.codehash: which sources a workflow script uses, found with ast, and their hash.

On a tiny fake package written to tmp_path (exact file sets), then on the real workflow's scripts.
"""

from __future__ import annotations

import shutil
import textwrap
from pathlib import Path

import pytest

from calib.runtime import codehash
from calib.runtime.codehash import code_version, stage_sources

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = ROOT / "workflow" / "scripts"

#: the fake package: stages import their code inside the stage functions, as calib.stages does
FILES = {
    # re-exports a name of a heavy submodule that neither stage uses
    "pkg/__init__.py": "from pkg.heavy import big\nfrom pkg.schema import SCHEMA\nVERSION = '1'\n",
    "pkg/heavy.py": "def big():\n    return 1\n",
    "pkg/consts.py": "SCALE = 2\n",
    "pkg/util.py": """\
        import numpy as np

        from . import consts
        from .consts import SCALE


        def scale(x):
            return np.asarray(x) * SCALE * consts.SCALE


        def other():
            from pkg.heavy import big
            return big()
        """,
    "pkg/stages.py": """\
        from pkg import util


        def one(x):
            from pkg.sub.mod import thing
            return thing(util.scale(x))


        def two():
            from pkg.report import render
            return render()


        def three():
            from pkg.schema import read
            return read()
        """,
    "pkg/sub/__init__.py": "INIT = 1\n",
    "pkg/sub/mod.py": """\
        from __future__ import annotations

        from typing import TYPE_CHECKING

        if TYPE_CHECKING:
            from pkg.heavy import big


        def thing(x: big) -> big:
            return x
        """,
    "pkg/report.py": "def render():\n    return 'page'\n",
    "pkg/templates/page.html": "<p>{{ x }}</p>\n",
    "pkg/schema.py": "SCHEMA = 'schema.yaml'\n\n\ndef read():\n    return SCHEMA\n",
    "schema.yaml": "type: object\n",
    "one.py": "from pkg import stages\n\nstages.one(1)\n",
    "two.py": "from pkg import stages\n\nstages.two()\n",
    "three.py": "import pkg.stages as s\n\ns.three()\n",
}

ONE = ["pkg/__init__.py", "pkg/consts.py", "pkg/stages.py", "pkg/sub/__init__.py", "pkg/sub/mod.py", "pkg/util.py"]
EXPECTED = {
    "one.py": [*ONE, "script"],
    "two.py": ["pkg.report/page.html", "pkg/__init__.py", "pkg/report.py", "pkg/stages.py", "script"],
    "three.py": ["pkg/__init__.py", "pkg/schema.py", "pkg/stages.py", "pkg:SCHEMA", "script"],
}


def write_package(folder: Path) -> Path:
    for name, text in FILES.items():
        path = folder / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(text), encoding="utf-8")
    return folder


def data(folder: Path) -> dict[str, tuple[Path, ...]]:
    """The fake package's data files: templates read by pkg.report, the schema by pkg.SCHEMA."""
    return {"pkg.report": (folder / "pkg" / "templates",), "pkg:SCHEMA": (folder / "schema.yaml",)}


def sources(folder: Path, script: str) -> list[str]:
    return list(stage_sources(folder / script, folder / "pkg", data(folder)))


def version(folder: Path, script: str) -> str:
    return code_version(folder / script, folder / "pkg", data(folder))


@pytest.fixture
def pkg(tmp_path: Path) -> Path:
    return write_package(tmp_path / "project")


@pytest.mark.parametrize("script", sorted(EXPECTED))
def test_the_sources_a_script_uses(pkg, script):
    assert sources(pkg, script) == EXPECTED[script]
    assert stage_sources(pkg / script, pkg / "pkg", data(pkg))["script"] == pkg / script


def edit(path: Path, before: str | None = None) -> None:
    """Add a comment line above the line starting with ``before`` (None: at the end of the file)."""
    lines = path.read_text(encoding="utf-8").splitlines(keepends=True)
    at = len(lines) if before is None else next(i for i, line in enumerate(lines) if line.startswith(before))
    path.write_text("".join([*lines[:at], "# an edit\n", *lines[at:]]), encoding="utf-8")


@pytest.mark.parametrize(
    ("edited", "before", "changed"),
    [
        ("pkg/consts.py", None, {"one.py"}),  # reached by a relative import
        ("pkg/sub/__init__.py", None, {"one.py"}),  # a package's __init__ runs when a submodule is imported
        ("pkg/templates/page.html", None, {"two.py"}),  # a data file of pkg.report
        ("schema.yaml", None, {"three.py"}),  # a data file of a re-exported name, counted where it is defined
        ("pkg/stages.py", None, {"one.py", "two.py", "three.py"}),  # module-level text: every user
        ("pkg/stages.py", "def two", {"two.py"}),  # one function: its users only
        ("pkg/util.py", "def scale", {"one.py"}),
        ("pkg/util.py", "def other", set()),  # a function no stage calls, in a module one does use
        ("pkg/__init__.py", None, {"one.py", "two.py", "three.py"}),
        ("pkg/__init__.py", "from pkg.heavy", set()),  # a re-export nobody uses
        ("pkg/heavy.py", None, set()),  # re-exported, imported under TYPE_CHECKING, in an unused function
        ("two.py", None, {"two.py"}),  # the script itself
    ],
)
def test_an_edit_changes_the_version_of_the_scripts_that_use_it(pkg, edited, before, changed):
    versions = {script: version(pkg, script) for script in EXPECTED}
    edit(pkg / edited, before)
    assert {script for script in EXPECTED if version(pkg, script) != versions[script]} == changed


def test_a_new_template_changes_the_report_version_only(pkg):
    before = {script: version(pkg, script) for script in EXPECTED}
    (pkg / "pkg" / "templates" / "extra.css").write_text("p{}\n", encoding="utf-8")
    assert "pkg.report/extra.css" in sources(pkg, "two.py")
    assert {s for s in EXPECTED if version(pkg, s) != before[s]} == {"two.py"}


def test_the_version_does_not_depend_on_where_the_project_is(pkg, tmp_path):
    moved = shutil.copytree(pkg, tmp_path / "elsewhere" / "copy")
    assert {s: version(pkg, s) for s in EXPECTED} == {s: version(moved, s) for s in EXPECTED}
    assert len({version(pkg, s) for s in EXPECTED}) == len(EXPECTED)
    assert all(len(version(pkg, s)) == 16 for s in EXPECTED)


def test_a_name_set_some_other_way_counts_the_whole_module(pkg):
    (pkg / "four.py").write_text("from pkg import util\n\nutil.made_at_run_time()\n", encoding="utf-8")
    assert sources(pkg, "four.py") == ["pkg/__init__.py", "pkg/consts.py", "pkg/heavy.py", "pkg/util.py", "script"]


# --------------------------------------------------------------------------------------
# The real workflow
# --------------------------------------------------------------------------------------


def real(rule: str) -> set[str]:
    return set(stage_sources(SCRIPTS / f"{rule}.py"))


RULES = sorted(p.stem for p in SCRIPTS.glob("*.py"))


def test_every_rule_has_a_script_and_its_own_version():
    assert "report" in RULES and "rerun" in RULES and "ingest" in RULES
    assert len({code_version(SCRIPTS / f"{rule}.py") for rule in RULES}) == len(RULES)


@pytest.mark.parametrize(
    ("module", "users"),
    [
        ("calib/report/html.py", {"report"}),
        ("calib/report/recording.py", {"rerun"}),
        ("calib/iso/program.py", {"iso_program", "validation"}),
        ("calib/identify/identifiability.py", {"endeffector"}),
        # the history and index pages are written by calib.report.history, not by a stage function;
        # the report and the recording by the report's own stages
        ("calib/stages/__init__.py", set(RULES) - {"campaign_run", "history", "index", "report", "rerun"}),
        ("calib/report/stages.py", {"report", "rerun"}),
        ("calib/runtime/stage_log.py", set(RULES) - {"campaign_run"}),  # a campaign's job runs its stages' own run
        ("calib/runtime/campaign_jobs.py", {"campaign_run"}),
    ],
)
def test_the_workflow_modules_and_their_users(module, users):
    assert {rule for rule in RULES if module in real(rule)} == users


def test_the_templates_belong_to_the_report_and_the_schema_to_the_readers_of_campaign_yaml():
    templates = ROOT / "calib" / "report" / "templates"
    if templates.is_dir():
        labels = {
            f"calib.report.html/{p.relative_to(templates).as_posix()}" for p in templates.rglob("*") if p.is_file()
        }
        assert labels and {rule for rule in RULES if labels <= real(rule)} == {"report"}
        assert {rule for rule in RULES if labels & real(rule)} == {"report"}
    assert {rule for rule in RULES if "calib.campaign:SCHEMA_PATH" in real(rule)} == {"ingest", "report", "rerun"}


@pytest.mark.parametrize(
    ("module", "before", "users"),
    [
        ("calib/identify/endeffector.py", "def identify_end_effector", {"endeffector"}),
        ("calib/report/recording.py", None, {"rerun"}),
        ("calib/report/html.py", None, {"report"}),
    ],
)
def test_an_edit_of_calib_changes_the_versions_of_its_users(tmp_path, module, before, users):
    copy = shutil.copytree(ROOT / "calib", tmp_path / "calib", ignore=shutil.ignore_patterns("__pycache__"))
    data = codehash.package_data(copy)

    def versions() -> dict[str, str]:
        return {rule: code_version(SCRIPTS / f"{rule}.py", copy, data) for rule in RULES}

    before_edit = versions()
    edit(tmp_path / module, before)
    after = versions()
    assert {rule for rule in RULES if after[rule] != before_edit[rule]} == users


def test_package_data_names_existing_files():
    data = codehash.package_data(ROOT / "calib")
    assert set(data) == {"calib.report.html", "calib.campaign:SCHEMA_PATH"}
    assert data["calib.campaign:SCHEMA_PATH"] == (ROOT / "workflow" / "schemas" / "campaign.schema.yaml",)
    assert all(path.exists() for path in data["calib.campaign:SCHEMA_PATH"])
