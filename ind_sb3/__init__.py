"""Independent multi-agent learners on highway-env, one Stable-Baselines3 model per vehicle.

The public API, importable from the package (``from ind_sb3 import make_env``)::

    make_env, HighwayMultiAgentEnv        the per-agent highway ParallelEnv (ind_sb3.envs.multi_agent)
    SCENARIOS                             the scenario registry: highway-env situations (ind_sb3.envs.scenarios)
    ExperimentConfig, load_experiment,    experiments: data (ind_sb3.config), validated (ind_sb3.experiment)
    DEFAULT_EXPERIMENT, ConfigError
    train, TrainResult, check_buildable   training one model per agent (ind_sb3.learners.training)
    Coordinator, AgentVecEnv              the round-robin coordinator and each model's VecEnv
                                          (ind_sb3.learners.coordinator)
    ALGORITHMS                            the algorithm registry (ind_sb3.learners.algorithms)
    DEFAULT_HYPERPARAMS, build_model      per-agent SB3 models: defaults and building (ind_sb3.learners.agents)
    KinematicsCNN                         the paper's CNN features extractor (ind_sb3.features)
    evaluate_run_dir, evaluate_baseline,  held-out evaluation (ind_sb3.evaluation)
    BASELINES

The names are imported on first use: ``import ind_sb3`` (and every ``python -m ind_sb3.<job> --help``) stays
free of torch, SB3 and highway-env until one of them is needed.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

#: Public name -> the module that defines it.
_EXPORTS: dict[str, str] = {
    "make_env": "ind_sb3.envs.multi_agent",
    "HighwayMultiAgentEnv": "ind_sb3.envs.multi_agent",
    "ExperimentConfig": "ind_sb3.config",
    "load_experiment": "ind_sb3.experiment",
    "DEFAULT_EXPERIMENT": "ind_sb3.config",
    "ConfigError": "ind_sb3.config",
    "train": "ind_sb3.learners.training",
    "TrainResult": "ind_sb3.learners.coordinator",
    "check_buildable": "ind_sb3.learners.training",
    "Coordinator": "ind_sb3.learners.coordinator",
    "AgentVecEnv": "ind_sb3.learners.coordinator",
    "SCENARIOS": "ind_sb3.envs.scenarios",
    "ALGORITHMS": "ind_sb3.learners.algorithms",
    "DEFAULT_HYPERPARAMS": "ind_sb3.learners.agents",
    "build_model": "ind_sb3.learners.agents",
    "KinematicsCNN": "ind_sb3.features",
    "evaluate_run_dir": "ind_sb3.evaluation.runs",
    "evaluate_baseline": "ind_sb3.evaluation.runs",
    "BASELINES": "ind_sb3.evaluation.policies",
}

__all__ = [
    "ALGORITHMS",
    "BASELINES",
    "DEFAULT_EXPERIMENT",
    "DEFAULT_HYPERPARAMS",
    "SCENARIOS",
    "AgentVecEnv",
    "ConfigError",
    "Coordinator",
    "ExperimentConfig",
    "HighwayMultiAgentEnv",
    "KinematicsCNN",
    "TrainResult",
    "build_model",
    "check_buildable",
    "evaluate_baseline",
    "evaluate_run_dir",
    "load_experiment",
    "make_env",
    "train",
]

if TYPE_CHECKING:
    from ind_sb3.config import DEFAULT_EXPERIMENT, ConfigError, ExperimentConfig
    from ind_sb3.envs.multi_agent import HighwayMultiAgentEnv, make_env
    from ind_sb3.envs.scenarios import SCENARIOS
    from ind_sb3.evaluation.policies import BASELINES
    from ind_sb3.evaluation.runs import evaluate_baseline, evaluate_run_dir
    from ind_sb3.experiment import load_experiment
    from ind_sb3.features import KinematicsCNN
    from ind_sb3.learners.agents import DEFAULT_HYPERPARAMS, build_model
    from ind_sb3.learners.algorithms import ALGORITHMS
    from ind_sb3.learners.coordinator import AgentVecEnv, Coordinator, TrainResult
    from ind_sb3.learners.training import check_buildable, train


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'ind_sb3' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later lookups skip __getattr__
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
