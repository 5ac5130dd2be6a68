"""What a leaderboard row holds: its columns, its identity, training budgets, and the board format's versions.

A leaderboard CSV has one row per run with the columns of :data:`LEADERBOARD_COLUMNS`, the last of which,
``schema``, holds the format's version (:data:`SCHEMA_VERSION`) on every row (writers of rows may leave it out).
The version is a column, not a comment line above the header, so that ``pandas.read_csv`` and spreadsheets read a
board as they read any CSV (a ``#`` line would need ``comment="#"`` in pandas and shows up as a stray first row in
Excel), and rows of boards concatenated by hand still say which format they came from.

Each format change is one :class:`Migration` in :data:`MIGRATIONS`, from the version before it: reading an older
board runs the chain up to the current version in memory, and the first write to it
(:func:`ind_sb3.results.board_io.append_row`, or ``python -m ind_sb3.leaderboard BOARD --migrate``) rewrites it
in the current format under its lock. The versions:

1. the first boards: no ``train_budget``, no ``schema`` column;
2. ``train_budget`` after ``seed`` (a v1 row's budget is derived from its ``train_episodes``: every learner on those
   boards trained for an episode budget, which it completed);
3. ``train_timesteps`` renamed ``train_env_steps`` (it counts environment steps, while ``--timesteps`` is a budget per
   model), ``success_rate`` after ``spawn_crash_rate``, and the ``schema`` column. A v2 row's success rate is
   derived only where it is exact: on highway without ``offroad_terminal`` an agent's episode ends by a crash or
   at the time limit, so ``success_rate = 1 - crash_rate``; the row's env config comes from its run folder's
   ``config.yaml`` or from the experiment YAML that reproduces its config hash
   (:mod:`ind_sb3.results.provenance`). Elsewhere the cell stays empty;
4. ``rules`` after ``algo`` and ``road_hash`` after ``config_hash``
   (:func:`ind_sb3.benchmark.cells.cell_identity`): which rules stood between the policies and the road, and which
   road the row was scored on. A ranking compares only rows of one road and one rules set
   (:mod:`ind_sb3.results.ranking`). An older row's two cells are derived from its env config, found as for
   version 3; a row whose env config cannot be found keeps them empty.

Adding a metric: its entry in :data:`ind_sb3.results.metrics.METRIC_INFO`, and a migration here that adds its
column (derived where the older rows determine it, else empty).
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Final, Protocol

from ind_sb3.results.metrics import METRIC_INFO, METRICS

__all__ = [
    "BOOTSTRAP_REPS",
    "LEADERBOARD_COLUMNS",
    "LEGACY_COLUMNS",
    "LOWER_IS_BETTER",
    "METRIC_COLUMNS",
    "MIGRATIONS",
    "NO_TRAINING",
    "NUMERIC_COLUMNS",
    "ROW_IDENTITY",
    "SCHEMA_COLUMN",
    "SCHEMA_VERSION",
    "SELF_DRIVING_BASELINES",
    "UNITS",
    "LeaderboardError",
    "Migration",
    "RowProvenance",
    "budget_order",
    "derived_budget",
    "format_budget",
    "is_budget",
    "row_identity",
]

# A list rather than a tuple: ``df[LEADERBOARD_COLUMNS]`` with a tuple would be read by pandas as
# one (MultiIndex) key.
LEADERBOARD_COLUMNS: Final[list[str]] = [
    "experiment",  # experiment (config) name the run belongs to; summaries are made per experiment
    "algo",  # learner or baseline name: dqn, ppo, random, idle, slower, idm, ...
    "rules",  # rules between the policies and the road (e.g. lane_change+headway3+anticipate); empty when none
    "seed",  # integer seed of the run (training and evaluation)
    "train_budget",  # planned training budget: "<n> episodes" or "<n> timesteps" (per model); "none" for baselines
    "train_episodes",  # episodes played during training (0 for baselines)
    "train_env_steps",  # environment steps taken during training, all agents at once (0 for baselines)
    "eval_episodes",  # number of evaluation episodes the metrics below average over
    "score",  # joint eval score: mean over episodes of the mean over agents of each agent's summed reward
    "score_std",  # std over evaluation episodes of the per-episode joint score
    "avg_reward",  # mean per-step reward, over eval episodes and agents
    "length",  # mean eval episode length in steps
    "crash_rate",  # fraction of eval (episode, agent) pairs that ended in a crash
    "spawn_crash_rate",  # fraction crashed in the first decision step (after the first action and any rules)
    "success_rate",  # fraction of eval (episode, agent) pairs the scenario counts as a success
    "mean_speed",  # mean speed in m/s, over eval episodes and agents
    "distance",  # mean distance driven per episode in m, over eval episodes and agents
    "right_lane_share",  # mean fraction of eval steps spent in the rightmost lane
    "wall_time_s",  # wall-clock seconds of the whole run (training + evaluation)
    "steps_per_s",  # training environment steps per wall-clock second
    "versions",  # versions of the key packages, e.g. "stable-baselines3=2.7.0;highway-env=1.12.0"
    "git_commit",  # commit of this repository the run was made from
    "config_hash",  # hash of the resolved run config, to tell apart same-named runs with other settings
    "road_hash",  # hash of the env id and env config without observation and rules: rows on one road compare
    "run_dir",  # run output directory (holds episodes.csv); relative paths are from the project root
    "finished_at",  # ISO-8601 UTC timestamp of when the run finished
    "schema",  # the board format's version (SCHEMA_VERSION); filled in by the board when a row leaves it out
]

#: The column holding the board format's version on every row.
SCHEMA_COLUMN: Final[str] = "schema"

#: The current board format.
SCHEMA_VERSION: Final[int] = 4

#: Baselines whose vehicles choose their own actions inside the simulation (IDM/MOBIL,
#: ``ind_sb3.evaluation.policies.IDMPolicy.drives_itself``): rules stand aside for them, so their rows (``rules``
#: empty) join every rules ranking of their road.
SELF_DRIVING_BASELINES: Final[frozenset[str]] = frozenset({"idm"})

#: Bootstrap replicates of every interval the boards print (the leaderboard command's and the README blocks'
#: default). With 2,000, a bound could move by a printed digit with the bootstrap seed (a probability of
#: improvement's lower bound read 0.84 or 0.76 depending on it); the percentile bounds' Monte Carlo error shrinks
#: with the square root of the replicates.
BOOTSTRAP_REPS: Final[int] = 10_000

#: ``train_budget`` of a run that did not train (a baseline); such runs join every budget's ranking.
NO_TRAINING: Final[str] = "none"

#: What makes rows comparable, see :func:`row_identity`.
ROW_IDENTITY: Final[list[str]] = ["experiment", "algo", "seed", "train_budget", "eval_episodes", "config_hash"]

_BUDGET_PATTERN: Final[re.Pattern[str]] = re.compile(r"([1-9][0-9]*) (episodes?|timesteps?)")

#: Columns that :func:`ind_sb3.results.ranking.summarize` can aggregate and the CLI accepts as ``--metric``.
METRIC_COLUMNS: Final[list[str]] = [METRICS[0], "score_std", *METRICS[1:], "wall_time_s", "steps_per_s"]

#: Columns that must hold numbers (an empty cell is read as missing).
NUMERIC_COLUMNS: Final[list[str]] = ["seed", "train_episodes", "train_env_steps", "eval_episodes", *METRIC_COLUMNS]

#: Metrics where smaller is better; rankings put the smallest first for these.
LOWER_IS_BETTER: Final[frozenset[str]] = frozenset(
    {*(m.name for m in METRIC_INFO.values() if not m.higher_is_better), "wall_time_s"}
)

#: What each metric column measures, for plot axes.
UNITS: Final[dict[str, str]] = {
    **{m.name: m.unit for m in METRIC_INFO.values()},
    "score_std": METRIC_INFO["score"].unit,
    "wall_time_s": "s",
    "steps_per_s": "steps/s",
}


class LeaderboardError(ValueError):
    """A leaderboard (or a run's episodes.csv) is missing or malformed; the message says how."""


# ----------------------------------------------------------------------------------------------
# Row identity and training budgets
# ----------------------------------------------------------------------------------------------


#: The part of a board's name that a training budget other than the experiment's adds: the rows of
#: ``benchmark --episodes 3000`` go to ``<experiment>__ep3000.csv`` (``ts<N>`` for a timesteps budget).
BUDGET_BOARD_PART: Final[re.Pattern[str]] = re.compile(r"(?:ep|ts)\d+")


def budget_board_part(episodes: int | None, timesteps: int | None) -> str:
    """The board-name part of a training budget (:data:`BUDGET_BOARD_PART`): ``ep<N>`` or ``ts<N>``.

    :param episodes: Budget in shared training episodes, if given.
    :param timesteps: Budget in timesteps per model, otherwise.
    :returns: The part.
    """
    return f"ep{episodes}" if episodes is not None else f"ts{timesteps}"


def format_budget(episodes: int | None = None, timesteps: int | None = None) -> str:
    """The ``train_budget`` cell of a run.

    :param episodes: Budget in shared training episodes, if the run had one.
    :param timesteps: Budget in timesteps per model (SB3's ``total_timesteps``), if the run had one.
    :returns: ``"1000 episodes"``, ``"1 episode"``, ``"50000 timesteps"``, or :data:`NO_TRAINING` when neither
        is given.
    :raises ValueError: If both are given.
    """
    if episodes is not None and timesteps is not None:
        raise ValueError(f"a run has one training budget, got episodes={episodes} and timesteps={timesteps}")
    if episodes is not None:
        return f"{int(episodes)} episode{'' if int(episodes) == 1 else 's'}"
    if timesteps is not None:
        return f"{int(timesteps)} timestep{'' if int(timesteps) == 1 else 's'}"
    return NO_TRAINING


def parse_budget(budget: str) -> tuple[int | None, int | None]:
    """The (episodes, timesteps) of a ``train_budget`` cell: the inverse of :func:`format_budget`.

    :param budget: A valid ``train_budget`` value (see :func:`is_budget`).
    :returns: ``(n, None)`` for an episode budget, ``(None, n)`` for a timestep budget, ``(None, None)`` for none.
    """
    match = _BUDGET_PATTERN.fullmatch(budget.strip())
    if match is None:
        return None, None
    n = int(match.group(1))
    return (n, None) if match.group(2).startswith("episode") else (None, n)


def is_budget(budget: str) -> bool:
    """Whether ``budget`` is a valid ``train_budget`` cell: :data:`NO_TRAINING`, ``<n> episodes``, ``<n> timesteps``.

    :param budget: The cell text.
    :returns: Whether it is valid.
    """
    return budget == NO_TRAINING or _BUDGET_PATTERN.fullmatch(budget) is not None


def derived_budget(train_episodes: Any) -> str:
    """The budget of a row without a ``train_budget`` cell: its training episodes, or none for 0 (a baseline).

    :param train_episodes: The row's train_episodes value (number, text or missing).
    :returns: A ``train_budget`` value.
    """
    try:
        episodes = float(train_episodes)
    except (TypeError, ValueError):
        return NO_TRAINING
    return format_budget(episodes=int(episodes)) if math.isfinite(episodes) and episodes > 0 else NO_TRAINING


def budget_order(budget: str) -> tuple[int, int, str]:
    """Sort key of budgets: episode budgets, then timestep budgets, each ascending; none last.

    :param budget: A ``train_budget`` value.
    :returns: The key.
    """
    match = _BUDGET_PATTERN.fullmatch(budget)
    if match is None:
        return (2, 0, budget)
    return (0 if match.group(2).startswith("episode") else 1, int(match.group(1)), budget)


def row_identity(row: Mapping[str, Any]) -> tuple[str, str, int, str, int | None, str]:
    """The cell a row belongs to: experiment, algo, seed, training budget, evaluation episodes, config hash.

    Two rows with the same identity are runs of the same job (a re-run; the last one counts); rows that
    differ in any part are different cells, so a 3-episode run never stands in for a 1000-episode one, and two
    configurations run under one experiment and algo name never merge. :func:`ind_sb3.results.ranking.summarize`
    deduplicates with it and ``python -m ind_sb3.benchmark`` skips the cells whose identity is on the board.
    Values are normalised so that a row read back from a CSV (as numbers or as text) and the row a benchmark cell
    is about to write compare equal.

    :param row: A leaderboard row (a mapping with the :data:`ROW_IDENTITY` keys).
    :returns: The identity tuple; a missing eval_episodes is ``None``.
    """
    eval_episodes = row["eval_episodes"]
    try:
        evals = float(eval_episodes)
        eval_key: int | None = int(evals) if math.isfinite(evals) else None
    except (TypeError, ValueError):
        eval_key = None
    return (
        str(row["experiment"]),
        str(row["algo"]),
        int(float(row["seed"])),
        str(row["train_budget"]).strip(),
        eval_key,
        str(row["config_hash"]).strip(),
    )


# ----------------------------------------------------------------------------------------------
# Versions and migrations
# ----------------------------------------------------------------------------------------------


class RowProvenance(Protocol):
    """Where a migration learns what an older row's cells do not say (see :mod:`ind_sb3.results.provenance`)."""

    def env_of(self, row: Mapping[str, str]) -> tuple[str, Mapping[str, Any]] | None:
        """The env id and full env config the row's run used, or ``None`` when it cannot be known for sure."""

    def road_of(self, row: Mapping[str, str]) -> tuple[str, str] | None:
        """The row's ``rules`` and ``road_hash`` cells, or ``None`` when its env config cannot be known for sure."""


#: Text rows during a migration: column name -> cell text, exactly as in the file.
TextRow = dict[str, str]


@dataclass(frozen=True)
class Migration:
    """One step of the board format: the columns of ``version`` and how a row of ``version - 1`` becomes one."""

    version: int
    columns: Sequence[str]
    """The columns of this version."""
    upgrade: Callable[[TextRow, RowProvenance], TextRow]
    """A row of the version before (text cells) to this version's; cells it does not know stay as they are."""
    change: str
    """What the version changed, for messages."""


_V3_COLUMNS: Final[list[str]] = [c for c in LEADERBOARD_COLUMNS if c not in ("rules", "road_hash")]

#: The row columns of version 1, the first boards (no ``train_budget``). The name is kept from when it was the one
#: older format.
LEGACY_COLUMNS: Final[list[str]] = [
    {"train_env_steps": "train_timesteps"}.get(c, c)
    for c in _V3_COLUMNS
    if c not in ("train_budget", "success_rate", SCHEMA_COLUMN)
]

_V2_COLUMNS: Final[list[str]] = [
    *LEGACY_COLUMNS[: LEGACY_COLUMNS.index("seed") + 1],
    "train_budget",
    *LEGACY_COLUMNS[LEGACY_COLUMNS.index("seed") + 1 :],
]

#: highway-env ids on which an agent's episode ends only by a crash, leaving the road (with ``offroad_terminal``)
#: or the time limit.
_HIGHWAY_IDS: Final[frozenset[str]] = frozenset({"highway-v0", "highway-fast-v0"})


def _add_budget(row: TextRow, _provenance: RowProvenance) -> TextRow:
    """v1 -> v2: the budget from train_episodes (every v1 learner trained for an episode budget, and completed it)."""
    return {**row, "train_budget": derived_budget(row["train_episodes"])}


def _success_rate_of(row: TextRow, provenance: RowProvenance) -> str:
    """A v2 row's success rate where it is exact (``1 - crash_rate`` on highway without ``offroad_terminal``),
    rounded as the benchmark rounds metrics; else an empty cell."""
    try:
        crash_rate = float(row["crash_rate"])
    except ValueError:
        return ""
    if not math.isfinite(crash_rate):
        return ""
    env = provenance.env_of(row)
    if env is None:
        return ""
    env_id, config = env
    if env_id not in _HIGHWAY_IDS or config.get("offroad_terminal", False):
        return ""
    return repr(round(1.0 - crash_rate, 6))


def _env_steps_and_success(row: TextRow, provenance: RowProvenance) -> TextRow:
    """v2 -> v3: train_timesteps is train_env_steps; success_rate where it is exact."""
    out = {("train_env_steps" if k == "train_timesteps" else k): v for k, v in row.items()}
    out["success_rate"] = _success_rate_of(row, provenance)
    out[SCHEMA_COLUMN] = "3"
    return out


def _rules_and_road(row: TextRow, provenance: RowProvenance) -> TextRow:
    """v3 -> v4: the rules and road hash of the row's env config, where it can be found."""
    road = provenance.road_of(row)
    rules, road_hash = road if road is not None else ("", "")
    return {**row, "rules": rules, "road_hash": road_hash, SCHEMA_COLUMN: "4"}


#: The chain of format versions, oldest first; the last one's columns are :data:`LEADERBOARD_COLUMNS`.
MIGRATIONS: Final[list[Migration]] = [
    Migration(1, LEGACY_COLUMNS, lambda row, _provenance: row, "the first format"),
    Migration(2, _V2_COLUMNS, _add_budget, "train_budget added"),
    Migration(
        3,
        _V3_COLUMNS,
        _env_steps_and_success,
        "train_timesteps renamed train_env_steps, success_rate and the schema column added",
    ),
    Migration(4, LEADERBOARD_COLUMNS, _rules_and_road, "rules and road_hash added"),
]


def required_columns(version: int) -> list[str]:
    """The columns a board of a format version must have: its columns, except the ``schema`` column (a current
    board written by other tools, e.g. pandas from a frame without it, is still read).

    :param version: 1 .. :data:`SCHEMA_VERSION`.
    :returns: The columns, in order.
    """
    return [c for c in MIGRATIONS[version - 1].columns if c != SCHEMA_COLUMN]


def header_version(header: Sequence[str]) -> tuple[int, list[str]]:
    """The format version of a header: the newest whose columns it has (extra columns are allowed).

    :param header: The file's header.
    :returns: ``(version, [])``, or ``(0, missing)`` when no version fits: the columns missing for the version
        that misses the fewest (the newest of those).
    """
    missing = {m.version: [c for c in required_columns(m.version) if c not in header] for m in MIGRATIONS}
    for version in sorted(missing, reverse=True):
        if not missing[version]:
            return version, []
    closest = min(sorted(missing, reverse=True), key=lambda v: len(missing[v]))
    return 0, missing[closest]


def upgrade_rows(rows: Sequence[TextRow], version: int, provenance: RowProvenance) -> list[TextRow]:
    """Run the migrations from ``version`` up to :data:`SCHEMA_VERSION` over text rows.

    :param rows: Rows of format ``version`` (extra columns are carried along untouched).
    :param version: Their format version.
    :param provenance: Where migrations look up what older rows do not say.
    :returns: The rows in the current format, in order.
    """
    for migration in MIGRATIONS[version:]:
        rows = [migration.upgrade(row, provenance) for row in rows]
    return list(rows)
