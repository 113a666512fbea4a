"""Hostile and broken files: every one ends in a short, safe CampaignError naming the file.

A campaign folder comes from outside the pipeline. Whatever it holds (an alias bomb, a
binary file, a FIFO, a symbolic link to /etc/passwd, terminal escape codes, a 200 MB export),
reading it must end in a table or in a :class:`calib.campaign.CampaignError` whose message
names the file (and the line where there is one), stays short, and holds no control
character, in bounded time and memory, before the content it guards is read.
"""

from __future__ import annotations

import errno
import os
import re
import shutil
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import pytest

from calib import campaign as cp
from calib import messages
from calib.campaign import CampaignError
from calib.model import MAX_MODEL_BYTES, MAX_YAML_DEPTH, ModelError, load_model, parse_yaml

ROOT = Path(__file__).resolve().parents[1]
FIXTURE = ROOT / "raw" / "fixture"
ORIGIN = "world/origin.tracker.csv"
SWEEP = "joints/m2_q4.tracker.csv"
# Anything a terminal would act on: C0 controls but the newline, DEL, C1, bidi marks.
RAW_CONTROL = re.compile("[\x00-\x09\x0b-\x1f\x7f-\x9f\u202a-\u202e\u2066-\u2069]")

ALIAS_BOMB = """\
lol: &a ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]
b: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a]
c: &c [*b, *b, *b, *b, *b, *b, *b, *b, *b]
d: &d [*c, *c, *c, *c, *c, *c, *c, *c, *c]
e: &e [*d, *d, *d, *d, *d, *d, *d, *d, *d]
f: &f [*e, *e, *e, *e, *e, *e, *e, *e, *e]
g: &g [*f, *f, *f, *f, *f, *f, *f, *f, *f]
h: &h [*g, *g, *g, *g, *g, *g, *g, *g, *g]
i: &i [*h, *h, *h, *h, *h, *h, *h, *h, *h]
"""


@pytest.fixture
def folder(tmp_path: Path) -> Path:
    return Path(shutil.copytree(FIXTURE, tmp_path / "fixture"))


def _error(folder: Path) -> CampaignError:
    """The CampaignError of reading ``folder``, checked to be short and terminal-safe."""
    start = time.perf_counter()
    with pytest.raises(CampaignError) as info:
        cp.read_campaign(folder)
    assert time.perf_counter() - start < 20
    message = str(info.value)
    assert len(message) < 5000, message[:300]
    assert not RAW_CONTROL.search(message), repr(message)
    return info.value


def _edit(path: Path, old: str, new: str) -> None:
    text = path.read_text(encoding="utf-8")
    assert old in text
    path.write_text(text.replace(old, new, 1), encoding="utf-8")


def _append(path: Path, text: str) -> None:
    with open(path, "a", encoding="utf-8") as f:
        f.write(text)


# --------------------------------------------------------------------------------------
# calib.messages
# --------------------------------------------------------------------------------------


def test_quote_caps_long_text_and_escapes_controls() -> None:
    assert messages.quote("12.5abc") == "'12.5abc'"
    long = messages.quote("x" * 100_000)
    assert len(long) <= messages.QUOTE_LIMIT + 3 and long.endswith("…'")
    shown = messages.quote("\x1b[2J\x00\x7f\x85\u202e\t\r\n")
    assert not RAW_CONTROL.search(shown) and "\\x1b" in shown and "\\t" in shown and "\n" not in shown


def test_quote_of_a_huge_structure_is_bounded_and_fast() -> None:
    shared: list = ["lol"] * 9
    for _ in range(30):  # 9**30 leaves if expanded: quote must not walk them
        shared = [shared] * 9
    start = time.perf_counter()
    shown = messages.quote(shared)
    assert time.perf_counter() - start < 1
    assert len(shown) <= messages.QUOTE_LIMIT + 3 and shown.endswith("…")
    assert messages.quote({"a": [1, 2.5, None]}) == "{'a': [1, 2.5, None]}"


