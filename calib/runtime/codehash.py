"""The code a workflow stage uses, and one hash of it: the stage's code version.

Every rule of the workflow has ``params: code=<hash>`` (``stage_code(rule)`` in
``workflow/rules/common.smk``): Snakemake re-runs a job whose params changed, so editing the
code a stage uses re-runs that stage, and editing any other code does not.

Which code a stage uses is found statically, with :mod:`ast`, from its script
(``workflow/scripts/<rule>.py``), without importing anything:

* the unit is a top-level name of a module. ``from calib.x import f``, or ``import calib.x as
  x`` and then ``x.f``, reaches the name ``f`` of module ``calib.x``; a name that a module
  binds by an import is followed to where it is defined, so a package's ``__init__.py`` that
  re-exports ``f`` from one submodule does not bring in its other submodules;
* a reached function, class or assignment reaches every top-level name it uses and the
  targets of the imports inside it. An import inside a function counts only if the function
  is reached: :mod:`calib.stages` imports each stage's code inside that stage's function;
* importing a module runs its other top-level statements, and those of every package above
  it (``import calib.a.b`` runs ``calib/a/__init__.py``): they are reached with it, but not
  the names those ``__init__.py`` files import;
* annotations and ``if TYPE_CHECKING:`` blocks do not run and are not followed; modules
  outside the package (numpy, …) are not followed either. Except in a module that loads some
  of its names lazily (a module-level ``__getattr__``, :pep:`562`): there the imports under
  ``if TYPE_CHECKING:`` say where each such name is defined, and are followed as re-exports;
* absolute (``calib.x.y``) and relative (``from .y import z``) imports are both resolved;
  an attribute of a module that is not one of its top-level names (set by ``setattr`` or
  ``globals()``) counts the whole module.

The hash covers the script and the data files a reached module reads (:func:`package_data`:
the report's templates, the campaign schema) whole, and of each module reached its
module-level statements (the docstring, the text after the last statement) and the source of
each top-level definition reached, with the comments above it. Editing a function re-runs the
stages that use that function; editing a module's docstring, every stage that uses any of it.

Functions
---------
stage_sources(script, root=None, data=None) -> dict[str, Path]
    The files a script uses, by the label they are hashed under.
code_version(script, root=None, data=None) -> str
    The SHA-256 (16 hex digits) of what of them the script uses.
package_data(root) -> dict[str, tuple[Path, ...]]
    The files besides Python sources that calib's modules read, by reader.
cached_code_versions(scripts, cache, root=None) -> dict[str, str]
    code_version of each script, kept in a file until a source, data file or script changes.
"""

from __future__ import annotations

import ast
import hashlib
import os
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

__all__ = ["code_version", "package_data", "source_files", "stage_sources"]

#: (module, top-level name); name None: the whole module (every name and statement of it)
Ref = tuple[str, str | None]
#: the name the script is parsed under (no module of the package has it)
_SCRIPT = "<script>"


def package_data(root: Path) -> dict[str, tuple[Path, ...]]:
    """The files besides Python sources that calib's code reads, by what reads them.

    A key ``"module"`` counts when anything of the module is reached, ``"module:NAME"`` only
    when its top-level name ``NAME`` is; a folder stands for every file below it. (The
    workflow's own config schema, which :mod:`calib.settings` reads for the library's
    defaults, is not here: a job gets those settings as params, which Snakemake compares.)

    Parameters
    ----------
    root : Path
        The folder of the calib package (``calib/``).
    """
    from calib.campaign import SCHEMA_PATH  # (the schema is in the workflow, not the package)

    return {
        # the report's jinja2 templates and stylesheet: the HTML report only, not the recording
        "calib.report.html": (root / "report" / "templates",),
        # every reader of campaign.yaml validates it against the schema
        "calib.campaign:SCHEMA_PATH": (SCHEMA_PATH,),
    }


@dataclass(frozen=True)
class _Module:
    """What a module's top level binds and uses."""

    name: str
    path: Path
    names: Mapping[str, frozenset[Ref]]  # top-level name -> what its definition uses
    body: frozenset[Ref]  # what its other top-level statements use (run on import)
    imported: Mapping[str, Ref]  # the top-level names bound by an import -> their target
    texts: Mapping[str, str]  # top-level name -> the source of the statements binding it
    body_text: str  # the source of the other statements (and of the text after the last one)


#: parsed modules by (package folder, module name, source): the workflow hashes every stage at once
_PARSED: dict[tuple[Path, str, str], _Module] = {}


