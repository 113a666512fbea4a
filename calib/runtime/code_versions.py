"""Each stage's code version (:func:`calib.runtime.codehash.code_version`), kept between runs.

Hashing every stage parses calib's modules (~0.5 s), which every Snakemake start would pay.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import calib
from calib.files import atomic_path
from calib.runtime.codehash import code_version, package_data, source_files

__all__ = ["cached_code_versions"]


def _stat(path: Path) -> list[int] | None:
    try:
        st = path.stat()
    except OSError:
        return None
    return [st.st_mode, st.st_size, st.st_mtime_ns, st.st_ino]


def _tree_stats(root: Path, extra: Sequence[Path]) -> list:
    """The stat of every file below ``root`` (sources and data) and of each of ``extra``."""
    files = sorted(p for p in root.rglob("*") if p.is_file() and "__pycache__" not in p.parts)
    return [[str(p), _stat(p)] for p in [*files, *extra]]


def cached_code_versions(scripts: Sequence[Path], cache: Path, root: Path | None = None) -> dict[str, str]:
    """:func:`code_version` of each of ``scripts``, by its path, kept in the JSON file ``cache``.

    Hashing every stage parses calib's modules (~0.5 s), which every Snakemake start paid, dry
    runs and no-op runs included. The hashes depend only on the files below the package folder
    (sources and data) and on the scripts, so they are kept with the stat (kind, size, mtime,
    inode) of each of those files and of the data files outside it, and computed afresh when
    any of them changed. A cache that cannot be read or written is not an error: the hashes
    are then computed, the same.

    Examples
    --------
    >>> import tempfile
    >>> script = Path(__file__).parents[2] / "workflow" / "scripts" / "lengths.py"
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     cached = cached_code_versions([script], Path(tmp) / "code.json")
    >>> cached[str(script)] == code_version(script)
    True
    """
    if root is None:
        root = Path(calib.__file__).resolve().parent
    scripts = [Path(s) for s in scripts]
    data = package_data(root)
    outside = sorted(
        {f for paths in data.values() for p in paths for _, f in source_files(Path(p)) if root not in f.parents}
    )
    key = {"version": 1, "files": _tree_stats(root, [*outside, *scripts])}
    try:
        record = json.loads(cache.read_text(encoding="utf-8"))
        if record["key"] == key and all(str(s) in record["versions"] for s in scripts):
            return {str(s): record["versions"][str(s)] for s in scripts}
    except (OSError, ValueError, KeyError, TypeError):
        pass  # no cache yet, or another layout: compute
    versions = {str(s): code_version(s, root, data) for s in scripts}
    try:
        cache.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(cache) as tmp:
            tmp.write_text(json.dumps({"key": key, "versions": versions}), encoding="utf-8")
    except OSError:
        pass  # a read-only project: no cache, the same hashes
    return versions
