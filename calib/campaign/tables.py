"""Reading the CSV files of a campaign (tracker exports, controller logs) within their limits.

A file is streamed line by line: its size, its number of lines and the length of each line
are checked before the content they guard is read (:data:`MAX_DATA_BYTES`,
:data:`MAX_LINES`, :data:`MAX_LINE_CHARS`), and a data line must be UTF-8 text without
control characters. :func:`_read_rows` gives header and data rows with their physical line
numbers, :func:`_check_header` the header's problems (with a hint when the file was written
with another delimiter), :class:`_Columns` typed columns with a problem per bad cell.
"""

from __future__ import annotations

import csv
import datetime as dt
import io
import math
import re
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from calib.campaign.errors import CampaignError, _Problems, _reason
from calib.campaign.layout import CONFIG_FILE
from calib.messages import excerpt
from calib.messages import quote as _q
from calib.model import FileProblem, open_input

# A tracker export must never be misread: Python's float() also takes "1_0", "nan", "inf",
# so numbers are matched strictly first.
_NUMBER = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?")
_INTEGER = re.compile(r"[+-]?\d+")
_INT64_MIN, _INT64_MAX = int(np.iinfo(np.int64).min), int(np.iinfo(np.int64).max)
#: Field delimiters that exports commonly use; a header split on the wrong one gets a hint.
_USUAL_DELIMITERS = (";", ",", "\t")

#: Largest tracker export or controller log read, in bytes (the fixture's largest is 50 KB).
MAX_DATA_BYTES = 200_000_000
#: Longest line of a CSV file, in characters (a data row is under 200).
MAX_LINE_CHARS = 10_000
#: Most physical lines of a CSV file (header, comments and data rows together).
MAX_LINES = 2_000_000


@dataclass
class _Rows:
    """The data rows of one CSV file: header names and ``(physical line, fields)``.

    ``header_text`` and ``first_row_text`` are the raw header and first data line, kept to
    recognise a file written with another delimiter than the one it was read with.
    """

    name: str
    header: list[str]
    header_line: int
    header_text: str = ""
    rows: list[tuple[int, list[str]]] = field(default_factory=list)
    first_row_text: str = ""


# In a data line (not a comment): C0 controls but the tab, DEL, and C1 controls; CR and LF
# are line ends. Such a character means a binary file or terminal escape codes, never data.
_CONTROL = re.compile("[\x00-\x08\x0b-\x1f\x7f-\x9f]")
_UNDECODED = re.compile("[\udc80-\udcff]")  # bytes that are not UTF-8 (surrogateescape)
_CHUNK = 1 << 20


def _open_data(path: Path, name: str) -> io.BufferedReader:
    """The file opened for reading, after the checks of calib.model.open_input (no symlink)."""
    try:
        return open_input(path, MAX_DATA_BYTES, follow_symlinks=False)
    except FileProblem as exc:
        problem = f"missing file ({path})" if exc.problem == "not found" else exc.problem
        if problem.startswith("is ") and "more than the limit" in problem:
            problem += " for a data file (split the session into repeat sessions, e.g. joints/m2_q4_b)"
        raise CampaignError(f"{name}: {problem}", file=name) from None


def _count_lines(f: io.BufferedReader) -> int:
    """Physical lines of the file (LF, CRLF or CR ends), counted on the bytes, then rewound."""
    lf = cr = 0
    last = b""
    while chunk := f.read(_CHUNK):
        lf += chunk.count(b"\n")
        cr += chunk.count(b"\r")
        last = chunk[-1:]
    f.seek(0)
    return max(lf, cr) + (1 if last not in (b"", b"\n", b"\r") else 0)


def _text_lines(path: Path, name: str) -> Iterable[tuple[int, str]]:
    """``(physical line, text)`` of a data file, streamed, within the limits of the module.

    Comment lines (``#``) may hold any bytes and are returned as they are; any other line
    must be UTF-8 without control characters. The first line that breaks a limit or a rule
    ends the reading with a CampaignError naming the line: a binary file or a file of the
    wrong kind has one on nearly every line, and one is enough to say so.
    """
    with _open_data(path, name) as raw:
        try:
            lines = _count_lines(raw)
            if lines > MAX_LINES:
                raise CampaignError(
                    f"{name}: {lines:,} lines, more than the limit of {MAX_LINES:,} for a data file "
                    "(split the session into repeat sessions, e.g. joints/m2_q4_b)",
                    file=name,
                )
            text = io.TextIOWrapper(raw, encoding="utf-8-sig", errors="surrogateescape", newline=None)
            number = 0
            while line := text.readline(MAX_LINE_CHARS + 2):
                number += 1
                line = line[:-1] if line.endswith("\n") else line
                if len(line) > MAX_LINE_CHARS:
                    raise CampaignError(
                        f"{name} line {number}: longer than {MAX_LINE_CHARS:,} characters "
                        "(not a tracker export or controller log?)",
                        file=name,
                        line=number,
                    )
                if line.lstrip().startswith("#"):
                    yield number, line
                    continue
                undecoded = _UNDECODED.search(line)
                if undecoded:
                    byte = ord(undecoded.group()) - 0xDC00
                    raise CampaignError(
                        f"{name} line {number}: not UTF-8 text (byte 0x{byte:02x}); save the file "
                        "as UTF-8 (only comment lines may use another encoding)",
                        file=name,
                        line=number,
                    )
                control = _CONTROL.search(line)
                if control:
                    raise CampaignError(
                        f"{name} line {number}: control character {_q(control.group())}: not a "
                        "plain-text CSV file (a binary file, or terminal escape codes?)",
                        file=name,
                        line=number,
                    )
                yield number, line
        except OSError as exc:
            raise CampaignError(f"{name}: cannot be read ({_reason(exc)})", file=name) from None