class _Package:
    """The modules of one package folder, parsed when first needed."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.package = root.name
        self._modules: dict[str, _Module | None] = {}
        self._paths: dict[str, Path | None] = {}

    def path(self, module: str) -> Path | None:
        """The source file of ``module`` if it belongs to the package (``a.b`` -> a/b.py or a/b/__init__.py)."""
        if module not in self._paths:
            self._paths[module] = None
            parts = module.split(".")
            if parts[0] == self.package:
                base = os.path.join(self.root, *parts[1:])
                for candidate in (os.path.join(base, "__init__.py"), base + ".py"):
                    if os.path.isfile(candidate):
                        self._paths[module] = Path(candidate)
                        break
        return self._paths[module]

    def is_package(self, module: str) -> bool:
        path = self.path(module)
        return path is not None and path.name == "__init__.py"

    def add(self, name: str, path: Path) -> None:
        """Parse ``path`` as a module ``name`` outside the package (a script that imports it)."""
        self._modules[name] = _parse(self, name, path, path.read_text(encoding="utf-8"))

    def module(self, name: str) -> _Module | None:
        if name not in self._modules:
            path = self.path(name)
            self._modules[name] = None if path is None else _parse(self, name, path, path.read_text(encoding="utf-8"))
        return self._modules[name]


def _parse(package: _Package, name: str, path: Path, source: str) -> _Module:
    """The top-level bindings of one module's source and what each uses (parsed once per source)."""
    key = (package.root, name, source)
    if key not in _PARSED:
        _PARSED[key] = _parse_source(package, name, path, source)
    return _PARSED[key]


