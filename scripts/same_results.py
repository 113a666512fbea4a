"""Exit non-zero unless two results/<campaign>/ folders hold the same numbers.

    python scripts/same_results.py RESULTS_A RESULTS_B

Compares every Parquet artifact the two folders share (their tables, not their provenance,
which names the time and the paths), and the calibrated model and ISO program after their
comment header. Used by scripts/install_check.sh: a run of the installed package must give
the checkout's numbers exactly.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pyarrow.parquet as pq

TEXT = ("model/calibrated.yaml", "model/iso_program_calibrated.csv")


def _body(path: Path) -> list[str]:
    return [line for line in path.read_text().splitlines() if not line.startswith("#")]


def differences(a: Path, b: Path) -> list[str]:
    """What differs between the results folders ``a`` and ``b`` (empty: the same numbers)."""
    names_a = {p.relative_to(a) for p in a.rglob("*.parquet")}
    names_b = {p.relative_to(b) for p in b.rglob("*.parquet")}
    out = [f"{n}: only in {a}" for n in sorted(names_a - names_b)]
    out += [f"{n}: only in {b}" for n in sorted(names_b - names_a)]
    for name in sorted(names_a & names_b):
        ta = pq.read_table(a / name).replace_schema_metadata(None)
        tb = pq.read_table(b / name).replace_schema_metadata(None)
        if not ta.equals(tb) and not ta.to_pandas().equals(tb.to_pandas()):
            out.append(f"{name}: the tables differ")
    for name in TEXT:
        if (a / name).is_file() != (b / name).is_file():
            out.append(f"{name}: in one folder only")
        elif (a / name).is_file() and _body(a / name) != _body(b / name):
            out.append(f"{name}: differs (after the comment header)")
    if not names_a:
        out.append(f"{a}: no artifacts")
    return out


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print("usage: python scripts/same_results.py RESULTS_A RESULTS_B", file=sys.stderr)
        return 2
    found = differences(Path(argv[0]), Path(argv[1]))
    for line in found:
        print(f"error: {line}", file=sys.stderr)
    return 1 if found else 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
