"""A rule's settings as an input file, so that a change to them re-runs its jobs by mtime.

Snakemake re-runs a job whose ``params`` changed (its ``params`` rerun trigger), but to compare
them it imports pandas in the main process (``persistence._serialize_param_pandas``), which
costs ~0.5 s of every run, a no-op included (issue 16: a no-op ≤ 1.5 s). The workflow's
profiles therefore leave ``params`` out of ``rerun-triggers``, and every rule with settings
(its stage's code version, the campaign's and the workflow's settings it reads) takes them
twice: as ``params`` for its script, and as a small JSON file of the same values, written when
the job is planned and rewritten only when they change (:class:`Settings`). A job whose
settings changed then has an input newer than its outputs, which Snakemake's ``mtime`` trigger
sees; one whose settings did not keeps its file's old time. The files live in the runtime's
own folder (``.snakemake/medrue/settings/<rule>/<wildcards>.json``), not among the results.

A run without the profile keeps Snakemake's own ``params`` trigger as well; both agree.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

__all__ = ["SETTINGS_ROOT", "Settings", "write_settings"]

#: where the settings files live, relative to the working directory
SETTINGS_ROOT = Path(".snakemake", "medrue", "settings")


def _text(values: Mapping[str, Any]) -> str:
    # repr for what JSON cannot hold (tuples become lists, as Snakemake's own comparison of
    # params does not care either), keys sorted: equal settings, equal text
    return json.dumps(values, sort_keys=True, default=repr, indent=1) + "\n"


def write_settings(path: Path, values: Mapping[str, Any]) -> Path:
    """Write ``values`` to ``path`` as JSON, unless it already holds exactly them (its time then
    stays); atomically, so that a reader never sees half a file. Returns ``path``.

    >>> import tempfile
    >>> p = Path(tempfile.mkdtemp()) / "axes" / "c" / "joints" / "m1_q2.json"
    >>> t0 = write_settings(p, {"code": "ab12", "max_fit_rms": 0.3}).stat().st_mtime_ns
    >>> write_settings(p, {"max_fit_rms": 0.3, "code": "ab12"}).stat().st_mtime_ns == t0
    True
    >>> json.loads(p.read_text())["max_fit_rms"]
    0.3
    """
    text = _text(values)
    try:
        if path.read_text(encoding="utf-8") == text:
            return path
    except (FileNotFoundError, UnicodeDecodeError):
        pass
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)
    return path


class Settings:
    """One rule's settings: ``values`` (name -> a value, or a function of the job's wildcards,
    as Snakemake's ``params`` take them) for ``params: **s.params``, and :meth:`file`, the
    input function of the file that holds them for the job.

    >>> import tempfile
    >>> from types import SimpleNamespace
    >>> s = Settings("axes", code="ab12", nests=lambda w: {"m1": w.c}, root=Path(tempfile.mkdtemp()))
    >>> w = SimpleNamespace(c="fixture", key="joints/m1_q2", items=lambda: [("c", "fixture"), ("key", "joints/m1_q2")])
    >>> Path(s.file(w)).relative_to(s.root).as_posix()
    'axes/fixture/joints/m1_q2.json'
    >>> json.loads(Path(s.file(w)).read_text())
    {'code': 'ab12', 'nests': {'m1': 'fixture'}}
    """

    def __init__(self, rule: str, root: Path = SETTINGS_ROOT, **values: Any) -> None:
        self.rule = rule
        self.root = Path(root)
        self.params: dict[str, Any] = values

    def values(self, wildcards: Any) -> dict[str, Any]:
        """The settings of the job with ``wildcards``, every function applied."""
        return {k: (v(wildcards) if callable(v) else v) for k, v in self.params.items()}

    def path(self, wildcards: Any) -> Path:
        """``<root>/<rule>/<wildcard values, in order>.json`` (``<rule>.json`` without any)."""
        parts = [str(v) for _, v in wildcards.items()]
        return (
            self.root / self.rule / Path(*parts[:-1], f"{parts[-1]}.json") if parts else self.root / f"{self.rule}.json"
        )

    def file(self, wildcards: Any) -> str:
        """The input function: the job's settings file, written if they changed."""
        return str(write_settings(self.path(wildcards), self.values(wildcards)))

    def __repr__(self) -> str:
        return f"Settings({self.rule!r}, {', '.join(self.params)})"
