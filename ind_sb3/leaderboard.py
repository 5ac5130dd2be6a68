"""``python -m ind_sb3.leaderboard``: rank a leaderboard's runs, draw its figures, migrate it, render the README.

Command line::

    python -m ind_sb3.leaderboard leaderboards/highway.csv [--metric score] [--out DIR] [--reps N] [--seed S] [--runs]
    python -m ind_sb3.leaderboard leaderboards/highway.csv --migrate
    python -m ind_sb3.leaderboard leaderboards/highway.csv --export marl-eval highway.json [--force]
    python -m ind_sb3.leaderboard --readme [README.md] [--check]

The first prints the ranked markdown table(s) and the probability of improvement of each learner over each baseline,
and writes ``<stem>_intervals.png`` (``<stem>_intervals_<metric>.png`` for another ``--metric``) and
``<stem>_curves.png`` next to the CSV (or into ``--out``). The learning curves need the runs' folders; without them
(they are not in git) the curve plot is skipped, and an existing one is left alone. So do the held-out learning
curves ``<stem>_heldout.png`` and the per-agent table, ``<stem>_agents.png`` and ``<stem>_agents.csv``
(:mod:`ind_sb3.results.run_results`). ``--migrate`` rewrites a board of an older format in the current one
(:mod:`ind_sb3.results.schema`). ``--export marl-eval PATH`` writes the board as marl-eval's raw-data JSON
(:mod:`ind_sb3.results.marl_eval`; ``python -m ind_sb3.export`` does the same for several boards). ``--readme``
rewrites the generated tables of the README and of the documentation pages in ``docs/`` beside it (the board pages
``docs/boards/<board>.md``) from the boards in the ``leaderboards/`` folder there (:mod:`ind_sb3.results.readme`);
with ``--check`` it changes nothing and exits with 1 when a page is not up to date.

Relative ``run_dir`` values are looked up as given (relative to the working directory) and, if no
``episodes.csv`` is there, relative to the leaderboard file's parent's parent, which is the project
root for the usual ``<root>/leaderboards/<name>.csv`` layout.

The library lives in :mod:`ind_sb3.results`.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from ind_sb3.cli import ArgumentParser, command
from ind_sb3.results.atomic import atomic_write_text
from ind_sb3.results.board_io import migrate_board, read_leaderboard
from ind_sb3.results.markdown import budgets_markdown, describe_sets, improvement_markdown, runs_markdown, to_markdown
from ind_sb3.results.marl_eval import EXPORT_FORMATS, write_marl_eval
from ind_sb3.results.plots import draw_learning_curves, intervals_filename, plot_intervals
from ind_sb3.results.ranking import improvement, summarize
from ind_sb3.results.readme import budget_boards, update_pages
from ind_sb3.results.run_results import agent_results, agents_markdown, draw_agent_results, draw_heldout_curves
from ind_sb3.results.schema import BOOTSTRAP_REPS, METRIC_COLUMNS, SCHEMA_VERSION, LeaderboardError

__all__ = ["main"]


def _positive_int(text: str) -> int:
    """Parse a positive integer argument.

    :param text: Command-line text.
    :returns: The integer.
    :raises argparse.ArgumentTypeError: If it is not an integer >= 1.
    """
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    return value


def _build_parser() -> ArgumentParser:
    """Build the CLI parser.

    :returns: The parser.
    """
    parser = ArgumentParser(
        prog="python -m ind_sb3.leaderboard",
        description="Rank the runs of a leaderboard CSV by IQM with stratified-bootstrap CIs and plot them: "
        "one ranking per training budget (baselines, which do not train, in each). With --readme, rewrite the "
        "generated tables of README.md and of the documentation pages (docs/) from the boards instead.",
        epilog="""Examples:

    python -m ind_sb3.leaderboard leaderboards/paper.csv                  # rankings, intervals, plots
    python -m ind_sb3.leaderboard leaderboards/paper.csv --metric crash_rate --runs
    python -m ind_sb3.leaderboard leaderboards/paper.csv --migrate        # an older board in the current format
    python -m ind_sb3.leaderboard --readme                                # README.md and docs/ tables
    python -m ind_sb3.leaderboard --readme --check                        # are they up to date?
