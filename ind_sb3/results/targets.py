"""The learning targets of each board, checked against the boards themselves.

A target (:data:`TARGETS`) asks of one board that some learner **without rules**, over at least five seeds, meet
every one of its conditions on IQMs over seeds: a number (``score >= 12.5``), a baseline of the same ranking
(``success_rate > idle``), the probability that a run of the learner beats a run of a baseline, or a score
interval entirely above a baseline's. :func:`targets_markdown` checks every learner row of the board and of its
budget siblings (``<board>__ep<N>.csv``) and shows, per target, the row that meets it (the best on score), or else
the one that comes nearest (most conditions met, then score), with the conditions it misses; the board pages'
``<!-- board:*:targets -->`` block is that table, rewritten by ``python -m ind_sb3.leaderboard --readme``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import pandas as pd

from ind_sb3.results.markdown import RankedBoard
from ind_sb3.results.ranking import ranked_runs, set_keys
from ind_sb3.results.schema import BOOTSTRAP_REPS, NO_TRAINING

__all__ = ["TARGETS", "Condition", "Target", "TargetCheck", "check_target", "targets_markdown"]

#: The metrics a condition may read.
TARGET_METRICS = ("score", "crash_rate", "success_rate")


@dataclasses.dataclass(frozen=True)
class Condition:
    """One condition on a learner row: ``metric op value``, ``value`` a number or a baseline's IQM.

    ``op`` is ``>=``, ``>`` or ``<=``; ``kind`` is ``value`` (the IQM against ``value`` or the baseline's IQM),
    ``improvement`` (P(the learner's score > the baseline's) >= ``value``) or ``interval`` (the learner's score
    interval's lower end above the baseline's upper end).
    """

    metric: str
    op: str = ">="
    value: float | None = None
    baseline: str | None = None
    kind: str = "value"

    def __post_init__(self) -> None:
        assert self.metric in TARGET_METRICS and self.op in (">=", ">", "<=") and self.kind in KINDS
        assert (self.value is not None) or (self.baseline is not None)

    @property
    def text(self) -> str:
        """The condition as the table writes it."""
        if self.kind == "improvement":
            return f"P(score > {self.baseline}) >= {self.value:g}"
        if self.kind == "interval":
            return f"score interval above {self.baseline}'s"
        bound = self.baseline if self.value is None else f"{self.value:g}"
        return f"{self.metric.replace('_rate', '')} {self.op} {bound}"


KINDS = ("value", "improvement", "interval")


@dataclasses.dataclass(frozen=True)
class Target:
    """A board's target: every condition, met by one learner row without rules over ``min_seeds`` seeds or more."""

    board: str
    conditions: tuple[Condition, ...]
    min_seeds: int = 5


#: The targets of the boards without rules (the learners must drive on their own), as the project set them.
TARGETS: tuple[Target, ...] = (
    Target("paper", (Condition("score", ">=", 21.0), Condition("score", kind="interval", baseline="slower"))),
    Target("light_traffic", (Condition("score", ">=", baseline="idm"), Condition("crash_rate", "<=", 0.05))),
    Target(
        "intersection",
        (
            Condition("score", ">", baseline="idle"),
            Condition("success_rate", ">", baseline="idle"),
            Condition("score", value=0.9, baseline="idle", kind="improvement"),
        ),
    ),
    Target("merge", (Condition("score", ">=", 12.5),)),
    Target("roundabout", (Condition("success_rate", ">=", 0.75), Condition("score", ">", baseline="slower"))),
    Target("racetrack", (Condition("score", ">=", 150.0),)),
)


@dataclasses.dataclass
class TargetCheck:
    """One learner row checked against a target."""

    label: str
    training: str
    seeds: int
    score: tuple[float, float, float]
    crash_rate: float
    success_rate: float
    missed: list[str]

    @property
    def met(self) -> bool:
        return not self.missed


def _compare(value: float, op: str, bound: float) -> bool:
    return bool(value >= bound if op == ">=" else value > bound if op == ">" else value <= bound)


class _Board(RankedBoard):
    """One board's rankings (the headline's :class:`~ind_sb3.results.markdown.RankedBoard`), for checking its
    learner rows."""

    def __init__(self, df: pd.DataFrame, reps: int, seed: int) -> None:
        runs = ranked_runs(df)
        super().__init__(df, reps, seed, set(runs.loc[runs["train_budget"] == NO_TRAINING, "algo"]))
        self.score = self.by_score
        self.keys = list(zip(self.score["experiment"], set_keys(self.score), strict=True))

    def value(self, metric: str, i: int) -> float:
        """Method ``i``'s IQM of ``metric``."""
        return float(self.score.loc[i, "iqm"]) if metric == "score" else self.iqm(metric, i)

    def baseline(self, name: str, i: int) -> int | None:
        """The row of baseline ``name`` in learner row ``i``'s ranking."""
        for j in self.score.index:
            if self.score.loc[j, "algo"] == name and self.keys[j] == self.keys[i]:
                return int(j)
        return None

    def holds(self, condition: Condition, i: int) -> bool:
        j = None if condition.baseline is None else self.baseline(condition.baseline, i)
        if condition.baseline is not None and j is None:
            return False
        if condition.kind == "improvement":
            assert j is not None and condition.value is not None
            match = self.improvement_of(i, j)
            return match is not None and float(match["probability"]) >= condition.value
        if condition.kind == "interval":
            assert j is not None
            return bool(self.score.loc[i, "iqm_ci_low"] > self.score.loc[j, "iqm_ci_high"])
        bound = condition.value if j is None else self.value(condition.metric, j)
        assert bound is not None
        return _compare(self.value(condition.metric, i), condition.op, bound)

    def checks(self, target: Target) -> list[TargetCheck]:
        out = []
        for i in self.score.index:
            r = self.score.loc[i]
            ruled = " + rules " in str(r["experiment"])
            if r["algo"] in self.baseline_algos or ruled or int(r["n_seeds"]) < target.min_seeds:
                continue
            out.append(
                TargetCheck(
                    label=self.labels[i],
                    training=str(r["train_budget"]),
                    seeds=int(r["n_seeds"]),
                    score=(float(r["iqm"]), float(r["iqm_ci_low"]), float(r["iqm_ci_high"])),
                    crash_rate=self.value("crash_rate", i),
                    success_rate=self.value("success_rate", i),
                    missed=[c.text for c in target.conditions if not self.holds(c, i)],
                )
            )
        return out


def check_target(target: Target, df: pd.DataFrame, reps: int = BOOTSTRAP_REPS, seed: int = 0) -> TargetCheck | None:
    """The row that meets ``target`` with the best score, else the nearest (fewest misses, then score); None
    without a learner row of enough seeds.

    :param df: the board's rows with those of its budget siblings (each budget is a ranking of its own)
    """
    checks = _Board(df, reps, seed).checks(target) if len(df) else []
    if not checks:
        return None
    return min(checks, key=lambda c: (len(c.missed), -c.score[0]))


def targets_markdown(boards: Sequence[tuple[str, pd.DataFrame]], reps: int = BOOTSTRAP_REPS, seed: int = 0) -> str:
    """The targets of :data:`TARGETS` whose board is in ``boards`` (name, its rows with its budget siblings'), one
    line each: the target, the row that meets it or comes nearest, its IQMs, and what it misses."""
    frames = dict(boards)
    header = ["board", "target (without rules, IQM over >= 5 seeds)", "met", "best row", "training", "seeds"]
    header += ["IQM score [95% CI]", "IQM crash rate", "IQM success rate", "misses"]
    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join([":---"] * 6 + ["---:"] * 3 + [":---"]) + " |"]
    for target in TARGETS:
        if target.board not in frames:
            continue
        check = check_target(target, frames[target.board], reps, seed)
        wanted = ", ".join(c.text for c in target.conditions)
        if check is None:
            missing = f"(no learner row with {target.min_seeds} seeds)"
            lines.append(f"| {target.board} | {wanted} | no | {missing} |" + " |" * 6)
            continue
        score = f"{check.score[0]:.1f} [{check.score[1]:.1f}, {check.score[2]:.1f}]"
        cells = [target.board, wanted, "yes" if check.met else "no", check.label, check.training, str(check.seeds)]
        cells += [score, f"{check.crash_rate:.3f}", f"{check.success_rate:.3f}", ", ".join(check.missed) or "-"]
        lines.append("| " + " | ".join(cells) + " |")
    lines += [
        "",
        "Per target, the learner row without rules that meets it with the best IQM score, or else the one nearest to "
        "it (fewest conditions missed, then score), over the board and its longer-budget boards; a baseline in a "
        "condition is that baseline's IQM in the same ranking.",
    ]
    return "\n".join(lines)