def test_clean_keeps_newlines_and_escapes_the_rest() -> None:
    text = messages.clean("a\x1b]0;pwned\x07b\tc\nd\re\udce9")
    assert text.split("\n") == ["a\\x1b]0;pwned\\x07b\\tc", "d\\re\\udce9"]
    assert messages.clean("a\nb", newlines=False) == "a\\nb"
    assert len(messages.clean("y" * 50_000)) == messages.LINE_LIMIT
    assert messages.clean("plain text, ünïcode ok") == "plain text, ünïcode ok"


# --------------------------------------------------------------------------------------
# campaign.yaml and the model file
# --------------------------------------------------------------------------------------


def test_alias_bomb_in_campaign_yaml_is_refused_at_once(folder: Path) -> None:
    _append(folder / "campaign.yaml", "tracker_notes:\n" + "".join(f"  {line}\n" for line in ALIAS_BOMB.splitlines()))
    assert (folder / "campaign.yaml").stat().st_size < 2000
    tracemalloc.start()
    try:
        error = _error(folder)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 20_000_000
    assert re.fullmatch(
        r"campaign\.yaml line 18: anchor &a: anchors and aliases are not allowed in campaign\.yaml; "
        r"write the value out in full",
        str(error),
    ), str(error)
    assert error.file == "campaign.yaml" and error.line == 18


def test_a_single_alias_is_refused_naming_its_line(folder: Path) -> None:
    _append(folder / "campaign.yaml", "robot_serial: *serial\n")
    assert "campaign.yaml line 17: alias *serial: anchors and aliases are not allowed in campaign.yaml" in str(
        _error(folder)
    )


@pytest.mark.parametrize("style", ["flow", "block"])
def test_deep_nesting_is_refused_without_recursion_error(folder: Path, style: str) -> None:
    depth = 100_000 if style == "flow" else 500
    if style == "flow":
        text = "tracker_notes: " + "[" * depth + "]" * depth + "\n"
    else:
        text = "tracker_notes:\n" + "".join(" " * (k + 1) + f"k{k}:\n" for k in range(depth)) + " " * depth + " v\n"
    _append(folder / "campaign.yaml", text)
    message = str(_error(folder))
    assert f"nested more than {MAX_YAML_DEPTH} levels deep" in message and message.startswith("campaign.yaml line ")


def test_nesting_within_the_limit_reaches_the_schema(folder: Path) -> None:
    inner = MAX_YAML_DEPTH - 1  # the top-level mapping is the first level
    _append(folder / "campaign.yaml", "tracker_notes: " + "[" * inner + "]" * inner + "\n")
    assert "unknown key 'tracker_notes' at top level" in str(_error(folder))


def test_huge_campaign_yaml_is_refused_before_parsing(folder: Path) -> None:
    with open(folder / "campaign.yaml", "a", encoding="utf-8") as f:
        f.write("# " + "padding " * 200_000 + "\n")
    assert str(_error(folder)).startswith("campaign.yaml: is 1,600,")
    assert "more than the limit of 1,000,000 bytes" in str(_error(folder))


def test_duplicate_and_unhashable_keys(folder: Path) -> None:
    _append(folder / "campaign.yaml", "? [a, b]\n: 1\n")
    assert "campaign.yaml line 17: a key must be text or a number" in str(_error(folder))


def test_non_finite_numbers_in_campaign_yaml(folder: Path) -> None:
    _edit(folder / "campaign.yaml", "smr_diameter: 38.1", "smr_diameter: .inf")
    _edit(folder / "campaign.yaml", "centre: [15.0, -3.7, 106.6]", "centre: [15.0, .nan, 106.6]")
    assert str(_error(folder)).split("\n") == [
        "campaign.yaml: smr_diameter: must be a finite number, got inf",
        "campaign.yaml: iso.centre[1]: must be a finite number, got nan",
    ]


