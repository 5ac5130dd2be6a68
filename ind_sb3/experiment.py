"""Validated experiments: raw YAML data and ``--set`` overrides in, an :class:`ExperimentConfig` out, and back.

:mod:`ind_sb3.config` holds the experiment as data; this module checks it against the registries (the
scenario of ``env_id`` for the env config, :data:`ind_sb3.learners.algorithms.ALGORITHMS` for the algorithms and their
hyperparameters, the extractor's keys) and derives what a run folder records (each agent's exact SB3 kwargs).
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from ind_sb3.config import (
    EXPERIMENT_KEYS,
    TRAINING_SEED_LIMIT,
    ConfigError,
    ExperimentConfig,
    as_int,
    as_number,
    check_keys,
    closest,
    deep_merge,
    load_yaml,
    parse_override,
)
from ind_sb3.envs.curriculum import validate_curriculum
from ind_sb3.envs.scenarios import action_space_kind, scenario_name, validate_env_config
from ind_sb3.features import validate_extractor_kwargs
from ind_sb3.learners.agents import model_kwargs, validate_hyperparams
from ind_sb3.learners.algorithms import ALGORITHMS, algorithms_for, check_action_space, refuse_unfit

__all__ = [
    "PER_AGENT_KEYS",
    "agent_settings",
    "agent_specs",
    "apply_override",
    "build_experiment",
    "experiment_record",
    "load_experiment",
]

#: The keys of one agent's entry in an experiment's ``per_agent``.
PER_AGENT_KEYS = ("hyperparams", "extractor")


def agent_settings(exp: ExperimentConfig) -> dict[str, tuple[dict[str, Any], dict[str, Any]]]:
    """Each agent's SB3 hyperparameters (over ind_sb3's defaults) and extractor kwargs: the experiment's for its
    algorithm, with its own ``per_agent`` entry merged over them key by key (nested mappings such as
    ``policy_kwargs`` merged too)."""
    out = {}
    for i, algo in enumerate(exp.algo):
        agent = f"agent_{i}"
        own = exp.per_agent.get(agent, {})
        out[agent] = (
            deep_merge(exp.hyperparams.get(algo) or {}, own.get("hyperparams") or {}),
            deep_merge(exp.extractor, own.get("extractor") or {}),
        )
    return out


def agent_specs(exp: ExperimentConfig) -> list[dict[str, Any]]:
    """Each agent's algorithm, model seed and exact SB3 constructor kwargs, in a YAML-friendly form."""
    specs = []
    settings = agent_settings(exp)
    for i, algo in enumerate(exp.algo):
        hyperparams, extractor = settings[f"agent_{i}"]
        kwargs = model_kwargs(algo, hyperparams, extractor, scenario_name(exp.env_id))
        policy = dict(kwargs["policy_kwargs"])
        extractor_class = policy["features_extractor_class"]
        policy["features_extractor_class"] = f"{extractor_class.__module__}.{extractor_class.__qualname__}"
        kwargs["policy_kwargs"] = policy
        kwargs = {k: list(v) if isinstance(v, tuple) else v for k, v in kwargs.items()}
        specs.append(
            {
                "agent": f"agent_{i}",
                "algo": algo,
                "seed": exp.seed + i,
                "policy": ALGORITHMS[algo].policy,
                "kwargs": kwargs,
            }
        )
    return specs


def experiment_record(exp: ExperimentConfig) -> dict[str, Any]:
    """The experiment as written to a run folder's ``config.yaml``: loadable again with ``--config``.

    ``agents`` is derived (each agent's algorithm, seed and SB3 constructor kwargs), written for the record.
    """
    data = dataclasses.asdict(exp)
    data["agents"] = agent_specs(exp)
    return data


def apply_override(data: dict[str, Any], path: list[str], value: Any) -> None:
    """Apply an override to raw experiment data.

    ``env.X``, ``extractor.X``, top-level experiment keys, and ``<algo>.X`` (shorthand for
    ``hyperparams.<algo>.X``) are accepted.
    """
    head = path[0]
    if head in ALGORITHMS:
        path = ["hyperparams", *path]
        head = "hyperparams"
    if head not in EXPERIMENT_KEYS:
        refuse_unfit(head)
        accepted = [*EXPERIMENT_KEYS, *ALGORITHMS]
        raise ConfigError(
            f"unknown --set key {'.'.join(path)!r}{closest(head, accepted)}; accepted: env.<key>, "
            f"<algo>.<hyperparameter> for algo in {', '.join(ALGORITHMS)}, extractor.<key>, "
            "or one of " + ", ".join(EXPERIMENT_KEYS)
        )
    node = data
    for part in path[:-1]:
        if not isinstance(node.get(part), dict):
            node[part] = {}
        node = node[part]
    node[path[-1]] = value


