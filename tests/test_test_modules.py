"""The tests' own structure: no module of tests/ imports a test module or conftest.py (shared helpers live in
tests/helpers.py, fixtures in conftest.py, which pytest loads itself), and the repository's root is defined once, in
tests/helpers.py.

Parsed with :mod:`ast`, nothing imported; the checker is tested on a toy folder in ``tmp_path``, so it can fail.
"""

from __future__ import annotations

import ast
from pathlib import Path

from .helpers import PROJECT_ROOT


def _imported_modules(tree: ast.Module) -> list[tuple[int, str]]:
    """(line, last part of the module name) of every import, ``from .x import y`` as ``x``."""
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name.rsplit(".", 1)[-1]) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.module:
                found.append((node.lineno, node.module.rsplit(".", 1)[-1]))
            else:  # from . import test_x
                found += [(node.lineno, alias.name) for alias in node.names]
    return found


def problems(tests: Path) -> list[str]:
    """Imports of a test module or of conftest.py by a module of ``tests``, and definitions of PROJECT_ROOT outside
    helpers.py."""
    found = []
    for path in sorted(tests.glob("*.py")):
        tree = ast.parse(path.read_text(), str(path))
        found += [
            f"{path.name}:{line}: imports {name}"
            for line, name in _imported_modules(tree)
            if name.startswith("test_") or name == "conftest"
        ]
        if path.name != "helpers.py":
            found += [
                f"{path.name}:{node.lineno}: defines PROJECT_ROOT"
                for node in tree.body
                if isinstance(node, ast.Assign | ast.AnnAssign)
                for target in (node.targets if isinstance(node, ast.Assign) else [node.target])
                if isinstance(target, ast.Name) and target.id == "PROJECT_ROOT"
            ]
    return found


def test_no_module_imports_a_test_module_or_conftest_and_the_root_is_defined_once() -> None:
    assert problems(PROJECT_ROOT / "tests") == []


def test_the_checker_names_each_problem_with_its_line(tmp_path: Path) -> None:
    (tmp_path / "helpers.py").write_text("from pathlib import Path\nPROJECT_ROOT = Path('.')\n")
    (tmp_path / "test_a.py").write_text("from .helpers import PROJECT_ROOT\n")
    (tmp_path / "test_b.py").write_text("import os\nfrom .test_a import x\nfrom . import test_a\nPROJECT_ROOT = 1\n")
    (tmp_path / "checks.py").write_text("from tests.test_a import y\nfrom .conftest import helper\n")
    assert problems(tmp_path) == [
        "checks.py:1: imports test_a",
        "checks.py:2: imports conftest",
        "test_b.py:2: imports test_a",
        "test_b.py:3: imports test_a",
        "test_b.py:4: defines PROJECT_ROOT",
    ]