def test_control_characters_in_campaign_yaml(folder: Path) -> None:
    _edit(folder / "campaign.yaml", 'serial: "SIM-0001"', 'serial: "SIM\x1b[2J-0001"')
    assert "campaign.yaml line 6: not valid YAML: control character #x001b" in str(_error(folder))


def test_campaign_yaml_that_is_not_utf8(folder: Path) -> None:
    path = folder / "campaign.yaml"
    path.write_bytes(path.read_bytes().replace(b"SIM-0001", b"SIM-\xe90001"))
    assert "campaign.yaml line 6: not UTF-8 text (byte 0xe9)" in str(_error(folder))


def test_alias_bomb_in_the_model_file(folder: Path) -> None:
    _append(folder / "nominal.yaml", ALIAS_BOMB)
    message = str(_error(folder))
    assert "nominal.yaml line 25: anchor &a: anchors and aliases are not allowed in a model file" in message


def test_huge_model_file(folder: Path) -> None:
    _append(folder / "nominal.yaml", "#" * (MAX_MODEL_BYTES + 1) + "\n")
    assert "more than the limit of 1,000,000 bytes" in str(_error(folder))
    with pytest.raises(ModelError, match=r"nominal\.yaml: is 1,000,994 bytes, more than the limit"):
        load_model(folder / "nominal.yaml")


def test_model_file_with_wrong_units_still_errors(folder: Path) -> None:
    _edit(folder / "nominal.yaml", "units: {length: mm, angle: deg}", "units: {length: m, angle: deg}")
    assert "units must be {length: mm, angle: deg}, got {length: 'm', angle: 'deg'}" in str(_error(folder))


def test_model_file_yaml_errors_name_the_line(folder: Path) -> None:
    _append(folder / "nominal.yaml", "home: {q1: 0.0\n")
    assert re.search(r"nominal\.yaml line 2\d: not valid YAML", str(_error(folder)))


def test_parse_yaml_never_raises_anything_but_file_problems() -> None:
    from calib.model import FileProblem

    for text in [
        "a: !!python/object:os.system x\n",
        "a: b: c\n",
        "\x00",
        "[" * 10**6,
        "? {a: 1}\n: 2\n",
        "a: 1\n<<: {b: 2}\n",
        "&x a: 1\n",
    ]:
        with pytest.raises(FileProblem):
            parse_yaml(text, "campaign.yaml")


# --------------------------------------------------------------------------------------
# Symbolic links and paths that leave the campaign folder
# --------------------------------------------------------------------------------------

LINK = "is a symbolic link; copy the file into the campaign folder instead"


def _link(path: Path, target: Path | str) -> None:
    if path.exists():
        if path.is_dir():
            shutil.rmtree(path)
        else:
            path.unlink()
    os.symlink(target, path)


@pytest.mark.parametrize(
    "entry",
    [
        "campaign.yaml",
        "nominal.yaml",
        ORIGIN,
        "joints/m1_q2.robot.csv",
        "iso/nominal/s01.tracker.csv",
        "tool/ee1.tracker.csv",
    ],
)
def test_symbolic_links_are_refused(folder: Path, tmp_path: Path, entry: str) -> None:
    outside = tmp_path / "outside"
    outside.mkdir()
    copy = outside / Path(entry).name
    shutil.copy(folder / entry, copy)
    _link(folder / entry, copy)
    error = _error(folder)
    assert f"{entry}: {LINK}" in str(error).split("\n"), str(error)
    assert "missing" not in str(error) and "no matching" not in str(error)


def test_symbolic_link_to_etc_passwd_never_shows_its_content(folder: Path) -> None:
    _link(folder / ORIGIN, "/etc/passwd")
    message = str(_error(folder))
    assert message == f"{ORIGIN}: {LINK}"
    assert "root:" not in message


@pytest.mark.parametrize("entry", ["joints", "iso/nominal", "iso"])
def test_symbolic_link_to_a_folder_is_refused(folder: Path, tmp_path: Path, entry: str) -> None:
    shutil.move(folder / entry, tmp_path / "moved")
    os.symlink(tmp_path / "moved", folder / entry)
    assert str(_error(folder)) == f"{entry}: is a symbolic link; copy the folder into the campaign folder instead"


