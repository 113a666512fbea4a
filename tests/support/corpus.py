"""The corpus of bad campaign folders: raw/fixture with exactly one defect each.

    .venv/bin/python -m tests.support.corpus OUT        # writes OUT/<case>/ for every case
    .venv/bin/python -m tests.support.corpus --list     # the case table

Each case folder is a copy of ``raw/fixture`` whose ``name:`` is the case id (so that every
case has its own ``results/<case>/``), with one defect made by the case's ``mutate``. Cases
that need something outside their folder (the target of a symbolic link, a model file
outside) find it in ``OUT/_outside/``. ``raw/fixture`` is only read.

The table (:data:`CASES`) says, per case, what the pipeline is expected to do with it:

``expected``
    Always ``"stop"``: a non-zero exit, before any calibrated model or report is written.
``fragments``
    Text the output must hold; ``{c}`` stands for the case folder as the pipeline names it
    (its absolute path). The first fragment names the file and the line or key.
``stage``
    Where the defect is caught: ``"dag"`` (the campaign check when the DAG is built, before
    any job), ``"ingest"`` (that session's ingest job; ``session`` is its key) or ``"late"``
    (a semantic fault that the plausibility and station checks see, in whichever stage: the
    run targets every results/ artifact). Messages of the later checks name the file
    relative to the campaign folder, without ``{c}/``.
``where``
    What the message points at besides the file: ``"line"``, ``"key"`` (a campaign.yaml or
    model-file key, a column, a target name) or ``"entry"`` (the entry itself is the problem:
    a symbolic link, a missing or stray file).
``xfail``
    Why the pipeline does not stop on it yet, for a semantic fault whose check is still to
    come; the test then expects a failure (strict), so that it flips when the check lands.
"""

from __future__ import annotations

import argparse
import os
import random
import shutil
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
FIXTURE = ROOT / "raw" / "fixture"
OUTSIDE = "_outside"

SWEEP = "joints/m2_q4.tracker.csv"
SWEEP_LOG = "joints/m2_q4.robot.csv"
ORIGIN = "world/origin.tracker.csv"
LINK = "links/m1.tracker.csv"
ISO_LOG = "iso/nominal/s01.robot.csv"
SYMLINK = "is a symbolic link; copy the file into the campaign folder instead"


@dataclass(frozen=True)
class Case:
    id: str
    defect: str
    mutate: Callable[[Path, Path], None]  # (case folder, the corpus's _outside/ folder)
    fragments: tuple[str, ...]
    stage: str  # "dag" | "ingest" | "late"
    where: str  # "line" | "key" | "entry"
    session: str | None = None  # the ingest job's session key (stage "ingest")
    expected: str = "stop"
    xfail: str | None = None

    @property
    def target(self) -> list[str]:
        """The snakemake targets of the run: the one ingest job (stage "ingest"), every results/
        artifact (stage "late": the checks are there; the report only shows them), or the
        default target (stage "dag": nothing runs)."""
        if self.stage == "ingest":
            return [f"results/{self.id}/ingest/{self.session}.parquet"]
        return ["all_results"] if self.stage == "late" else []


# --------------------------------------------------------------------------------------
# Editing helpers (each keeps the rest of the file byte for byte)
# --------------------------------------------------------------------------------------


def _read(path: Path) -> str:
    return path.read_bytes().decode("utf-8")


def _write(path: Path, text: str) -> None:
    path.write_bytes(text.encode("utf-8"))


def replace(path: Path, old: str, new: str) -> None:
    text = _read(path)
    if old not in text:
        raise ValueError(f"{path}: {old!r} not found")
    _write(path, text.replace(old, new, 1))


def append(path: Path, text: str) -> None:
    _write(path, _read(path) + text)


def lines_of(path: Path) -> list[str]:
    return _read(path).split("\n")


def set_field(path: Path, line: int, column: str, value: str, delimiter: str = ",") -> None:
    """Set one cell (``line`` is the 1-based physical line)."""
    lines = lines_of(path)
    header = next(text for text in lines if text and not text.startswith("#")).split(delimiter)
    fields = lines[line - 1].split(delimiter)
    fields[header.index(column)] = value
    lines[line - 1] = delimiter.join(fields)
    _write(path, "\n".join(lines))


def set_line(path: Path, line: int, text: str) -> None:
    lines = lines_of(path)
    lines[line - 1] = text
    _write(path, "\n".join(lines))


def copy_line(path: Path, line: int) -> None:
    """Append a copy of a line at the end of the file."""
    append(path, lines_of(path)[line - 1] + "\n")


