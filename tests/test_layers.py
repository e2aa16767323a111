"""The package layers, checked on the static import graph (docs/layers.md).

Every ``import`` and ``from ... import`` of every module of the library packages and of ``models``
counts, wherever it is: at module level, inside a function, under ``if TYPE_CHECKING``, in a
``try``. So do ``importlib.import_module("...")`` and ``__import__("...")`` calls whose argument
is a string literal. The rule:

* the library is ``mbd < codegen < sil < vmodel``: a package imports only the packages below it;
* ``models`` (project data) imports only ``mbd`` and ``codegen``;
* no library package imports ``models``;
* an **entry point** (:data:`ENTRY_POINTS`: ``mbd/__main__.py``, what ``python -m mbd`` runs) is
  not library code but a launcher: it may import exactly the modules listed for it (the command
  line, ``vmodel.cli``) besides what its package may import, and no module imports an entry point.

The graph is read from the source (``ast``), never by importing it, so an import that only a
rarely called function makes is seen as well as one at the top of the file.
"""
from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: the library's layers, lowest first: each may import those before it
LIBRARY = ("mbd", "codegen", "sil", "vmodel")
#: what each package may import besides itself
ALLOWED: dict[str, frozenset[str]] = {
    **{pkg: frozenset(LIBRARY[:i]) for i, pkg in enumerate(LIBRARY)},
    "models": frozenset({"mbd", "codegen"}),
}
PACKAGES = tuple(ALLOWED)
#: the entry points (``python -m <package>``): module -> the modules it may import beyond its
#: package's layer (docs/layers.md, "Entry points")
ENTRY_POINTS: dict[str, frozenset[str]] = {"mbd.__main__": frozenset({"vmodel.cli"})}


@dataclass(frozen=True)
class Edge:
    """One import of a project package by a module of another."""

    module: str          # the importing module, e.g. "sil.harness"
    target: str          # the imported module, e.g. "codegen.cprint"
    line: int
    function_level: bool  # inside a function (a lazy import)

    @property
    def source_package(self) -> str:
        return self.module.split(".")[0]

    @property
    def target_package(self) -> str:
        return self.target.split(".")[0]

    def __str__(self) -> str:
        where = "in a function" if self.function_level else "at module level"
        return f"{self.module}:{self.line} imports {self.target} ({where})"


def _module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _resolve_relative(module: str, is_package: bool, level: int, name: str | None) -> str:
    """The absolute name of ``from <level dots><name> import ...`` in ``module``."""
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[:len(base) - (level - 1)] if level > 1 else base
    return ".".join(base + ([name] if name else []))


def _string_import(node: ast.Call) -> str | None:
    """The module of ``importlib.import_module("x")``, ``import_module("x")`` or ``__import__("x")``."""
    f = node.func
    name = f.attr if isinstance(f, ast.Attribute) else f.id if isinstance(f, ast.Name) else None
    if name in ("import_module", "__import__") and node.args:
        arg = node.args[0]
        if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
            return arg.value
    return None


def imports_of(path: Path, root: Path) -> list[Edge]:
    """Every import of a project package (:data:`PACKAGES`) in one file, function-level included."""
    module = _module_name(path, root)
    is_package = path.name == "__init__.py"
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    edges: list[Edge] = []

    def visit(node: ast.AST, in_function: bool) -> None:
        targets: list[str] = []
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = _resolve_relative(module, is_package, node.level, node.module)
            # ``from pkg import sub`` may import the submodule pkg.sub: count pkg (the package is
            # what the rule is about)
            targets = [base]
        elif isinstance(node, ast.Call):
            found = _string_import(node)
            if found:
                targets = [found]
        for t in targets:
            if t.split(".")[0] in PACKAGES:
                edges.append(Edge(module, t, node.lineno, in_function))
        inside = in_function or isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
        for child in ast.iter_child_nodes(node):
            visit(child, inside)

    visit(tree, False)
    return edges


def import_graph(root: Path, packages: tuple[str, ...] = PACKAGES) -> list[Edge]:
    """Every import between project packages of every ``.py`` file under ``root/<package>``."""
    edges: list[Edge] = []
    for pkg in packages:
        for path in sorted((root / pkg).rglob("*.py")):
            edges += imports_of(path, root)
    return edges


def violations(edges: list[Edge]) -> list[Edge]:
    """The imports that break the layering rule (see the module docstring)."""
    def allowed(e: Edge) -> bool:
        if e.target in ENTRY_POINTS or any(e.target.startswith(m + ".") for m in ENTRY_POINTS):
            return False       # an entry point is run, never imported
        return (e.target_package == e.source_package
                or e.target_package in ALLOWED.get(e.source_package, frozenset())
                or e.target in ENTRY_POINTS.get(e.module, frozenset()))
    return [e for e in edges if not allowed(e)]


