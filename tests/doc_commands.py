"""The commands the documentation shows: every ``python -m ind_sb3.<command> ...`` of README.md and of the pages of
docs/, for the tests that parse them (test_documented_commands.py) and run them (test_documented_commands_run.py)."""

from __future__ import annotations

import re
from pathlib import Path

from .helpers import PROJECT_ROOT

#: Placeholders the pages use for values of the reader's, and a value of the right kind for each.
PLACEHOLDERS = {
    "RUN_DIR": "runs/example",
    "RUN_DIR2": "runs/other",
    "BOARD": "leaderboards/paper.csv",
    "ALGO": "idqn",
    "YAML": "experiments/paper.yaml",
    "HEAD_IP": "127.0.0.1",
    "SPEC": "idm",
    "NAME": "example",
    "PATH": "example.yaml",
    "FILE": "example.csv",
    "FILE.log": "example.log",
    "DIR": "example",
    "S": "0",
    "N": "2",
    "K": "1",
    "E": "0",
    "P": "5",
}

COMMAND = re.compile(r"(?:\.venv/bin/)?python -m ind_sb3\.(\w+)(.*)")
INLINE = re.compile(r"`((?:\.venv/bin/)?python -m ind_sb3\.\w+ [^`]+)`")


def documented_pages() -> list[Path]:
    """README.md and every page of docs/."""
    return [PROJECT_ROOT / "README.md", *sorted((PROJECT_ROOT / "docs").rglob("*.md"))]


def documented_commands(text: str, *, fenced_only: bool = False) -> list[tuple[int, str]]:
    """The ``python -m ind_sb3...`` commands of a markdown text, with their line numbers: each line of a fenced
    block (continued lines joined, comments cut, commands chained with ``&&`` apart) and each inline code span with
    arguments (a bare ``python -m ind_sb3.run`` names the command), except spans that leave out part of the command
    (``...``) or show optional parts in brackets. ``fenced_only``: the fenced blocks' commands alone."""
    found: list[tuple[int, str]] = []
    lines = text.split("\n")
    fenced = False
    pending = ""
    prose: list[tuple[int, str]] = []
    for number, line in enumerate(lines, 1):
        if line.lstrip().startswith("```"):
            fenced = not fenced
            continue
        if not fenced:
            prose.append((number, line))
            continue
        line = pending + line
        if line.endswith("\\"):
            pending = line[:-1] + " "
            continue
        pending = ""
        for part in re.split(r"&&|;", line.split(" # ")[0]):
            match = COMMAND.search(part)
            if match:
                found.append((number, " ".join(match.group(0).split())))
    if fenced_only:
        return found
    # Inline spans may wrap across the lines of a paragraph: join each paragraph first.
    paragraph: list[tuple[int, str]] = []
    for number, line in [*prose, (0, "")]:
        if line.strip():
            paragraph.append((number, line))
            continue
        joined = " ".join(text for _, text in paragraph)
        for match in INLINE.finditer(joined):
            span = match.group(1)
            if "..." in span or "[" in span:
                continue
            found.append((paragraph[0][0], span))
        paragraph = []
    return found
