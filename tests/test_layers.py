"""The package's layers (docs/layout.md, "Layers"): no module imports from a layer above its own, no import circle,
and a function-level import only where it has a reason.

Every module of ``ind_sb3`` is parsed with :mod:`ast` (nothing is imported). Each ``ind_sb3.*`` import, at module
level or inside a function, is mapped to its layer by the longest matching module prefix of :data:`LAYERS`; an
import from a higher layer fails the test with its ``file:line``, unless :data:`UPWARD` names it with its reason.
A function-level import (one that runs when the function is called, not when the module is imported) is allowed
for the heavy third-party packages of :data:`LAZY_PACKAGES`, which keep ``--help`` and the light commands fast;
any other one carries a comment saying why, on its line or the line above.

The checker is tested on a small package written into ``tmp_path``, so it can fail.
"""

from __future__ import annotations

import ast
import dataclasses
import re
import sys
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path

from .helpers import PROJECT_ROOT

#: The layers, lowest first: a module may import from its own layer and the layers below it. A module belongs to
#: the layer of its longest matching prefix (``ind_sb3`` alone: the commands at the top level of the package).
LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("foundation", ("ind_sb3.config", "ind_sb3.extras", "ind_sb3.cli")),
    ("distributed", ("ind_sb3.distributed",)),
    ("envs", ("ind_sb3.envs",)),
    ("results", ("ind_sb3.results",)),
    ("learners", ("ind_sb3.features", "ind_sb3.learners", "ind_sb3.experiment")),
    ("evaluation", ("ind_sb3.evaluation",)),
    ("tuning", ("ind_sb3.tuning",)),
    ("benchmark", ("ind_sb3.benchmark",)),
    ("commands", ("ind_sb3",)),
)

#: Third-party packages imported inside the functions that need them, so that importing a module (and every
#: ``python -m ind_sb3.<command> --help``) does not pay for them: seconds each (torch, SB3, highway-env), or an
#: optional extra that may not be installed (ray, psycopg2, imageio: ind_sb3/extras.py).
LAZY_PACKAGES = frozenset(
    {
        "torch",
        "stable_baselines3",
        "sb3_contrib",
        "highway_env",
        "supersuit",
        "matplotlib",
        "optuna",
        "sqlalchemy",
        "scipy",
        "tqdm",
        "ray",
        "psycopg2",
        "imageio",
    }
)

#: The imports that go upward on purpose: (importing module, imported module) -> why.
UPWARD: dict[tuple[str, str], str] = {
    ("ind_sb3.results.provenance", "ind_sb3.benchmark.cells"): (
        "a board of an older format is migrated when it is read, and a migration may need what made a row: the "
        "experiment YAML that gives the row's identity again (row_experiment) and its rules cell (rules_cell); "
        "imported only when an older board is read"
    ),
}


@dataclasses.dataclass(frozen=True)
class Import:
    """One import statement's target, where it is, and whether it runs only when its function is called."""

    module: str
    """The importing module (``ind_sb3.results.board_io``)."""
    file: Path
    line: int
    target: str
    """The imported module (``from ind_sb3.x import y`` imports ``ind_sb3.x.y`` when that is a module)."""
    in_function: bool
    reason: str
    """The comment on the statement's first line or the line above it, empty if none."""

    @property
    def where(self) -> str:
        return f"{self.file}:{self.line}"


def module_name(path: Path, root: Path) -> str:
    """``root/pkg/a/b.py`` -> ``pkg.a.b``; ``root/pkg/a/__init__.py`` -> ``pkg.a``."""
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def package_modules(root: Path, package: str) -> dict[str, Path]:
    """Every module of ``package`` under ``root``: dotted name -> file."""
    return {module_name(path, root): path for path in sorted((root / package).rglob("*.py"))}


def _comment(lines: Sequence[str], line: int) -> str:
    """The ``#`` comment on source line ``line`` (1-based) or alone on the line above it."""
    own = lines[line - 1].partition("#")[2].strip()
    above = lines[line - 2].strip() if line >= 2 else ""
    return own or (above[1:].strip() if above.startswith("#") else "")


def _function_scopes(tree: ast.AST) -> Iterator[tuple[ast.stmt, bool]]:
    """Every import statement of ``tree`` and whether it sits inside a function (or a lambda)."""

    def visit(node: ast.AST, in_function: bool) -> Iterator[tuple[ast.stmt, bool]]:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.Import | ast.ImportFrom):
                yield child, in_function
            inner = in_function or isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda)
            yield from visit(child, inner)

    yield from visit(tree, False)


