"""Benchmark cells: one job of a benchmark (a method on an experiment with a seed), the validated experiment it
runs, and the identity of the leaderboard row it writes.

A cell's row identity (:func:`cell_identity`: experiment, algo name, seed, training budget, evaluation episodes,
config hash) is what a rerun compares to skip finished cells, and :func:`row_experiment` goes the other way: from
a board row back to the experiment YAML that made it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from ind_sb3.config import ConfigError, ExperimentConfig, closest, load_yaml, with_run_settings
from ind_sb3.envs.rules import IND_SB3_ENV_KEYS, rules_label
from ind_sb3.envs.scenarios import road_hash
from ind_sb3.evaluation.heldout import DEFAULT_CURVE_EPISODES
from ind_sb3.evaluation.policies import BASELINES
from ind_sb3.experiment import experiment_record, load_experiment
from ind_sb3.learners.agents import resolve_hyperparams
from ind_sb3.learners.algorithms import ALGORITHMS, independent_methods, refuse_unfit, shared_methods
from ind_sb3.results.hashes import config_hash
from ind_sb3.results.schema import SELF_DRIVING_BASELINES, format_budget, parse_budget, row_identity

__all__ = [
    "RULES_OFF_SUFFIX",
    "Cell",
    "cell_algo_name",
    "cell_budget",
    "cell_experiment",
    "cell_hash",
    "cell_identity",
    "method_names",
    "parse_method",
    "row_cell",
    "row_experiment",
    "rules_cell",
    "rules_off",
]


def method_names() -> list[str]:
    """Every method name a benchmark accepts (besides per-agent lists): learners, parameter sharing, baselines."""
    return [*independent_methods(), *shared_methods(), *BASELINES]


@dataclasses.dataclass(frozen=True)
class Cell:
    """One job: a method on an experiment with a seed."""

    config_path: str
    experiment: str
    method: str
    seed: int
    episodes: int | None
    timesteps: int | None
    eval_episodes: int
    eval_every: int | None = None
    """Learners: shared episodes between held-out curve evaluations (None: about ten per run; 0: none)."""
    curve_episodes: int = DEFAULT_CURVE_EPISODES
    """Learners: held-out scenes per curve evaluation."""
    config_text: str | None = dataclasses.field(default=None, compare=False, repr=False)
    """The YAML itself, for a cell that runs where ``config_path`` does not exist (another machine)."""

    @property
    def label(self) -> str:
        return f"{self.experiment}/{self.method}/s{self.seed}"


def parse_method(method: str) -> tuple[str, list[str] | str]:
    """``(kind, algos)``: kind is learner, shared or baseline."""
    if method in independent_methods():
        return "learner", independent_methods()[method]
    if method in shared_methods():
        return "shared", shared_methods()[method]
    if method in BASELINES:
        return "baseline", method
    parts = method.split(",")
    if len(parts) > 1 and all(p in ALGORITHMS for p in parts):
        return "learner", parts
    for part in parts:
        refuse_unfit(part)
    raise ConfigError(
        f"unknown method {method!r}{closest(method, method_names())}; accepted: "
        + ", ".join(method_names())
        + ", or a per-agent list such as dqn,ppo,dqn"
    )


def cell_experiment(cell: Cell) -> ExperimentConfig:
    """The validated experiment of a cell: the YAML, with the cell's method, seed and budget."""
    data: dict[str, Any] = yaml.safe_load(cell.config_text) if cell.config_text else load_yaml(cell.config_path)
    kind, algos = parse_method(cell.method)
    data = with_run_settings(
        data,
        algo=None if kind == "baseline" else algos,
        seed=cell.seed,
        episodes=cell.episodes,
        timesteps=cell.timesteps,
    )
    if data.get("episodes") is None and data.get("timesteps") is None:
        data["episodes"] = 1  # baselines do not train; a budget keeps the config valid
    exp = load_experiment(base=data)
    resolve_hyperparams(exp)
    return exp


def cell_algo_name(cell: Cell, exp: ExperimentConfig) -> str:
    kind, _algos = parse_method(cell.method)
    name = cell.method.replace(",", "-")
    return f"{name}-{exp.tag}" if exp.tag and kind != "baseline" else name


def cell_hash(cell: Cell, exp: ExperimentConfig) -> str:
    """What makes two cells the same job: env, and for learners the budget and hyperparameters too."""
    kind, _ = parse_method(cell.method)
    if kind == "baseline":
        return config_hash({"env_id": exp.env_id, "env": exp.env})
    return config_hash({**experiment_record(exp), "method": cell.method})


def cell_budget(cell: Cell, exp: ExperimentConfig) -> str:
    """The cell's ``train_budget`` leaderboard cell: the learners' budget, ``none`` for a baseline."""
    kind, _ = parse_method(cell.method)
    if kind == "baseline":
        return format_budget()
    return format_budget(episodes=exp.episodes, timesteps=exp.timesteps)