def build_experiment(data: Mapping[str, Any]) -> ExperimentConfig:
    """Validate raw experiment data (YAML + overrides) into an :class:`ExperimentConfig`.

    :raises ConfigError: on any unknown key, wrong type or inconsistent value
    """
    check_keys(data, EXPERIMENT_KEYS, "experiment")
    exp = ExperimentConfig()
    exp.name = str(data.get("name", exp.name))
    exp.tag = str(data.get("tag") or "")
    exp.env_id = str(data.get("env_id", exp.env_id))
    env = data.get("env") or {}
    if not isinstance(env, Mapping):
        raise ConfigError(f"env must be a mapping of highway-env config keys, got {env!r}")
    exp.env = validate_env_config(exp.env_id, env)
    exp.algo = _agent_algorithms(data, exp)
    exp.episodes, exp.timesteps = _budget(data)
    exp.curriculum = validate_curriculum(data.get("curriculum"), exp.env_id, exp.env, exp.episodes)
    exp.seed = as_int(data.get("seed", 0), "seed", 0)
    if exp.seed >= TRAINING_SEED_LIMIT:
        raise ConfigError(
            f"seed must be below {TRAINING_SEED_LIMIT} (higher env seeds are held out for evaluation), got {exp.seed}"
        )
    exp.hyperparams = _hyperparams(data)
    extractor = data.get("extractor") or {}
    if not isinstance(extractor, Mapping):
        raise ConfigError(f"extractor must be a mapping, got {extractor!r}")
    validate_extractor_kwargs(extractor)
    exp.extractor = dict(extractor)
    exp.per_agent = _per_agent(data, exp)
    exp.crash_penalty = as_number(data.get("crash_penalty", 0.0), "crash_penalty", 0.0)
    exp.ttc_penalty = as_number(data.get("ttc_penalty", 0.0), "ttc_penalty", 0.0)
    exp.ttc_threshold = as_number(data.get("ttc_threshold", 2.0), "ttc_threshold", 0.0)
    if exp.ttc_threshold <= 0:
        raise ConfigError(f"ttc_threshold must be a number of seconds > 0, got {exp.ttc_threshold:g}")
    if "agents" in data and data["agents"] != agent_specs(exp):
        raise ConfigError(
            "'agents' is derived from algo, seed, hyperparams and extractor (it records each agent's "
            "SB3 kwargs); edit those keys instead, or delete 'agents'"
        )
    return exp


def _per_agent(data: Mapping[str, Any], exp: ExperimentConfig) -> dict[str, dict[str, Any]]:
    """``per_agent``: agent name -> its own ``hyperparams`` (of its algorithm) and ``extractor``, each checked."""
    raw = data.get("per_agent") or {}
    agents = [f"agent_{i}" for i in range(exp.n_agents)]
    if not isinstance(raw, Mapping):
        raise ConfigError(f"per_agent must map agent names ({', '.join(agents)}) to their own settings, got {raw!r}")
    out: dict[str, dict[str, Any]] = {}
    for agent, entry in raw.items():
        if agent not in agents:
            raise ConfigError(
                f"per_agent: unknown agent {agent!r}{closest(str(agent), agents)}; this experiment's agents: "
                + ", ".join(agents)
            )
        where = f"per_agent.{agent}"
        if not isinstance(entry, Mapping):
            raise ConfigError(f"{where} must be a mapping with hyperparams and/or extractor, got {entry!r}")
        check_keys(entry, PER_AGENT_KEYS, where)
        algo = exp.algo[agents.index(agent)]
        own: dict[str, Any] = {}
        for key in PER_AGENT_KEYS:
            value = entry.get(key) or {}
            if not isinstance(value, Mapping):
                raise ConfigError(f"{where}.{key} must be a mapping, got {value!r}")
            try:
                if key == "hyperparams":
                    validate_hyperparams(algo, value)
                else:
                    validate_extractor_kwargs(value)
            except ConfigError as exc:
                raise ConfigError(f"{where}.{key} ({algo}): {exc}") from None
            if value:
                own[key] = dict(value)
        if own:
            out[str(agent)] = own
    return out


