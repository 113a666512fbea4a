"""Things made once per pytest session and shared by every test that only reads them.

pytest-xdist runs the tests in worker processes; a session fixture is made once per worker.
What is expensive to make (a finished workflow run, a simulated and identified campaign) is
made here once for the whole session instead: in a folder that all workers see (the parent of
their temporary folders), under a file lock, by whichever worker needs it first; the others
wait for it and then read it.
"""

from __future__ import annotations

import contextlib
import copyreg
import fcntl
import os
import pickle
import shutil
import types
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TypeVar

import pytest

T = TypeVar("T")


def _mappingproxy(mapping: dict) -> types.MappingProxyType:
    return types.MappingProxyType(mapping)


# calib's frozen objects (a Model's values) hold read-only mappings, which pickle cannot take
# as they are: stored as the dict they show
copyreg.pickle(types.MappingProxyType, lambda proxy: (_mappingproxy, (dict(proxy),)))


def shared_root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The folder every worker of this session sees (its own temporary folder without xdist)."""
    base = tmp_path_factory.getbasetemp()
    root = (base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base) / "shared"
    root.mkdir(exist_ok=True)
    return root


@contextlib.contextmanager
def locked(path: Path, blocking: bool = True) -> Iterator[bool]:
    """An exclusive lock on ``path`` (made if missing) for the ``with`` block.

    Yields whether it was taken: always True when ``blocking``, else False if another
    process holds it.
    """
    with open(path, "a") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | (0 if blocking else fcntl.LOCK_NB))
        except BlockingIOError:
            yield False
            return
        try:
            yield True
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def folder_once(root: Path, name: str, make: Callable[[Path], None]) -> Path:
    """``root/name``, made by ``make(folder)`` exactly once per session, by whichever caller comes first.

    ``make`` writes into a scratch folder that becomes ``root/name`` only when it returns, so
    a failed ``make`` leaves nothing that looks finished (the next caller tries again).
    """
    done = root / name
    with locked(root / f".{name}.lock"):
        if not done.is_dir():
            scratch = root / f".{name}.making"
            shutil.rmtree(scratch, ignore_errors=True)
            make(scratch)
            scratch.rename(done)
    return done


def _pickle_path(root: Path, name: str) -> Path:
    return root / f"{name}.pickle"


def _compute_and_store(root: Path, name: str, compute: Callable[[], T]) -> T:
    value = compute()
    path = _pickle_path(root, name)
    scratch = path.with_suffix(".making")
    scratch.write_bytes(pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL))
    scratch.rename(path)
    return value


def value_once(root: Path, name: str, compute: Callable[[], T]) -> T:
    """``compute()``, computed once per session (pickled under ``root``) and read back elsewhere."""
    path = _pickle_path(root, name)
    with locked(root / f".{name}.lock"):
        if path.is_file():
            return pickle.loads(path.read_bytes())
        return _compute_and_store(root, name, compute)


def values_once(root: Path, items: dict[str, Callable[[], T]]) -> dict[str, T]:
    """:func:`value_once` of many items, the workers sharing the work.

    A worker first computes the items no one else is computing (their locks free), then waits
    for the rest: two workers that need the same twenty campaigns each make about ten.
    """
    out: dict[str, T] = {}
    while len(out) < len(items):
        waiting = False
        for name, compute in items.items():
            if name in out:
                continue
            with locked(root / f".{name}.lock", blocking=waiting) as taken:
                if not taken:
                    continue
                path = _pickle_path(root, name)
                out[name] = (
                    pickle.loads(path.read_bytes()) if path.is_file() else _compute_and_store(root, name, compute)
                )
        waiting = True
    return {name: out[name] for name in items}