#: The algo suffix of a row whose learners trained behind rules and were evaluated with them switched off
#: (:func:`ind_sb3.benchmark.row.cell_rows`).
RULES_OFF_SUFFIX = "-rules-off"


def rules_off(env: Mapping[str, Any]) -> dict[str, Any]:
    """Test-time overrides that switch off every rule an env config turns on (each key back to its default of
    :data:`ind_sb3.envs.rules.IND_SB3_ENV_KEYS`), for ``evaluate_run_dir(..., shields=...)``.

    :param env: The full env config of a run.
    :returns: ``{key: default}`` for each rules key that is on; empty when none is.
    """
    return {key: default for key, default in IND_SB3_ENV_KEYS.items() if env.get(key, default) != default}


def rules_cell(method: str, env: Mapping[str, Any]) -> str:
    """A board row's ``rules`` cell: the rules its env config puts between the method's policies and the road
    (:func:`ind_sb3.envs.rules.rules_label`), empty for a baseline whose vehicles drive themselves (IDM/MOBIL:
    the rules stand aside, so its row is the road's without rules) and for a ``-rules-off`` row (its models were
    evaluated with every rule of their training env switched off, :data:`RULES_OFF_SUFFIX`).

    :param method: The method or board algo name (a baseline's board name is its own).
    :param env: The full env config of the row's run.
    :returns: The cell.
    """
    if method in SELF_DRIVING_BASELINES or method.endswith(RULES_OFF_SUFFIX):
        return ""
    return rules_label(env)


def cell_identity(cell: Cell, exp: ExperimentConfig) -> dict[str, Any]:
    """The identity fields of the cell's leaderboard row (:data:`ind_sb3.results.schema.ROW_IDENTITY`), and the
    road it is scored on: its ``rules`` (:func:`rules_cell`) and ``road_hash``
    (:func:`ind_sb3.envs.scenarios.road_hash`), which decide the rows it is ranked with.

    The row a cell writes and the check that skips finished cells both use these, compared with
    :func:`ind_sb3.results.schema.row_identity` (which reads the identity fields only).
    """
    return {
        "experiment": exp.name,
        "algo": cell_algo_name(cell, exp),
        "seed": cell.seed,
        "train_budget": cell_budget(cell, exp),
        "eval_episodes": cell.eval_episodes,
        "config_hash": cell_hash(cell, exp),
        "rules": rules_cell(cell.method, exp.env),
        "road_hash": road_hash(exp.env_id, exp.env),
    }


def row_cell(row: Mapping[str, Any], experiments: str | Path) -> Cell | None:
    """The cell a leaderboard row was made from: the cell of an experiment YAML under ``experiments`` (any depth)
    whose identity, config hash included, is the row's, for a method the row's algo names.

    Equal config hashes mean equal resolved configs, so the cell's experiment is the row's run's, env included, and
    running the cell again makes the row again.

    :param row: A leaderboard row (numbers or text cells; ``train_budget`` set).
    :param experiments: Folder of experiment YAMLs.
    :returns: The cell (its ``config_path`` under ``experiments``, its budget set as the row's), or ``None`` if no
        YAML there gives the row's identity.
    """
    target = row_identity(row)
    if target[1].endswith(RULES_OFF_SUFFIX):  # made by the same cell as the row behind the rules
        target = (target[0], target[1].removesuffix(RULES_OFF_SUFFIX), *target[2:])
    experiment, algo, seed, budget, eval_episodes, _ = target
    episodes, timesteps = parse_budget(budget)
    for path in sorted(Path(experiments).rglob("*.yaml")):
        try:
            data = load_yaml(path)
        except ConfigError:
            continue
        if str(data.get("name", experiment)) != experiment:  # the identity below checks the name too
            continue
        tag = str(data.get("tag") or "")
        names = {algo, algo.removesuffix(f"-{tag}")} if tag else {algo}
        for method in sorted({m for name in names for m in (name, name.replace("-", ","))}):
            try:
                parse_method(method)
                cell = Cell(str(path), experiment, method, seed, episodes, timesteps, eval_episodes or 0)
                exp = cell_experiment(cell)
            except (ConfigError, ValueError):
                continue
            if row_identity({**cell_identity(cell, exp), "eval_episodes": eval_episodes}) == target:
                return cell
    return None


def row_experiment(row: Mapping[str, Any], experiments: str | Path) -> ExperimentConfig | None:
    """The experiment a leaderboard row was made from (:func:`row_cell`'s).

    :param row: A leaderboard row (numbers or text cells; ``train_budget`` set).
    :param experiments: Folder of experiment YAMLs.
    :returns: The experiment with the row's method and seed, or ``None`` if no YAML there gives the row's identity.
    """
    cell = row_cell(row, experiments)
    return None if cell is None else cell_experiment(cell)
