"""Rankings of a leaderboard's runs: which runs are comparable, summaries over seeds, probability of improvement.

A row's cell is :func:`ind_sb3.results.schema.row_identity`: (experiment, algo, seed, training budget, evaluation
episodes, config hash). Rows of one cell are re-runs and only the last counts; rows that differ in any of these
are different cells. :func:`summarize` aggregates the runs the rliable way (IQM and mean with stratified-bootstrap
intervals, see :mod:`ind_sb3.results.stats`) in separate rankings per experiment, evaluation-episode count and
training budget: learners trained for different budgets are never ranked together, and baselines (which do not
train, ``train_budget`` ``none``) appear in every budget's ranking. A method is an algo and its config hash.

Rows are compared only with rows scored on the same road behind the same rules (the ``road_hash`` and ``rules``
columns, :func:`ranked_runs`): a learner behind rules is ranked with the baselines behind the same rules, under
the ranking name ``<experiment> + rules <rules>``, and with the baselines whose vehicles drive themselves
(:data:`~ind_sb3.results.schema.SELF_DRIVING_BASELINES`: the rules stand aside for them), which join every rules
ranking of their road.
"""

from __future__ import annotations

from typing import Any, Final, NamedTuple

import numpy as np
import pandas as pd

from ind_sb3.results.schema import (
    BOOTSTRAP_REPS,
    LOWER_IS_BETTER,
    METRIC_COLUMNS,
    NO_TRAINING,
    ROW_IDENTITY,
    SELF_DRIVING_BASELINES,
    LeaderboardError,
    budget_order,
    derived_budget,
    row_identity,
)
from ind_sb3.results.stats import aggregate_runs, probability_of_improvement, probability_of_improvement_ci

__all__ = [
    "RankedMethod",
    "improvement",
    "latest_runs",
    "learner_methods",
    "method_labels",
    "ranked_methods",
    "ranked_runs",
    "set_keys",
    "summarize",
]


_SUMMARY_COLUMNS: Final[list[str]] = [
    "experiment",
    "train_budget",
    "eval_episodes",
    "rank",
    "algo",
    "config_hash",
    "n_seeds",
    "mean",
    "mean_ci_low",
    "mean_ci_high",
    "iqm",
    "iqm_ci_low",
    "iqm_ci_high",
    "std",
]


_IMPROVEMENT_COLUMNS: Final[list[str]] = [
    "experiment",
    "train_budget",
    "eval_episodes",
    "learner",
    "baseline",
    "n_learner",
    "n_baseline",
    "probability",
    "ci_low",
    "ci_high",
]


def with_budget(df: pd.DataFrame) -> pd.DataFrame:
    """``df`` with a ``train_budget`` column, derived from ``train_episodes`` where it is missing or empty.

    :param df: Leaderboard rows.
    :returns: ``df`` itself when every row has a budget, else a copy with the budgets filled in.
    """
    if "train_budget" in df.columns and not (df["train_budget"].astype(str).str.strip() == "").any():
        return df
    if "train_episodes" not in df.columns:
        raise LeaderboardError(
            "cannot tell the runs' training budgets: expected a train_budget or train_episodes column"
        )
    out = df.copy()
    if "train_budget" not in out.columns:
        out["train_budget"] = ""
    unset = out["train_budget"].astype(str).str.strip() == ""
    out.loc[unset, "train_budget"] = [derived_budget(v) for v in out.loc[unset, "train_episodes"]]
    return out


def latest_runs(df: pd.DataFrame) -> pd.DataFrame:
    """Keep one row per cell (:func:`~ind_sb3.results.schema.row_identity`, config hash included): the last one,
    i.e. the most recently appended.

    A re-run of the same cell is not an independent sample; counting both would shrink the CIs.

    :param df: Leaderboard rows.
    :returns: Deduplicated rows in file order, each with a train_budget.
    """
    df = with_budget(df)
    if df.empty:
        return df
    keys = pd.Series([row_identity(r) for r in df[ROW_IDENTITY].to_dict("records")], index=df.index)
    return df[~keys.duplicated(keep="last")]