def test_symbolic_link_among_the_notes_is_refused_and_hidden_ones_are_ignored(folder: Path) -> None:
    os.symlink("/etc/passwd", folder / "notes.txt")
    os.symlink("user@host.1234", folder / ".#campaign.yaml")  # an editor's lock file: hidden, never read
    assert str(_error(folder)) == f"notes.txt: {LINK}"


@pytest.mark.parametrize(
    ("model", "why"),
    [
        ("/etc/passwd", "is an absolute path"),
        ("../fixture/nominal.yaml", "leaves the campaign folder ('..')"),
        ("models/../../nominal.yaml", "leaves the campaign folder ('..')"),
        ("C:/robots/nominal.yaml", "is an absolute path"),
        ("~/nominal.yaml", "is an absolute path"),
    ],
)
def test_model_paths_outside_the_campaign_folder_are_refused(folder: Path, model: str, why: str) -> None:
    _edit(folder / "campaign.yaml", "model: nominal.yaml", f"model: {model!r}")
    message = str(_error(folder))
    assert message.startswith(f"campaign.yaml: model: {model!r} {why}; the campaign folder must be self-contained")
    assert "root:" not in message


def test_model_file_in_a_sub_folder_is_allowed(folder: Path) -> None:
    (folder / "models").mkdir()
    shutil.move(folder / "nominal.yaml", folder / "models" / "nominal.yaml")
    (folder / "models" / "old-nominal.yaml").write_text("# a previous version\n")
    _edit(folder / "campaign.yaml", "model: nominal.yaml", "model: models/nominal.yaml")
    campaign = cp.read_campaign(folder)
    assert campaign.nominal.robot == "MedRUE" and len(campaign.sessions) == 14
    # discovery knows the folder from campaign.yaml when not told
    assert [r.key for r in cp.discover_sessions(folder)] == list(campaign.sessions)
    # ... and only that folder: another one is still unknown, a CSV in it is still a stray data file
    (folder / "extra").mkdir()
    (folder / "models" / "m2_q4.tracker.csv").write_text("pose,target,x,y,z\n")
    assert str(_error(folder)).split("\n") == [
        "extra: unknown folder in the campaign folder (known folders: world, joints, links, tool, iso, validate "
        "and models/, the model file's)",
        "models/m2_q4.tracker.csv: data file outside the session folders (session files belong in world/, "
        "joints/, links/, tool/, iso/ or validate/)",
    ]


def test_model_file_inside_a_session_folder_is_refused(folder: Path) -> None:
    shutil.move(folder / "nominal.yaml", folder / "world" / "nominal.yaml")
    _edit(folder / "campaign.yaml", "model: nominal.yaml", "model: world/nominal.yaml")
    assert "campaign.yaml: model: 'world/nominal.yaml' is inside the session folder world/" in str(_error(folder))


def test_symbolic_link_on_the_way_to_the_model_file(folder: Path, tmp_path: Path) -> None:
    (tmp_path / "models").mkdir()
    shutil.move(folder / "nominal.yaml", tmp_path / "models" / "nominal.yaml")
    os.symlink(tmp_path / "models", folder / "models")
    _edit(folder / "campaign.yaml", "model: nominal.yaml", "model: models/nominal.yaml")
    assert str(_error(folder)) == "models: is a symbolic link; copy the folder into the campaign folder instead"


# --------------------------------------------------------------------------------------
# Data files: size, lines, bytes
# --------------------------------------------------------------------------------------


def test_huge_data_file_is_refused_before_reading(folder: Path) -> None:
    with open(folder / ORIGIN, "r+b") as f:  # sparse: no disk, no time
        f.truncate(cp.MAX_DATA_BYTES + 1)
    start = time.perf_counter()
    message = str(_error(folder))
    assert time.perf_counter() - start < 5
    assert f"{ORIGIN}: is 200,000,001 bytes, more than the limit of 200,000,000 bytes for a data file" in message