def _targets(node: ast.stmt, module: str, is_package: bool, modules: Mapping[str, Path]) -> list[str]:
    """The modules an import statement imports (absolute names; relative imports resolved)."""
    if isinstance(node, ast.Import):
        return [alias.name for alias in node.names]
    assert isinstance(node, ast.ImportFrom)
    base = node.module or ""
    if node.level:
        anchor = module.split(".")
        anchor = anchor[: len(anchor) - node.level + (1 if is_package else 0)]
        base = ".".join([*anchor, *([base] if base else [])])
    submodules = [f"{base}.{alias.name}" for alias in node.names if f"{base}.{alias.name}" in modules]
    return submodules if len(submodules) == len(node.names) else [base, *submodules]


def package_imports(root: Path, package: str) -> list[Import]:
    """Every import statement of every module of ``package`` (one entry per imported module)."""
    modules = package_modules(root, package)
    found = []
    for module, path in modules.items():
        text = path.read_text(encoding="utf-8")
        lines = text.splitlines()
        for node, in_function in _function_scopes(ast.parse(text, filename=str(path))):
            for target in _targets(node, module, path.name == "__init__.py", modules):
                found.append(
                    Import(
                        module=module,
                        file=path.relative_to(root),
                        line=node.lineno,
                        target=target,
                        in_function=in_function,
                        reason=_comment(lines, node.lineno),
                    )
                )
    return found


def layer_of(module: str, layers: Sequence[tuple[str, Sequence[str]]]) -> int | None:
    """The index of the layer whose longest prefix matches ``module``; None outside every layer (third party)."""
    best: tuple[int, int] | None = None
    for index, (_, prefixes) in enumerate(layers):
        for prefix in prefixes:
            matches = module == prefix or module.startswith(prefix + ".")
            if matches and (best is None or len(prefix) > best[0]):
                best = (len(prefix), index)
    return None if best is None else best[1]


def upward_imports(
    imports: Sequence[Import],
    layers: Sequence[tuple[str, Sequence[str]]],
    allowed: Mapping[tuple[str, str], str],
) -> list[str]:
    """``file:line: module (layer) imports target (higher layer)`` for every import that goes upward."""
    problems = []
    for imp in imports:
        own, theirs = layer_of(imp.module, layers), layer_of(imp.target, layers)
        if own is None or theirs is None or theirs <= own or (imp.module, imp.target) in allowed:
            continue
        problems.append(
            f"{imp.where}: {imp.module} (layer {layers[own][0]}) imports {imp.target} (layer {layers[theirs][0]})"
        )
    return problems


def undocumented_function_imports(imports: Sequence[Import], lazy: frozenset[str]) -> list[str]:
    """``file:line: target`` for every function-level import that is neither a lazy package nor explained."""
    return [
        f"{imp.where}: {imp.target} imported inside a function without a reason comment"
        for imp in imports
        if imp.in_function and imp.target.split(".")[0] not in lazy and not imp.reason
    ]


def import_cycles(imports: Sequence[Import], package: str) -> list[list[str]]:
    """The circles among the package's modules, module-level and function-level imports alike (each once)."""
    graph: dict[str, set[str]] = {}
    for imp in imports:
        # A module importing itself (a command's `if __name__ == "__main__":` block) is no circle.
        if imp.target != imp.module and (imp.target == package or imp.target.startswith(package + ".")):
            graph.setdefault(imp.module, set()).add(imp.target)
    cycles: list[list[str]] = []
    seen: set[frozenset[str]] = set()
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node: str) -> None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                cycle = path[path.index(nxt) :]
                if frozenset(cycle) not in seen:
                    seen.add(frozenset(cycle))
                    cycles.append([*cycle, nxt])
            elif nxt not in state:
                visit(nxt)
        path.pop()
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node)
    return cycles


# ---- the package ----------------------------------------------------------------------------------------------


def _package_imports() -> list[Import]:
    return package_imports(PROJECT_ROOT, "ind_sb3")


def test_no_module_imports_from_a_higher_layer() -> None:
    problems = upward_imports(_package_imports(), LAYERS, UPWARD)
    assert not problems, "imports from a higher layer (docs/layout.md, Layers):\n" + "\n".join(problems)


def test_every_allowed_upward_import_still_exists() -> None:
    pairs = {(imp.module, imp.target) for imp in _package_imports()}
    assert set(UPWARD) <= pairs, f"UPWARD names imports that are gone: {sorted(set(UPWARD) - pairs)}"


