"""The generated tables of the README and of the documentation pages, written from the board CSVs so that they
never drift from them.

A generated block sits between two markers, in README.md or in any page of ``docs/`` (the board pages
``docs/boards/<board>.md``)::

    <!-- board:paper:ranking:score -->
    | rank | algo | ... |
    <!-- /board -->

``board`` is the board's stem (``leaderboards/<board>.csv``), then the kind of block and, for some, its metric:

* ``ranking[:metric]``: the ranking table(s) of ``python -m ind_sb3.leaderboard`` (default metric ``score``);
* ``improvement[:metric]``: the probability of improvement of each learner over each baseline;
* ``metrics``: the IQM over seeds of every evaluation metric, per method;
* ``runs``: one line per learner run (the ``--runs`` table);
* ``budgets[:metric]``: the budget axis, IQM per method and training budget, over the board and its
  longer-budget siblings (``<board>__ep<N>.csv``, ``<board>__ts<N>.csv``: the boards of ``benchmark --episodes N``);
* ``agents``: the per-agent table, from ``leaderboards/<board>_agents.csv``, which the leaderboard command writes
  with ``<board>_agents.png`` from the run folders (they are not in git); without that file the block is left
  as it is;
* ``figures``: the board's figures (``leaderboards/<board>_*.png``) that exist;
* ``crossplay``: the cross-play summaries of the board's learner rows (``leaderboards/crossplay/<board>__<algo>.yaml``,
  written by ``python -m ind_sb3.crossplay``; not those of another ``--episodes``), with their heat maps;
* ``zoo``: the board's rows that the zoo holds (``zoo/<board>/<algo>/s<seed>/``, ``python -m ind_sb3.zoo add``,
  in the folder beside the boards' folder): the row's rules, its IQM score over the board's seeds, the seeds the
  zoo holds, the model card and the command that watches it drive; ``<!-- board:*:zoo -->`` lists every board's;
* ``targets``, with ``*`` for the board (``<!-- board:*:targets -->``): each board's learning target
  (:data:`ind_sb3.results.targets.TARGETS`), the learner row without rules that meets it or comes nearest, over
  the board and its budget siblings, and what that row misses;
* ``headline``, with ``*`` for the board (``<!-- board:*:headline -->``): one table of every experiment board,
  each board's best learner against its best baseline, boards in the order the pages first show them (the README,
  then the documentation in its navigation's order, :func:`documentation_pages`).

Rankings use the command's defaults (:data:`~ind_sb3.results.schema.BOOTSTRAP_REPS` bootstrap replicates, seed 0),
so a block equals what the command prints. ``python -m ind_sb3.leaderboard --readme`` rewrites every block of every
page (:func:`update_pages`) and, for each experiment board (``leaderboards/<name>.csv``, no ``__`` in the name)
that no page has a block of yet, e.g. a new scenario's, writes its page ``docs/boards/<name>.md`` from
:data:`SECTION_TEMPLATE` (a section of the README where there is no ``docs/boards/``); ``--check`` only says
whether the pages are up to date. The same command rewrites the ``<!-- bench:KIND -->`` blocks from the
benchmark scripts' results files (:mod:`ind_sb3.results.readme_benchmarks`).
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import pandas as pd
import yaml

from ind_sb3.results.board_io import read_leaderboard
from ind_sb3.results.markdown import (
    budgets_markdown,
    crossplay_markdown,
    headline_markdown,
    improvement_markdown,
    metrics_markdown,
    runs_markdown,
    to_markdown,
)
from ind_sb3.results.metrics import METRICS
from ind_sb3.results.ranking import improvement, summarize
from ind_sb3.results.readme_benchmarks import RESULTS_DIR, find_bench_blocks, render_bench_blocks
from ind_sb3.results.run_results import agents_markdown
from ind_sb3.results.schema import BOOTSTRAP_REPS, BUDGET_BOARD_PART, LeaderboardError
from ind_sb3.results.stats import aggregate_runs
from ind_sb3.results.targets import targets_markdown
from ind_sb3.results.zoo_folders import zoo_entries

__all__ = [
    "BLOCK_KINDS",
    "EVERY_BOARD",
    "SECTION_TEMPLATE",
    "Block",
    "PageUpdate",
    "agents_table_path",
    "budget_boards",
    "documentation_pages",
    "find_blocks",
    "render_block",
    "update",
    "update_pages",
]

_BLOCK: Final[re.Pattern[str]] = re.compile(
    r"<!-- board:(?P<board>[\w.-]+|\*):(?P<kind>[a-z]+)(?::(?P<metric>\w+))? -->\n(?P<body>.*?)<!-- /board -->",
    re.DOTALL,
)

#: The page (or README section) of a board that has no block yet; ``{name}`` is the board's stem, ``{heading}``
#: the heading's ``#`` marks.
SECTION_TEMPLATE: Final[str] = """{heading} {name} (`experiments/{name}.yaml`)

