"""Experiment configuration: defaults, YAML loading, ``--set`` overrides and validation with clear messages.

Every user-facing mistake raises :class:`ConfigError` with one line that says what is wrong and what is
accepted; the entry points turn it into ``error: ...`` and exit code 2.
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import difflib
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import yaml


class ConfigError(ValueError):
    """A user-facing configuration mistake; its message is one line meant for the terminal."""


#: Run seeds stay below this; env seeds from it upwards are evaluation scenes (see ind_sb3.evaluate).
TRAINING_SEED_LIMIT = 1_000_000


def closest(name: str, accepted: Iterable[str]) -> str:
    """Return ``" (did you mean 'x'?)"`` for the closest accepted names, or an empty string."""
    matches = difflib.get_close_matches(name, list(accepted), n=3, cutoff=0.6)
    if not matches:
        return ""
    return " (did you mean " + " or ".join(repr(m) for m in matches) + "?)"


def deep_merge(base: Mapping[str, Any], update: Mapping[str, Any]) -> dict[str, Any]:
    """Merge ``update`` into a copy of ``base``; nested dicts are merged key by key, not replaced."""
    merged = copy.deepcopy(dict(base))
    for key, value in update.items():
        if isinstance(value, Mapping) and isinstance(merged.get(key), Mapping):
            merged[key] = deep_merge(merged[key], value)
        else:
            merged[key] = copy.deepcopy(value)
    return merged


def validate_env_config(env_id: str, config: Mapping[str, Any]) -> dict[str, Any]:
    """The full, checked env config of ``env_id``: :func:`ind_sb3.scenarios.validate_env_config`."""
    from ind_sb3.scenarios import validate_env_config as validate

    return validate(env_id, config)


def check_keys(given: Mapping[str, Any], accepted: Iterable[str], where: str) -> None:
    accepted = sorted(accepted)
    for key in given:
        if key not in accepted:
            raise ConfigError(f"unknown {where} key {key!r}{closest(key, accepted)}; accepted: " + ", ".join(accepted))


# --------------------------------------------------------------------------------------------------------------
# Experiment
# --------------------------------------------------------------------------------------------------------------


@dataclasses.dataclass
class ExperimentConfig:
    """Everything needed to (re)run one training run: written back as the run folder's ``config.yaml``."""

    name: str = "default"
    """Experiment name: names run folders and the leaderboard file."""
    env_id: str = "highway-v0"
    """A highway-env id of a registered scenario (:data:`ind_sb3.scenarios.SCENARIOS`)."""
    env: dict[str, Any] = dataclasses.field(default_factory=dict)
    """highway-env config deltas over the scenario's defaults (``observation`` / ``action`` merged per key)."""
    algo: list[str] = dataclasses.field(default_factory=lambda: ["dqn"])
    """One algorithm per agent (a single name applies to every agent)."""
    episodes: int | None = None
    """Training budget in shared episodes (the paper used 1000); exclusive with ``timesteps``."""
    timesteps: int | None = None
    """Training budget per model, as in SB3's ``learn(total_timesteps=...)``; exclusive with ``episodes``."""
    seed: int = 0
    """Run seed: the shared env's first reset uses it; agent i's model is built with ``seed + i``."""
    hyperparams: dict[str, dict[str, Any]] = dataclasses.field(default_factory=dict)
    """Per-algorithm SB3 constructor kwargs over ind_sb3's defaults, e.g. ``{"dqn": {"learning_rate": 1e-3}}``."""
    extractor: dict[str, Any] = dataclasses.field(default_factory=dict)
    """Keyword arguments of the CNN features extractor (``n_filters``, ``kernel_size``, ``features_dim``)."""
    tag: str = ""
    """Variant label appended to the method's leaderboard name (e.g. ``tuned`` gives ``idqn-tuned``)."""

    @property
    def n_agents(self) -> int:
        return int(self.env["controlled_vehicles"])

    @property
    def scenario(self) -> str:
        """Name of the scenario of :attr:`env_id` (:data:`ind_sb3.scenarios.SCENARIOS`)."""
        from ind_sb3.scenarios import scenario_class

        return scenario_class(self.env_id).name

    def agent_specs(self) -> list[dict[str, Any]]:
        """Each agent's algorithm, model seed and exact SB3 constructor kwargs, in a YAML-friendly form."""
        from ind_sb3.agents import model_kwargs

        specs = []
        for i, algo in enumerate(self.algo):
            kwargs = model_kwargs(algo, self.hyperparams.get(algo), self.extractor, self.scenario)
            policy = dict(kwargs["policy_kwargs"])
            extractor_class = policy["features_extractor_class"]
            policy["features_extractor_class"] = f"{extractor_class.__module__}.{extractor_class.__qualname__}"
            kwargs["policy_kwargs"] = policy
            kwargs = {k: list(v) if isinstance(v, tuple) else v for k, v in kwargs.items()}
            specs.append(
                {
                    "agent": f"agent_{i}",
                    "algo": algo,
                    "seed": self.seed + i,
                    "policy": "MlpPolicy",
                    "kwargs": kwargs,
                }
            )
        return specs

    def to_dict(self) -> dict[str, Any]:
        """The experiment as written to a run folder's ``config.yaml``: loadable again with ``--config``.

        ``agents`` is derived (each agent's algorithm, seed and SB3 constructor kwargs), written for the record.
        """
        data = dataclasses.asdict(self)
        data["agents"] = self.agent_specs()
        return data