def test_too_many_lines_are_refused_before_parsing(folder: Path) -> None:
    _append(folder / ORIGIN, "#\n" * cp.MAX_LINES)
    tracemalloc.start()
    try:
        message = str(_error(folder))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert f"{ORIGIN}: 2,000,022 lines, more than the limit of 2,000,000 for a data file" in message
    assert peak < 50_000_000  # counted on the bytes, not read into lines


def test_very_long_line(folder: Path) -> None:
    _append(folder / ORIGIN, "1,ORIGIN," + "9" * 50_000 + ",1,1,,\n")
    assert f"{ORIGIN} line 23: longer than 10,000 characters" in str(_error(folder))


def test_a_line_of_exactly_the_limit_is_read(folder: Path) -> None:
    line = "23,ORIGIN,1.0,2.0,3.0,2026-11-02T08:00:00,"
    _append(folder / ORIGIN, line + "0" * (cp.MAX_LINE_CHARS - len(line)) + "\n")
    campaign = cp.read_campaign(folder)
    assert campaign.sessions["world/origin"]["pose"].max() == 23


@pytest.mark.parametrize("newline", ["\r\n", "\r"])
def test_other_line_ends_still_read(folder: Path, newline: str) -> None:
    before = cp.read_campaign(folder).sessions["world/origin"]
    text = (folder / ORIGIN).read_text()
    (folder / ORIGIN).write_bytes(text.replace("\n", newline).encode())
    after = cp.read_campaign(folder).sessions["world/origin"]
    assert after.equals(before) and len(after) == 17


def test_binary_garbage(folder: Path) -> None:
    (folder / ORIGIN).write_bytes(bytes(range(256)) * 20)
    message = str(_error(folder))
    assert message.startswith(f"{ORIGIN} line 1: "), message


def test_nul_bytes(folder: Path) -> None:
    _edit(folder / ORIGIN, "ORIGIN", "ORI\x00GIN")
    assert f"{ORIGIN} line 12: control character '\\x00': not a plain-text CSV file" in str(_error(folder))


def test_escape_codes_in_a_header_are_refused_and_never_echoed(folder: Path) -> None:
    _edit(folder / SWEEP, "pose,target", "\x1b]0;owned\x07\x1b[2Jpose,target")
    message = str(_error(folder))
    assert f"{SWEEP} line 5: control character '\\x1b'" in message and "\x1b" not in message


def test_bidi_override_in_a_cell_is_escaped(folder: Path) -> None:
    _edit(folder / SWEEP, ",N1,", ",N1\u202e,")
    message = str(_error(folder))
    assert "unknown target 'N1\\u202e'" in message and "\u202e" not in message


def test_not_utf8_in_the_data(folder: Path) -> None:
    path = folder / SWEEP
    path.write_bytes(path.read_bytes().replace(b",N1,", b",N\xe91,", 1))
    assert f"{SWEEP} line 12: not UTF-8 text (byte 0xe9); save the file as UTF-8" in str(_error(folder))


def test_legacy_code_page_in_comment_lines_is_fine(folder: Path) -> None:
    path = folder / SWEEP
    path.write_bytes(path.read_bytes().replace(b"# units: mm", b"# units: mm, \xb5m, 20 \xb0C, \x80", 1))
    assert len(cp.read_campaign(folder).sessions["joints/m2_q4"]) > 0


def test_a_long_cell_is_quoted_capped(folder: Path) -> None:
    _edit(folder / SWEEP, ",N1,", ",N" + "9" * 5000 + ",")
    message = str(_error(folder))
    assert "unknown target 'N999" in message and "…'" in message and len(message) < 1000


def test_a_file_bad_on_every_row_keeps_a_short_message(folder: Path) -> None:
    _append(folder / ORIGIN, "".join(f"{k},ORIGIN,x{k},1,1,,\n" for k in range(100, 50_100)))
    error = _error(folder)
    assert len(error.problems) <= 1000 and str(error).endswith("… and 49980 more problems")


