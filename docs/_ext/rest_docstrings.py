"""A Griffe extension for the API reference (docs/api.md): the package's reST-flavoured docstrings read as
mkdocstrings' Markdown reads them.

Docstrings here are written for Sphinx: fields (``:param x:``, ``:returns:``, ``:raises E:``) are Griffe's
``sphinx`` style and need nothing; the rest is rewritten once the package is loaded, on every object of it:

* a role, ``:func:`name``` (``func``, ``class``, ``meth``, ``attr``, ``data``, ``mod``, ``exc``, ``obj``,
  ``const``), becomes a code span that links to the object where the site documents it and stays plain code
  where it does not (an optional cross-reference: no warning); ``~a.b.c`` shows ``c``, ``title <a.b>`` shows
  ``title``, and a name is looked up from the docstring's own scope, as Sphinx does;
* a paragraph ending in ``::`` ends in ``:`` (the indented block after it is a code block in Markdown too);
* a link ```text <url>`_`` becomes ``[text](url)``;
* ``#:`` comment lines right above a module or class attribute become its docstring, as Sphinx reads them.

mkdocs.yml loads it by path (``extensions: [docs/_ext/rest_docstrings.py]``); ``exclude_docs`` keeps it out of
the site.
"""

from __future__ import annotations

import html
import re
from pathlib import Path
from typing import Any

import griffe

ROLE = re.compile(r":(?:py:)?(?:func|class|meth|attr|data|mod|exc|obj|const):`(?P<target>[^`]+)`")
TITLED = re.compile(r"(?P<title>.+?)\s*<(?P<target>[^>]+)>")
LITERAL_BLOCK = re.compile(r"(?<=\S)::$", re.MULTILINE)
LINK = re.compile(r"`(?P<text>[^`<]+?)\s*<(?P<url>[^>`]+)>`__?")
COMMENT = re.compile(r"^\s*#: ?(?P<text>.*)$")


def qualified(obj: griffe.Object, name: str) -> str:
    """The full path of ``name`` seen from ``obj``'s scope: the scope's own member, import or parent's member,
    else the name as written (a dotted name is already a path)."""
    for scope in (obj, *_parents(obj)):
        try:
            return scope.resolve(name)
        except (griffe.NameResolutionError, AttributeError, KeyError):
            continue
    return name


def _parents(obj: griffe.Object) -> list[griffe.Object]:
    parents = []
    while obj.parent is not None:
        obj = obj.parent
        parents.append(obj)
    return parents


def rewrite(text: str, obj: griffe.Object) -> str:
    """A docstring's text with its reST roles, literal-block markers and links in Markdown."""

    def role(match: re.Match[str]) -> str:
        target = match["target"].strip()
        titled = TITLED.fullmatch(target)
        if titled:  # :func:`title <target>`
            shown, target = titled["title"], titled["target"].removeprefix("~")
        else:
            shown = target.removeprefix("~")
            if target.startswith("~"):
                shown = shown.rsplit(".", 1)[-1]
            target = target.removeprefix("~")
        identifier = qualified(obj, target)
        code = f"<code>{html.escape(shown)}</code>"
        return f'<autoref identifier="{html.escape(identifier)}" optional>{code}</autoref>'

    text = ROLE.sub(role, text)
    text = LITERAL_BLOCK.sub(":", text)
    return LINK.sub(lambda m: f"[{m['text']}]({m['url']})", text)


def comment_docstring(attribute: griffe.Attribute, lines: list[str]) -> str | None:
    """The ``#:`` comment lines right above an attribute's first line, joined, or ``None``."""
    if attribute.lineno is None:
        return None
    found = []
    index = attribute.lineno - 2
    while index >= 0 and (match := COMMENT.match(lines[index])):
        found.append(match["text"])
        index -= 1
    return "\n".join(reversed(found)) if found else None


class RestDocstrings(griffe.Extension):
    """Rewrite every docstring of a loaded package for Markdown (see the module docstring)."""

    def __init__(self) -> None:
        self._lines: dict[Path, list[str]] = {}

    def on_package(self, *, pkg: griffe.Module, loader: griffe.GriffeLoader, **kwargs: Any) -> None:
        parser = pkg.docstring.parser if pkg.docstring else None
        options = pkg.docstring.parser_options if pkg.docstring else None
        for obj in _objects(pkg):
            if obj.docstring is None and isinstance(obj, griffe.Attribute):
                text = comment_docstring(obj, self._source(obj))
                if text is not None:
                    obj.docstring = griffe.Docstring(
                        text, lineno=obj.lineno, parent=obj, parser=parser, parser_options=options
                    )
            if obj.docstring is not None:
                obj.docstring.value = rewrite(obj.docstring.value, obj)

    def _source(self, obj: griffe.Object) -> list[str]:
        path = obj.filepath
        if isinstance(path, list):  # a namespace package: no attribute has a source line there
            return []
        if path not in self._lines:
            self._lines[path] = path.read_text(encoding="utf-8").splitlines()
        return self._lines[path]


def _objects(obj: griffe.Object) -> list[griffe.Object]:
    """``obj`` and every object defined in it, depth first (not the aliases: their targets are visited where
    they are defined)."""
    found = [obj]
    for member in obj.members.values():
        if not member.is_alias:
            found += _objects(member)  # type: ignore[arg-type]
    return found