def _text(df: pd.DataFrame, column: str) -> pd.Series:
    """A column as text, empty where it is missing (a board of format 3 or older read without migration)."""
    if column not in df.columns:
        return pd.Series("", index=df.index, dtype=object)
    return df[column].fillna("").astype(str).str.strip()


def ranked_runs(df: pd.DataFrame) -> pd.DataFrame:
    """:func:`latest_runs` with ``experiment`` set to the name of the ranking each run belongs to: its experiment,
    `` + rules <rules>`` where rules stood between its policies and the road, and `` (road <road_hash>)`` where its
    experiment has rows on more than one road. The board's own experiment name moves to ``board_experiment``.

    :param df: Leaderboard rows.
    :returns: The deduplicated rows, relabelled (a copy).
    """
    runs = latest_runs(df).copy()
    rules, roads = _text(runs, "rules"), _text(runs, "road_hash")
    experiments = runs["experiment"].astype(str)
    several_roads = roads.groupby(experiments).transform("nunique") > 1
    names = experiments.where(rules == "", experiments + " + rules " + rules)
    names = names.where(~several_roads, names + " (road " + roads + ")")
    runs["board_experiment"] = runs["experiment"]
    runs["experiment"] = names
    return runs


def _rankings(runs: pd.DataFrame) -> list[tuple[str, pd.DataFrame]]:
    """(ranking name, rows) of :func:`ranked_runs`' rows: each name's rows, and for a rules ranking the
    self-driving baselines of its experiment and road without rules too."""
    rules = _text(runs, "rules").to_numpy()
    roads = _text(runs, "road_hash").to_numpy()
    names = runs["experiment"].to_numpy()
    boards = runs["board_experiment"].to_numpy()
    joins_any = runs["algo"].isin(SELF_DRIVING_BASELINES).to_numpy() & (runs["train_budget"] == NO_TRAINING).to_numpy()
    out = []
    for name in pd.unique(names):
        mine = names == name
        first = int(np.flatnonzero(mine)[0])  # positions: a frame concatenated from several boards repeats labels
        if rules[first]:
            mine = mine | (joins_any & (rules == "") & (boards == boards[first]) & (roads == roads[first]))
        out.append((str(name), runs[mine]))
    return out


def same_value(column: pd.Series, value: Any) -> pd.Series:
    """Rows of ``column`` equal to ``value``, NaN matching NaN.

    :param column: Values.
    :param value: The value to match.
    :returns: Boolean mask.
    """
    if pd.isna(value):
        return column.isna()
    return column == value


def comparable_sets(runs: pd.DataFrame) -> list[tuple[Any, str, Any, pd.DataFrame]]:
    """Split runs into the sets that may be ranked together.

    Per ranking name (:func:`ranked_runs`: experiment, road and rules) and evaluation-episode count, one set per
    training budget (ascending): the learners trained for that budget plus the baselines, which do not train.
    Without learners, the baselines alone.

    :param runs: :func:`ranked_runs`' rows.
    :returns: (ranking name, train_budget, eval_episodes, rows) per set, in order.
    """
    sets: list[tuple[Any, str, Any, pd.DataFrame]] = []
    for experiment, in_experiment in _rankings(runs):
        for eval_episodes in pd.unique(in_experiment["eval_episodes"]):
            rows = in_experiment[same_value(in_experiment["eval_episodes"], eval_episodes)]
            trained = rows["train_budget"] != NO_TRAINING
            budgets = sorted(pd.unique(rows.loc[trained, "train_budget"]), key=budget_order) or [NO_TRAINING]
            for budget in budgets:
                sets.append((experiment, str(budget), eval_episodes, rows[~trained | (rows["train_budget"] == budget)]))
    return sets


