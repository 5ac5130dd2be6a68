"""The public API the README and the documentation pages document: every ``ind_sb3.X`` and ``from ind_sb3 import X``
in them resolves."""

from __future__ import annotations

import importlib
import importlib.util
import re
import subprocess
import sys
from pathlib import Path

import pytest

import ind_sb3

ROOT = Path(__file__).resolve().parent.parent
DOCS = [ROOT / "README.md", ROOT / "tuning" / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]


def documented_paths() -> set[str]:
    """Dotted ``ind_sb3...`` names and the names of ``from ind_sb3[.module] import a, b`` lines in the docs."""
    paths: set[str] = set()
    for doc in DOCS:
        text = doc.read_text()
        for module, names in re.findall(r"from (ind_sb3(?:\.\w+)*) import ([\w, ]+)", text):
            paths |= {f"{module}.{name.strip()}" for name in names.split(",") if name.strip()}
        paths |= {match.rstrip(".") for match in re.findall(r"\bind_sb3(?:\.\w+)+", text)}
    return paths


def package_exports_in_readme() -> set[str]:
    text = " ".join((ROOT / "docs" / "commands.md").read_text().split())
    match = re.search(r"The package exports (.*?):", text)
    assert match, "docs/commands.md lists the package's exports ('The package exports `make_env`, ...:')"
    return set(re.findall(r"`(\w+)`", match.group(1)))


def is_module(name: str) -> bool:
    try:
        return importlib.util.find_spec(name) is not None
    except ModuleNotFoundError:  # a prefix of name is a module, not a package
        return False


def resolve(path: str) -> object:
    """Import the longest module prefix of ``path``, then look the rest up as attributes."""
    parts = path.split(".")
    cut = max(n for n in range(1, len(parts) + 1) if is_module(".".join(parts[:n])))
    obj: object = importlib.import_module(".".join(parts[:cut]))
    for attr in parts[cut:]:
        obj = getattr(obj, attr)
    return obj


def test_the_readme_documents_the_package_level_api():
    assert "ind_sb3.make_env" in documented_paths()
    assert {"make_env", "load_experiment", "train"} <= {p.split(".")[-1] for p in documented_paths()}


@pytest.mark.parametrize("path", sorted(documented_paths()))
def test_every_documented_name_resolves(path):
    obj = resolve(path)
    parts = path.split(".")
    if len(parts) == 2 and not is_module(path):  # ind_sb3.<name>, not a module
        assert parts[1] in ind_sb3.__all__, f"the README documents {path} but ind_sb3.__all__ lacks it"
        module, name = parts
        assert getattr(importlib.import_module(module), name) is obj


def test_readme_list_of_exports_is_the_package_all():
    assert package_exports_in_readme() == set(ind_sb3.__all__)


def test_every_export_imports_from_the_package():
    namespace: dict[str, object] = {}
    exec("from ind_sb3 import *", namespace)
    assert set(ind_sb3.__all__) <= set(namespace)
    from ind_sb3 import HighwayMultiAgentEnv, make_env

    env = make_env(config={"controlled_vehicles": 2, "vehicles_count": 3})
    assert isinstance(env, HighwayMultiAgentEnv) and env.possible_agents == ["agent_0", "agent_1"]
    env.close()
    with pytest.raises(AttributeError, match="no attribute 'nonexistent'"):
        ind_sb3.nonexistent  # noqa: B018


def test_importing_the_package_loads_no_heavy_dependency():
    """``python -m ind_sb3.<job> --help`` imports the package first: the exports load on first use only."""
    heavy = "{'torch', 'stable_baselines3', 'highway_env'}"
    code = f"import sys, ind_sb3; ind_sb3.__all__; print(sorted({heavy} & set(sys.modules)))"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert proc.stdout.strip() == "[]"