```bash
python -m ind_sb3.benchmark --config experiments/{name}.yaml --algos random idle slower idm idqn ippo --seeds 0 1 2 3 4
python -m ind_sb3.leaderboard leaderboards/{name}.csv
python -m ind_sb3.leaderboard --readme
```

`python -m ind_sb3.leaderboard --readme` writes the tables below from the board.

Joint score (per episode, the mean over the agents of each agent's summed reward), IQM over seeds with 95%
stratified-bootstrap intervals:

<!-- board:{name}:ranking:score -->
<!-- /board -->

Success rate (the scenario's success, per agent-episode):

<!-- board:{name}:ranking:success_rate -->
<!-- /board -->

Probability of improvement of each learner over each baseline on the score:

<!-- board:{name}:improvement:score -->
<!-- /board -->

Every evaluation metric, IQM over seeds:

<!-- board:{name}:metrics -->
<!-- /board -->

Per learner run:

<!-- board:{name}:runs -->
<!-- /board -->

<!-- board:{name}:figures -->
<!-- /board -->

Cross-play (`python -m ind_sb3.crossplay leaderboards/{name}.csv ALGO`):

<!-- board:{name}:crossplay -->
<!-- /board -->

Trained agents of this board in the zoo (`python -m ind_sb3.zoo list`):

<!-- board:{name}:zoo -->
<!-- /board -->
"""

_FIGURES: Final[list[tuple[str, str]]] = [
    ("intervals", "_intervals.png"),
    *((f"{metric.replace('_', ' ')}", f"_intervals_{metric}.png") for metric in METRICS[1:]),
    ("per agent", "_agents.png"),
    ("held-out curves", "_heldout.png"),
    ("learning curves", "_curves.png"),
]


@dataclass(frozen=True)
class Block:
    """One generated block of the README."""

    board: str
    kind: str
    metric: str | None
    start: int
    """Offset of the block's body (after the opening marker's line) in the README text."""
    end: int
    """Offset of the closing marker."""

    @property
    def label(self) -> str:
        return f"board:{self.board}:{self.kind}" + (f":{self.metric}" if self.metric else "")


def find_blocks(text: str) -> list[Block]:
    """The generated blocks of a README, in order.

    :param text: The README.
    :returns: The blocks.
    """
    return [Block(m["board"], m["kind"], m["metric"], m.start("body"), m.end("body")) for m in _BLOCK.finditer(text)]


def agents_table_path(board: Path) -> Path:
    """The per-agent table the leaderboard command writes next to a board: ``<board>_agents.csv``.

    :param board: The board CSV.
    :returns: The table's file.
    """
    return board.with_name(f"{board.stem}_agents.csv")


def _boards_seen_from(page_dir: Path, boards: Path) -> Path:
    """The boards' folder as a page's links reach it: the nearest ``<folder>/<boards' name>`` at or above the
    page's folder that is the boards' folder (``docs/leaderboards`` links to ``leaderboards/``, so that the
    documentation site holds the figures), else the folder itself."""
    for folder in (page_dir, *page_dir.resolve().parents):
        seen = folder / boards.name
        if seen.exists() and seen.resolve() == boards.resolve():
            return seen
    return boards


def _link(path: Path, boards: Path, page_dir: Path) -> str:
    """A link from a page's folder to a file under the boards' folder."""
    seen = _boards_seen_from(page_dir, boards) / path.resolve().relative_to(boards.resolve())
    return Path(os.path.relpath(seen.absolute(), page_dir.absolute())).as_posix()


def _figures(board: Path, readme_dir: Path) -> str | None:
    lines = []
    for label, suffix in _FIGURES:
        figure = board.with_name(board.stem + suffix)
        if figure.is_file():
            lines.append(f"![{label}]({_link(figure, board.parent, readme_dir)})")
    return "\n".join(lines)


def _agents(board: Path) -> str | None:
    table = agents_table_path(board)
    if not table.is_file():
        return None  # drawn from run folders elsewhere: kept as it is
    return agents_markdown(pd.read_csv(table, keep_default_na=False, na_values=[""]))


def crossplay_files(board: Path) -> list[Path]:
    """The cross-play summaries of a board's rows at the default evaluation episodes, by name."""
    folder = board.parent / "crossplay"
    return [p for p in sorted(folder.glob(f"{board.stem}__*.yaml")) if "__eval" not in p.stem]


def _crossplay(board: Path, readme_dir: Path) -> str:
    files = crossplay_files(board)
    summaries = [yaml.safe_load(path.read_text()) for path in files]
    figures = [
        f"![cross-play {s['algo']}]({_link(path.with_suffix('.png'), board.parent, readme_dir)})"
        for s, path in zip(summaries, files, strict=True)
        if path.with_suffix(".png").is_file()
    ]
    return "\n\n".join([crossplay_markdown(summaries), *figures])


#: The zoo's folder, beside the boards' folder (``zoo/`` beside ``leaderboards/``).
ZOO_FOLDER: Final[str] = "zoo"


def _zoo(boards: Path, board: str | None, reps: int, seed: int) -> str:
    entries = zoo_entries(boards.parent / ZOO_FOLDER, board)
    if not entries:
        where = f"{board}'s rows" if board else "any board's rows"
        add = "python -m ind_sb3.zoo add leaderboards/<board>.csv ALGO --runs RUN_DIR"
        return f"The zoo holds none of {where} yet (`{add}`)."
    lines = [
        "| board | row | rules | IQM score [95% CI] (board seeds) | zoo seeds | model card | watch it drive |",
        "| :--- | :--- | :--- | ---: | :--- | :--- | :--- |",
    ]
    for name, algo, seeds in entries:
        path = boards / f"{name}.csv"
        rows = _board(path) if path.is_file() else pd.DataFrame(columns=["algo", "seed", "score", "rules"])
        rows = rows[rows["algo"] == algo].drop_duplicates("seed", keep="last")
        if rows.empty:
            cell, rules = "not on the board", ""
        else:
            s = aggregate_runs(rows["score"].to_numpy(dtype=float), reps=reps, seed=seed)
            cell = f"{s.iqm:.2f} [{s.iqm_ci_low:.2f}, {s.iqm_ci_high:.2f}] ({len(rows)})"
            rules = str(rows["rules"].iloc[-1]) if "rules" in rows and pd.notna(rows["rules"].iloc[-1]) else ""
        lines.append(
            f"| {name} | `{algo}` | {rules or 'none'} | {cell} | {', '.join(map(str, seeds))} | "
            f"`{ZOO_FOLDER}/{name}/{algo}/README.md` | `python -m ind_sb3.zoo evaluate {name}/{algo} --video` |"
        )
    return "\n".join(lines)


#: The kinds of block, and whether each takes a metric (``board:NAME:ranking:crash_rate``).
BLOCK_KINDS: Final[dict[str, bool]] = {
    "ranking": True,
    "improvement": True,
    "budgets": True,
    "metrics": False,
    "runs": False,
    "agents": False,
    "figures": False,
    "crossplay": False,
    "zoo": False,
    "headline": False,
    "targets": False,
}

#: The board name of a block over every experiment board (``<!-- board:*:headline -->``).
EVERY_BOARD: Final[str] = "*"
#: The kinds of block over every board: only over every board (``True``), or either (``False``).
EVERY_BOARD_KINDS: Final[dict[str, bool]] = {"headline": True, "targets": True, "zoo": False}


def render_block(
    block: Block,
    board: Path,
    readme_dir: Path,
    reps: int = BOOTSTRAP_REPS,
    seed: int = 0,
    board_order: Sequence[str] = (),
) -> str | None:
    """The content of one block, from its board.

    :param block: The block.
    :param board: Its board CSV; for a ``headline`` block, the folder of the boards.
    :param readme_dir: The README's folder (figure links are relative to it).
    :param reps: Bootstrap replicates, as the leaderboard command's default.
    :param seed: Bootstrap seed, as the leaderboard command's default.
    :param board_order: For a ``headline`` block, the boards to show first, in this order (the rest by name).
    :returns: The block's lines (ending in a newline), or ``None`` to keep the block as it is.
    :raises LeaderboardError: If the block is unknown or the board cannot be read.
    """
    if block.kind not in BLOCK_KINDS:
        raise LeaderboardError(
            f"README block {block.label}: unknown kind {block.kind!r}; expected one of {', '.join(BLOCK_KINDS)}"
        )
    if block.metric is not None and not BLOCK_KINDS[block.kind]:
        raise LeaderboardError(f"README block {block.label}: {block.kind} takes no metric; expected board:NAME:kind")
    every = block.board == EVERY_BOARD
    if (every and block.kind not in EVERY_BOARD_KINDS) or (not every and EVERY_BOARD_KINDS.get(block.kind, False)):
        raise LeaderboardError(
            f"README block {block.label}: a headline or targets block is over every board and only it is (a zoo "
            f"block may be); expected board:{EVERY_BOARD}:headline, board:{EVERY_BOARD}:targets, "
            f"board:{EVERY_BOARD}:zoo or board:NAME:kind"
        )
    metric = block.metric or "score"
    renderers: dict[str, Callable[[], str | None]] = {
        "ranking": lambda: to_markdown(summarize(_board(board), metric, reps, seed)),
        "improvement": lambda: improvement_markdown(improvement(_board(board), metric, reps, seed)),
        "budgets": lambda: budgets_markdown(_budget_boards(board), metric, reps, seed),
        "metrics": lambda: metrics_markdown(_board(board)),
        "runs": lambda: runs_markdown(_board(board)),
        "agents": lambda: _agents(board),
        "figures": lambda: _figures(board, readme_dir),
        "crossplay": lambda: _crossplay(board, readme_dir),
        "zoo": lambda: _zoo(board if every else board.parent, None if every else block.board, reps, seed),
        "headline": lambda: headline_markdown(
            [(path.stem, _board(path)) for path in _experiment_boards(board, board_order)], reps, seed
        ),
        "targets": lambda: targets_markdown(
            [(path.stem, _budget_boards(path)) for path in _experiment_boards(board, board_order)], reps, seed
        ),
    }
    body = renderers[block.kind]()
    return None if body is None else (body + "\n" if body else "")


def budget_boards(board: Path) -> list[Path]:
    """A board and, in name order, its siblings that differ only in the training budget
    (``<board>__ep3000.csv``: :data:`~ind_sb3.results.schema.BUDGET_BOARD_PART`).

    :param board: The experiment's board CSV.
    :returns: The board, then its budget siblings.
    """
    siblings = [
        path
        for path in sorted(board.parent.glob(f"{board.stem}__*.csv"))
        if BUDGET_BOARD_PART.fullmatch(path.stem.removeprefix(f"{board.stem}__"))
    ]
    return [board, *siblings]


def _budget_boards(board: Path) -> pd.DataFrame:
    return pd.concat([_board(path) for path in budget_boards(board)], ignore_index=True)


_BOARDS: dict[tuple[Path, float], pd.DataFrame] = {}


def _board(path: Path) -> pd.DataFrame:
    """A board read once per README update (and again when the file changed)."""
    key = (path.resolve(), path.stat().st_mtime if path.exists() else 0.0)
    if key not in _BOARDS:
        _BOARDS[key] = read_leaderboard(path)
    return _BOARDS[key]


def _experiment_boards(boards: Path, first: Sequence[str] = ()) -> list[Path]:
    """The experiment boards of a folder (``<name>.csv``, no ``__`` in the name, not a per-agent table): those
    named in ``first`` in that order, then the others by name."""
    found = {
        board.stem: board
        for board in sorted(boards.glob("*.csv"))
        if "__" not in board.stem and not board.stem.endswith("_agents")
    }
    return [found[name] for name in dict.fromkeys(first) if name in found] + [
        board for name, board in found.items() if name not in first
    ]


def _with_sections(text: str, boards: Path, present: set[str] | None = None) -> tuple[str, list[str]]:
    """``text`` with a section from :data:`SECTION_TEMPLATE` for every experiment board without a block (in
    ``text``, or among ``present`` when given).

    Sections go before the first ``## `` heading after ``## Leaderboards`` (at the end without one).
    """
    if present is None:
        present = {block.board for block in find_blocks(text)}
    new = [board.stem for board in _experiment_boards(boards) if board.stem not in present]
    if not new:
        return text, []
    sections = "".join(SECTION_TEMPLATE.format(name=name, heading="###") + "\n" for name in new)
    heading = text.find("\n## Leaderboards")
    after = text.find("\n## ", heading + 1) if heading >= 0 else -1
    at = after + 1 if after >= 0 else len(text)
    prefix = text[:at] if text[:at].endswith("\n\n") or at == 0 else text[:at].rstrip("\n") + "\n\n"
    return prefix + sections + text[at:], new


def update(readme: Path, boards: Path, reps: int = BOOTSTRAP_REPS, seed: int = 0) -> tuple[str, list[str], list[str]]:
    """One page with every generated block rewritten from its board, and new boards' sections added.

    :param readme: The page (README.md, or any markdown file).
    :param boards: The folder of the board CSVs (``leaderboards/``).
    :param reps: Bootstrap replicates of the rankings.
    :param seed: Bootstrap seed.
    :returns: The new text, the labels of the blocks that changed (and ``section:<board>`` for added sections),
        and the blocks kept as they are (their data is not here).
    :raises LeaderboardError: If a block names a board that does not exist or is malformed.
    """
    text, added = _with_sections(readme.read_text(encoding="utf-8"), boards)
    order = [block.board for block in find_blocks(text) if block.board != EVERY_BOARD]
    text, changed, kept = _render_blocks(text, readme.parent, boards, reps, seed, order)
    return text, [f"section:{name}" for name in added] + changed, kept


@dataclass(frozen=True)
class PageUpdate:
    """A page that :func:`update_pages` rewrote, or found up to date."""

    path: Path
    text: str
    """The page with its blocks rewritten."""
    changed: list[str]
    """Labels of the blocks that changed (``page:<board>`` for a new board's page)."""
    kept: list[str]
    """Blocks kept as they are (their data is not here)."""


#: Where the board pages live, below the README's folder.
BOARD_PAGES: Final[Path] = Path("docs") / "boards"


def documentation_pages(readme: Path) -> list[Path]:
    """The pages that may hold generated blocks: the README, then the markdown pages of ``docs/`` beside it in
    the order of ``mkdocs.yml``'s navigation, then those the navigation leaves out, by name.

    :param readme: The README; ``docs/`` and ``mkdocs.yml`` are looked for in its folder.
    :returns: The pages that exist.
    """
    docs = readme.parent / "docs"
    pages = sorted(path for path in docs.rglob("*.md") if path.is_file()) if docs.is_dir() else []
    nav: list[str] = []
    config = readme.parent / "mkdocs.yml"
    if config.is_file():

        def walk(item: object) -> None:
            if isinstance(item, str) and item.endswith(".md"):
                nav.append(item)
            elif isinstance(item, dict):
                for value in item.values():
                    walk(value)
            elif isinstance(item, list):
                for value in item:
                    walk(value)

        walk(yaml.safe_load(config.read_text(encoding="utf-8")).get("nav", []))
    rank = {name: index for index, name in enumerate(nav)}
    pages.sort(key=lambda path: (rank.get(path.relative_to(docs).as_posix(), len(rank)), path))
    return [readme, *pages]


def update_pages(readme: Path, boards: Path, reps: int = BOOTSTRAP_REPS, seed: int = 0) -> list[PageUpdate]:
    """Every page's generated blocks rewritten from the boards (:func:`documentation_pages`), and a page
    ``docs/boards/<name>.md`` from :data:`SECTION_TEMPLATE` for each experiment board no page has a block of (a
    README section instead where the README's folder has no ``docs/boards/``).

    :param readme: The README.
    :param boards: The folder of the board CSVs (``leaderboards/``).
    :param reps: Bootstrap replicates of the rankings.
    :param seed: Bootstrap seed.
    :returns: The pages that hold blocks, README first, each with its new text and what changed.
    :raises LeaderboardError: If a block names a board that does not exist or is malformed.
    """
    texts = {page: page.read_text(encoding="utf-8") for page in documentation_pages(readme)}
    present = {block.board for text in texts.values() for block in find_blocks(text)}
    added: dict[Path, list[str]] = {}
    board_pages = readme.parent / BOARD_PAGES
    if board_pages.is_dir():
        for board in _experiment_boards(boards):
            if board.stem not in present:
                page = board_pages / f"{board.stem}.md"
                texts[page] = SECTION_TEMPLATE.format(name=board.stem, heading="#")
                added[page] = [f"page:{board.stem}"]
    else:
        texts[readme], new = _with_sections(texts[readme], boards, present)
        added[readme] = [f"section:{name}" for name in new]
    order = [block.board for text in texts.values() for block in find_blocks(text) if block.board != EVERY_BOARD]
    updates = []
    for page, text in texts.items():
        if not find_blocks(text) and not find_bench_blocks(text):
            continue
        text, changed, kept = _render_blocks(text, page.parent, boards, reps, seed, order)
        text, bench_changed = render_bench_blocks(text, readme.parent / RESULTS_DIR)
        updates.append(PageUpdate(page, text, added.get(page, []) + changed + bench_changed, kept))
    return updates


def _render_blocks(
    text: str, page_dir: Path, boards: Path, reps: int, seed: int, order: Sequence[str]
) -> tuple[str, list[str], list[str]]:
    """``text`` with every block rewritten, the labels of those that changed, and those kept as they are."""
    changed: list[str] = []
    kept: list[str] = []
    pieces: list[str] = []
    position = 0
    for block in find_blocks(text):
        board = boards if block.board == EVERY_BOARD else boards / f"{block.board}.csv"
        if not board.exists():
            raise LeaderboardError(f"README block {block.label}: no board {board}; expected a leaderboard CSV there")
        body = render_block(block, board, page_dir, reps, seed, order)
        old = text[block.start : block.end]
        if body is None:
            kept.append(block.label)
            body = old
        elif body != old:
            changed.append(block.label)
        pieces += [text[position : block.start], body]
        position = block.end
    pieces.append(text[position:])
    return "".join(pieces), changed, kept