def _read_rows(path: Path, name: str, delimiter: str) -> _Rows:
    """Split a CSV file into header and data rows, keeping physical 1-based line numbers."""
    table: _Rows | None = None
    for number, line in _text_lines(path, name):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        try:
            fields = _split(line, delimiter)
        except csv.Error as exc:
            raise CampaignError(
                f"{name} line {number}: cannot be split into fields ({exc})", file=name, line=number
            ) from None
        if table is None:
            table = _Rows(name, [f.lower() for f in fields], number, line)
        else:
            if not table.rows:
                table.first_row_text = line
            table.rows.append((number, fields))
    if table is None:
        raise CampaignError(f"{name}: empty file (no header row)", file=name)
    if not table.rows:
        raise CampaignError(
            f"{name} line {table.header_line}: empty file (header but no data rows)", file=name, line=table.header_line
        )
    return table


def _split(line: str, delimiter: str) -> list[str]:
    return [f.strip() for f in next(csv.reader([line], delimiter=delimiter))]


def _yaml_char(char: str) -> str:
    """``char`` as a YAML flow scalar that reads back as itself (a tab needs double quotes)."""
    return '"\\t"' if char == "\t" else f"'{char}'"


def _other_delimiter(table: _Rows, required: tuple[str, ...], delimiter: str) -> str | None:
    """The usual delimiter other than ``delimiter`` that splits the header into ``required``."""
    for other in _USUAL_DELIMITERS:
        if other != delimiter and other in table.header_text:
            header = [f.lower() for f in _split(table.header_text, other)]
            if all(c in header for c in required):
                return other
    return None


def _delimiter_hint(table: _Rows, found: str, tracker: bool) -> str:
    """What to change when the file is ``found``-delimited (tracker export or controller log)."""
    what = "tab" if found == "\t" else repr(found)
    if not tracker:
        return f"looks like {what}-delimited: controller logs use ',' between fields and '.' as decimal mark"
    # The decimal mark cannot be the delimiter; otherwise a decimal comma in the data says ','.
    sample = _split(table.first_row_text, found) if table.first_row_text else []
    comma = found != "," and any(re.fullmatch(r"[+-]?\d*,\d+(?:[eE][+-]?\d+)?", f) for f in sample)
    decimal = "," if comma else "."
    return (
        f"looks like {what}-delimited: set tracker_export: "
        f"{{delimiter: {_yaml_char(found)}, decimal: {_yaml_char(decimal)}}} in {CONFIG_FILE}"
    )


def _check_header(
    table: _Rows,
    required: Iterable[str],
    optional: Iterable[str],
    problems: _Problems,
    *,
    delimiter: str = ",",
    tracker: bool = True,
) -> None:
    required, optional = tuple(required), tuple(optional)
    header, line = table.header, table.header_line
    missing = [c for c in required if c not in header]
    if missing:
        found = _other_delimiter(table, required, delimiter)
        if found is not None:
            # The whole header is one or a few unknown "columns": only the hint helps.
            word = "column" if len(missing) == 1 else "columns"
            problems.add(
                table.name,
                line,
                f"missing {word} {', '.join(map(_q, missing))} "
                f"(header: {excerpt(', '.join(header))}): "
                f"{_delimiter_hint(table, found, tracker)}",
            )
            problems.raise_if_any()
    repeated = sorted({c for c in header if header.count(c) > 1})
    if repeated:
        problems.add(table.name, line, f"column {', '.join(map(_q, repeated))} appears more than once")
    if missing:
        word = "column" if len(missing) == 1 else "columns"
        problems.add(
            table.name, line, f"missing {word} {', '.join(map(_q, missing))} (header: {excerpt(', '.join(header))})"
        )
    unknown = [c for c in header if c not in required and c not in optional]
    if unknown:
        word = "column" if len(unknown) == 1 else "columns"
        problems.add(
            table.name,
            line,
            f"unknown {word} {', '.join(map(_q, unknown))} (expected {', '.join(required + optional)})",
        )
    problems.raise_if_any()


def _number_text(text: str, decimal: str) -> str | None:
    """``text`` with ``.`` as decimal mark if it is written as a plain number, else None."""
    other = "," if decimal == "." else "."
    if other in text:  # a thousands separator or the wrong export setting: refuse, don't guess
        return None
    text = text.replace(decimal, ".")
    return text if _NUMBER.fullmatch(text) else None