""",
    )
    parser.add_argument(
        "leaderboard",
        type=Path,
        nargs="?",
        metavar="BOARD",
        help="a board CSV that python -m ind_sb3.benchmark fills, one row per (method, seed) run: "
        "leaderboards/<experiment>.csv, e.g. leaderboards/paper.csv",
    )
    parser.add_argument("--metric", default="score", choices=METRIC_COLUMNS, help="column to rank by (default: score)")
    parser.add_argument(
        "--out", type=Path, default=None, metavar="DIR", help="folder for the PNGs (default: next to the CSV)"
    )
    parser.add_argument(
        "--reps", type=_positive_int, default=BOOTSTRAP_REPS, help=f"bootstrap replicates (default: {BOOTSTRAP_REPS})"
    )
    parser.add_argument("--seed", type=int, default=0, help="bootstrap seed (default: 0)")
    parser.add_argument(
        "--window",
        type=_positive_int,
        default=20,
        help="learning-curve moving average, episodes (default: 20)",
    )
    parser.add_argument(
        "--runs",
        action="store_true",
        help="also print one line per learner run (training budget and steps, score, crash rates, wall time)",
    )
    _add_page_options(parser)
    return parser


def _add_page_options(parser: argparse.ArgumentParser) -> None:
    """What rewrites files instead of ranking: the board's migration, the README's and the pages' tables."""
    parser.add_argument(
        "--migrate",
        action="store_true",
        help=f"rewrite the board in the current format (version {SCHEMA_VERSION}) if it is older, and stop",
    )
    parser.add_argument(
        "--export",
        nargs=2,
        metavar=("FORMAT", "PATH"),
        help=f"write the board in another tool's format and stop: {', '.join(EXPORT_FORMATS)} (marl-eval's raw-data "
        "JSON, for its and rliable's plots); an existing PATH is refused unless --force",
    )
    parser.add_argument("--force", action="store_true", help="with --export: replace an existing PATH")
    parser.add_argument(
        "--readme",
        type=Path,
        nargs="?",
        const=Path("README.md"),
        default=None,
        help="rewrite the generated tables of this README (default: README.md) and of the pages of the docs/ "
        "folder beside it from the boards in the leaderboards/ folder there, adding a page docs/boards/<board>.md "
        "for a board without one",
    )
    parser.add_argument(
        "--check", action="store_true", help="with --readme: change nothing, exit 1 if a page is not up to date"
    )


def _readme(readme: Path, check: bool, reps: int, seed: int) -> int:
    """Rewrite (or with ``check``, compare) the generated blocks of the README and of the documentation pages.

    :returns: 0 when written or up to date, 1 when ``check`` finds a difference.
    :raises LeaderboardError: If the README or a board it names cannot be read.
    """
    if not readme.is_file():
        raise LeaderboardError(f"{readme}: no such file; expected the README to rewrite (--readme PATH)")
    pages = update_pages(readme, readme.parent / "leaderboards", reps, seed)
    for page in pages:
        for label in page.kept:
            print(
                f"{page.path}: {label}: kept as it is (its data, e.g. <board>_agents.csv, is not here)", file=sys.stderr
            )
    stale = [page for page in pages if page.changed]
    if check:
        for page in stale:
            print(
                f"{page.path} is not up to date: {', '.join(page.changed)}; run python -m ind_sb3.leaderboard --readme"
            )
        if not stale:
            print(f"{readme} and {len(pages) - 1} documentation page(s) are up to date")
        return 1 if stale else 0
    for page in pages:
        if page.changed:
            page.path.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_text(page.path, page.text)
        print(
            f"{page.path}: {len(page.changed)} block(s) rewritten"
            + (f" ({', '.join(page.changed)})" if page.changed else "")
        )
        if any(label.startswith("page:") for label in page.changed):
            print(f"{page.path}: a new board's page; add it to the nav of mkdocs.yml")
    return 0


