"""Writing the workflow's files atomically, and naming and hashing them (no pandas, no pyarrow).

The one writer of every file the workflow writes (artifacts, model files, controller programs,
the report, the recording): :func:`atomic_path`. Light on purpose: the workflow imports it when
it reads its rules, where pandas and pyarrow would cost a third of a second at every start.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import re
import secrets
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

__all__ = ["ArtifactError", "StrPath", "atomic_path", "atomic_write", "file_sha256", "input_name", "write_text"]

#: anything open() takes as a file name
StrPath = str | os.PathLike[str]
_CHUNK = 1 << 20


class ArtifactError(ValueError):
    """An artifact that cannot be written or read as specified."""


def file_sha256(path: StrPath) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(_CHUNK), b""):
            h.update(block)
    return h.hexdigest()


def input_name(path: StrPath) -> str:
    """How a file is named in ``inputs``: relative to the working directory (the project
    root when the workflow runs) if it is below it, else its absolute path; always ``/``."""
    absolute = Path(os.path.abspath(path))
    cwd = Path.cwd()
    return absolute.relative_to(cwd).as_posix() if absolute.is_relative_to(cwd) else absolute.as_posix()


@contextlib.contextmanager
def atomic_path(path: StrPath, suffix: str | None = None) -> Iterator[Path]:
    """A temporary path beside ``path`` to write to; renamed onto ``path`` if the block succeeds.

    The one way every file of the workflow is written (artifacts, model files, the controller
    program, the report and the recording). The temporary file is hidden, in the same folder
    (so ``os.replace`` is a rename on one file system) and ends in ``suffix`` (default: the
    path's own), so that tools which look at it (Rerun's ``.rrd``) still recognise it. It is
    synced before the rename, and removed if the block raises: a failed write leaves no
    partial file, and any earlier file untouched. The folder is created if needed.

    Raises
    ------
    ArtifactError
        If the block wrote nothing to the path.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    end = path.suffix if suffix is None else suffix
    tmp = path.with_name(f".{path.stem}.tmp{os.getpid()}-{secrets.token_hex(4)}{end}")
    try:
        yield tmp
        if not tmp.is_file():
            raise ArtifactError(f"{path}: the writer produced no file")
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


#: the temporary files of :func:`atomic_path`: ``.<stem>.tmp<pid>-<8 hex digits><suffix>``
TEMPORARY = re.compile(r"^\..+\.tmp(?P<pid>\d+)-[0-9a-f]{8}(\.[^.]+)?$")


def leftover(path: StrPath) -> bool:
    """Whether ``path`` is a temporary file of :func:`atomic_path` whose writer is gone (killed
    before its rename: ``kill -9``, a lost node): never current, safe to remove.

    >>> leftover("results/c/.world.tmp999999999-0a1b2c3d.parquet"), leftover("results/c/world.parquet")
    (True, False)
    """
    match = TEMPORARY.match(Path(path).name)
    if match is None:
        return False
    try:
        os.kill(int(match["pid"]), 0)
    except ProcessLookupError:
        return True
    except (PermissionError, OverflowError):
        return False
    return False


def atomic_write(path: StrPath, write: Callable[[Path], Any]) -> Path:
    """Let ``write(tmp)`` produce ``path`` through :func:`atomic_path`; returns ``path``."""
    with atomic_path(path) as tmp:
        write(tmp)
    return Path(path)


def write_text(text: str, path: StrPath) -> Path:
    """Write a text file (model YAML, controller program CSV) atomically, UTF-8."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)
