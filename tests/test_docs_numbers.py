"""No hand-typed number in the pages' prose: every number of README.md and of docs/**/*.md outside generated
blocks, code and inline code is in a generated block of the same page, declared by the page, or one of the kinds
of number that need neither (the rule: docs/board-files.md, "Numbers in the prose")."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: A generated block: ``<!-- board:...-->`` ... ``<!-- /board -->``, ``<!-- bench:... -->`` ... ``<!-- /bench -->``.
GENERATED = re.compile(r"<!-- (?P<family>[a-z]+):[^>]*-->\n(?P<body>.*?)<!-- /(?P=family) -->", re.DOTALL)
#: A page's declared numbers: ``<!-- numbers: 100 (held-out episodes per cell), 6390 (Ray's head port) -->``.
DECLARED = re.compile(r"<!-- numbers: (?P<items>.*?) -->", re.DOTALL)
DECLARED_ITEM = re.compile(r"(?P<number>-?[\d.,]+) \((?P<why>[^)]+)\)")
FENCED = re.compile(r"^(?P<fence>```|~~~).*?^(?P=fence)\s*$", re.DOTALL | re.MULTILINE)
INLINE_CODE = re.compile(r"(?P<ticks>`+).+?(?P=ticks)", re.DOTALL)
HTML_TAG = re.compile(r"</?[a-zA-Z][^>]*>")
COMMENT = re.compile(r"<!--.*?-->", re.DOTALL)
LINK_TARGET = re.compile(r"\]\([^)]*\)|<https?://[^>]*>|https?://\S+")
#: A number: digits with optional thousands separators and decimals, not part of a word or a name (``ep1000``,
#: ``highway-v0``, ``agent_0``, ``seeds 0-2``'s ``2``, ``1e-3``) nor of a version (``1.12.1``); a sign is not part
#: of it, a unit after it may be (``38x``, ``17.3k``).
NUMBER = re.compile(r"(?<![\w./])(?<!\w-)\d+(?:,\d{3})*(?:\.\d+)?(?!\.?\d)(?![eE][-+]?\d)(?![A-Za-z_]+\d)")
VERSION = re.compile(r"\b\d+\.\d+\.\d+\b|\b(?:[Pp]ython|v|version) ?\d+(?:\.\d+)?\b")
#: Small counts (three agents, 2 cores, 5 seeds) and list numbers: integers up to this need no declaration.
SMALL = 10
#: The project's defining facts, which every page may state without declaring them.
PROJECT_FACTS: dict[str, str] = {
    "95": "the confidence level of every interval, in percent",
    "100": "held-out evaluation episodes per cell, the default",
    "1000": "the paper's training budget, in episodes",
    "998": "the evaluation seed of held-out learning curves, refused as a cell seed",
    "999": "the evaluation seed of tuning, refused as a cell seed",
    "130": "the exit code after Ctrl-C",
    "5432": "PostgreSQL's port",
    "6390": "Ray's head port in the docs (not its default 6379, often a Redis server's)",
}


def pages() -> list[Path]:
    return [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]


def canonical(number: str) -> str:
    return number.replace(",", "").lstrip("-")


def numbers(text: str) -> list[str]:
    return [canonical(match.group()) for match in NUMBER.finditer(text)]


def prose(text: str) -> str:
    """A page less its generated blocks, declarations, comments, code blocks, inline code, HTML tags, link targets
    and versions."""
    for pattern in (GENERATED, FENCED, COMMENT, INLINE_CODE, HTML_TAG, LINK_TARGET, VERSION):
        text = pattern.sub(" ", text)
    return text


def declared(text: str) -> set[str]:
    found = set()
    for declaration in DECLARED.finditer(text):
        items = DECLARED_ITEM.findall(declaration["items"])
        assert items, f"a declaration names each number with its reason, '100 (held-out episodes)': {declaration[0]}"
        found |= {canonical(number) for number, _ in items}
    return found


def is_free(number: str) -> bool:
    """A number that needs neither a block nor a declaration: a project fact, a small integer or a year."""
    if number in PROJECT_FACTS:
        return True
    if "." in number:
        return False
    value = int(number)
    return value <= SMALL or 1990 <= value <= 2039


def hand_typed(text: str) -> list[str]:
    """The numbers of a page's prose that no generated block of it contains, it does not declare and are not free."""
    generated = {number for block in GENERATED.finditer(text) for number in numbers(block["body"])}
    allowed = generated | declared(text)
    return [number for number in numbers(prose(text)) if number not in allowed and not is_free(number)]


def test_the_scanner_finds_a_hand_typed_number_and_accepts_what_the_rule_allows():
    page = (
        "Scored 38.6 (see below), 4,199 env steps, three agents on 2 cores since 2024, highway-env 1.12.1,\n"
        "`--episodes 300`, agent_0 on highway-v0, ep1000, 100 episodes.\n"
        "<!-- numbers: 100 (held-out evaluation episodes per cell) -->\n"
        "```bash\npython -m ind_sb3.run --episodes 250\n```\n"
        "<!-- board:paper:ranking:score -->\n| idqn | 38.6 [38.1, 39.0] |\n<!-- /board -->\n"
    )
    assert hand_typed(page) == ["4199"]
    assert numbers("gap -0.031 [-0.106, 0.074], 97% of 17.3k, 1.05x") == [
        "0.031",
        "0.106",
        "0.074",
        "97",
        "17.3",
        "1.05",
    ]
    with pytest.raises(AssertionError, match="reason"):
        declared("<!-- numbers: 100 -->")


@pytest.mark.parametrize("page", pages(), ids=lambda path: path.relative_to(ROOT).as_posix())
def test_no_hand_typed_number_in_the_prose(page: Path):
    found = hand_typed(page.read_text(encoding="utf-8"))
    assert not found, (
        f"{page.relative_to(ROOT)}: numbers in the prose that no generated block of the page holds and no"
        f" '<!-- numbers: N (why) -->' declares: {', '.join(dict.fromkeys(found))}"
        " (the rule: docs/board-files.md, Numbers in the prose)"
    )