EXPERIMENT_KEYS = (*(f.name for f in dataclasses.fields(ExperimentConfig)), "agents")

#: The built-in default of ``python -m ind_sb3.run`` with no arguments: three DQN agents in light traffic, where
#: driving skill (not spawn luck) decides the score, on a budget that finishes in about two minutes on 2 cores.
#: Its DQN learns faster than the boards' defaults (learning rate 1e-3, learning from step 100, exploring over
#: the first 20% of the budget), so that so short a run shows learning: measured on seed 0, the score of the
#: first 12 episodes vs the last 12 rises from 11.5 to 17.8 and the crash share falls from 78% to 56% (with the
#: boards' defaults the score fell, 12.9 to 11.6, and crashes rose, 67% to 81%). ``tests/test_learning.py``
#: checks it.
DEFAULT_EXPERIMENT: dict[str, Any] = {
    "name": "default",
    "env_id": "highway-v0",
    "env": {"vehicles_density": 1, "duration": 30},
    "algo": "dqn",
    "episodes": 120,
    "seed": 0,
    "hyperparams": {"dqn": {"learning_rate": 1e-3, "learning_starts": 100, "exploration_fraction": 0.2}},
}


def load_yaml(path: str | Path) -> dict[str, Any]:
    """Read a YAML mapping; any read or parse problem becomes one :class:`ConfigError` line."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f"cannot read config file {str(path)!r}: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"config file {str(path)!r} is not a YAML text file (byte {exc.object[exc.start]:#04x} at offset "
            f"{exc.start} is not UTF-8); give an experiment YAML such as experiments/paper.yaml"
        ) from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        if mark is None and isinstance(exc, yaml.reader.ReaderError):  # a control character, e.g. a NUL byte
            where = f" at offset {exc.position}"
        problem = getattr(exc, "problem", None) or getattr(exc, "reason", None) or "invalid YAML"
        raise ConfigError(f"bad YAML in {str(path)!r}{where}: {problem}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(
            f"config file {str(path)!r} must hold a YAML mapping of experiment keys, "
            f"got {type(data).__name__}; accepted keys: " + ", ".join(EXPERIMENT_KEYS)
        )
    return data


def parse_override(text: str) -> tuple[list[str], Any]:
    """Parse one ``--set key.path=value`` override; the value is read as YAML (numbers, lists, booleans)."""
    if "=" not in text:
        raise ConfigError(
            f"--set expects key=value (e.g. env.vehicles_density=2 or dqn.learning_rate=1e-3), got {text!r}"
        )
    key, raw = text.split("=", 1)
    path = [part for part in key.strip().split(".") if part]
    if not path:
        raise ConfigError(f"--set has an empty key in {text!r}")
    try:
        value = yaml.safe_load(raw) if raw.strip() else ""
    except yaml.YAMLError:
        value = raw
    # YAML 1.1 reads "1e-3" as a string; a user writing a number means a number.
    if isinstance(value, str):
        with contextlib.suppress(ValueError):
            value = float(value)
    return path, value


def apply_override(data: dict[str, Any], path: list[str], value: Any) -> None:
    """Apply an override to raw experiment data.

    ``env.X``, ``extractor.X``, top-level experiment keys, and ``<algo>.X`` (shorthand for
    ``hyperparams.<algo>.X``) are accepted.
    """
    from ind_sb3.algorithms import ALGORITHMS

    head = path[0]
    if head in ALGORITHMS:
        path = ["hyperparams", *path]
        head = "hyperparams"
    if head not in EXPERIMENT_KEYS:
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


def with_run_settings(
    raw: Mapping[str, Any],
    *,
    algo: str | list[str] | None = None,
    seed: int | None = None,
    episodes: int | None = None,
    timesteps: int | None = None,
    agents: int | None = None,
) -> dict[str, Any]:
    """A copy of raw experiment data with a run's algorithm, seed, budget and agent count set (None: keep).

    The one place where ``run``'s, ``benchmark``'s and ``tune``'s flags meet the YAML: a budget replaces the
    other kind of budget, and the derived ``agents`` list is dropped when what it derives from changes.

    :raises ConfigError: on an agent count below 1
    """
    data = copy.deepcopy(dict(raw))
    if algo is not None:
        data["algo"] = algo
    if agents is not None:
        if agents < 1:
            raise ConfigError(f"--agents must be an integer >= 1, got {agents}")
        data["env"] = {**(data.get("env") or {}), "controlled_vehicles": agents}
    if episodes is not None:
        data["episodes"], data["timesteps"] = episodes, None
    if timesteps is not None:
        data["timesteps"], data["episodes"] = timesteps, None
    if seed is not None:
        data["seed"] = seed
    if any(v is not None for v in (algo, agents, seed)):
        data.pop("agents", None)  # derived: recomputed from the changed keys
    return data


def _as_int(value: Any, name: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | float) or int(value) != value or value < minimum:
        raise ConfigError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def build_experiment(data: Mapping[str, Any]) -> ExperimentConfig:
    """Validate raw experiment data (YAML + overrides) into an :class:`ExperimentConfig`.

    :raises ConfigError: on any unknown key, wrong type or inconsistent value
    """
    from ind_sb3.agents import validate_hyperparams
    from ind_sb3.algorithms import ALGORITHMS

    check_keys(data, EXPERIMENT_KEYS, "experiment")
    exp = ExperimentConfig()
    exp.name = str(data.get("name", exp.name))
    exp.tag = str(data.get("tag") or "")
    exp.env_id = str(data.get("env_id", exp.env_id))
    env = data.get("env") or {}
    if not isinstance(env, Mapping):
        raise ConfigError(f"env must be a mapping of highway-env config keys, got {env!r}")
    exp.env = validate_env_config(exp.env_id, env)
    n_agents = exp.env["controlled_vehicles"]

    algo = data.get("algo", exp.algo)
    names = [a.strip().lower() for a in algo.split(",")] if isinstance(algo, str) else [str(a).lower() for a in algo]
    for name in names:
        if name not in ALGORITHMS:
            raise ConfigError(
                f"unknown algorithm {name!r}{closest(name, ALGORITHMS)}; accepted: "
                + ", ".join(ALGORITHMS)
                + " (one name, or a comma list with one per agent)"
            )
    if len(names) == 1:
        names = names * n_agents
    if len(names) != n_agents:
        raise ConfigError(
            f"algo list has {len(names)} entries ({','.join(names)}) but there are {n_agents} agents; "
            "give one algorithm, or exactly one per agent"
        )
    exp.algo = names

    episodes, timesteps = data.get("episodes"), data.get("timesteps")
    if episodes is not None and timesteps is not None:
        raise ConfigError("give either episodes or timesteps as the training budget, not both")
    if episodes is None and timesteps is None:
        raise ConfigError("no training budget: set episodes (shared episodes) or timesteps (per model)")
    exp.episodes = None if episodes is None else _as_int(episodes, "episodes", 1)
    exp.timesteps = None if timesteps is None else _as_int(timesteps, "timesteps", 1)
    exp.seed = _as_int(data.get("seed", 0), "seed", 0)
    if exp.seed >= TRAINING_SEED_LIMIT:
        raise ConfigError(
            f"seed must be below {TRAINING_SEED_LIMIT} (higher env seeds are held out for evaluation), got {exp.seed}"
        )

    hyperparams = data.get("hyperparams") or {}
    if not isinstance(hyperparams, Mapping):
        raise ConfigError(f"hyperparams must map an algorithm name to SB3 kwargs, got {hyperparams!r}")
    for name, kwargs in hyperparams.items():
        if name not in ALGORITHMS:
            raise ConfigError(
                f"unknown algorithm {name!r} in hyperparams{closest(str(name), ALGORITHMS)}; "
                "accepted: " + ", ".join(ALGORITHMS)
            )
        if not isinstance(kwargs, Mapping):
            raise ConfigError(f"hyperparams.{name} must be a mapping of SB3 {name.upper()} kwargs, got {kwargs!r}")
        validate_hyperparams(name, kwargs)
    exp.hyperparams = {k: dict(v) for k, v in hyperparams.items()}

    extractor = data.get("extractor") or {}
    if not isinstance(extractor, Mapping):
        raise ConfigError(f"extractor must be a mapping, got {extractor!r}")
    from ind_sb3.features import validate_extractor_kwargs

    validate_extractor_kwargs(extractor)
    exp.extractor = dict(extractor)
    if "agents" in data and data["agents"] != exp.agent_specs():
        raise ConfigError(
            "'agents' is derived from algo, seed, hyperparams and extractor (it records each agent's "
            "SB3 kwargs); edit those keys instead, or delete 'agents'"
        )
    return exp


def load_experiment(
    path: str | Path | None = None, overrides: Iterable[str] = (), base: Mapping[str, Any] | None = None
) -> ExperimentConfig:
    """Load an experiment YAML (or ``base``), apply ``--set`` overrides, validate.

    :param path: YAML experiment file, or None for ``base``
    :param overrides: ``key.path=value`` strings
    :param base: raw experiment data used when ``path`` is None
    """
    data: dict[str, Any] = load_yaml(path) if path is not None else copy.deepcopy(dict(base or {}))
    for text in overrides:
        keys, value = parse_override(text)
        apply_override(data, keys, value)
    return build_experiment(data)
