"""The API reference (docs/api.md, rendered by mkdocstrings): it covers every name the package exports and the
public names of each module the commands page imports from, each with text, and none of the docstrings it shows
keeps reST markup that Markdown would print as it is."""

from __future__ import annotations

import importlib.util
import re
import sys
from pathlib import Path
from types import ModuleType

import griffe
import pytest

ROOT = Path(__file__).resolve().parents[1]
EXTENSION = ROOT / "docs" / "_ext" / "rest_docstrings.py"


def extension_module() -> ModuleType:
    spec = importlib.util.spec_from_file_location("rest_docstrings", EXTENSION)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("rest_docstrings", module)
    spec.loader.exec_module(module)
    return module


rest = extension_module()


@pytest.fixture(scope="module")
def package() -> griffe.Module:
    loaded = griffe.load(
        "ind_sb3",
        search_paths=[ROOT],
        extensions=griffe.load_extensions(rest.RestDocstrings()),
        docstring_parser="sphinx",
        resolve_aliases=True,
    )
    assert isinstance(loaded, griffe.Module)
    return loaded


def api_page_modules() -> list[str]:
    """The modules docs/api.md renders (``::: module`` lines)."""
    return re.findall(r"^::: ([\w.]+)$", (ROOT / "docs" / "api.md").read_text(), flags=re.MULTILINE)


def commands_page_modules() -> set[str]:
    """``ind_sb3`` and every module the commands page imports from (``from ind_sb3.zoo import load_zoo``)."""
    text = (ROOT / "docs" / "commands.md").read_text()
    return {"ind_sb3", *re.findall(r"^from (ind_sb3(?:\.\w+)*) import", text, flags=re.MULTILINE)}


def test_the_api_page_renders_the_package_and_each_module_the_commands_page_imports_from():
    assert commands_page_modules() <= set(api_page_modules())
    assert "ind_sb3.zoo" in commands_page_modules()  # the commands page's zoo example: kept in sync
    config = (ROOT / "mkdocs.yml").read_text()
    assert "api.md" in config and "rest_docstrings.py:RestDocstrings" in config


def shown_names(module: griffe.Object) -> list[str]:
    """The names the page shows of a module: its ``__all__`` less ``main`` (a command line, which ``--help``
    documents; docs/api.md filters it out)."""
    return [str(name) for name in module.exports or () if name != "main"]


def test_every_documented_name_is_exported_and_has_text(package):
    for path in api_page_modules():
        module = package if path == "ind_sb3" else package.get_member(path.removeprefix("ind_sb3."))
        assert module.exports, f"{path} has no __all__: the page would show whatever griffe finds public"
        for name in shown_names(module):
            member = module.get_member(name)
            target = member.final_target if member.is_alias else member
            assert target.docstring is not None and target.docstring.value.strip(), f"{path}.{name} has no docstring"


def documented_objects(package: griffe.Module) -> list[griffe.Object]:
    """Every object docs/api.md shows: each exported name's target and its members."""
    found: list[griffe.Object] = []
    for path in api_page_modules():
        module = package if path == "ind_sb3" else package.get_member(path.removeprefix("ind_sb3."))
        found.append(module)
        for name in shown_names(module):
            member = module.get_member(name)
            found += rest._objects(member.final_target if member.is_alias else member)
    return found


def test_no_rest_markup_is_left_in_what_the_page_shows(package):
    left = {}
    for obj in documented_objects(package):
        text = obj.docstring.value if obj.docstring else ""
        if re.search(r":\w+:`|(?<=\S)::$|`_\b", text, flags=re.MULTILINE):
            left[obj.path] = text
    assert not left, f"reST markup left in: {sorted(left)}"


def test_roles_become_code_that_links_where_the_site_documents_the_target(package):
    train = package.get_member("learners.training.train")
    text = rest.rewrite(":func:`~ind_sb3.experiment.load_experiment` and :class:`Coordinator`", train)
    assert text == (
        '<autoref identifier="ind_sb3.experiment.load_experiment" optional><code>load_experiment</code></autoref>'
        ' and <autoref identifier="ind_sb3.learners.coordinator.Coordinator" optional>'
        "<code>Coordinator</code></autoref>"
    )  # a bare name is looked up in the docstring's own module, as Sphinx does
    assert rest.rewrite(":meth:`the step <ind_sb3.Coordinator.learn>`", train) == (
        '<autoref identifier="ind_sb3.Coordinator.learn" optional><code>the step</code></autoref>'
    )
    assert rest.rewrite("``code`` stays; a block follows::", train) == "``code`` stays; a block follows:"
    assert rest.rewrite("see `the paper <https://arxiv.org/abs/1>`_.", train) == (
        "see [the paper](https://arxiv.org/abs/1)."
    )


def test_comment_docstrings_above_attributes_are_read(package):
    scenarios = package.get_member("envs.scenarios.SCENARIOS")
    assert scenarios.docstring is not None
    assert scenarios.docstring.value.startswith("name -> scenario class")
