"""The package's shape: every import points down, and the library speaks in parameters.

The import graph is read from the source with ``ast``: relative imports,
imports inside functions and ``__init__`` re-exports all count.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

import momentmatch

PACKAGE = Path(momentmatch.__file__).parent
REPO = PACKAGE.parents[1]

#: The package's parts from the bottom up: a module may import its own part and those below.
# "": the package's __init__, the public API.
LAYERS = ["errors", "extras", "_checks", "interrupts", "progress", "seeds", "references", "runtime", "pages", "systems", "simulation",
          "trajectory_check", "csv_io", "data", "collect", "steady_state", "metrics", "persist", "optim", "estimators", "delta", "rom",
          "methods", "benchmarks", "fit_predict", "follow", "study", "", "cli", "__main__"]


def module_names(root: Path) -> dict[str, Path]:
    """Dotted module name -> file, for every module of the package at ``root``."""
    out = {}
    for path in sorted(root.rglob("*.py")):
        parts = (root.name, *path.relative_to(root).with_suffix("").parts)
        out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


def import_graph(root: Path) -> dict[str, set[str]]:
    """Module -> the package's modules it imports, anywhere in its body."""
    modules = module_names(root)
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        targets = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                targets.update(alias.name for alias in node.names)
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1])
                    base = f"{base}.{node.module}" if node.module else base
                else:
                    base = node.module or ""
                for alias in node.names:
                    targets.add(f"{base}.{alias.name}" if f"{base}.{alias.name}" in modules else base)
        graph[name] = {t for t in targets if t in modules and t != name}
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph`` as a path that returns to its start, or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (found := visit(node)):
            return found
    return None


def part_of(module: str) -> str:
    """The top-level part of a module: ``momentmatch.study.store`` -> ``study``."""
    return module.split(".")[1] if "." in module else ""


def part_graph(graph: dict[str, set[str]]) -> dict[str, set[str]]:
    out: dict[str, set[str]] = {}
    for source, targets in graph.items():
        out.setdefault(part_of(source), set()).update(part_of(t) for t in targets if part_of(t) != part_of(source))
    return out


def test_no_import_cycle_between_modules_or_parts():
    graph = import_graph(PACKAGE)
    assert "momentmatch.estimators.neural.trainer" in graph["momentmatch.estimators.neural.estimator"]
    assert find_cycle(graph) is None, find_cycle(graph)
    assert find_cycle(part_graph(graph)) is None, find_cycle(part_graph(graph))


def test_every_import_points_down_the_layers():
    graph = import_graph(PACKAGE)
    assert {part_of(m) for m in graph} == set(LAYERS)
    upward = [(m, t) for m, targets in graph.items() for t in targets
              if LAYERS.index(part_of(t)) > LAYERS.index(part_of(m))]
    assert upward == []


def test_the_optimizers_import_no_estimator():
    graph = import_graph(PACKAGE)
    for module, targets in graph.items():
        if part_of(module) == "optim":
            assert {part_of(t) for t in targets} <= {"optim", "errors", "_checks"}, (module, targets)


def _write(root: Path, files: dict[str, str]) -> Path:
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return root / "pkg"


@pytest.mark.parametrize(
    "files",
    [
        # a function-level import closes the loop
        {"pkg/__init__.py": "", "pkg/a.py": "from .b import g\n", "pkg/b.py": "def g():\n    from . import a\n"},
        # an __init__ re-export: pkg -> pkg.sub -> pkg.sub.x -> pkg
        {"pkg/__init__.py": "from .sub import thing\nhelper = 1\n", "pkg/sub/__init__.py": "from .x import thing\n",
         "pkg/sub/x.py": "from .. import helper\nthing = helper\n"},
        # an absolute import back up
        {"pkg/__init__.py": "", "pkg/a.py": "import pkg.b\n", "pkg/b.py": "from pkg.a import *\n"},
    ],
    ids=["function-level", "init-re-export", "absolute"],
)
def test_a_synthetic_cycle_is_found(tmp_path, files):
    cycle = find_cycle(import_graph(_write(tmp_path, files)))
    assert cycle is not None and cycle[0] == cycle[-1] and len(cycle) >= 3


def test_a_synthetic_cycle_between_parts_is_found(tmp_path):
    pkg = _write(tmp_path, {"pkg/__init__.py": "", "pkg/one/__init__.py": "", "pkg/two/__init__.py": "",
                            "pkg/one/a.py": "from ..two import b\n", "pkg/two/b.py": "", "pkg/two/c.py": "from ..one import a\n"})
    graph = import_graph(pkg)
    assert find_cycle(graph) is None  # no module cycle ...
    assert find_cycle(part_graph(graph)) is not None  # ... but the parts one and two depend on each other


def _error_texts(tree: ast.AST):
    for node in ast.walk(tree):
        if isinstance(node, ast.Raise) and node.exc is not None:
            for part in ast.walk(node.exc):
                if isinstance(part, ast.Constant) and isinstance(part.value, str):
                    yield node.lineno, part.value


def test_library_errors_name_parameters_not_flags():
    flags = re.compile(r"(^|[\s(`'\"])--[a-z]")
    found = [(path.name, line, text) for path in PACKAGE.rglob("*.py") if path.name != "cli.py"
             for line, text in _error_texts(ast.parse(path.read_text())) if flags.search(text)]
    assert found == []


def test_nothing_cites_files_outside_the_repository():
    outside = re.compile("SP" + "EC|sha" + "red/|DES" + r"IGN\.md")
    files = [REPO / "README.md", REPO / "CITATION.cff", *(REPO / d for d in ("src", "tests", "bench", "examples", "docs"))]
    texts = [p for f in files for p in ([f] if f.is_file() else
                                        (q for ext in ("*.py", "*.md", "*.rst") for q in f.rglob(ext)
                                         if "_build" not in q.parts and "generated" not in q.parts
                                         and "auto_examples" not in q.parts))]
    assert [str(p) for p in texts if outside.search(p.read_text())] == []
    assert (REPO / "docs" / "design.md").is_file()


def _layout_entries() -> list[str]:
    """The module paths listed in docs/design.md's layout block, in order."""
    text = (REPO / "docs" / "design.md").read_text()
    section = text[text.index("## Layout: every import points down"):]
    block = section[section.index("```\n") + 4:]
    block = block[:block.index("```")]
    return [line.split()[0] for line in block.splitlines() if line.strip()]


def test_every_module_appears_in_the_design_layout_and_nothing_else_does():
    modules = sorted(str(p.relative_to(PACKAGE)) for p in PACKAGE.rglob("*.py"))
    listed = _layout_entries()
    assert sorted(listed) == modules
    # The list runs up the layers, as LAYERS does.
    parts = [LAYERS.index(entry.split("/")[0].removesuffix(".py") if entry != "__init__.py" else "")
             for entry in listed]
    assert parts == sorted(parts)