def summarize(
    df: pd.DataFrame,
    metric: str = "score",
    reps: int = BOOTSTRAP_REPS,
    seed: int = 0,
    *,
    confidence: float = 0.95,
    higher_is_better: bool | None = None,
) -> pd.DataFrame:
    """Aggregate the runs of each method: n_seeds, mean, IQM, their CIs and the std, ranked per comparable set.

    The intervals are stratified-bootstrap percentile intervals over seeds
    (:func:`ind_sb3.results.stats.aggregate_runs`); with one seed they collapse to the point. Rows of the same cell
    (:func:`~ind_sb3.results.schema.row_identity`) count once, the last one. Rows whose metric is missing (NaN)
    are left out, so
    ``n_seeds`` is the number of runs actually aggregated.

    Runs are ranked only against comparable runs: per experiment (in order of first appearance), per
    number of evaluation episodes, and per training budget (ascending), each ranking holding the learners
    of that budget plus every baseline (``train_budget`` ``none``, which does not train). A method is one
    (algo, config_hash): an algo name whose runs have several config hashes in one ranking is shown as
    several methods, never pooled. Within a ranking, best first by IQM (ties broken by mean, then algo
    name): descending, except for :data:`~ind_sb3.results.schema.LOWER_IS_BETTER` metrics such as ``crash_rate``, unless
    ``higher_is_better`` says otherwise.

    :param df: Leaderboard rows, e.g. from :func:`~ind_sb3.results.board_io.read_leaderboard`.
    :param metric: Numeric column to aggregate.
    :param reps: Bootstrap replicates.
    :param seed: Bootstrap seed (the same for every group, so results are reproducible).
    :param confidence: Interval coverage in ``(0, 1)``.
    :param higher_is_better: Ranking direction; ``None`` picks it from the metric.
    :returns: Columns experiment, train_budget, eval_episodes, rank, algo, config_hash, n_seeds, mean,
        mean_ci_low, mean_ci_high, iqm, iqm_ci_low, iqm_ci_high, std; ``attrs`` records metric,
        confidence, reps, seed and direction.
    :raises LeaderboardError: If a needed column is missing or the metric is not numeric.
    :raises ValueError: If ``reps < 1`` or ``confidence`` is outside ``(0, 1)``.
    """
    if reps < 1:
        raise ValueError(f"reps must be a positive integer, got {reps!r}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")
    needed = [c for c in ROW_IDENTITY if c != "train_budget"] + [metric]
    missing = [c for c in needed if c not in df.columns]
    if missing:
        raise LeaderboardError(
            f"cannot summarize: missing columns {', '.join(missing)}; expected leaderboard rows with "
            f"{', '.join(ROW_IDENTITY)} and the metric (one of {', '.join(METRIC_COLUMNS)})"
        )
    # An empty frame built without dtypes has object columns; it simply summarizes to no rows.
    if len(df) and not pd.api.types.is_numeric_dtype(df[metric]):
        raise LeaderboardError(f"cannot summarize: column {metric} is not numeric; expected numbers")
    higher = metric not in LOWER_IS_BETTER if higher_is_better is None else higher_is_better

    runs = ranked_runs(df)
    runs = runs[np.isfinite(pd.to_numeric(runs[metric]).to_numpy(dtype=np.float64))]
    out_rows: list[dict[str, Any]] = []
    for experiment, budget, eval_episodes, members in comparable_sets(runs):
        rows = []
        for (algo, config_hash), group in members.groupby(["algo", "config_hash"], sort=False, dropna=False):
            summary = aggregate_runs(group[metric].to_numpy(dtype=np.float64), reps, confidence, seed)
            rows.append(
                {
                    "experiment": experiment,
                    "train_budget": budget,
                    "eval_episodes": eval_episodes,
                    "algo": algo,
                    "config_hash": config_hash,
                    "n_seeds": summary.n,
                    **summary.as_dict(),
                }
            )
        sign = -1.0 if higher else 1.0
        rows.sort(key=lambda r: (sign * r["iqm"], sign * r["mean"], str(r["algo"]), str(r["config_hash"])))
        for rank, r in enumerate(rows, start=1):
            r["rank"] = rank
        out_rows.extend(rows)
    result = pd.DataFrame(out_rows, columns=_SUMMARY_COLUMNS)
    result["rank"] = result["rank"].astype("int64")
    result["n_seeds"] = result["n_seeds"].astype("int64")
    result["eval_episodes"] = result["eval_episodes"].astype("float64")
    result.attrs.update(
        {"metric": metric, "confidence": confidence, "reps": reps, "seed": seed, "higher_is_better": higher}
    )
    return result


