"""``python -m ind_sb3.crossplay``: cross-play of a board row's seeds, and its learners among baseline partners.

Example::

    python -m ind_sb3.crossplay leaderboards/merge.csv idqn                  # every (seed, partner seed) pair
    python -m ind_sb3.crossplay leaderboards/merge.csv idqn --partners idm   # and each seed among IDM/MOBIL
    python -m ind_sb3.crossplay leaderboards/merge.csv idqn --runs runs/benchmark/merge/merge__idqn__s*

Independent learners train beside one set of partners: their co-learners of the same seed. For every pair of the
row's seeds (evaluated seed ``i``, partner seed ``j``), each agent of run ``i`` drives its own slot in turn while
run ``j``'s agents drive the other slots (:mod:`ind_sb3.evaluation.partners`; slots are positions, so every agent
keeps the start it trained from), all on the same held-out scenes (evaluation seed ``--seed``). A cell's value is
the mixed team's joint metric averaged over the passes; the diagonal ``i = j`` is the run's own evaluation
(self-play). Reported, for score, crash rate and success rate, each with a bootstrap interval over the evaluated
seeds (10,000 resamples): the self-play mean, the cross-play mean (off-diagonal, per evaluated seed the mean over
its partner seeds), and the **cross-play gap**, self-play minus cross-play per evaluated seed: how much a seed's
agents lean on partners that learned beside them. ``--partners idm`` (or another baseline) adds a column: each
seed's agents, one at a time, among that baseline's vehicles in the other controlled slots (mixed autonomy).

Run folders: the row's ``run_dir`` (as given, then relative to the project root), else the zoo's
(``zoo/<board>/<algo>/s<seed>``, ``python -m ind_sb3.zoo``), or ``--runs`` (each checked to be the row's: same
experiment, board name, seed, road and rules). Every evaluation lands in the evaluated run's
folder (``eval/seed<s>__ep<n>__partners-...``), and an evaluation found there is read, not run again, so a killed
cross-play resumes where it stopped. Writes ``crossplay/<board stem>__<algo>.csv`` (one row per cell), ``.yaml``
(the summary) and ``.png`` (the heat map) in the board's folder (or at ``--out PREFIX``), ``__eval<M>`` added for
another ``--episodes``; existing files are refused unless ``--force``. The README's ``crossplay`` block of the board
shows every such summary (``python -m ind_sb3.leaderboard --readme``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import yaml

from ind_sb3.cli import ArgumentParser, check_evaluation_counts, command
from ind_sb3.config import ConfigError
from ind_sb3.evaluation.loop import DEFAULT_EVAL_EPISODES
from ind_sb3.evaluation.partners import evaluate_with_partners, parse_partners, partners_tag
from ind_sb3.evaluation.policies import BASELINES
from ind_sb3.evaluation.runs import evaluate_run_dir, evaluation_dir, read_run_config
from ind_sb3.results.atomic import atomic_write_text
from ind_sb3.results.board_io import read_leaderboard
from ind_sb3.results.plots import new_figure, save_figure
from ind_sb3.results.schema import BOOTSTRAP_REPS, LeaderboardError
from ind_sb3.results.stats import bootstrap_ci, mean
from ind_sb3.zoo import row_runs

#: The metrics of a cross-play table (the mixed team's joint values).
CROSSPLAY_METRICS = ("score", "crash_rate", "success_rate")

__all__ = ["CROSSPLAY_METRICS", "crossplay_summary", "main", "run_crossplay"]


def _cached(folder: Path) -> dict[str, Any] | None:
    path = folder / "eval_summary.yaml"
    if not path.is_file():
        return None
    data = yaml.safe_load(path.read_text())
    return data if isinstance(data, dict) and "summary" in data else None


def _self_play(run: Path, episodes: int, seed: int) -> tuple[dict[str, Any], Path]:
    folder = evaluation_dir(run, seed, episodes)
    cached = _cached(folder)
    if cached is None:
        _, summary = evaluate_run_dir(run, episodes, seed)
        return summary, folder
    return cached["summary"], folder


def _with_partners(run: Path, spec: str, episodes: int, seed: int) -> tuple[dict[str, Any], Path]:
    exp, _ = read_run_config(run)  # the agents only: the evaluation loads the models
    agents = [f"agent_{i}" for i in range(len(exp.algo))]
    folder = evaluation_dir(run, seed, episodes, suffix=partners_tag(parse_partners(spec), agents, agents))
    cached = _cached(folder)
    if cached is None:
        _, document, folder = evaluate_with_partners(run, spec, episodes=episodes, seed=seed)
        return document["summary"], folder
    return cached["summary"], folder


def _own(summary: Mapping[str, Any]) -> float:
    """The evaluated agents' own mean score (every agent's, for self-play)."""
    return float(np.mean([v["score"] for k, v in summary.items() if k != "joint"]))


def run_crossplay(
    runs: Mapping[int, Path],
    algo: str,
    episodes: int = DEFAULT_EVAL_EPISODES,
    seed: int | None = None,
    baselines: Sequence[str] = (),
    progress: Any = None,
) -> pd.DataFrame:
    """Every cell of the cross-play matrix of ``runs`` (seed -> run folder), and each seed beside ``baselines``.

    :returns: one row per cell: ``algo, evaluated_seed, partner, kind`` (``self``, ``cross`` or ``baseline``),
        ``eval_seed, episodes``, the team's joint :data:`CROSSPLAY_METRICS`, ``own_score`` and ``eval_dir``
    """
    seed = min(runs) if seed is None else seed
    rows = []
    cells = [(i, j) for i in runs for j in runs] + [(i, b) for i in runs for b in baselines]
    for n, (i, partner) in enumerate(cells):
        if partner == i:
            summary, folder = _self_play(runs[i], episodes, seed)
            kind = "self"
        elif isinstance(partner, int):
            summary, folder = _with_partners(runs[i], str(runs[partner]), episodes, seed)
            kind = "cross"
        else:
            summary, folder = _with_partners(runs[i], str(partner), episodes, seed)
            kind = "baseline"
        joint = summary["joint"]
        rows.append(
            {
                "algo": algo,
                "evaluated_seed": i,
                "partner": str(partner),
                "kind": kind,
                "eval_seed": seed,
                "episodes": episodes,
                **{metric: float(joint[metric]) for metric in CROSSPLAY_METRICS},
                "own_score": _own(summary),
                "eval_dir": str(folder),
            }
        )
        if progress is not None:
            progress(n + 1, len(cells), rows[-1])
    return pd.DataFrame(rows)


def _interval(values: np.ndarray, reps: int) -> list[float]:
    low, high = bootstrap_ci(values, mean, reps=reps, seed=0)
    return [float(values.mean()), float(low), float(high)]


def crossplay_summary(cells: pd.DataFrame, reps: int = BOOTSTRAP_REPS) -> dict[str, Any]:
    """Self-play, cross-play and their gap (and each baseline partner's column) per metric, as
    ``[mean, low, high]`` with a bootstrap interval over the evaluated seeds.

    Per evaluated seed ``i``: self ``M[i, i]``, cross the mean of ``M[i, j]`` over the other seeds ``j``, gap
    self minus cross; a baseline partner's value and self minus it likewise.
    """
    seeds = sorted(set(cells["evaluated_seed"]))
    out: dict[str, Any] = {"seeds": [int(s) for s in seeds], "bootstrap_reps": reps}
    for metric in CROSSPLAY_METRICS:
        by = cells.set_index(["evaluated_seed", "partner"])[metric]
        diag = np.array([by[(s, str(s))] for s in seeds])
        cross = np.array(
            [cells[(cells["evaluated_seed"] == s) & (cells["kind"] == "cross")][metric].mean() for s in seeds]
        )
        block: dict[str, Any] = {
            "self_play": _interval(diag, reps),
            "cross_play": _interval(cross, reps),
            "gap": _interval(diag - cross, reps),
        }
        for baseline in sorted(set(cells.loc[cells["kind"] == "baseline", "partner"])):
            values = np.array([by[(s, baseline)] for s in seeds])
            block[f"with_{baseline}"] = _interval(values, reps)
            block[f"gap_{baseline}"] = _interval(diag - values, reps)
        out[metric] = block
    return out


def summary_markdown(summary: Mapping[str, Any]) -> str:
    """The summary as a table: one row per metric, ``mean [low, high]`` per column."""
    columns = [c for c in summary["score"] if isinstance(summary["score"][c], list)]
    lines = ["| metric | " + " | ".join(c.replace("_", " ") for c in columns) + " |", "|" + "---|" * (len(columns) + 1)]
    for metric in CROSSPLAY_METRICS:
        cells = [f"{m:.3g} [{lo:.3g}, {hi:.3g}]" for m, lo, hi in (summary[metric][c] for c in columns)]
        lines.append(f"| {metric.replace('_', ' ')} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def plot_matrix(cells: pd.DataFrame, path: Path, title: str) -> Path:
    """Heat maps of the score and crash-rate matrices (evaluated seed x partner), baseline columns at the right."""
    seeds = sorted(set(cells["evaluated_seed"]))
    partners = [str(s) for s in seeds] + sorted(set(cells.loc[cells["kind"] == "baseline", "partner"]))
    fig = new_figure(3.2 * 2 + 0.4 * len(partners), 0.45 * len(seeds) + 1.8)
    axes = fig.subplots(1, 2)
    for ax, metric, cmap in zip(axes, ("score", "crash_rate"), ("viridis", "magma_r"), strict=True):
        matrix = cells.pivot(index="evaluated_seed", columns="partner", values=metric).reindex(
            index=seeds, columns=partners
        )
        image = ax.imshow(matrix.to_numpy(dtype=float), cmap=cmap, aspect="auto")
        for (r, c), value in np.ndenumerate(matrix.to_numpy(dtype=float)):
            red, green, blue, _ = image.cmap(image.norm(value))
            ink = "k" if 0.299 * red + 0.587 * green + 0.114 * blue > 0.5 else "w"  # dark text on light cells
            text = f"{value:.2f}" if metric != "score" else f"{value:.1f}"
            ax.text(c, r, text, ha="center", va="center", fontsize=7, color=ink)
        ax.set_xticks(range(len(partners)), partners)
        ax.set_yticks(range(len(seeds)), [str(s) for s in seeds])
        ax.set_xlabel("partner seed (or baseline)")
        ax.set_ylabel("evaluated seed")
        ax.set_title(metric.replace("_", " "))
        fig.colorbar(image, ax=ax, shrink=0.8)
    fig.suptitle(title, fontsize=9)
    return save_figure(fig, path)


def output_prefix(board: Path, algo: str, episodes: int, out: str | None) -> Path:
    """``<board dir>/crossplay/<board stem>__<algo>`` (``__eval<M>`` for another number of episodes), or ``out``;
    the README's ``crossplay`` block of the board reads the first (:mod:`ind_sb3.results.readme`)."""
    if out:
        return Path(out)
    extra = "" if episodes == DEFAULT_EVAL_EPISODES else f"__eval{episodes}"
    return board.parent / "crossplay" / f"{board.stem}__{algo}{extra}"


def build_parser() -> ArgumentParser:
    parser = ArgumentParser(prog="python -m ind_sb3.crossplay", description=__doc__)
    parser.add_argument("board", metavar="BOARD", help="a leaderboard CSV, e.g. leaderboards/merge.csv")
    parser.add_argument("algo", metavar="ALGO", help="a learner row's algo on it, e.g. idqn")
    parser.add_argument("--runs", nargs="+", metavar="RUN_DIR", help="the row's run folders (default: its run_dir)")
    parser.add_argument(
        "--partners",
        nargs="+",
        default=[],
        metavar="BASELINE",
        help="baseline partner columns, e.g. idm (mixed autonomy): " + ", ".join(BASELINES),
    )
    parser.add_argument("--episodes", type=int, default=DEFAULT_EVAL_EPISODES, metavar="N", help="episodes per cell")
    parser.add_argument(
        "--seed", type=int, metavar="S", help="evaluation seed of every cell (default: the row's lowest seed)"
    )
    parser.add_argument("--out", metavar="PREFIX", help="output prefix (default: beside the board)")
    parser.add_argument("--force", action="store_true", help="replace existing output files")
    return parser


@command(errors=(ConfigError, LeaderboardError))
def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    check_evaluation_counts(args.episodes, args.seed)
    unknown = [p for p in args.partners if p not in BASELINES]
    if unknown:
        raise ConfigError(f"--partners takes baselines, got {', '.join(unknown)}; accepted: {', '.join(BASELINES)}")
    board_path = Path(args.board)
    board = read_leaderboard(board_path)
    prefix = output_prefix(board_path, args.algo, args.episodes, args.out)
    outputs = [prefix.with_name(prefix.name + ext) for ext in (".csv", ".yaml", ".png")]
    existing = [str(p) for p in outputs if p.exists()]
    if existing and not args.force:
        raise ConfigError(f"{', '.join(existing)} exist; give --force to replace them, or --out PREFIX")
    runs = row_runs(board, args.algo, args.runs)
    for name in args.partners:
        parse_partners(name)
    cells = run_crossplay(runs, args.algo, args.episodes, args.seed, args.partners, _progress)
    summary = crossplay_summary(cells)
    row = board[board["algo"] == args.algo].iloc[0]
    summary.update(
        {
            "board": str(board_path),
            "algo": args.algo,
            "rules": str(row["rules"]),
            "eval_seed": int(cells["eval_seed"].iloc[0]),
            "episodes": args.episodes,
        }
    )
    prefix.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(outputs[0], cells.to_csv(index=False))
    atomic_write_text(outputs[1], yaml.safe_dump(summary, sort_keys=False))
    plot_matrix(cells, outputs[2], f"{board_path.stem} {args.algo}: cross-play, evaluation seed {summary['eval_seed']}")
    print(summary_markdown(summary))
    print("wrote: " + ", ".join(map(str, outputs)))
    return 0


def _progress(done: int, total: int, row: Mapping[str, Any]) -> None:
    print(
        f"[{done}/{total}] seed {row['evaluated_seed']} with {row['partner']}: score {row['score']:.2f}, "
        f"crash rate {row['crash_rate']:.3f}",
        flush=True,
    )


if __name__ == "__main__":
    raise SystemExit(main())
