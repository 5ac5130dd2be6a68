"""Experiment configuration as data: the experiment dataclass, defaults, YAML reading, ``--set`` parsing.

A leaf module: it imports nothing else of ind_sb3, so every other module may import it. Turning raw data into a
validated :class:`ExperimentConfig` needs the registries (scenarios, algorithms, the extractor) and lives in
:mod:`ind_sb3.experiment`.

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


#: Run seeds stay below this; env seeds from it upwards are evaluation scenes (:func:`evaluation_seeds`).
TRAINING_SEED_LIMIT = 1_000_000

#: The first evaluation scene: episode ``e`` of an evaluation with seed ``s`` resets the env with
#: ``EVAL_SEED_BASE + s * EVAL_SEED_STRIDE + e``, above every training seed.
EVAL_SEED_BASE = TRAINING_SEED_LIMIT

#: The scenes of one evaluation seed: at most this many episodes.
EVAL_SEED_STRIDE = 10_000


def evaluation_seeds(seed: int, episodes: int) -> list[int]:
    """The env seeds of an evaluation: a fixed block per evaluation seed, disjoint from training seeds."""
    if episodes > EVAL_SEED_STRIDE:
        raise ConfigError(f"at most {EVAL_SEED_STRIDE} evaluation episodes per seed, got {episodes}")
    start = EVAL_SEED_BASE + seed * EVAL_SEED_STRIDE
    return list(range(start, start + episodes))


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
    """Everything needed to (re)run one training run: written back as the run folder's ``config.yaml``.

    Build one with :func:`ind_sb3.experiment.load_experiment` (validated); :func:`ind_sb3.experiment.experiment_record`
    is what a run folder records.
    """

    name: str = "default"
    """Experiment name: names run folders and the leaderboard file."""
    env_id: str = "highway-v0"
    """A highway-env id of a registered scenario (:data:`ind_sb3.envs.scenarios.SCENARIOS`)."""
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
    crash_penalty: float = 0.0
    """Training only: subtracted from a learning agent's reward on the step it crashes (>= 0). Scores, episode
    records, evaluations and boards keep the env's own reward; only what the models learn from changes."""
    ttc_penalty: float = 0.0
    """Training only, like ``crash_penalty``: on a step that ends with the agent's time to collision (with what
    is ahead of or behind it in its lane) below ``ttc_threshold``, ``ttc_penalty * (1 - ttc / ttc_threshold)`` is
    subtracted from its reward (>= 0): a close call costs before it becomes a crash."""
    ttc_threshold: float = 2.0
    """Seconds: the time to collision below which ``ttc_penalty`` applies (> 0)."""
    per_agent: dict[str, dict[str, Any]] = dataclasses.field(default_factory=dict)
    """Settings of single agents, over the experiment's for that agent only: ``agent_i -> {hyperparams: {SB3 kwargs
    of its algorithm}, extractor: {...}}``, each merged key by key (e.g. the rearmost agent's own ``gamma``, or a
    ``--per-agent`` tuning study's sets: :func:`ind_sb3.experiment.agent_settings`)."""
    curriculum: list[dict[str, Any]] = dataclasses.field(default_factory=list)
    """Training only: phases ``{episodes: N, env: {traffic key: value}}`` whose traffic the first training episodes
    drive with before the budget's rest drives on ``env`` (:mod:`ind_sb3.envs.curriculum`); evaluations use
    ``env``."""

    @property
    def n_agents(self) -> int:
        return int(self.env["controlled_vehicles"])


EXPERIMENT_KEYS = (*(f.name for f in dataclasses.fields(ExperimentConfig)), "agents")

#: Keys added to :class:`ExperimentConfig` after boards and run folders were written, with their defaults: a
#: config hash leaves such a key out while it has its default, so the runs written before it keep their hash.
HASHED_WHEN_SET: dict[str, Any] = {
    "crash_penalty": 0.0,
    "ttc_penalty": 0.0,
    "ttc_threshold": 2.0,
    "per_agent": {},
    "curriculum": [],
}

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


#: The key of an experiment YAML that names the YAML it varies (a path relative to its own folder).
BASE_KEY = "base"


def load_yaml(path: str | Path, _chain: tuple[Path, ...] = ()) -> dict[str, Any]:
    """Read a YAML mapping; any read or parse problem becomes one :class:`ConfigError` line.

    A mapping with a ``base:`` key (:data:`BASE_KEY`; a path relative to the file's folder) is the base's mapping
    (read the same way, so bases chain) with this file's keys merged over it (:func:`deep_merge`: nested mappings
    key by key), so a variant of an experiment holds only what it changes. A cycle of bases is refused in one line.
    """
    path = Path(path)
    data = _read_yaml(path)
    if BASE_KEY not in data:
        return data
    base = data.pop(BASE_KEY)
    if not isinstance(base, str) or not base.strip():
        raise ConfigError(f"{BASE_KEY}: in {str(path)!r} must be the path of the YAML it varies, got {base!r}")
    base_path = (path.parent / base).resolve()
    chain = (*_chain, path.resolve())
    if base_path in chain:
        cycle = " -> ".join(str(p) for p in (*chain[chain.index(base_path) :], base_path))
        raise ConfigError(f"{BASE_KEY}: in {str(path)!r} makes a cycle of bases: {cycle}")
    return deep_merge(load_yaml(base_path, chain), data)


def _read_yaml(path: Path) -> dict[str, Any]:
    """One YAML file's mapping, with one-line errors."""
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


def as_int(value: Any, name: str, minimum: int) -> int:
    """``value`` as an int, or one :class:`ConfigError` line naming ``name`` and the accepted range."""
    if isinstance(value, bool) or not isinstance(value, int | float) or int(value) != value or value < minimum:
        raise ConfigError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def as_number(value: Any, name: str, minimum: float) -> float:
    """``value`` as a finite float, or one :class:`ConfigError` line naming ``name`` and the accepted range."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not minimum <= value < float("inf"):
        raise ConfigError(f"{name} must be a number >= {minimum:g}, got {value!r}")
    return float(value)