def map_rows(path: Path, edit: Callable[[int, list[str], list[str]], list[str]]) -> None:
    """Rewrite every data row: ``edit(line, header, fields) -> fields``."""
    lines = lines_of(path)
    header = None
    for k, text in enumerate(lines):
        if not text or text.startswith("#"):
            continue
        if header is None:
            header = text.split(",")
            continue
        lines[k] = ",".join(edit(k + 1, header, text.split(",")))
    _write(path, "\n".join(lines))


def drop_column(path: Path, column: str) -> None:
    lines = lines_of(path)
    index = None
    for k, text in enumerate(lines):
        if not text or text.startswith("#"):
            continue
        fields = text.split(",")
        if index is None:
            index = fields.index(column)
        del fields[index]
        lines[k] = ",".join(fields)
    _write(path, "\n".join(lines))


def relink(path: Path, target: Path) -> None:
    """Replace ``path`` by a symbolic link to ``target`` (a copy of it made first)."""
    if path.is_dir():
        shutil.copytree(path, target)
        shutil.rmtree(path)
    else:
        shutil.copy2(path, target)
        path.unlink()
    os.symlink(target, path)


def rename_session(folder: Path, old: str, new: str) -> None:
    for suffix in (".tracker.csv", ".robot.csv"):
        (folder / f"{old}{suffix}").rename(folder / f"{new}{suffix}")


ALIAS_BOMB = "".join(
    f"  {chr(97 + k)}: &{chr(97 + k)} [{', '.join([f'*{chr(96 + k)}'] * 9) if k else ', '.join(['lol'] * 9)}]\n"
    for k in range(9)
)


def _metres(line: int, header: list[str], fields: list[str]) -> list[str]:
    for axis in ("x", "y", "z"):
        k = header.index(axis)
        fields[k] = f"{float(fields[k]) / 1000.0:.7f}"
    return fields


def _warped(seed: int) -> Callable[[int, list[str], list[str]], list[str]]:
    """Every plate spot (not the reference shots) up or down by up to 0.5 mm: a warped plate."""
    rng = np.random.default_rng(seed)

    def edit(line: int, header: list[str], fields: list[str]) -> list[str]:
        if fields[header.index("pose")].strip():
            k = header.index("z")
            fields[k] = f"{float(fields[k]) + rng.uniform(-0.5, 0.5):.4f}"
        return fields

    return edit


def _bumped(first: int) -> Callable[[int, list[str], list[str]], list[str]]:
    """From line ``first`` on, every shot 0.8 mm off in x, 0.5 mm in z: the tracker was knocked."""

    def edit(line: int, header: list[str], fields: list[str]) -> list[str]:
        if line >= first:
            for axis, delta in (("x", 0.8), ("z", -0.5)):
                k = header.index(axis)
                fields[k] = f"{float(fields[k]) + delta:.4f}"
        return fields

    return edit


def _poses_exchanged(a: int, b: int) -> Callable[[int, list[str], list[str]], list[str]]:
    """Poses ``a`` and ``b`` numbered the other way round (a tracker export's rows mixed up)."""

    def edit(line: int, header: list[str], fields: list[str]) -> list[str]:
        k = header.index("pose")
        fields[k] = {str(a): str(b), str(b): str(a)}.get(fields[k], fields[k])
        return fields

    return edit


def scaled(
    columns: str | tuple[str, ...], factor: float, decimals: int = 4
) -> Callable[[int, list[str], list[str]], list[str]]:
    """A :func:`map_rows` edit: every value of ``columns`` multiplied by ``factor``, written with
    ``decimals`` decimals (as an export writes numbers)."""
    names = (columns,) if isinstance(columns, str) else columns

    def edit(line: int, header: list[str], fields: list[str]) -> list[str]:
        for column in names:
            k = header.index(column)
            fields[k] = f"{float(fields[k]) * factor:.{decimals}f}"
        return fields

    return edit


def _sorted_by(path: Path, column: str) -> None:
    """A log's rows sorted by ``column`` (a spreadsheet's sort after the run), its header first."""
    header, *rows = lines_of(path)
    rows = [r for r in rows if r]
    k = header.split(",").index(column)
    rows.sort(key=lambda r: float(r.split(",")[k]))
    _write(path, "\n".join([header, *rows]) + "\n")


def _shuffled(path: Path, seed: int) -> None:
    """A log's rows in another order than the run's (merged or re-sorted by hand), its header first."""
    header, *rows = lines_of(path)
    rows = [r for r in rows if r]
    order = np.random.default_rng(seed).permutation(len(rows))
    _write(path, "\n".join([header, *(rows[k] for k in order)]) + "\n")


def _garbage(path: Path) -> None:
    path.write_bytes(random.Random(1).randbytes(4096))