def test_function_level_imports_are_lazy_packages_or_explained() -> None:
    problems = undocumented_function_imports(_package_imports(), LAZY_PACKAGES)
    assert not problems, "\n".join(problems)


def test_the_package_has_no_import_circle() -> None:
    cycles = import_cycles(_package_imports(), "ind_sb3")
    assert not cycles, "\n".join(" -> ".join(cycle) for cycle in cycles)


def test_every_module_has_a_layer_and_the_layout_page_lists_them_in_order() -> None:
    for module in package_modules(PROJECT_ROOT, "ind_sb3"):
        assert layer_of(module, LAYERS) is not None, module
    text = (PROJECT_ROOT / "docs" / "layout.md").read_text()
    block = re.search(r"## Layers\n(.*?)\n## ", text, flags=re.DOTALL)
    assert block, "docs/layout.md has a Layers section"
    listed = re.findall(r"^\| (\w+) \| `", block.group(1), flags=re.MULTILINE)
    assert listed == [name for name, _ in reversed(LAYERS)], "docs/layout.md lists the layers, highest first"
    for name, prefixes in LAYERS:
        row = re.search(rf"^\| {name} \|(.*)$", block.group(1), flags=re.MULTILINE)
        assert row and all(f"`{p}`" in row.group(1) for p in prefixes if p != "ind_sb3"), name


def test_lazy_packages_are_third_party() -> None:
    for name in LAZY_PACKAGES:
        assert name not in sys.stdlib_module_names and layer_of(name, LAYERS) is None, name


# ---- the checker, on a package of its own -------------------------------------------------------------------


def _write(root: Path, files: Mapping[str, str]) -> None:
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)


TOY_LAYERS = (("low", ("toy.low",)), ("high", ("toy.high",)), ("top", ("toy",)))


def test_the_checker_names_every_upward_import_with_its_line(tmp_path: Path) -> None:
    _write(
        tmp_path,
        {
            "toy/__init__.py": "",
            "toy/low/__init__.py": "",
            "toy/low/base.py": "import os\n\nfrom toy.high import tool\n",
            "toy/low/lazy.py": "def f():\n    from toy.high.tool import g  # a reason does not make it legal\n",
            "toy/high/__init__.py": "",
            "toy/high/tool.py": "from toy.low import base\nfrom . import helper\n\ng = 1\n",
            "toy/low/util.py": "",
            "toy/high/helper.py": "from ..low import util\n",
            "toy/command.py": "from toy.high.tool import g\nfrom toy.low import base\n",
        },
    )
    imports = package_imports(tmp_path, "toy")
    assert upward_imports(imports, TOY_LAYERS, {}) == [
        "toy/low/base.py:3: toy.low.base (layer low) imports toy.high.tool (layer high)",
        "toy/low/lazy.py:2: toy.low.lazy (layer low) imports toy.high.tool (layer high)",
    ]
    assert upward_imports(imports, TOY_LAYERS, {("toy.low.lazy", "toy.high.tool"): "why"}) == [
        "toy/low/base.py:3: toy.low.base (layer low) imports toy.high.tool (layer high)",
    ]
    relative = {imp.target for imp in imports if imp.module in ("toy.high.tool", "toy.high.helper")}
    assert relative == {"toy.low.base", "toy.high.helper", "toy.low.util"}
    assert import_cycles(imports, "toy") == [["toy.high.tool", "toy.low.base", "toy.high.tool"]]


def test_the_checker_wants_a_reason_for_a_function_level_import(tmp_path: Path) -> None:
    _write(
        tmp_path,
        {
            "toy/__init__.py": "",
            "toy/job.py": (
                "import json\n\n\n"
                "def run():\n"
                "    import torch\n"
                "    import shutil\n"
                "    # lazy: the sibling imports torch\n"
                "    from toy import other\n"
                "    from toy import other as again  # the same, with its reason on its line\n"
                "    return lambda: __import__('x')\n\n\n"
                "class Job:\n"
                "    import csv\n\n"
                "    def go(self):\n"
                "        import csv\n"
            ),
            "toy/other.py": "",
        },
    )
    problems = undocumented_function_imports(package_imports(tmp_path, "toy"), frozenset({"torch"}))
    assert problems == [
        "toy/job.py:6: shutil imported inside a function without a reason comment",
        "toy/job.py:17: csv imported inside a function without a reason comment",
    ]