def set_keys(summary_df: pd.DataFrame) -> list[tuple[str, Any]]:
    """The (train_budget, eval_episodes) of each summary row; NaN evaluation counts become ``None``.

    :param summary_df: Output of :func:`summarize`.
    :returns: One key per row.
    """
    return [
        (str(b), None if pd.isna(e) else int(e))
        for b, e in zip(summary_df["train_budget"], summary_df["eval_episodes"], strict=True)
    ]


def method_labels(summary_df: pd.DataFrame) -> list[str]:
    """Each summary row's method name: the algo, plus its config hash where one ranking has the algo twice.

    :param summary_df: Output of :func:`summarize`.
    :returns: One label per row.
    """
    ranking = list(zip(summary_df["experiment"], set_keys(summary_df), summary_df["algo"], strict=True))
    return [
        f"{algo} [{config_hash}]" if ranking.count(key) > 1 else str(algo)
        for key, algo, config_hash in zip(ranking, summary_df["algo"], summary_df["config_hash"], strict=True)
    ]


class RankedMethod(NamedTuple):
    """One method of one ranking of :func:`summarize`, with its runs."""

    experiment: Any
    train_budget: str
    eval_episodes: Any
    label: str
    """The method's name as :func:`~ind_sb3.results.markdown.to_markdown` shows it (``algo`` or
    ``algo [config hash]``)."""
    runs: pd.DataFrame
    """Its runs: the last row of each cell, with a finite metric."""

    @property
    def trained(self) -> bool:
        return bool((self.runs["train_budget"] != NO_TRAINING).any())


def ranked_methods(
    df: pd.DataFrame, metric: str = "score", *, higher_is_better: bool | None = None
) -> list[RankedMethod]:
    """Every method of every ranking of :func:`summarize` (per experiment, evaluation episodes and training budget,
    baselines in each), in ranking order, with its runs.

    :param df: Leaderboard rows.
    :param metric: The ranked metric.
    :param higher_is_better: Ranking direction; ``None`` picks it from the metric.
    :returns: The methods, set after set.
    """
    summary = summarize(df, metric, reps=1, higher_is_better=higher_is_better)  # only its order and names are used
    runs = ranked_runs(df)
    runs = runs[np.isfinite(pd.to_numeric(runs[metric]).to_numpy(dtype=np.float64))]
    sets = comparable_sets(runs)
    methods = []
    for label, r in zip(method_labels(summary), summary.itertuples(index=False), strict=True):
        members = next(
            rows
            for experiment, budget, eval_episodes, rows in sets
            if experiment == r.experiment
            and budget == r.train_budget
            and (eval_episodes == r.eval_episodes or (pd.isna(eval_episodes) and pd.isna(r.eval_episodes)))
        )
        mine = (members["algo"] == r.algo) & same_value(members["config_hash"], r.config_hash)
        methods.append(RankedMethod(r.experiment, str(r.train_budget), r.eval_episodes, label, members[mine]))
    return methods


