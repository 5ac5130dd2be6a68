"""What a tuning command runs with: :class:`TuneSettings`, and the constants every tuning module shares.

The leaf of :mod:`ind_sb3.tuning`: it imports none of the other tuning modules. The settings are plain data, so
that worker processes (spawn start method) and Ray tasks receive them pickled.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from optuna.trial import TrialState

from ind_sb3.config import ExperimentConfig
from ind_sb3.experiment import build_experiment
from ind_sb3.results.hashes import config_hash

#: The evaluation seed of tuning (see :func:`ind_sb3.config.evaluation_seeds`): its scenes are held out from
#: training like every evaluation scene, and also differ from the scenes the benchmark evaluates runs on
#: (evaluation seed = run seed, 0, 1, 2 ...), so the tuned method is not selected on its test scenes.
TUNING_EVAL_SEED = 999

#: The training seed of every trial unless ``--seed`` says otherwise: no board cell trains with it (cells train with
#: seeds 0 .. 997, and the benchmark refuses 998 and 999, the curve's and tuning's evaluation seeds), so a tuned
#: setting is never chosen on the training run of a board row.
TUNING_TRAIN_SEED = 1000

#: Trial states that use up the ``--trials`` budget. RUNNING counts so that N workers together never start
#: more than the budget; FAIL does not (a killed worker's trial is retried), nor WAITING (a queued retry).
BUDGET_STATES = (TrialState.COMPLETE, TrialState.PRUNED, TrialState.RUNNING)

#: The ``--pruner`` choices (see :func:`ind_sb3.tuning.study.make_pruner`).
PRUNERS = ("median", "halving", "hyperband", "none")


@dataclasses.dataclass
class TuneSettings:
    """Everything a tuning worker needs; plain data, so that spawned worker processes receive it pickled."""

    algo: str
    """Algorithm of every agent, a key of :data:`ind_sb3.learners.algorithms.ALGORITHMS` (dqn: idqn, ...)."""
    config: str
    """The experiment YAML the study tunes on."""
    experiment: dict[str, Any]
    """Raw experiment data: the YAML with ``algo``, the trials' ``seed`` and the per-trial budget applied."""
    study: str
    """Study name."""
    storage: str
    """RDB URL (``sqlite:///...``, ``postgresql://...``) or path of the journal file."""
    trials: int
    """Finished (complete or pruned) trials the study should have, over every worker and run."""
    workers: int = 1
    """Worker processes on this machine, each running ``study.optimize`` on the shared storage."""
    timeout: float | None = None
    """Seconds after which a worker starts no new trial (running trials finish)."""
    eval_episodes: int = 20
    """Evaluation episodes per evaluation."""
    evals: int = 4
    """Evaluations per trial, evenly spaced over its budget; the last one is the trial's value."""
    eval_seed: int = TUNING_EVAL_SEED
    """Evaluation seed: every evaluation of every trial runs on the same scenes."""
    pruner: str = "median"
    """median, halving, hyperband or none."""
    startup_trials: int = 5
    """Trials the median pruner never prunes (it needs completed trials to compare with)."""
    sampler_seed: int | None = None
    """Seed of the TPE sampler; worker i uses seed + i, plus an offset per run of the study
    (:func:`ind_sb3.tuning.study.make_sampler`)."""
    per_agent: bool = False
    """Sample one hyperparameter set per agent instead of one shared by all agents."""
    out: str = ""
    """Folder of trials.csv, history.png and importance.png."""
    export: str = ""
    """Experiment YAML written with the best trial's hyperparameters."""
    replace_export: bool = False
    """Replace ``export`` even if it holds another study's export (``--export`` named it, or ``--force``)."""
    heartbeat: int = 10
    """RDB storages: seconds between a running trial's heartbeats."""
    grace_period: int = 30
    """RDB storages: a running trial without a heartbeat for this long is failed (and retried)."""
    max_retry: int = 3
    """How often a failed (killed) trial is retried."""
    command: str = ""
    """The command line, for the exported YAML's header."""

    def experiment_config(self) -> ExperimentConfig:
        return build_experiment(self.experiment)

    def identity(self) -> dict[str, Any]:
        """What must not change when a study is resumed: trials of different setups are not comparable."""
        exp = self.experiment_config()
        return {
            "experiment": exp.name,
            "env_hash": config_hash({"env_id": exp.env_id, "env": exp.env}),
            "algo": self.algo,
            "per_agent": self.per_agent,
            "episodes": exp.episodes,
            "timesteps": exp.timesteps,
            "seed": exp.seed,
            "eval_episodes": self.eval_episodes,
            "evals": self.evals,
            "eval_seed": self.eval_seed,
        }


def per_trial_budget(exp: ExperimentConfig) -> int:
    """A trial's training budget: shared episodes, or timesteps per model."""
    budget = exp.episodes if exp.episodes is not None else exp.timesteps
    assert budget is not None  # build_experiment requires one of them
    return budget
