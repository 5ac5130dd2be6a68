"""A curriculum over traffic: the training env's traffic changes between phases of an episode budget.

An experiment's ``curriculum`` is a list of phases, each ``{episodes: N, env: {key: value, ...}}``. The first
phase's N shared training episodes drive with its traffic keys over the experiment's ``env``, the next phase's
episodes with the next phase's, and the episodes left of the budget with the experiment's own ``env``: the env that
every evaluation (the final one, the held-out curve, the boards) uses. For example light traffic first, then the
paper's density::

    env: {vehicles_density: 2, vehicles_count: 50}     # the task: what the run is evaluated on
    episodes: 1000
    curriculum:
      - episodes: 300
        env: {vehicles_density: 1, vehicles_count: 20}  # the first 300 training episodes

A phase changes only traffic (:data:`TRAFFIC_KEYS`, those of the scenario): highway-env reads these keys when it
places or spawns vehicles, so the models' observation and action spaces, the episode length and the rewards'
definitions stay those of the task. The change takes effect at the reset that starts the phase's first episode
(:meth:`ind_sb3.envs.multi_agent.HighwayMultiAgentEnv.configure_traffic`); a resumed run sets the traffic of the
episode it resumes at, so ``--resume`` computes what the uninterrupted run does. The budget must be in episodes and
leave at least one episode on the task's own traffic. Independent learners only: parameter sharing trains on
SuperSuit's copies of the env, which the curriculum does not reach (refused in one line).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from ind_sb3.config import ConfigError, as_int, check_keys
from ind_sb3.envs.scenarios import validate_env_config

__all__ = ["PHASE_KEYS", "TRAFFIC_KEYS", "traffic_at", "validate_curriculum"]

#: The env keys a phase may change: highway-env's traffic keys, read when vehicles are placed (highway's
#: ``vehicles_count`` and ``vehicles_density`` at reset) or spawned (intersection's ``initial_vehicle_count`` at
#: reset, ``spawn_probability`` at every step).
TRAFFIC_KEYS = ("vehicles_count", "vehicles_density", "initial_vehicle_count", "spawn_probability")

#: The keys of one phase.
PHASE_KEYS = ("episodes", "env")


def validate_curriculum(raw: Any, env_id: str, env: Mapping[str, Any], episodes: int | None) -> list[dict[str, Any]]:
    """Check an experiment's ``curriculum`` and return it as plain data (``[]`` for none).

    :param raw: the experiment's ``curriculum`` value (None or a list of phases)
    :param env_id: the scenario, whose traffic keys a phase may change
    :param env: the experiment's full (validated) env config: the task
    :param episodes: the episode budget (None: a timestep budget, refused)
    :raises ConfigError: one line naming the phase and key at fault and what is accepted
    """
    if raw is None or raw == []:
        return []
    if not isinstance(raw, Sequence) or isinstance(raw, str | bytes):
        raise ConfigError(f"curriculum must be a list of phases ({{episodes: N, env: {{...}}}}), got {raw!r}")
    if episodes is None:
        raise ConfigError("curriculum needs an episode budget (episodes: N), not timesteps: its phases are episodes")
    accepted = [key for key in TRAFFIC_KEYS if key in env]
    phases: list[dict[str, Any]] = []
    for i, phase in enumerate(raw):
        where = f"curriculum phase {i}"
        if not isinstance(phase, Mapping):
            raise ConfigError(f"{where} must be a mapping {{episodes: N, env: {{...}}}}, got {phase!r}")
        check_keys(phase, PHASE_KEYS, where)
        count = as_int(phase.get("episodes"), f"{where} episodes", 1)
        traffic = phase.get("env") or {}
        if not isinstance(traffic, Mapping) or not traffic:
            raise ConfigError(f"{where} env must map traffic keys to values ({', '.join(accepted)}), got {traffic!r}")
        for key in traffic:
            if key not in accepted:
                raise ConfigError(
                    f"{where} changes env.{key}; a phase changes only {env_id}'s traffic: "
                    + (", ".join(accepted) if accepted else "(none: this scenario has no traffic keys)")
                )
        validate_env_config(env_id, {**env, **traffic})  # the values, by the scenario's own checks
        phases.append({"episodes": count, "env": dict(traffic)})
    total = sum(phase["episodes"] for phase in phases)
    if total >= episodes:
        raise ConfigError(
            f"the curriculum's phases take {total} of the {episodes} training episodes; leave at least one on the "
            "experiment's own env (the one evaluations use): more episodes, or shorter phases"
        )
    return phases


def traffic_at(curriculum: Sequence[Mapping[str, Any]], episode: int, env: Mapping[str, Any]) -> dict[str, Any]:
    """The traffic keys shared training episode ``episode`` (0-based) drives with: its phase's, or the task's own
    ``env`` values past the last phase (every key any phase changes; ``{}`` without a curriculum)."""
    changed = {key for phase in curriculum for key in phase["env"]}
    traffic = {key: env[key] for key in sorted(changed)}
    start = 0
    for phase in curriculum:
        if episode < start + phase["episodes"]:
            return {**traffic, **phase["env"]}
        start += phase["episodes"]
    return traffic
