"""No function of the package is longer than :data:`LIMIT` lines of code (its docstring not counted), except in the
modules that mirror highway-env's simulation statement for statement (:data:`MIRRORED`), where a function follows
the stock one it reproduces bit for bit. Complexity has its own gate: ruff's C90 (pyproject.toml)."""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

from .helpers import PROJECT_ROOT

LIMIT = 60

#: Modules that reproduce highway-env's own code (checked against its source digests, ind_sb3/envs/stock_source.py).
MIRRORED = frozenset({"ind_sb3/envs/fast_sim.py", "ind_sb3/envs/observation.py"})


def code_lines(node: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    """A function's lines from ``def`` to its last line, less its docstring's."""
    lines = node.end_lineno - node.lineno + 1  # type: ignore[operator]
    first = node.body[0]
    if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) and isinstance(first.value.value, str):
        lines -= first.end_lineno - first.lineno + 1  # type: ignore[operator]
    return lines


def long_functions(root: Path, package: str, limit: int, mirrored: frozenset[str]) -> Iterator[str]:
    """``file:line name (N lines)`` for every function of ``package`` over ``limit`` lines outside ``mirrored``."""
    for path in sorted((root / package).rglob("*.py")):
        relative = path.relative_to(root).as_posix()
        if relative in mirrored:
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and code_lines(node) > limit:
                yield f"{relative}:{node.lineno} {node.name} ({code_lines(node)} lines)"


def test_no_function_is_longer_than_the_limit() -> None:
    found = list(long_functions(PROJECT_ROOT, "ind_sb3", LIMIT, MIRRORED))
    assert not found, f"functions over {LIMIT} lines (split them into named helpers):\n" + "\n".join(found)


def test_the_mirrored_modules_exist() -> None:
    for name in MIRRORED:
        assert (PROJECT_ROOT / name).is_file(), name


def test_the_check_finds_a_long_function(tmp_path: Path) -> None:
    body = "".join(f"    x{i} = {i}\n" for i in range(LIMIT))
    docstring = '    """' + "A docstring\n    of several lines.\n" * 20 + '    """\n'
    short_body = "".join(f"    x{i} = {i}\n" for i in range(LIMIT - 1))
    (tmp_path / "toy").mkdir()
    (tmp_path / "toy" / "long.py").write_text(f"def long():\n{body}\n\ndef documented():\n{docstring}{short_body}")
    (tmp_path / "toy" / "copy.py").write_text(f"def long():\n{body}")
    found = list(long_functions(tmp_path, "toy", LIMIT, frozenset({"toy/copy.py"})))
    assert found == [f"toy/long.py:1 long ({LIMIT + 1} lines)"]
