"""Markdown tables of a leaderboard: rankings, probability of improvement, per-run and per-method tables."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

from ind_sb3.results.metrics import METRIC_INFO, METRICS
from ind_sb3.results.ranking import improvement, latest_runs, method_labels, ranked_runs, set_keys, summarize
from ind_sb3.results.schema import BOOTSTRAP_REPS, NO_TRAINING, budget_order

__all__ = [
    "budgets_markdown",
    "crossplay_markdown",
    "describe_sets",
    "headline_markdown",
    "improvement_markdown",
    "md_escape",
    "metrics_markdown",
    "runs_markdown",
    "set_heading",
    "to_markdown",
]


def _auto_decimals(values: np.ndarray) -> int:
    """Pick decimals so a whole table reads like ``12.3`` or ``0.052`` consistently.

    :param values: All numbers shown in the table.
    :returns: Number of decimals.
    """
    finite = np.abs(values[np.isfinite(values)])
    largest = float(finite.max()) if finite.size else 0.0
    if largest >= 10:
        return 1
    if largest >= 1:
        return 2
    return 3


def md_escape(text: Any) -> str:
    """Make ``text`` safe inside a markdown table cell.

    :param text: Cell content.
    :returns: Text with pipes escaped and newlines flattened.
    """
    return str(text).replace("|", "\\|").replace("\n", " ")


def set_heading(budget: str, eval_episodes: int | None) -> str:
    """Describe one comparable set, e.g. ``training budget 1000 episodes, 100 evaluation episodes per run``.

    :param budget: The set's train_budget.
    :param eval_episodes: The set's evaluation episodes per run.
    :returns: The text.
    """
    trained = "baselines only (no training)" if budget == NO_TRAINING else f"training budget {budget}"
    evaluated = "" if eval_episodes is None else f", {eval_episodes} evaluation episodes per run"
    return trained + evaluated


def to_markdown(summary_df: pd.DataFrame, decimals: int | None = None) -> str:
    """Render a :func:`~ind_sb3.results.ranking.summarize` result as plain markdown tables, one method per line.

    Point estimates and intervals are shown as ``12.3 [10.1, 14.2]``. A summary of several rankings (ranking
    names, training budgets or evaluation-episode counts) gives one table per ranking, each under a bold line naming
    it (with the ranking name where there are several), with the baselines in every table; a single ranking gives
    a single table without that line.

    :param summary_df: Output of :func:`~ind_sb3.results.ranking.summarize`.
    :param decimals: Decimals for all numbers; ``None`` chooses from the magnitude of the values.
    :returns: The tables, lines joined with ``\\n`` (no trailing newline).
    """
    metric = summary_df.attrs.get("metric", "value")
    pct = f"{100 * summary_df.attrs.get('confidence', 0.95):g}%"
    shown = ["mean", "mean_ci_low", "mean_ci_high", "iqm", "iqm_ci_low", "iqm_ci_high", "std"]
    d = _auto_decimals(summary_df[shown].to_numpy(dtype=np.float64).ravel()) if decimals is None else decimals
    keys = list(zip(summary_df["experiment"], set_keys(summary_df), strict=True))
    labels = method_labels(summary_df)
    set_order = list(dict.fromkeys(keys))
    with_experiment = len({experiment for experiment, _ in set_order}) > 1

    def interval(point: float, low: float, high: float) -> str:
        return f"{point:.{d}f} [{low:.{d}f}, {high:.{d}f}]"

    blocks = []
    for experiment, set_key in set_order or [("", ("", None))]:
        members = [i for i, k in enumerate(keys) if k == (experiment, set_key)]
        header = ["rank", "algo", "seeds", f"IQM {metric} [{pct} CI]", f"mean {metric} [{pct} CI]", "std"]
        align = ["---:", ":---", "---:", "---:", "---:", "---:"]
        lines = ["| " + " | ".join(md_escape(h) for h in header) + " |", "| " + " | ".join(align) + " |"]
        if len(set_order) > 1:
            name = (f"{experiment}, " if with_experiment else "") + set_heading(*set_key)
            lines = [f"**{md_escape(name)}**", "", *lines]
        for i in members:
            r = summary_df.iloc[i]
            cells = [str(r["rank"]), md_escape(labels[i]), str(r["n_seeds"])]
            cells += [
                interval(r["iqm"], r["iqm_ci_low"], r["iqm_ci_high"]),
                interval(r["mean"], r["mean_ci_low"], r["mean_ci_high"]),
                f"{r['std']:.{d}f}",
            ]
            lines.append("| " + " | ".join(cells) + " |")
        blocks.append("\n".join(lines))
    return "\n\n".join(blocks)


def improvement_markdown(improvement_df: pd.DataFrame) -> str:
    """Render :func:`~ind_sb3.results.ranking.improvement` as markdown: per set a table of learners (rows) by
    baselines (columns), each
    cell ``0.83 [0.61, 1.00]``; under a bold line naming the set when there are several.

    :param improvement_df: Output of :func:`~ind_sb3.results.ranking.improvement`.
    :returns: The tables (empty text when there is nothing to compare).
    """
    metric = improvement_df.attrs.get("metric", "score")
    pct = f"{100 * improvement_df.attrs.get('confidence', 0.95):g}%"
    relation = ">" if improvement_df.attrs.get("higher_is_better", True) else "<"
    keys = list(zip(improvement_df["experiment"], set_keys(improvement_df), strict=True))
    set_order = list(dict.fromkeys(keys))
    with_experiment = len({experiment for experiment, _ in set_order}) > 1
    blocks = []
    for experiment, set_key in set_order:
        members = improvement_df[[k == (experiment, set_key) for k in keys]]
        baselines = list(dict.fromkeys(members["baseline"]))
        header = [f"P(learner's {metric} {relation} baseline's) [{pct} CI]", *baselines]
        lines = [
            "| " + " | ".join(md_escape(h) for h in header) + " |",
            "| " + " | ".join([":---", *["---:"] * len(baselines)]) + " |",
        ]
        if len(set_order) > 1:
            name = (f"{experiment}, " if with_experiment else "") + set_heading(*set_key)
            lines = [f"**{md_escape(name)}**", "", *lines]
        for learner, rows in members.groupby("learner", sort=False):
            cells = {r.baseline: f"{r.probability:.2f} [{r.ci_low:.2f}, {r.ci_high:.2f}]" for r in rows.itertuples()}
            n_seeds = int(rows["n_learner"].iloc[0])
            label = md_escape(f"{learner} ({n_seeds} seed{'' if n_seeds == 1 else 's'})")
            lines.append("| " + " | ".join([label, *(cells.get(b, "") for b in baselines)]) + " |")
        blocks.append("\n".join(lines))
    return "\n\n".join(blocks)


def describe_sets(summary_df: pd.DataFrame) -> str:
    """One sentence saying which training budgets and evaluation sizes the rankings of a summary are for.

    :param summary_df: Output of :func:`~ind_sb3.results.ranking.summarize`.
    :returns: The sentence.
    """
    sets = list(dict.fromkeys(set_keys(summary_df)))
    if len(sets) == 1:
        return f"Runs compared: {set_heading(*sets[0])} (baselines do not train)."
    return (
        f"{len(sets)} separate rankings, one per training budget and number of evaluation episodes: runs "
        "trained for different budgets are never ranked together; baselines, which do not train, join every "
        "ranking of their number of evaluation episodes."
    )


def runs_markdown(df: pd.DataFrame) -> str:
    """One line per learner run (the last row of each cell): its budget, training steps, evaluation and wall time.

    :param df: Leaderboard rows, e.g. from :func:`~ind_sb3.results.board_io.read_leaderboard`.
    :returns: A markdown table (header only if no run trained).
    """
    runs = ranked_runs(df)
    learners = runs[runs["train_budget"] != NO_TRAINING]
    with_experiment = learners["experiment"].nunique() > 1
    header = [*(["experiment"] if with_experiment else []), "algo", "seed", "train budget", "train env steps"]
    header += ["eval episodes", "score", "crash rate", "spawn crash rate", "wall time [min]"]
    align = [*([":---"] if with_experiment else []), ":---", "---:", "---:", "---:"] + ["---:"] * 5

    def number(value: Any, spec: str) -> str:
        return "" if pd.isna(value) else format(float(value), spec)

    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join(align) + " |"]
    for r in learners.itertuples(index=False):
        cells = [*([md_escape(r.experiment)] if with_experiment else []), md_escape(r.algo), str(r.seed)]
        cells += [md_escape(r.train_budget), number(r.train_env_steps, ".0f"), number(r.eval_episodes, ".0f")]
        cells += [number(r.score, ".2f"), number(r.crash_rate, ".3f"), number(r.spawn_crash_rate, ".3f")]
        cells.append(number(r.wall_time_s / 60 if not pd.isna(r.wall_time_s) else r.wall_time_s, ".0f"))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def budgets_markdown(df: pd.DataFrame, metric: str = "score", reps: int = BOOTSTRAP_REPS, seed: int = 0) -> str:
    """One line per method, one column per training budget: the budget axis of a board and its longer-budget
    siblings, each cell ``IQM [95% CI] (seeds)`` as in the rankings.

    Baselines do not train: they fill the ``no training`` column only. A method is named as in the rankings
    (``algo``, or ``algo [config hash]`` where one budget has the algo twice); methods keep the order of their
    first ranking, budgets go ascending.

    :param df: Leaderboard rows of one experiment and one evaluation-episode count, any number of budgets.
    :param metric: The metric.
    :param reps: Bootstrap replicates, as the leaderboard command's default.
    :param seed: Bootstrap seed, as the leaderboard command's default.
    :returns: The table and a line saying what it shows, joined with ``\\n``; empty without rows.
    """
    summary = summarize(df, metric, reps, seed)
    if summary.empty:
        return ""
    runs = latest_runs(df)
    baselines = set(runs.loc[runs["train_budget"] == NO_TRAINING, "algo"])
    d = _auto_decimals(summary[["iqm", "iqm_ci_low", "iqm_ci_high"]].to_numpy(dtype=np.float64).ravel())
    budgets = sorted({str(b) for b in summary["train_budget"]} - {NO_TRAINING}, key=budget_order)
    columns = ([NO_TRAINING] if baselines else []) + budgets
    cells: dict[str, dict[str, str]] = {}
    for label, r in zip(method_labels(summary), summary.itertuples(index=False), strict=True):
        column = NO_TRAINING if r.algo in baselines else str(r.train_budget)
        cell = f"{r.iqm:.{d}f} [{r.iqm_ci_low:.{d}f}, {r.iqm_ci_high:.{d}f}] ({r.n_seeds})"
        cells.setdefault(label, {}).setdefault(column, cell)  # a baseline is in every budget's ranking: once
    heads = ["no training" if c == NO_TRAINING else c for c in columns]
    lines = [
        "| " + " | ".join(["method", *(md_escape(h) for h in heads)]) + " |",
        "| " + " | ".join([":---", *("---:" for _ in columns)]) + " |",
    ]
    for label, row in cells.items():
        lines.append("| " + " | ".join([md_escape(label), *(row.get(c, "") for c in columns)]) + " |")
    pct = f"{100 * summary.attrs['confidence']:g}%"
    lines += ["", f"IQM {md_escape(metric)} over seeds [{pct} stratified-bootstrap CI] (seeds), per training budget."]
    return "\n".join(lines)


def metrics_markdown(df: pd.DataFrame) -> str:
    """Every evaluation metric of every method: per ranking (by score), one line per method with the IQM over seeds
    of each metric of :data:`ind_sb3.results.metrics.METRICS` (an empty cell where no run has a value).

    :param df: Leaderboard rows, e.g. from :func:`~ind_sb3.results.board_io.read_leaderboard`.
    :returns: The tables, under a bold line per ranking when there are several.
    """
    by_score = summarize(df, "score", reps=1)  # only the IQM points are shown: the bootstrap does not matter

    def methods(summary: pd.DataFrame) -> list[tuple[Any, ...]]:
        return list(zip(summary["experiment"], set_keys(summary), summary["algo"], summary["config_hash"], strict=True))

    iqms: dict[tuple[tuple[Any, ...], str], float] = {}
    for metric in METRICS:
        summary = by_score if metric == "score" else summarize(df, metric, reps=1)
        iqms.update({(method, metric): iqm for method, iqm in zip(methods(summary), summary["iqm"], strict=True)})
    rows = methods(by_score)
    labels = method_labels(by_score)
    set_order = list(dict.fromkeys((experiment, key) for experiment, key, *_ in rows))
    with_experiment = len({experiment for experiment, _ in set_order}) > 1
    blocks = []
    for experiment, key in set_order:
        lines = [
            "| algo | seeds | " + " | ".join(f"IQM {metric}" for metric in METRICS) + " |",
            "| :--- | ---: | " + " | ".join("---:" for _ in METRICS) + " |",
        ]
        if len(set_order) > 1:
            name = (f"{experiment}, " if with_experiment else "") + set_heading(*key)
            lines = [f"**{md_escape(name)}**", "", *lines]
        for i, method in enumerate(rows):
            if method[:2] != (experiment, key):
                continue
            cells = [md_escape(labels[i]), str(by_score["n_seeds"].iloc[i])]
            for metric in METRICS:
                value = iqms.get((method, metric))
                cells.append("" if value is None else f"{value:.{METRIC_INFO[metric].decimals}f}")
            lines.append("| " + " | ".join(cells) + " |")
        blocks.append("\n".join(lines))
    return "\n\n".join(blocks)


def headline_markdown(boards: list[tuple[str, pd.DataFrame]], reps: int = BOOTSTRAP_REPS, seed: int = 0) -> str:
    """Every board in one table: its best learner without rules against its best baseline, and, where the board
    has rows behind rules, its best learner behind rules against the best baseline behind the same rules.

    Per board, the learner with the highest IQM score of the rankings without rules (:func:`summarize`'s sets),
    and the baseline with the highest IQM score of that same ranking. Then, if learners ran behind rules, the one
    with the highest IQM score of those rankings and the best baseline that drove behind the same rules (always-IDLE,
    always-SLOWER or random; IDM/MOBIL, whose vehicles drive themselves, stands on the row without rules). Each
    with its seeds, training budget, IQM score [95% CI], IQM crash rate and IQM success rate, then the probability
    that a run of the learner beats a run of the baseline on score (:func:`~ind_sb3.results.ranking.improvement`).
    A board without a learner (or without a baseline) shows what it has.

    :param boards: (board name, leaderboard rows) in the order to show.
    :param reps: Bootstrap replicates, as the leaderboard command's default.
    :param seed: Bootstrap seed, as the leaderboard command's default.
    :returns: The table and a line saying what it shows, joined with ``\\n``; empty without boards.
    """
    if not boards:
        return ""
    method_head = ["seeds", "training", "IQM score [95% CI]", "IQM crash rate", "IQM success rate"]
    header = ["board", "rules", "best learner", *method_head, "best baseline", *method_head]
    header += ["P(learner's score > baseline's) [95% CI]"]
    align = [":---", ":---", *[":---", "---:", ":---", "---:", "---:", "---:"] * 2, "---:"]
    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join(align) + " |"]
    for name, df in boards:
        for rules, cells in _headline_rows(df, reps, seed):
            lines.append("| " + " | ".join([md_escape(name), md_escape(rules or "none"), *cells]) + " |")
    lines += [
        "",
        "Per board, the learner with the highest IQM score without rules and the best baseline of its ranking (same "
        "road, training budget and evaluation episodes); where learners ran behind rules, also the best of those "
        "beside the best baseline behind the same rules (a learner behind rules is a hybrid: its margin over that "
        "baseline is what the learned part adds). IQM over seeds with 95% stratified-bootstrap intervals.",
    ]
    return "\n".join(lines)


class RankedBoard:
    """One board ranked by IQM score, for the headline (:func:`_headline_rows`) and the targets
    (:mod:`ind_sb3.results.targets`): a ranked method's IQMs and cells, and the probability of improvement of a
    learner over a baseline."""

    def __init__(self, df: pd.DataFrame, reps: int, seed: int, baseline_algos: set[str]) -> None:
        self.by_score = summarize(df, "score", reps, seed)
        #: IQM points only
        self.others = {metric: summarize(df, metric, reps=1) for metric in ("crash_rate", "success_rate")}
        self.labels = method_labels(self.by_score)
        self.baseline_algos = baseline_algos
        trained = ~self.by_score["algo"].isin(baseline_algos)
        self.pairs = improvement(df, "score", reps, seed) if trained.any() else None

    def best(self, mask: pd.Series) -> int | None:
        scores = self.by_score["iqm"].where(mask)
        return int(scores.idxmax()) if scores.notna().any() else None

    def iqm(self, metric: str, i: int) -> float:
        """Method ``i``'s IQM of ``crash_rate`` or ``success_rate`` (NaN where the board has none)."""
        r, frame = self.by_score.loc[i], self.others[metric]
        same = (frame["experiment"] == r["experiment"]) & (frame["algo"] == r["algo"])
        same &= (frame["config_hash"].astype(str) == str(r["config_hash"])) & (
            frame["train_budget"] == r["train_budget"]
        )
        value = frame.loc[same, "iqm"]
        return float(value.iloc[0]) if same.any() and pd.notna(value.iloc[0]) else float("nan")

    def cells(self, i: int | None) -> list[str]:
        """A method's cells: its label, seeds, training budget, IQM score [CI], crash and success rates."""
        if i is None:
            return [""] * 6
        r = self.by_score.loc[i]
        rates = [f"{value:.3f}" if pd.notna(value) else "" for value in (self.iqm(m, i) for m in self.others)]
        training = "none" if r["algo"] in self.baseline_algos else str(r["train_budget"])
        score = f"{r['iqm']:.1f} [{r['iqm_ci_low']:.1f}, {r['iqm_ci_high']:.1f}]"
        return [md_escape(self.labels[i]), str(r["n_seeds"]), md_escape(training), score, *rates]

    def improvement_of(self, learner: int, baseline: int) -> pd.Series | None:
        """P(learner > baseline) on score with its interval (``probability``, ``ci_low``, ``ci_high``), or None."""
        if self.pairs is None:
            return None
        pairs, by_score = self.pairs, self.by_score
        match = pairs[
            (pairs["learner"] == self.labels[learner])
            & (pairs["baseline"] == self.labels[baseline])
            & (pairs["experiment"] == by_score.loc[learner, "experiment"])
            & (pairs["train_budget"] == by_score.loc[learner, "train_budget"])
        ]
        return match.iloc[0] if len(match) else None

    def probability(self, learner: int | None, baseline: int | None) -> str:
        """P(learner > baseline) [CI], or empty."""
        m = None if learner is None or baseline is None else self.improvement_of(learner, baseline)
        return "" if m is None else f"{m['probability']:.2f} [{m['ci_low']:.2f}, {m['ci_high']:.2f}]"

    def row(self, learner: int | None, baseline: int | None) -> list[str]:
        return [*self.cells(learner), *self.cells(baseline), self.probability(learner, baseline)]


def _headline_rows(df: pd.DataFrame, reps: int, seed: int) -> list[tuple[str, list[str]]]:
    """One board's rows of :func:`headline_markdown`: (rules, cells) without rules, then behind rules if any."""
    runs = ranked_runs(df)
    rules_of = dict(zip(runs["experiment"], runs["rules"].fillna("").astype(str), strict=True)) if len(runs) else {}
    ranked = RankedBoard(df, reps, seed, set(runs.loc[runs["train_budget"] == NO_TRAINING, "algo"]))
    by_score = ranked.by_score
    keys = list(zip(by_score["experiment"], set_keys(by_score), strict=True))
    trained = ~by_score["algo"].isin(ranked.baseline_algos)
    ruled = by_score["experiment"].map(lambda e: bool(rules_of.get(e, "")))
    # Methods whose own runs drove behind their ranking's rules (not IDM/MOBIL, which joins from the road without).
    behind_rules = {(e, str(a)) for e, a in zip(runs["experiment"], runs["algo"], strict=True) if rules_of.get(e, "")}
    own_rules = pd.Series(
        [(e, str(a)) in behind_rules for e, a in zip(by_score["experiment"], by_score["algo"], strict=True)],
        index=by_score.index,
    )
    out = []
    learner = ranked.best(trained & ~ruled)
    in_set = pd.Series([learner is None or key == keys[learner] for key in keys], index=by_score.index)
    baseline = ranked.best(~trained & ~ruled & in_set)
    if learner is not None or baseline is not None or not ruled.any():
        out.append(("", ranked.row(learner, baseline)))
    hybrid = ranked.best(trained & ruled)
    if hybrid is not None:
        in_set = pd.Series([key == keys[hybrid] for key in keys], index=by_score.index)
        behind = ranked.best(~trained & own_rules & in_set)
        out.append((rules_of[by_score.loc[hybrid, "experiment"]], ranked.row(hybrid, behind)))
    return out


def crossplay_markdown(summaries: Sequence[Mapping[str, Any]]) -> str:
    """Cross-play summaries (``python -m ind_sb3.crossplay``'s ``.yaml``) as one table: per learner row, the
    self-play and cross-play score and crash rate with the gap, and each baseline partner's column; every value
    the mean over the evaluated seeds with its bootstrap interval."""
    if not summaries:
        return "No cross-play on this board yet (`python -m ind_sb3.crossplay leaderboards/<board>.csv ALGO`)."
    baselines = sorted({key.removeprefix("with_") for s in summaries for key in s["score"] if key.startswith("with_")})
    columns = ["self_play", "cross_play", "gap", *(f"with_{b}" for b in baselines)]
    header = ["algo", "rules", "seeds", "eval seed x episodes"]
    for metric in ("score", "crash_rate"):
        header += [f"{metric.replace('_', ' ')}: {c.replace('_', ' ').replace('with ', 'beside ')}" for c in columns]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for summary in summaries:
        cells = [
            md_escape(summary["algo"]),
            md_escape(summary.get("rules") or "none"),
            str(len(summary["seeds"])),
            f"{summary['eval_seed']} x {summary['episodes']}",
        ]
        for metric, digits in (("score", 1), ("crash_rate", 3)):
            for column in columns:
                value = summary[metric].get(column)
                cells.append(
                    "" if value is None else f"{value[0]:.{digits}f} [{value[1]:.{digits}f}, {value[2]:.{digits}f}]"
                )
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)
