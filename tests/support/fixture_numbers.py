"""The fixture's numbers: identified parameters and ISO 9283 tables, as a JSON snapshot.

A refactor must not change what the workflow computes. ``test_workflow`` compares a fresh run
of ``raw/fixture`` with ``tests/data/fixture_numbers.json`` to 1e-9; after a deliberate change
of the method, regenerate it (with ``raw/fixture`` regenerated and run first)::

    .venv/bin/python -m tests.support.fixture_numbers results/fixture > tests/data/fixture_numbers.json
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from calib.artifact import read_table

SNAPSHOT = Path(__file__).resolve().parents[1] / "data" / "fixture_numbers.json"
#: what a refactor may change: nothing beyond rounding, on the machine that made the snapshot
TOLERANCE = 1e-9
#: another CPU's rounding (BLAS kernels; measured with OPENBLAS_CORETYPE Haswell / Sandybridge /
#: Prescott) moves the identified values by ~4e-10 (mm, deg): compared to this
CROSS_CPU_TOLERANCE = 1e-8
#: ... and their σ by up to ~5e-5 of themselves (finite differences through iterative fits):
#: compared relative to this; the ISO tables do not depend on either
CROSS_CPU_STD = 1e-3
ISO_MODELS = ("nominal", "calibrated")


def snapshot(results: Path) -> dict[str, Any]:
    """``{"parameters": {name: [value, std]}, "iso": {model: {point: {metric: value}}}}``."""
    parameters = read_table(results / "model" / "parameters.parquet")
    out: dict[str, Any] = {
        "parameters": {str(r.parameter): [float(r.identified), float(r.std)] for r in parameters.itertuples()},
        "iso": {},
    }
    for model in ISO_MODELS:
        table = read_table(results / "iso" / f"{model}.parquet")
        numeric = [c for c in table.columns if c not in ("model", "point") and np.issubdtype(table[c].dtype, np.number)]
        out["iso"][model] = {str(r["point"]): {c: float(r[c]) for c in numeric} for _, r in table.iterrows()}
    return out


def differences(
    got: dict[str, Any],
    want: dict[str, Any],
    tolerance: float = TOLERANCE,
    parameters: float | None = None,
    std_relative: float | None = None,
) -> list[str]:
    """Every number of ``want`` that ``got`` lacks or differs from by more than ``tolerance``
    (``parameters`` instead, if given, for the identified values; ``std_relative`` times the
    value, if given, for their σ)."""
    problems: list[str] = []

    def walk(g: Any, w: Any, where: str) -> None:
        if isinstance(w, dict):
            if not isinstance(g, dict) or set(g) != set(w):
                problems.append(f"{where}: keys {sorted(g) if isinstance(g, dict) else g!r} != {sorted(w)}")
                return
            for k in w:
                walk(g[k], w[k], f"{where}/{k}")
        elif isinstance(w, list):
            for i, (a, b) in enumerate(zip(g, w, strict=True)):
                walk(a, b, f"{where}[{i}]")
        elif not (np.isnan(w) and np.isnan(g)) and not abs(g - w) <= limit(where, w):
            problems.append(f"{where}: {g!r} != {w!r}")

    def limit(where: str, w: float) -> float:
        if where.startswith("/parameters/"):
            if where.endswith("[1]") and std_relative is not None:
                return std_relative * abs(w)
            if where.endswith("[0]") and parameters is not None:
                return parameters
        return tolerance

    walk(got, want, "")
    return problems


if __name__ == "__main__":
    json.dump(snapshot(Path(sys.argv[1])), sys.stdout, indent=1, sort_keys=True)
    sys.stdout.write("\n")