def improvement(
    df: pd.DataFrame,
    metric: str = "score",
    reps: int = BOOTSTRAP_REPS,
    seed: int = 0,
    *,
    confidence: float = 0.95,
    higher_is_better: bool | None = None,
) -> pd.DataFrame:
    """Probability of improvement of every learner over every baseline, per comparable set (rliable's definition).

    For a learner X and a baseline Y of one ranking (:func:`summarize`'s sets: experiment, evaluation episodes,
    training budget), the probability that a run of X beats a run of Y on ``metric``
    (:func:`ind_sb3.results.stats.probability_of_improvement`: the Mann-Whitney U over ``n * m``, ties 1/2; "beats" is
    "lower" for :data:`~ind_sb3.results.schema.LOWER_IS_BETTER` metrics), with a stratified-bootstrap interval over runs
    (:func:`ind_sb3.results.stats.probability_of_improvement_ci`). Methods are named as in
    :func:`~ind_sb3.results.markdown.to_markdown`.

    :param df: Leaderboard rows, e.g. from :func:`~ind_sb3.results.board_io.read_leaderboard`.
    :param metric: Numeric column to compare.
    :param reps: Bootstrap replicates.
    :param seed: Bootstrap seed.
    :param confidence: Interval coverage in ``(0, 1)``.
    :param higher_is_better: Direction; ``None`` picks it from the metric.
    :returns: One row per (set, learner, baseline), learners and baselines in their ranking order; empty when no
        set has both.
    """
    higher = metric not in LOWER_IS_BETTER if higher_is_better is None else higher_is_better
    sign = 1.0 if higher else -1.0
    by_set: dict[tuple[Any, str, Any], list[RankedMethod]] = {}
    for method in ranked_methods(df, metric, higher_is_better=higher):
        by_set.setdefault((method.experiment, method.train_budget, method.eval_episodes), []).append(method)
    out_rows: list[dict[str, Any]] = []
    for (experiment, budget, eval_episodes), methods in by_set.items():
        for learner in (m for m in methods if m.trained):
            for baseline in (m for m in methods if not m.trained):
                x = sign * learner.runs[metric].to_numpy(dtype=np.float64)
                y = sign * baseline.runs[metric].to_numpy(dtype=np.float64)
                low, high = probability_of_improvement_ci(x, y, reps=reps, confidence=confidence, seed=seed)
                out_rows.append(
                    {
                        "experiment": experiment,
                        "train_budget": budget,
                        "eval_episodes": eval_episodes,
                        "learner": learner.label,
                        "baseline": baseline.label,
                        "n_learner": x.size,
                        "n_baseline": y.size,
                        "probability": probability_of_improvement(x, y),
                        "ci_low": low,
                        "ci_high": high,
                    }
                )
    result = pd.DataFrame(out_rows, columns=_IMPROVEMENT_COLUMNS)
    result.attrs.update({"metric": metric, "confidence": confidence, "reps": reps, "higher_is_better": higher})
    return result


def learner_methods(df: pd.DataFrame) -> list[tuple[Any, str, str, pd.DataFrame]]:
    """The learner methods of a leaderboard: (experiment, training budget, method, runs), the last row per cell.

    A method is an algo and its config hash, named ``algo [hash]`` where one experiment and budget has the algo
    with several config hashes. Baselines (``train_budget`` ``none``) are left out.

    :param df: Leaderboard rows.
    :returns: One entry per method, in order of first appearance.
    """
    runs = ranked_runs(df)
    learners = runs[runs["train_budget"] != NO_TRAINING]
    hashes_per_algo = learners.groupby(["experiment", "train_budget", "algo"])["config_hash"].nunique(dropna=False)
    methods = []
    for (experiment, algo, config_hash, budget), group in learners.groupby(
        ["experiment", "algo", "config_hash", "train_budget"], sort=False, dropna=False
    ):
        method = f"{algo} [{config_hash}]" if hashes_per_algo[(experiment, budget, algo)] > 1 else str(algo)
        methods.append((experiment, str(budget), method, group))
    return methods