# --------------------------------------------------------------------------------------
# Entries that are not files
# --------------------------------------------------------------------------------------


def test_folder_where_a_file_should_be(folder: Path) -> None:
    (folder / ORIGIN).unlink()
    (folder / ORIGIN).mkdir()
    assert str(_error(folder)) == f"{ORIGIN}: unexpected folder in world/"


def test_campaign_yaml_and_model_file_as_folders(folder: Path) -> None:
    (folder / "nominal.yaml").unlink()
    (folder / "nominal.yaml").mkdir()
    assert str(_error(folder)) == "nominal.yaml: is a folder, not a file (campaign.yaml names it as model:)"
    (folder / "campaign.yaml").unlink()
    (folder / "campaign.yaml").mkdir()
    assert str(_error(folder)) == "campaign.yaml: is a folder, not a file"


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
@pytest.mark.parametrize("entry", [ORIGIN, "campaign.yaml", "nominal.yaml"])
def test_fifo_never_blocks(folder: Path, entry: str) -> None:
    (folder / entry).unlink()
    os.mkfifo(folder / entry)
    message = str(_error(folder))  # (would hang forever if the FIFO were opened for a blocking read)
    assert f"{entry}: is not a regular file (a FIFO, socket or device" in message, message


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
def test_fifo_read_directly_never_blocks(folder: Path) -> None:
    config = cp.load_config(folder)
    ref = next(r for r in cp.discover_sessions(folder) if r.key == "world/origin")
    (folder / ORIGIN).unlink()
    os.mkfifo(folder / ORIGIN)
    with pytest.raises(CampaignError, match=r"world/origin\.tracker\.csv: is not a regular file"):
        cp.read_session(ref, config)


def test_unreadable_file(folder: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    real_open = os.open

    def refusing_open(path, flags, *args, **kwargs):
        if str(path).endswith("origin.tracker.csv"):
            raise PermissionError(errno.EACCES, "Permission denied", str(path))
        return real_open(path, flags, *args, **kwargs)

    monkeypatch.setattr(os, "open", refusing_open)
    assert str(_error(folder)) == f"{ORIGIN}: cannot be read (permission denied)"


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="root reads any file")
def test_unreadable_file_and_folder_for_real(folder: Path) -> None:
    (folder / ORIGIN).chmod(0)
    (folder / "links").chmod(0)
    try:
        message = str(_error(folder))
    finally:
        (folder / ORIGIN).chmod(0o644)
        (folder / "links").chmod(0o755)
    assert "links: cannot list the folder (permission denied)" in message


def test_file_name_with_control_characters(folder: Path) -> None:
    (folder / "joints" / "m2_q4_\x1b[31m.tracker.csv").write_text("pose,target,x,y,z\n")
    message = str(_error(folder))
    assert message == (
        "joints/m2_q4_\\x1b[31m.tracker.csv: the name has a control character or undecodable bytes; rename it"
    )


# --------------------------------------------------------------------------------------
# The stage runner prints nothing raw either
# --------------------------------------------------------------------------------------


def test_stage_runner_prints_a_clean_message(tmp_path: Path) -> None:
    code = (
        "from calib.runtime.stage_log import stage\n"
        "@stage('demo')\n"
        "def demo():\n"
        "    raise ValueError('bad \\x1b[2J header \\x07' + 'x' * 5000)\n"
        f"demo(log={str(tmp_path / 'demo.log')!r})\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        timeout=120,
    )
    assert done.returncode == 1
    assert "Traceback" not in done.stderr
    assert done.stderr.startswith("Error in stage demo:\nbad \\x1b[2J header \\x07xxx")
    assert not RAW_CONTROL.search(done.stderr)
    assert len(done.stderr) < messages.LINE_LIMIT + 100
    assert "\x1b" not in (tmp_path / "demo.log").read_text()