def _agent_algorithms(data: Mapping[str, Any], exp: ExperimentConfig) -> list[str]:
    """Each agent's algorithm: ``algo`` (one name for all, or one per agent), each taking the env's actions."""
    n_agents = exp.env["controlled_vehicles"]
    # Without an algo, the first registered algorithm that takes the experiment's actions (DQN for discrete ones).
    kind = action_space_kind(exp.env)
    algo = data.get("algo", algorithms_for(kind)[:1])
    names = [a.strip().lower() for a in algo.split(",")] if isinstance(algo, str) else [str(a).lower() for a in algo]
    for name in names:
        if name not in ALGORITHMS:
            refuse_unfit(name)
            raise ConfigError(
                f"unknown algorithm {name!r}{closest(name, ALGORITHMS)}; accepted: "
                + ", ".join(ALGORITHMS)
                + " (one name, or a comma list with one per agent)"
            )
    for name in dict.fromkeys(names):
        check_action_space(name, kind, f"{exp.env_id}'s action.type {exp.env['action']['type']!r}")
    if len(names) == 1:
        names = names * n_agents
    if len(names) != n_agents:
        raise ConfigError(
            f"algo list has {len(names)} entries ({','.join(names)}) but there are {n_agents} agents; "
            "give one algorithm, or exactly one per agent"
        )
    return names


def _budget(data: Mapping[str, Any]) -> tuple[int | None, int | None]:
    """The training budget: ``(episodes, None)`` or ``(None, timesteps)``."""
    episodes, timesteps = data.get("episodes"), data.get("timesteps")
    if episodes is not None and timesteps is not None:
        raise ConfigError("give either episodes or timesteps as the training budget, not both")
    if episodes is None and timesteps is None:
        raise ConfigError("no training budget: set episodes (shared episodes) or timesteps (per model)")
    return (
        None if episodes is None else as_int(episodes, "episodes", 1),
        None if timesteps is None else as_int(timesteps, "timesteps", 1),
    )


def _hyperparams(data: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """``hyperparams``: algorithm name -> SB3 kwargs, each checked against its algorithm."""
    hyperparams = data.get("hyperparams") or {}
    if not isinstance(hyperparams, Mapping):
        raise ConfigError(f"hyperparams must map an algorithm name to SB3 kwargs, got {hyperparams!r}")
    for name, kwargs in hyperparams.items():
        if name not in ALGORITHMS:
            refuse_unfit(str(name))
            raise ConfigError(
                f"unknown algorithm {name!r} in hyperparams{closest(str(name), ALGORITHMS)}; "
                "accepted: " + ", ".join(ALGORITHMS)
            )
        if not isinstance(kwargs, Mapping):
            raise ConfigError(f"hyperparams.{name} must be a mapping of SB3 {name.upper()} kwargs, got {kwargs!r}")
        validate_hyperparams(name, kwargs)
    return {k: dict(v) for k, v in hyperparams.items()}


def load_experiment(
    path: str | Path | None = None, overrides: Iterable[str] = (), base: Mapping[str, Any] | None = None
) -> ExperimentConfig:
    """Load an experiment YAML (or ``base``), apply ``--set`` overrides, validate.

    :param path: YAML experiment file, or None for ``base``
    :param overrides: ``key.path=value`` strings
    :param base: raw experiment data used when ``path`` is None
    """
    data: dict[str, Any] = load_yaml(path) if path is not None else copy.deepcopy(dict(base or {}))
    algorithm_overrides: dict[str, str] = {}
    for text in overrides:
        keys, value = parse_override(text)
        apply_override(data, keys, value)
        named = keys[1] if keys[0] == "hyperparams" and len(keys) > 1 else keys[0]
        if named in ALGORITHMS:
            algorithm_overrides.setdefault(named, text)
    exp = build_experiment(data)
    for algo, text in algorithm_overrides.items():
        # Kept in hyperparams it would change nothing but the config hash: an override no model reads is a typo.
        if algo not in exp.algo:
            used = ", ".join(sorted(set(exp.algo)))
            raise ConfigError(
                f"--set {text} sets a {algo} hyperparameter, but no agent uses {algo}; this run's algorithms: "
                f"{used} (--set <algo>.<key>=... for one of them, or --algo {algo})"
            )
    return exp