def _tool_as_file(folder: Path, outside: Path) -> None:
    shutil.rmtree(folder / "tool")
    (folder / "tool").write_text("end-effector sessions: see the lab book\n")


def _folder_as_file(folder: Path, outside: Path) -> None:
    (folder / ORIGIN).unlink()
    (folder / ORIGIN).mkdir()
    (folder / ORIGIN / "export.csv").write_text("pose,target,x,y,z\n")


def _sparse(path: Path, size: int) -> None:
    with open(path, "r+b") as f:
        f.truncate(size)


def _case(
    id: str,
    defect: str,
    mutate: Callable[[Path, Path], None],
    *fragments: str,
    stage: str,
    where: str,
    session: str | None = None,
    xfail: str | None = None,
) -> Case:
    return Case(id, defect, mutate, tuple(fragments), stage, where, session, "stop", xfail)


C = "{c}"
CASES: list[Case] = [
    # ---------------------------------------------------------------- campaign.yaml
    _case(
        "yaml-syntax",
        "campaign.yaml: a flow mapping left open",
        lambda f, o: replace(f / "campaign.yaml", "tool: SMR_TOOL}", "tool: SMR_TOOL"),
        f"{C}/campaign.yaml line 9: not valid YAML: expected ',' or '}}', but got ':'",
        stage="dag",
        where="line",
    ),
    _case(
        "yaml-unknown-key",
        "campaign.yaml: a misspelt key",
        lambda f, o: replace(f / "campaign.yaml", "tracker: {", "trackr: {"),
        f"{C}/campaign.yaml: unknown key 'trackr' at top level (did you mean 'tracker'?)",
        stage="dag",
        where="key",
    ),
    _case(
        "yaml-missing-key",
        "campaign.yaml: no smr_diameter",
        lambda f, o: replace(f / "campaign.yaml", "smr_diameter: 38.1\n", ""),
        f"{C}/campaign.yaml: missing key 'smr_diameter' at top level",
        stage="dag",
        where="key",
    ),
    _case(
        "yaml-wrong-type",
        "campaign.yaml: a number written with its unit",
        lambda f, o: replace(f / "campaign.yaml", "smr_diameter: 38.1", "smr_diameter: 38.1 mm"),
        f"{C}/campaign.yaml: smr_diameter: expected a number, got '38.1 mm'",
        stage="dag",
        where="key",
    ),
    _case(
        "yaml-duplicate-key",
        "campaign.yaml: robot given twice",
        lambda f, o: append(f / "campaign.yaml", "robot: MedRUE\n"),
        f"{C}/campaign.yaml line 17: duplicate key 'robot' (first on line 2)",
        stage="dag",
        where="line",
    ),
    _case(
        "yaml-alias-bomb",
        "campaign.yaml: 1 KB of nested aliases (a billion laughs)",
        lambda f, o: append(f / "campaign.yaml", "tracker_notes:\n" + ALIAS_BOMB),
        f"{C}/campaign.yaml line 18: anchor &a: anchors and aliases are not allowed in campaign.yaml",
        stage="dag",
        where="line",
    ),
    _case(
        "yaml-deep-nesting",
        "campaign.yaml: a list nested 50,000 deep",
        lambda f, o: append(f / "campaign.yaml", "tracker_notes: " + "[" * 50_000 + "]" * 50_000 + "\n"),
        f"{C}/campaign.yaml line 17: nested more than 20 levels deep",
        stage="dag",
        where="line",
    ),
    _case(
        "yaml-huge",
        "campaign.yaml: 1.2 MB (a pasted export)",
        lambda f, o: append(f / "campaign.yaml", ("# " + "x" * 98 + "\n") * 12_000),
        f"{C}/campaign.yaml: is 1,212,576 bytes, more than the limit of 1,000,000 bytes",
        stage="dag",
        where="entry",
    ),
    _case(
        "yaml-bad-units",
        "campaign.yaml: units.length cm",
        lambda f, o: replace(f / "campaign.yaml", "units: {length: mm", "units: {length: cm"),
        f"{C}/campaign.yaml: units.length: 'cm' is not one of mm, m, in",
        stage="dag",
        where="key",
    ),
    _case(
        "yaml-not-finite",
        "campaign.yaml: smr_diameter .inf",
        lambda f, o: replace(f / "campaign.yaml", "smr_diameter: 38.1", "smr_diameter: .inf"),
        f"{C}/campaign.yaml: smr_diameter: must be a finite number, got inf",
        stage="dag",
        where="key",
    ),
    _case(
        "yaml-world-not-shot",
        "campaign.yaml: targets.world names PW4, which world/nests never shot",
        lambda f, o: replace(f / "campaign.yaml", "world: [PW1, PW2, PW3]", "world: [PW1, PW2, PW4]"),
        f"{C}/world/nests.tracker.csv: no shot of world nest 'PW4'",
        stage="ingest",
        where="key",
        session="world/nests",
    ),
    _case(
        "yaml-unknown-nest",
        "campaign.yaml: nests.m1.L11 lists M1N11, a nest no session shot",
        lambda f, o: replace(f / "campaign.yaml", "L11: [M1N1, M1N2, M1N3]", "L11: [M1N1, M1N2, M1N3, M1N11]"),
        "campaign.yaml: nests.m1.L11: nest 'M1N11' is never shot",
        stage="late",
        where="key",
    ),
    # ---------------------------------------------------------------- the model file
    _case(
        "model-missing",
        "the model file named by campaign.yaml is not there",
        lambda f, o: (f / "nominal.yaml").unlink(),
        f"{C}/campaign.yaml: model: file 'nominal.yaml' not found",
        stage="dag",
        where="key",
    ),
    _case(
        "model-missing-key",
        "nominal.yaml: no tool.d_fw",
        lambda f, o: replace(f / "nominal.yaml", "  d_fw: 65.0\n", ""),
        f"{C}/nominal.yaml: missing key 'tool.d_fw'",
        stage="dag",
        where="key",
    ),
    _case(
        "model-not-a-number",
        "nominal.yaml: a length with its unit",
        lambda f, o: replace(f / "nominal.yaml", "  d_fw: 65.0", "  d_fw: 65.0 mm"),
        f"{C}/nominal.yaml: tool.d_fw must be a number, got '65.0 mm'",
        stage="dag",
        where="key",
    ),
    _case(
        "model-wrong-units",
        "nominal.yaml: units.length m",
        lambda f, o: replace(f / "nominal.yaml", "units: {length: mm", "units: {length: m"),
        f"{C}/nominal.yaml: units must be {{length: mm, angle: deg}}, got {{length: 'm', angle: 'deg'}}",
        stage="dag",
        where="key",
    ),
    _case(
        "model-symlink",
        "the model file is a symbolic link to a copy outside the folder",
        lambda f, o: relink(f / "nominal.yaml", o / f"{f.name}.nominal.yaml"),
        f"{C}/nominal.yaml: {SYMLINK}",
        stage="dag",
        where="entry",
    ),
    _case(
        "model-outside",
        "model: names a file outside the campaign folder",
        lambda f, o: replace(f / "campaign.yaml", "model: nominal.yaml", "model: ../_outside/nominal.yaml"),
        f"{C}/campaign.yaml: model: '../_outside/nominal.yaml' leaves the campaign folder ('..'); "
        "the campaign folder must be self-contained",
        stage="dag",
        where="key",
    ),
    _case(
        "model-absolute",
        "model: /etc/passwd",
        lambda f, o: replace(f / "campaign.yaml", "model: nominal.yaml", "model: /etc/passwd"),
        f"{C}/campaign.yaml: model: '/etc/passwd' is an absolute path; the campaign folder must be self-contained",
        stage="dag",
        where="key",
    ),
    # ---------------------------------------------------------------- file layout
    _case(
        "layout-unknown-folder",
        "a folder the reader does not know",
        lambda f, o: ((f / "photos").mkdir(), (f / "photos" / "setup.txt").write_text("tripod\n")),
        f"{C}/photos: unknown folder in the campaign folder",
        stage="dag",
        where="entry",
    ),
    _case(
        "layout-stray-csv",
        "a tracker export left at the top level",
        lambda f, o: shutil.copy(f / SWEEP, f / "m2_q4.tracker.csv"),
        f"{C}/m2_q4.tracker.csv: data file outside the session folders",
        stage="dag",
        where="entry",
    ),
    _case(
        "layout-tracker-without-robot",
        "links/m1 without its controller log",
        lambda f, o: (f / "links/m1.robot.csv").unlink(),
        f"{C}/links/m1.tracker.csv: no matching links/m1.robot.csv (both are needed)",
        stage="dag",
        where="entry",
    ),
    _case(
        "layout-unknown-file-in-joints",
        "a note among the sweeps",
        lambda f, o: (f / "joints/notes.txt").write_text("q4 sweep redone\n"),
        f"{C}/joints/notes.txt: unknown file in joints/",
        stage="dag",
        where="entry",
    ),
    _case(
        "layout-bad-sweep-name",
        "a sweep of m2 named after q2 (a joint of m1)",
        lambda f, o: rename_session(f, "joints/m2_q4", "joints/m2_q2"),
        f"{C}/joints/m2_q2.tracker.csv and joints/m2_q2.robot.csv: 'q2' is not a proximal joint of m2",
        stage="dag",
        where="entry",
    ),
    _case(
        "layout-symlinked-session-file",
        "world/origin.tracker.csv is a symbolic link",
        lambda f, o: relink(f / ORIGIN, o / f"{f.name}.origin.tracker.csv"),
        f"{C}/{ORIGIN}: {SYMLINK}",
        stage="dag",
        where="entry",
    ),
    _case(
        "layout-symlinked-folder",
        "joints/ is a symbolic link to a folder outside",
        lambda f, o: relink(f / "joints", o / f"{f.name}.joints"),
        f"{C}/joints: is a symbolic link; copy the folder into the campaign folder instead",
        stage="dag",
        where="entry",
    ),
    _case(
        "layout-tool-as-file",
        "tool is a file, not a folder",
        _tool_as_file,
        f"{C}/tool: expected a folder, found a file",
        stage="dag",
        where="entry",
    ),
    _case(
        "layout-folder-as-file",
        "world/origin.tracker.csv is a folder",
        _folder_as_file,
        f"{C}/{ORIGIN}: unexpected folder in world/",
        stage="dag",
        where="entry",
    ),
    _case(
        "layout-control-char-name",
        "a session file whose name holds terminal escape codes",
        lambda f, o: shutil.copy(f / SWEEP, f / "joints/m2_q4_\x1b[2J\x1b]0;x\x07.tracker.csv"),
        f"{C}/joints/m2_q4_\\x1b[2J\\x1b]0;x\\x07.tracker.csv: the name has a control character or "
        "undecodable bytes; rename it",
        stage="dag",
        where="entry",
    ),
    _case(
        "layout-missing-world-file",
        "no world/plate.tracker.csv",
        lambda f, o: (f / "world/plate.tracker.csv").unlink(),
        f"{C}/world/plate.tracker.csv: missing (every campaign needs it)",
        stage="dag",
        where="entry",
    ),
    # ---------------------------------------------------------------- CSV content
    _case(
        "csv-non-number",
        "a coordinate with letters",
        lambda f, o: set_field(f / SWEEP, 17, "x", "18.6892abc"),
        f"{C}/{SWEEP} line 17: column 'x': not a number: '18.6892abc'",
        stage="ingest",
        where="line",
        session="joints/m2_q4",
    ),
    _case(
        "csv-sigma-in-microns",
        "the sigma column in µm while units.length is mm (the outlier rule's floor would be 7 mm)",
        lambda f, o: map_rows(f / SWEEP, scaled("sigma", 1000.0)),
        f"{C}/{SWEEP} line 6: sigma = 7.6 mm is more than any laser tracker states for a shot (1 mm; 408 of "
        "408 shots, median 7 mm): is the sigma column in µm, or in another unit than units.length ('mm' in "
        "campaign.yaml)?",
        stage="ingest",
        where="line",
        session="joints/m2_q4",
    ),
    _case(
        "csv-log-sorted-after-the-run",
        "tool/ee1.robot.csv sorted by q1 after the run: the tracker's times say the order was another",
        lambda f, o: _sorted_by(f / "tool/ee1.robot.csv", "q1"),
        f"{C}/tool/ee1.robot.csv line 2: the rows are not in the order the poses were shot: by the tracker's times "
        "(tool/ee1.tracker.csv), 67 of 80 poses are out of it, the first here (pose 48). Was the log sorted or "
        "merged after the run? Its rows must stay in the order the robot visited the poses",
        stage="ingest",
        where="line",
        session="tool/ee1",
    ),
    _case(
        "csv-empty-cell",
        "an empty coordinate",
        lambda f, o: set_field(f / SWEEP, 17, "y", ""),
        f"{C}/{SWEEP} line 17: column 'y' is empty",
        stage="ingest",
        where="line",
        session="joints/m2_q4",
    ),
    _case(
        "csv-wrong-delimiter",
        "a tracker export written with ';' and decimal commas",
        lambda f, o: _write(f / SWEEP, _read(f / SWEEP).replace(",", ";").replace(".", ",")),
        f"{C}/{SWEEP} line 5: missing columns 'pose', 'target', 'x', 'y', 'z' (header: pose;target;x;y;z;time;"
        "sigma): looks like ';'-delimited: set tracker_export: {delimiter: ';', decimal: ','} in campaign.yaml",
        stage="ingest",
        where="line",
        session="joints/m2_q4",
    ),
    _case(
        "csv-decimal-comma",
        "one coordinate with a decimal comma in a ',' export",
        lambda f, o: set_field(f / SWEEP, 17, "x", "18,6892"),
        f"{C}/{SWEEP} line 17: 8 fields, the header on line 5 has 7",
        stage="ingest",
        where="line",
        session="joints/m2_q4",
    ),
    _case(
        "csv-missing-column",
        "a tracker export without z",
        lambda f, o: drop_column(f / SWEEP, "z"),
        f"{C}/{SWEEP} line 5: missing column 'z' (header: pose, target, x, y, time, sigma)",
        stage="ingest",
        where="line",
        session="joints/m2_q4",
    ),
    _case(
        "csv-duplicate-column",
        "a header naming x twice",
        lambda f, o: replace(f / SWEEP, "pose,target,x,y,z,time,sigma", "pose,target,x,y,z,time,x"),
        f"{C}/{SWEEP} line 5: column 'x' appears more than once",
        stage="ingest",
        where="line",
        session="joints/m2_q4",
    ),
    _case(
        "csv-unknown-target",
        "a shot of N11, which campaign.yaml does not list",
        lambda f, o: set_field(f / SWEEP, 17, "target", "N11"),
        f"{C}/{SWEEP} line 17: unknown target 'N11' (nests of m2: N1, N2,",
        stage="ingest",
        where="line",
        session="joints/m2_q4",
    ),
    _case(
        "csv-duplicate-shot",
        "the same shot twice",
        lambda f, o: copy_line(f / SWEEP, 17),
        f"{C}/{SWEEP} line 414: duplicate shot of target 'N10' at pose 1 (lines 17 and 414)",
        stage="ingest",
        where="line",
        session="joints/m2_q4",
    ),
    _case(
        "csv-pose-not-in-log",
        "a shot at pose 99, which the controller log lacks",
        lambda f, o: set_field(f / SWEEP, 17, "pose", "99"),
        f"{C}/{SWEEP} line 17: pose 99 is not in joints/m2_q4.robot.csv",
        stage="ingest",
        where="line",
        session="joints/m2_q4",
    ),
    _case(
        "csv-log-pose-never-shot",
        "a controller log row no shot refers to",
        lambda f, o: append(f / SWEEP_LOG, "99,0.000000,-20.000000,-45.000000,112.000000,-45.000000,0.000000\n"),
        f"{C}/{SWEEP_LOG} line 68: pose 99 was never shot (not in {SWEEP})",
        stage="ingest",
        where="line",
        session="joints/m2_q4",
    ),
    _case(
        "csv-duplicate-log-pose",
        "a controller log row twice",
        lambda f, o: copy_line(f / SWEEP_LOG, 3),
        f"{C}/{SWEEP_LOG} line 68: duplicate pose 2 (also on line 3)",
        stage="ingest",
        where="line",
        session="joints/m2_q4",
    ),
    _case(
        "csv-header-only",
        "world/origin.tracker.csv: the header and nothing else",
        lambda f, o: _write(f / ORIGIN, "\n".join(lines_of(f / ORIGIN)[:5]) + "\n"),
        f"{C}/{ORIGIN} line 5: empty file (header but no data rows)",
        stage="ingest",
        where="line",
        session="world/origin",
    ),
    _case(
        "csv-empty-file",
        "world/origin.tracker.csv: 0 bytes",
        lambda f, o: _write(f / ORIGIN, ""),
        f"{C}/{ORIGIN}: empty file (no header row)",
        stage="ingest",
        where="entry",
        session="world/origin",
    ),
    _case(
        "csv-binary-garbage",
        "world/origin.tracker.csv: 4 KB of random bytes",
        lambda f, o: _garbage(f / ORIGIN),
        f"{C}/{ORIGIN} line 1: not UTF-8 text (byte 0x",
        stage="ingest",
        where="line",
        session="world/origin",
    ),
    _case(
        "csv-escape-in-header",
        "terminal escape codes in a header (clear screen, set title)",
        lambda f, o: replace(f / SWEEP, "pose,target", "\x1b]0;pwned\x07\x1b[2Jpose,target"),
        f"{C}/{SWEEP} line 5: control character '\\x1b': not a plain-text CSV file",
        stage="ingest",
        where="line",
        session="joints/m2_q4",
    ),
    _case(
        "csv-long-line",
        "a 20,000-character line",
        lambda f, o: set_field(f / SWEEP, 17, "x", "1" * 20_000),
        f"{C}/{SWEEP} line 17: longer than 10,000 characters",
        stage="ingest",
        where="line",
        session="joints/m2_q4",
    ),
    _case(
        "csv-non-finite",
        "a coordinate of 1e999 (overflows to inf)",
        lambda f, o: set_field(f / SWEEP, 17, "x", "1e999"),
        f"{C}/{SWEEP} line 17: column 'x': not a finite number: '1e999'",
        stage="ingest",
        where="line",
        session="joints/m2_q4",
    ),
    _case(
        "csv-nan-text",
        "a coordinate written NaN",
        lambda f, o: set_field(f / SWEEP, 17, "z", "NaN"),
        f"{C}/{SWEEP} line 17: column 'z': not a number: 'NaN'",
        stage="ingest",
        where="line",
        session="joints/m2_q4",
    ),
    _case(
        "csv-negative-sigma",
        "a negative sigma",
        lambda f, o: set_field(f / SWEEP, 17, "sigma", "-0.0069"),
        f"{C}/{SWEEP} line 17: column 'sigma': must be ≥ 0, got '-0.0069'",
        stage="ingest",
        where="line",
        session="joints/m2_q4",
    ),
    _case(
        "csv-bad-iso-point",
        "an ISO point P10 in the controller log",
        lambda f, o: set_field(f / ISO_LOG, 2, "point", "P10"),
        f"{C}/{ISO_LOG} line 2: column 'point': 'P10' is not an ISO point P1 … P9",
        stage="ingest",
        where="line",
        session="iso/nominal/s01",
    ),
    _case(
        "csv-bad-time",
        "a time that is not ISO 8601",
        lambda f, o: set_field(f / SWEEP, 17, "time", "02/11/2026 15:00:52"),
        f"{C}/{SWEEP} line 17: column 'time': not an ISO 8601 time: '02/11/2026 15:00:52'",
        stage="ingest",
        where="line",
        session="joints/m2_q4",
    ),
    _case(
        "csv-not-utf8",
        "a target name in Latin-1",
        lambda f, o: (f / SWEEP).write_bytes((f / SWEEP).read_bytes().replace(b"1,N10,", b"1,N\xb010,", 1)),
        f"{C}/{SWEEP} line 17: not UTF-8 text (byte 0xb0); save the file as UTF-8",
        stage="ingest",
        where="line",
        session="joints/m2_q4",
    ),
    _case(
        "csv-huge-file",
        "world/origin.tracker.csv: 200 MB + 1 byte",
        lambda f, o: _sparse(f / ORIGIN, 200_000_001),
        f"{C}/{ORIGIN}: is 200,000,001 bytes, more than the limit of 200,000,000 bytes",
        stage="ingest",
        where="entry",
        session="world/origin",
    ),
    _case(
        "csv-too-many-lines",
        "world/origin.tracker.csv: 2,000,000 comment lines appended",
        lambda f, o: append(f / ORIGIN, "#\n" * 2_000_000),
        f"{C}/{ORIGIN}: 2,000,022 lines, more than the limit of 2,000,000",
        stage="ingest",
        where="entry",
        session="world/origin",
    ),
    # ---------------------------------------------------------------- semantic faults (later checks)
    _case(
        "late-world-order",
        "targets.world lists the world nests in the wrong order (PW2, PW1, PW3)",
        lambda f, o: replace(f / "campaign.yaml", "world: [PW1, PW2, PW3]", "world: [PW2, PW1, PW3]"),
        "are the world nests listed in targets.world of campaign.yaml in the order PW1, PW2, PW3",
        stage="late",
        where="key",
    ),
    _case(
        "late-nests-swapped",
        "two nests of mechanism m1 listed under each other's links in campaign.yaml (M1N3 of L11, M1N5 of L13)",
        lambda f, o: replace(
            f / "campaign.yaml",
            "L11: [M1N1, M1N2, M1N3], L12: [M1N4], L13: [M1N5, M1N6, M1N7]",
            "L11: [M1N1, M1N2, M1N5], L12: [M1N4], L13: [M1N3, M1N6, M1N7]",
        ),
        "nests M1N5 and M1N3 look swapped between links L11 and L13 in campaign.yaml (nests.m1)",
        stage="late",
        where="key",
    ),
    _case(
        "late-metres",
        "joints/m2_q4.tracker.csv exported in metres while units.length says mm",
        lambda f, o: map_rows(f / SWEEP, _metres),
        f"{SWEEP}: the world nests are 0.001 times as far apart in this session's reference shots as in "
        "world/nests (a factor of 0.001: metres read as millimetres?)",
        stage="late",
        where="entry",
    ),
    _case(
        "late-warped-plate",
        "every plate spot up or down by up to 0.5 mm (a warped plate), and no tool/ session",
        lambda f, o: (map_rows(f / "world/plate.tracker.csv", _warped(16)), shutil.rmtree(f / "tool")),
        "world/plate: the 12 spots lie ",
        stage="late",
        where="key",
    ),
    _case(
        "late-poses-exchanged",
        "poses 10 and 11 of joints/m2_q4.tracker.csv numbered the other way round",
        lambda f, o: map_rows(f / SWEEP, _poses_exchanged(10, 11)),
        "joints/m2_q4: at 2 of the 117 poses of joints/m2_q4, links/m2 the nests are not where the controller "
        "log puts them on their circles",
        f"{SWEEP_LOG} line 11 (pose 10): +2.000°, 12.61 mm along the circle",
        f"{SWEEP_LOG} line 12 (pose 11): -2.000°, 12.62 mm along the circle",
        stage="late",
        where="line",
    ),
    _case(
        "late-export-of-another-sweep",
        "joints/m1_q3.tracker.csv is a copy of joints/m1_q2.tracker.csv (the export of the other joint's sweep)",
        lambda f, o: shutil.copyfile(f / "joints/m1_q2.tracker.csv", f / "joints/m1_q3.tracker.csv"),
        "joints/m1_q3: no nest traces B1, C1: none of its nests (M1N4, M1N5, M1N6, M1N7) is in "
        "joints/m1_q3.tracker.csv, which has M1N1, M1N2, M1N3, M1N8, M1N9, M1N10. Is the file this session's "
        "export (not another session's)",
        stage="late",
        where="entry",
    ),
    _case(
        "late-tool-q6-sign",
        "tool/ee1.robot.csv logs q6 with the opposite sign",
        lambda f, o: map_rows(f / "tool/ee1.robot.csv", scaled("q6", -1.0)),
        "end-effector fit: no tool and carriage fit the tool shots: fitting them, the model broke at pose "
        "tool/ee1.tracker.csv line 12 (pose 1): F2 is not ahead of F1 along x_0. Do the tool sessions' logs "
        "describe their shots (the joint columns, their signs, units.angle), and is targets.tool the SMR on the tool?",
        stage="late",
        where="entry",
    ),
    _case(
        "late-tool-log-sorted",
        "tool/ee1.robot.csv sorted by q1 after the run, and no time column in the tracker export to tell",
        lambda f, o: (_sorted_by(f / "tool/ee1.robot.csv", "q1"), drop_column(f / "tool/ee1.tracker.csv", "time")),
        "tool/ee1: q1 is approached from one side only (79 pose(s) after a move in +x, 1 after a move in −x)",
        "The rows of tool/ee1.robot.csv run in order of q1: was the log sorted after the run? Its rows must stay in "
        "the order the robot visited the poses",
        stage="late",
        where="entry",
    ),
    _case(
        "late-tool-log-shuffled",
        "tool/ee1.robot.csv's rows in another order than the robot visited the poses, and no time column",
        lambda f, o: (_shuffled(f / "tool/ee1.robot.csv", 3), drop_column(f / "tool/ee1.tracker.csv", "time")),
        "29 of 80 tool shots are far off the fit",
        "a log that does not match the shots (its poses, or its rows not in the order the robot visited them: the "
        "backlash goes by that order)? Worst:",
        stage="late",
        where="entry",
    ),
    _case(
        "late-tracker-bumped",
        "the tracker was knocked in the middle of links/m1 (0.9 mm)",
        lambda f, o: map_rows(f / LINK, _bumped(270)),
        f"{LINK}: the tracker moved during the session: the reference shots at its end differ from those at its start",
        stage="late",
        where="key",
    ),
]