def _parse_source(package: _Package, name: str, path: Path, source: str) -> _Module:
    tree = ast.parse(source, filename=str(path))
    is_package = path.name == "__init__.py"
    top: list[ast.stmt] = [s for s in tree.body if not _type_checking_only(s)]
    # each statement's text runs from the end of the one before: the comments above a
    # definition are part of it
    lines = source.splitlines(keepends=True)
    chunk: dict[int, str] = {}
    end = 0
    for stmt in tree.body:
        chunk[id(stmt)] = "".join(lines[end : stmt.end_lineno])
        end = stmt.end_lineno or end
    texts: dict[str, str] = {}
    body_text = ["".join(lines[end:])]
    bound: set[str] = set()
    for stmt in top:
        bound.update(_bound_names(stmt))
    # names bound by ``import calib.x as x`` / ``from calib import x`` (a submodule): x.f -> (calib.x, f)
    aliases: dict[str, str] = {}
    for stmt in top:
        for local, (module, attr) in _imports(package, name, is_package, stmt):
            if attr is None:
                aliases[local] = module
    names: dict[str, set[Ref]] = {n: set() for n in bound}
    body: set[Ref] = set()
    imported: dict[str, Ref] = {}
    if "__getattr__" in bound:  # lazy names: their TYPE_CHECKING imports say where they are defined
        for stmt in tree.body:
            if isinstance(stmt, ast.If) and _type_checking_only(stmt):
                for inner in stmt.body:
                    for local, target in _imports(package, name, is_package, inner):
                        names.setdefault(local, set()).add(target)
                        imported[local] = target
    for stmt in top:
        binds: list[str] = []
        if isinstance(stmt, (ast.Import, ast.ImportFrom)):
            binds = list(_bound_names(stmt))
            for local, target in _imports(package, name, is_package, stmt):
                names.setdefault(local, set()).add(target)
                imported[local] = target
        elif isinstance(stmt, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            binds = [stmt.name]
            names[stmt.name] |= _uses(package, name, is_package, stmt, bound, aliases)
        elif isinstance(stmt, (ast.Assign, ast.AnnAssign)) and all(isinstance(t, ast.Name) for t in _targets(stmt)):
            binds = [t.id for t in _targets(stmt)]  # type: ignore[attr-defined]
            value = stmt.value
            uses = set() if value is None else _uses(package, name, is_package, value, bound, aliases)
            for assigned in binds:
                names[assigned] |= uses
        else:  # if/try/with/for/expressions (the docstring), augmented assignments: they run on import
            body |= _uses(package, name, is_package, stmt, bound, aliases)
            body_text.append(chunk[id(stmt)])
        for bound_name in binds:
            texts[bound_name] = texts.get(bound_name, "") + chunk[id(stmt)]
    return _Module(
        name,
        path,
        {n: frozenset(u) for n, u in names.items()},
        frozenset(body),
        imported,
        texts,
        "".join(body_text),
    )


def _targets(stmt: ast.Assign | ast.AnnAssign) -> list[ast.expr]:
    return list(stmt.targets) if isinstance(stmt, ast.Assign) else [stmt.target]


def _type_checking_only(stmt: ast.stmt) -> bool:
    """``if TYPE_CHECKING:`` (without an else): code for the type checker only."""
    if not isinstance(stmt, ast.If) or stmt.orelse:
        return False
    test = stmt.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _bound_names(stmt: ast.stmt) -> Iterator[str]:
    """The module-level names a top-level statement binds (inside if/try/with/for too, not
    inside a function or class body)."""
    if isinstance(stmt, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
        yield stmt.name
        return
    if isinstance(stmt, (ast.Import, ast.ImportFrom)):
        for alias in stmt.names:
            if alias.name != "*":
                yield alias.asname or alias.name.split(".")[0]
        return
    for field, value in ast.iter_fields(stmt):
        for child in value if isinstance(value, list) else [value]:
            if isinstance(child, ast.stmt):
                yield from _bound_names(child)
            elif isinstance(child, ast.ExceptHandler):
                for inner in child.body:
                    yield from _bound_names(inner)
            elif isinstance(child, ast.AST) and field != "body":
                for node in ast.walk(child):
                    if isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
                        yield node.id


def _base(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    """The absolute module a ``from … import`` names (relative ones resolved against ``module``)."""
    if not node.level:
        return node.module or ""
    parts = module.split(".")
    if not is_package:
        parts = parts[:-1]
    parts = parts[: len(parts) - (node.level - 1)]
    return ".".join(parts + ([node.module] if node.module else []))


def _imports(package: _Package, module: str, is_package: bool, node: ast.stmt) -> Iterator[tuple[str, Ref]]:
    """(local name, what it refers to) for an import statement of ``module``'s package."""
    if isinstance(node, ast.Import):
        for alias in node.names:
            if package.path(alias.name) is not None:
                # ``import a.b`` binds ``a`` but runs a.b: count all of a.b (rare in this code)
                yield alias.asname or alias.name.split(".")[0], (alias.name, None)
    elif isinstance(node, ast.ImportFrom):
        base = _base(module, is_package, node)
        if package.path(base) is None:
            return
        for alias in node.names:
            if alias.name == "*":
                yield "*", (base, None)
                continue
            submodule = f"{base}.{alias.name}"
            target: Ref = (submodule, None) if package.path(submodule) is not None else (base, alias.name)
            yield alias.asname or alias.name, target


def _uses(
    package: _Package,
    module: str,
    is_package: bool,
    node: ast.AST,
    bound: set[str],
    aliases: Mapping[str, str],
) -> set[Ref]:
    """What ``node`` (a definition, an expression or a statement of ``module``) uses."""
    uses: set[Ref] = set()
    stack: list[ast.AST] = [node]
    while stack:
        n = stack.pop()
        if isinstance(n, (ast.Import, ast.ImportFrom)):
            uses.update(target for _, target in _imports(package, module, is_package, n))
            continue
        if isinstance(n, ast.Attribute) and isinstance(n.value, ast.Name) and n.value.id in aliases:
            uses.add((aliases[n.value.id], n.attr))  # x.f of a module alias x: only f
            continue
        if isinstance(n, ast.Name) and n.id in bound:
            uses.add((module, n.id))
            continue
        if isinstance(n, ast.If) and _type_checking_only(n):
            continue
        stack.extend(_children(n))
    return uses


#: fields that do not run (annotations) or hold no names (expression contexts)
_SKIPPED = frozenset({"annotation", "returns", "ctx", "type_comment"})


def _children(node: ast.AST) -> Iterator[ast.AST]:
    """The child nodes of ``node`` that run: annotations left out."""
    for field in node._fields:
        if field in _SKIPPED:
            continue
        value = getattr(node, field, None)
        if isinstance(value, list):
            yield from (child for child in value if isinstance(child, ast.AST))
        elif isinstance(value, ast.AST):
            yield value


def _reach(package: _Package, start: frozenset[Ref]) -> set[Ref]:
    """Every reference reachable from ``start`` (each module reached as ``(module, "")`` too)."""
    seen: set[Ref] = set()
    entered: set[str] = set()
    todo: list[Ref] = list(start)
    while todo:
        ref = todo.pop()
        if ref in seen:
            continue
        seen.add(ref)
        name, attr = ref
        mod = package.module(name)
        if mod is None:
            continue
        if name not in entered:  # first time in this module: importing it runs its body
            entered.add(name)
            seen.add((name, ""))
            todo.extend(mod.body)
            parent = name.rpartition(".")[0]
            if parent:
                todo.append((parent, ""))
        if attr is None or attr == "*":
            for uses in mod.names.values():
                todo.extend(uses)
        elif attr in mod.names:
            todo.extend(mod.names[attr])
        elif attr and package.path(f"{name}.{attr}") is not None:
            todo.append((f"{name}.{attr}", None))  # a submodule used as an attribute of its package
        elif attr:
            todo.append((name, None))  # a name set some other way (globals(), setattr): all of it
    return seen


def _defined(package: _Package, module: str, attr: str) -> tuple[str, str]:
    """Where the top-level name ``attr`` of ``module`` is defined (re-exports followed)."""
    for _ in range(100):  # (an import cycle of re-exports cannot loop forever)
        mod = package.module(module)
        target = None if mod is None else mod.imported.get(attr)
        if target is None or target[1] is None:
            break
        module, attr = target[0], target[1]
    return module, attr


def source_files(folder_or_file: Path) -> list[tuple[str, Path]]:
    """(path relative to it, file) of a file, or of every file below a folder, sorted."""
    if folder_or_file.is_dir():
        files = sorted(p for p in folder_or_file.rglob("*") if p.is_file() and "__pycache__" not in p.parts)
        return [(p.relative_to(folder_or_file).as_posix(), p) for p in files]
    return [("", folder_or_file)] if folder_or_file.is_file() else []


@dataclass(frozen=True)
class _Used:
    """What one script uses: each file by label, and the text of it that counts."""

    files: Mapping[str, Path]
    contents: Mapping[str, bytes]


def _walk(script: Path, root: Path | None, data: Mapping[str, Sequence[Path]] | None) -> _Used:
    if root is None:
        import calib

        root = Path(calib.__file__).resolve().parent
    root = Path(root)
    if data is None:
        data = package_data(root)
    package = _Package(root)
    # the script runs as a module no other module imports: what its statements use is reached
    package.add(_SCRIPT, Path(script))
    seen = _reach(package, frozenset({(_SCRIPT, "")}))
    files: dict[str, Path] = {"script": Path(script)}
    contents: dict[str, bytes] = {"script": Path(script).read_bytes()}
    for name in sorted({name for name, attr in seen if attr == ""}):
        mod, path = package.module(name), package.path(name)
        if mod is None or path is None:
            continue
        label = path.relative_to(root.parent).as_posix()
        whole = (name, None) in seen or (name, "*") in seen
        used = sorted(mod.texts if whole else {a for m, a in seen if m == name and a and a in mod.texts})
        files[label] = path
        contents[label] = (mod.body_text + "".join(f"\0{n}\0{mod.texts[n]}" for n in used)).encode()
    modules = {name for name, attr in seen if attr == "" and package.path(name) is not None}
    for key, paths in data.items():
        module, _, attr = key.partition(":")
        if attr:  # "calib.campaign:SCHEMA_PATH" counts where SCHEMA_PATH is defined
            module, attr = _defined(package, module, attr)
        if module in modules and (not attr or (module, attr) in seen or (module, None) in seen):
            for path in paths:
                for rel, file in source_files(Path(path)):
                    label = f"{key}/{rel}" if rel else key
                    files[label], contents[label] = file, file.read_bytes()
    order = sorted(files)
    return _Used({k: files[k] for k in order}, {k: contents[k] for k in order})


def stage_sources(
    script: Path, root: Path | None = None, data: Mapping[str, Sequence[Path]] | None = None
) -> dict[str, Path]:
    """The files ``script`` uses, by the label each is hashed under.

    Parameters
    ----------
    script : Path
        A workflow script (``workflow/scripts/<rule>.py``).
    root : Path, optional
        The package folder to follow imports into (default: calib's, checkout or installed).
    data : mapping of str to sequence of Path, optional
        The data files modules read, keyed ``"module"`` or ``"module:NAME"``
        (default: :func:`package_data` of calib).

    Returns
    -------
    dict of str to Path
        ``"script"``: the script; ``"<package>/<path>.py"``: each module reached;
        ``"<key>/<file>"``: each data file of a reached key. Sorted by label.
    """
    return dict(_walk(script, root, data).files)


def code_version(script: Path, root: Path | None = None, data: Mapping[str, Sequence[Path]] | None = None) -> str:
    """SHA-256 (16 hex digits) of what ``script`` uses, by label: the script and the data files
    whole, of each module the definitions reached (with the comments above them) and its
    module-level statements. Moving the checkout does not change it; editing any of that does."""
    digest = hashlib.sha256()
    for label, content in _walk(script, root, data).contents.items():
        digest.update(label.encode() + b"\0" + str(len(content)).encode() + b"\0" + content)
    return digest.hexdigest()[:16]
