"""Layers only point down (docs/ARCHITECTURE.md, "Layers"): every import of a calib module,
anywhere in a file (inside functions too), is of its own layer or one below."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from tests.support.paths import ROOT

#: docs/ARCHITECTURE.md's layers, lowest first
LAYERS = (
    ("calib", "calib.files", "calib.messages", "calib.list_columns", "calib.table_schema", "calib.workflow_files",
     "calib.rotations", "calib.params"),
    ("calib.fit",),
    ("calib.model", "calib.error_maps", "calib.kinematics", "calib.backlash", "calib.settings", "calib.limits"),
    ("calib.campaign", "calib.conditions"),
    ("calib.identify", "calib.iso", "calib.uncertainty", "calib.history", "calib.plan"),
    ("calib.store", "calib.artifact", "calib.schemas", "calib.schema_declarations", "calib.simulate",
     "calib.plan.predict", "calib.plan.make", "calib.plan.sheets"),
    ("calib.stages", "calib.runtime"),
    ("calib.report",),
)  # fmt: skip


def layer(module: str) -> int | None:
    """The layer of ``module``: that of the longest name of :data:`LAYERS` it is or is inside."""
    found = [(len(name), i) for i, names in enumerate(LAYERS) for name in names if module == name or
             module.startswith(name + ".")]  # fmt: skip
    return max(found)[1] if found else None


def modules() -> dict[str, Path]:
    calib = ROOT / "calib"
    files = (f for f in sorted(calib.rglob("*.py")) if "_workflow_files" not in f.parts)
    return {".".join(f.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__"): f for f in files}


def imported(path: Path) -> list[tuple[int, str]]:
    """``(line, module)`` of every calib import in ``path``."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module and node.module.startswith("calib"):
            names = [f"calib.{a.name}" for a in node.names] if node.module == "calib" else [node.module]
            out += [(node.lineno, n) for n in names]
        elif isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names if a.name.split(".")[0] == "calib"]
    return out


def test_every_module_has_a_layer() -> None:
    assert [m for m in modules() if layer(m) is None] == []


@pytest.mark.parametrize(("module", "path"), sorted(modules().items()))
def test_imports_point_down(module: str, path: Path) -> None:
    mine = layer(module)
    assert mine is not None
    up = [f"line {line}: {name}" for line, name in imported(path) if (layer(name) or 0) > mine]
    assert up == [], f"{module} (layer {mine}) imports from above"


@pytest.mark.parametrize(
    ("module", "expected"),
    [("calib.report.sections.iso", 7), ("calib.identify.steps", 4), ("calib.store.paths", 5), ("calib", 0)],
)
def test_layer_by_hand(module: str, expected: int) -> None:
    assert layer(module) == expected


def test_an_import_inside_a_function_counts(tmp_path: Path) -> None:
    path = tmp_path / "m.py"
    path.write_text("def f():\n    from calib.report.html import write_report\n    import calib.runtime.cli\n")
    assert imported(path) == [(2, "calib.report.html"), (3, "calib.runtime.cli")]
    assert [layer(name) for _, name in imported(path)] == [7, 6]


def test_no_test_imports_another_test_file() -> None:
    # what two test files share lives in tests/support
    tests = sorted((ROOT / "tests").glob("test_*.py"))
    found = [
        f"{t.name} line {line}" for t in tests for line, name in _test_imports(t) if name.startswith("tests.test_")
    ]
    assert found == []


def _test_imports(path: Path) -> list[tuple[int, str]]:
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module:
            out.append((node.lineno, node.module))
        elif isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
    return out