def test_the_import_graph_follows_the_layers():
    edges = import_graph(ROOT)
    bad = violations(edges)
    assert not bad, "imports against the layers (docs/layers.md):\n" + "\n".join(map(str, bad))


def test_the_graph_is_seen_at_all():
    """The checker finds the imports that are there: a checker that read nothing would pass."""
    edges = import_graph(ROOT)
    pairs = {(e.source_package, e.target_package) for e in edges}
    # the layers do use each other: each of these is an import the packages cannot do without
    assert {("codegen", "mbd"), ("sil", "codegen"), ("sil", "mbd"), ("vmodel", "sil"), ("vmodel", "codegen"),
            ("models", "mbd"), ("models", "codegen")} <= pairs
    assert any(e.module == "vmodel.commands" and e.target.startswith("sil") for e in edges)
    assert any(e.module == "vmodel.cli" and e.target == "vmodel" and e.function_level for e in edges)


def test_no_library_package_names_models():
    edges = import_graph(ROOT, LIBRARY)
    assert not [e for e in edges if e.target_package == "models"]


def _write(root: Path, rel: str, text: str) -> None:
    path = root / rel
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)


@pytest.mark.parametrize("rel, text, expected", [
    # an upward import at module level
    ("mbd/bad.py", "import codegen.cprint\n", ("mbd.bad", "codegen.cprint", False)),
    # an upward import hidden in a function (what used to hide the cycle)
    ("codegen/bad.py", "def f():\n    from sil.build import build_unit\n    return build_unit\n",
     ("codegen.bad", "sil.build", True)),
    # the project data by a string literal
    ("sil/bad.py", "import importlib\n\ndef ecus():\n    return importlib.import_module('models.ecus').ECUS\n",
     ("sil.bad", "models.ecus", True)),
    # a relative import that climbs out of its package resolves to the package it reaches
    ("vmodel/sub/bad.py", "from ...models import ecus\n", ("vmodel.sub.bad", "models", False)),
    # project data reaching into the V layer
    ("models/bad.py", "class C:\n    def m(self):\n        import vmodel.verify\n",
     ("models.bad", "vmodel.verify", True)),
])
def test_a_violating_module_is_reported(tmp_path, rel, text, expected):
    for pkg in PACKAGES:
        _write(tmp_path, f"{pkg}/__init__.py", "")
    _write(tmp_path, "vmodel/sub/__init__.py", "")
    _write(tmp_path, rel, text)
    bad = violations(import_graph(tmp_path))
    assert [(e.module, e.target, e.function_level) for e in bad] == [expected]


def test_the_entry_point_is_seen_and_allowed_only_its_command_line():
    """``mbd/__main__.py`` imports ``vmodel.cli`` (the one allowed upward edge, docs/layers.md)."""
    edges = import_graph(ROOT)
    assert [(e.module, e.target) for e in edges if e.module in ENTRY_POINTS] == [("mbd.__main__", "vmodel.cli")]


@pytest.mark.parametrize("rel, text, expected", [
    # the entry point reaching past the command line into the library above its package
    ("mbd/__main__.py", "from vmodel.cli import main\nfrom vmodel.verify import verify\n",
     [("mbd.__main__", "vmodel.verify", False)]),
    # a library module importing the entry point (of its own package: still refused)
    ("mbd/uses_main.py", "from mbd.__main__ import _main\n", [("mbd.uses_main", "mbd.__main__", False)]),
    # the entry point of another package than the one allowed one
    ("codegen/__main__.py", "def f():\n    import vmodel.cli\n", [("codegen.__main__", "vmodel.cli", True)]),
])
def test_an_entry_point_may_import_only_its_command_line(tmp_path, rel, text, expected):
    for pkg in PACKAGES:
        _write(tmp_path, f"{pkg}/__init__.py", "")
    _write(tmp_path, rel, text)
    assert [(e.module, e.target, e.function_level) for e in violations(import_graph(tmp_path))] == expected


def test_allowed_imports_are_not_reported(tmp_path):
    for pkg in PACKAGES:
        _write(tmp_path, f"{pkg}/__init__.py", "")
    _write(tmp_path, "vmodel/ok.py", "import sil.build\nfrom codegen import package\nfrom mbd.errors import MbdError\n")
    _write(tmp_path, "models/ok.py", "from codegen.ecu import ECU\nimport mbd.blocks\nfrom . import other\n")
    _write(tmp_path, "sil/ok.py", "def f():\n    from codegen.cprint import print_component\n")
    _write(tmp_path, "mbd/__main__.py", "def _main():\n    from vmodel.cli import main\n    return main()\n")
    edges = import_graph(tmp_path)
    assert len(edges) == 8 and violations(edges) == []