BY_ID = {case.id: case for case in CASES}


def make_case(case: Case, dest: Path, source: Path = FIXTURE) -> Path:
    """``dest/<case.id>``: a copy of ``source`` named ``case.id``, with the case's one defect."""
    outside = dest / OUTSIDE
    outside.mkdir(parents=True, exist_ok=True)
    if not (outside / "nominal.yaml").exists():
        shutil.copy2(source / "nominal.yaml", outside / "nominal.yaml")
    folder = dest / case.id
    shutil.copytree(source, folder, symlinks=True)
    replace(folder / "campaign.yaml", "name: fixture\n", f"name: {case.id}\n")
    case.mutate(folder, outside)
    return folder


def make_corpus(dest: Path, source: Path = FIXTURE, cases: list[Case] | None = None) -> dict[str, Path]:
    """Every case (or ``cases``) under ``dest``; ``source`` is only read."""
    dest.mkdir(parents=True, exist_ok=True)
    return {case.id: make_case(case, dest, source) for case in (CASES if cases is None else cases)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("out", nargs="?", type=Path, help="folder to write the corpus into (must not exist)")
    parser.add_argument("--list", action="store_true", help="print the case table and exit")
    args = parser.parse_args(argv)
    if args.list or args.out is None:
        for case in CASES:
            note = f"  [xfail: {case.xfail}]" if case.xfail else ""
            print(f"{case.id:32} {case.stage:6} {case.where:5} {case.defect}{note}")
        return 0
    if args.out.exists():
        print(f"{args.out}: exists; give a new folder", file=sys.stderr)
        return 2
    folders = make_corpus(args.out)
    print(f"{len(folders)} case folders in {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