@command(errors=(LeaderboardError,))
def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI: print the ranked markdown table(s), write the interval and learning-curve PNGs.

    :param argv: Arguments without the program name; ``None`` reads ``sys.argv[1:]``.
    :returns: 0 on success, 2 on bad input (after one ``error: ...`` line on stderr); with ``--readme --check``,
        1 when the README is not up to date.
    """
    parser = _build_parser()
    args = parser.parse_args(argv)
    if (args.leaderboard is None) == (args.readme is None):
        parser.error("give a leaderboard CSV, or --readme (not both)")
    if args.check and args.readme is None:
        parser.error("--check goes with --readme")
    if args.force and args.export is None:
        parser.error("--force goes with --export")
    try:
        if args.readme is not None:
            return _readme(args.readme, args.check, args.reps, args.seed)
        source: Path = args.leaderboard
        if args.export is not None:
            fmt, path = args.export
            return _export(source, fmt, path, force=args.force)
        if args.migrate:
            version = migrate_board(source)
            done = "already in" if version == SCHEMA_VERSION else f"rewritten from format {version} to"
            print(f"{source}: {done} format {SCHEMA_VERSION}")
            return 0
        return _rank(args, source)
    except OSError as exc:
        raise LeaderboardError(f"cannot write the plots: {exc}; expected a writable --out directory") from None


def _export(source: Path, fmt: str, path: str, force: bool) -> int:
    """The ``--export FORMAT PATH`` command.

    :returns: 0.
    :raises LeaderboardError: On an unknown format, an existing path without ``force``, or an unreadable board.
    """
    if fmt not in EXPORT_FORMATS:
        raise LeaderboardError(f"unknown export format {fmt!r}; accepted: {', '.join(EXPORT_FORMATS)}")
    out = Path(path)
    if out.exists() and not force:
        raise LeaderboardError(f"{out} exists; give --force to replace it, or another PATH")
    board = read_leaderboard(source)
    try:
        print(write_marl_eval([board], out))
    except OSError as exc:
        raise LeaderboardError(f"cannot write {out}: {exc.strerror or exc}; expected a writable PATH") from None
    return 0


def _rank(args: argparse.Namespace, source: Path) -> int:
    """The ranking command: print the tables, draw the figures.

    :returns: 0.
    :raises LeaderboardError: On a malformed or empty board.
    """
    df = read_leaderboard(source)
    if df.empty:
        raise LeaderboardError(f"{source}: has a header but no runs; expected at least one row")
    summary = summarize(df, metric=args.metric, reps=args.reps, seed=args.seed)
    if summary.empty:
        raise LeaderboardError(f"{source}: no run has a value for {args.metric}; expected at least one number")
    out_dir: Path = args.out if args.out is not None else source.parent
    intervals_png = plot_intervals(summary, out_dir / intervals_filename(source.stem, args.metric))
    curves_line = draw_learning_curves(df, out_dir / f"{source.stem}_curves.png", args.window)
    gain = improvement(df, args.metric, args.reps, args.seed)
    heldout_line = draw_heldout_curves(df, out_dir / f"{source.stem}_heldout.png", args.reps, args.seed)
    agents = agent_results(df, args.reps, args.seed)
    agents_line = draw_agent_results(agents, out_dir / f"{source.stem}_agents.png")
    print(to_markdown(summary))
    print()
    print(
        f"IQM = interquartile mean; [{100 * summary.attrs['confidence']:g}% CI] = stratified-bootstrap "
        f"percentile interval over seeds ({args.reps} reps, seed {args.seed}); ranked by IQM, "
        f"{'higher' if summary.attrs['higher_is_better'] else 'lower'} is better. {describe_sets(summary)}"
    )
    if not gain.empty:
        print()
        print(
            f"Probability of improvement of each learner over each baseline (rliable's P(X > Y): the share of pairs "
            f"of a learner run and a baseline run that the learner wins on {args.metric}, ties 1/2), with "
            f"[{100 * summary.attrs['confidence']:g}% CI] = stratified-bootstrap interval over runs:"
        )
        print()
        print(improvement_markdown(gain))
    if not agents.table.empty:
        print()
        print("Per agent (agent_0 spawns rearmost), final evaluations: IQM over seeds [95% CI from 2 seeds on]:")
        print()
        print(agents_markdown(agents.table))
    boards = budget_boards(source)
    if len(boards) > 1:  # the same experiment trained for other budgets (benchmark --episodes N)
        print()
        print(f"Per training budget, with {', '.join(str(path) for path in boards[1:])}:")
        print()
        print(
            budgets_markdown(
                pd.concat([df, *(read_leaderboard(path) for path in boards[1:])]), args.metric, args.reps, args.seed
            )
        )
    if args.runs:
        print()
        print(runs_markdown(df))
        print()
    print(f"intervals plot: {intervals_png}")
    for line in (curves_line, heldout_line, agents_line):
        if line is not None:
            print(line)
    return 0


if __name__ == "__main__":
    # The package's own module, not this __main__ copy, so that the library and this CLI share one module state.
    from ind_sb3.leaderboard import main as _package_main

    raise SystemExit(_package_main())
