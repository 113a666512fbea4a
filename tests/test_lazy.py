"""The packages' lazily imported names (calib.lazy): each name's module, as the lazy table says
it, is where the package's ``if TYPE_CHECKING:`` imports (which mypy and the code hash read)
say it is, and importing one module of the package does not import the rest."""

from __future__ import annotations

import ast
import importlib
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: package -> its lazy table's name
PACKAGES = {"calib.fit": "_WHERE", "calib.identify": "_WHERE"}


def _type_checking_imports(package: str) -> dict[str, str]:
    tree = ast.parse((ROOT / package.replace(".", "/") / "__init__.py").read_text(encoding="utf-8"))
    out = {}
    for stmt in tree.body:
        if isinstance(stmt, ast.If) and ast.unparse(stmt.test) == "TYPE_CHECKING":
            for inner in stmt.body:
                assert isinstance(inner, ast.ImportFrom) and inner.module is not None
                out |= {alias.name: inner.module for alias in inner.names}
    return out


@pytest.mark.parametrize(("package", "table"), PACKAGES.items())
def test_the_lazy_table_and_the_type_checking_imports_agree(package: str, table: str) -> None:
    module = importlib.import_module(package)
    where = getattr(module, table)
    assert where == _type_checking_imports(package)
    assert sorted(where) == sorted(module.__all__)
    for name, source in where.items():
        assert getattr(module, name) is getattr(importlib.import_module(source), name)


def test_one_module_of_calib_identify_does_not_import_the_rest() -> None:
    code = (
        "import sys, calib.identify.stations; "
        "print(' '.join(m for m in ('calib.identify.endeffector', 'calib.identify.axes', 'scipy.optimize') "
        "if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