def _parse_float(text: str, decimal: str) -> float | None:
    """The finite number in ``text`` with decimal mark ``decimal``, None if it is not one.

    Text that is written as a number but overflows a float (``1e999``) is not one either.
    """
    number = _number_text(text, decimal)
    if number is None:
        return None
    value = float(number)
    return value if math.isfinite(value) else None


class _Columns:
    """Typed column values of a :class:`_Rows`, collecting a problem per bad cell."""

    def __init__(self, table: _Rows, problems: _Problems, decimal: str = ".", hint: str = "") -> None:
        self.table, self.problems, self.decimal = table, problems, decimal
        self.index = {c: i for i, c in enumerate(table.header)}
        self.lines = [line for line, _ in table.rows]
        self.good = [True] * len(table.rows)
        for k, (_, fields) in enumerate(table.rows):
            if len(fields) != len(table.header):
                count = f"{len(fields)} fields, the header on line {table.header_line} has {len(table.header)}"
                self._bad(k, f"{count} ({hint})" if hint else count)

    def _bad(self, k: int, text: str) -> None:
        if self.good[k]:  # one problem per row is enough to find it
            self.problems.add(self.table.name, self.lines[k], text)
        self.good[k] = False

    def _cells(self, column: str) -> Iterable[tuple[int, str]]:
        i = self.index[column]
        for k, (_, fields) in enumerate(self.table.rows):
            if self.good[k]:
                yield k, fields[i]

    def floats(self, column: str, *, optional: bool = False, minimum: float | None = None) -> np.ndarray:
        out = np.full(len(self.table.rows), np.nan)
        if column not in self.index:
            return out
        for k, text in self._cells(column):
            if text == "" and optional:
                continue
            number = _number_text(text, self.decimal)
            value = None if number is None else float(number)
            if value is None:
                self._bad(
                    k, f"column {_q(column)}: not a number: {_q(text)}" if text else f"column {_q(column)} is empty"
                )
            elif not math.isfinite(value):  # 1e999 overflows to inf
                self._bad(k, f"column {_q(column)}: not a finite number: {_q(text)}")
            elif minimum is not None and value < minimum:
                self._bad(k, f"column {_q(column)}: must be ≥ {minimum:g}, got {_q(text)}")
            else:
                out[k] = value
        return out

    def ints(
        self,
        column: str,
        *,
        minimum: int | None = None,
        blank: np.ndarray | None = None,
        blank_value: int = 0,
        empty_hint: str = "",
    ) -> np.ndarray:
        """Integer cells; rows where ``blank`` is True are empty by design and get ``blank_value``.

        ``empty_hint`` says, in the problem of any other empty cell, why it may not be empty.
        """
        out = np.zeros(len(self.table.rows), dtype=np.int64)
        for k, text in self._cells(column):
            if blank is not None and blank[k]:
                out[k] = blank_value
            elif not text:
                self._bad(k, f"column {_q(column)} is empty" + (f" ({empty_hint})" if empty_hint else ""))
            elif not _INTEGER.fullmatch(text):
                self._bad(k, f"column {_q(column)}: not an integer: {_q(text)}")
            elif not _INT64_MIN <= int(text) <= _INT64_MAX:  # would not fit the int64 column
                self._bad(k, f"column {_q(column)}: integer too large: {_q(text)}")
            elif minimum is not None and int(text) < minimum:
                self._bad(k, f"column {_q(column)}: must be ≥ {minimum}, got {_q(text)}")
            else:
                out[k] = int(text)
        return out

    def strings(self, column: str, *, pattern: re.Pattern | None = None, what: str = "") -> list[str]:
        out = [""] * len(self.table.rows)
        if column not in self.index:
            return out
        for k, text in self._cells(column):
            if pattern is not None and not pattern.fullmatch(text):
                self._bad(
                    k, f"column {_q(column)}: {_q(text)} is not {what}" if text else f"column {_q(column)} is empty"
                )
            else:
                out[k] = text
        return out

    def times(self, column: str) -> list[str]:
        out = self.strings(column)
        given = [k for k, text in enumerate(out) if text and self.good[k]]
        bad = []
        for k in given:
            try:
                dt.datetime.fromisoformat(out[k])
            except ValueError:
                bad.append(k)
        if len(bad) > 1 and len(bad) == len(given):
            # a whole column in another format (the tracker software's locale): one problem, not one a line
            self._bad(
                bad[0],
                f"column {_q(column)}: none of its {len(bad)} values is an ISO 8601 time (this line's: "
                f"{_q(out[bad[0]])}); export them as ISO 8601 (2026-11-03T08:00:00), or leave the optional column out",
            )
            for k in bad[1:]:
                self.good[k] = False
            return out
        for k in bad:
            self._bad(k, f"column {_q(column)}: not an ISO 8601 time: {_q(out[k])}")
        return out

    def keep(self) -> np.ndarray:
        """Indices of the rows without any problem."""
        return np.flatnonzero(self.good)
