"""Checkpoints of a training run: written atomically at shared-episode boundaries, restored by ``--resume``.

Layout (inside a run folder)::

    checkpoints/
        run.yaml                 resume hash, budget and curve settings of the run (written at its start)
        latest                   name of the newest complete checkpoint
        episode_000120/
            manifest.yaml        episodes, env steps, each model's num_timesteps (for people)
            state.pkl            the coordinator's snapshot: pending steps, terminal transitions, RNG states,
                                 on-policy rollout buffers (RecurrentPPO's with their LSTM states)
            models/agent_<i>.zip SB3 models (weights, optimiser, counters, schedules); models/shared.zip for a
                                 parameter-sharing run (ind_sb3.learners.shared.SharedLearners)
            replay/agent_<i>.pkl off-policy replay buffers (SB3's own save_replay_buffer)

Every path is named by :class:`ind_sb3.results.run_paths.RunPaths`. A checkpoint is written into a hidden
temporary folder that is flushed to disk and renamed into place once complete
(:func:`ind_sb3.results.atomic.atomic_path`), then ``latest`` is replaced atomically and older checkpoints are
removed: a kill at any moment leaves the previous checkpoint usable. What a resume must match is ``run.yaml``'s
resume hash (:mod:`ind_sb3.results.hashes`); a checkpoint records no hash of its own. Restoring one
(:func:`load_checkpoint`) and continuing with :meth:`ind_sb3.learners.coordinator.Coordinator.learn` (or the shared
model's ``learn()``) computes what the
uninterrupted run computes.
"""

from __future__ import annotations

import dataclasses
import datetime
import pickle
import shutil
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm

from ind_sb3.config import ConfigError
from ind_sb3.learners.algorithms import Algorithm
from ind_sb3.learners.coordinator import Snapshot
from ind_sb3.results.atomic import atomic_path, atomic_write_text
from ind_sb3.results.run_paths import CheckpointPaths, RunPaths

FORMAT_VERSION = 1


def default_checkpoint_every(episodes: int | None, timesteps: int | None, max_steps: int) -> int:
    """About ten checkpoints per run: every 10% of an episode budget (a timestep budget in full-length episodes)."""
    if episodes is None:
        assert timesteps is not None
        episodes = max(1, timesteps // max(max_steps, 1))
    return max(1, episodes // 10)


#: The key of ``checkpoints/run.yaml`` that holds the hash a resume must match.
RESUME_HASH = "resume_hash"


def write_run_record(run_dir: Path, resume_hash: str, settings: Mapping[str, Any]) -> None:
    """Record at a run's start what a resume must match (``resume_hash``: the hash of the run's whole
    ``config.yaml``, :func:`ind_sb3.results.hashes.resume_hash`), the budget and the settings a resume continues
    with (the held-out curve's)."""
    paths = RunPaths(Path(run_dir))
    paths.checkpoints.mkdir(exist_ok=True)
    record = {"format": FORMAT_VERSION, RESUME_HASH: resume_hash, **dict(settings)}
    atomic_write_text(paths.run_record, yaml.safe_dump(record, sort_keys=False))


def read_run_record(run_dir: Path) -> dict[str, Any] | None:
    """A run's record of :func:`write_run_record`, or None when it has none; the resume hash is under
    :data:`RESUME_HASH` (run folders written before that name keep it under ``config_hash``)."""
    path = RunPaths(Path(run_dir)).run_record
    if not path.exists():
        return None
    record = yaml.safe_load(path.read_text()) or {}
    if RESUME_HASH not in record and "config_hash" in record:
        record[RESUME_HASH] = record.pop("config_hash")
    return record


def write_checkpoint(run_dir: Path, snapshot: Snapshot) -> Path:
    """Write ``snapshot`` and its models as the run's newest checkpoint; return its folder.

    :param run_dir: the run folder
    :param snapshot: from the coordinator's ``checkpoint`` callback (its models still suspended in ``learn()``)
    """
    paths = RunPaths(Path(run_dir))
    paths.checkpoints.mkdir(exist_ok=True)
    final = paths.checkpoint(snapshot.episodes).root
    # The same boundary written again (a resumed run crossing it cannot, but be safe) replaces the older folder.
    with atomic_path(final) as tmp:
        _write_checkpoint_files(CheckpointPaths(tmp), snapshot)
    atomic_write_text(paths.latest_checkpoint, final.name + "\n")
    for old in paths.checkpoints.iterdir():
        stale = RunPaths.is_checkpoint_name(old.name) or old.name.startswith(".")  # older, or a torn write
        if old.is_dir() and old.name != final.name and stale:
            shutil.rmtree(old, ignore_errors=True)
    return final


def _write_checkpoint_files(checkpoint: CheckpointPaths, snapshot: Snapshot) -> None:
    checkpoint.models.mkdir(parents=True)
    rollout_buffers: dict[str, Any] = {}
    timesteps: dict[str, int] = {}
    for agent, model in snapshot.models.items():
        model.save(checkpoint.model(agent))
        timesteps[agent] = int(model.num_timesteps)
        if isinstance(model, OffPolicyAlgorithm):
            checkpoint.replay_buffers.mkdir(exist_ok=True)
            model.save_replay_buffer(checkpoint.replay_buffer(agent))
        elif isinstance(model, OnPolicyAlgorithm):
            rollout_buffers[agent] = model.rollout_buffer
    state = {
        "format": FORMAT_VERSION,
        "snapshot": dataclasses.replace(snapshot, models={}),
        "rollout_buffers": rollout_buffers,
    }
    with open(checkpoint.state, "wb") as handle:
        pickle.dump(state, handle, protocol=pickle.HIGHEST_PROTOCOL)
    manifest = {
        "format": FORMAT_VERSION,
        "episodes": snapshot.episodes,
        "env_steps": snapshot.env_steps,
        "agent_timesteps": timesteps,
        "written_at": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
    }
    checkpoint.manifest.write_text(yaml.safe_dump(manifest, sort_keys=False))


def latest_checkpoint(run_dir: Path) -> Path | None:
    """The newest complete checkpoint of a run, or None."""
    paths = RunPaths(Path(run_dir))
    if not paths.checkpoints.is_dir():
        return None
    pointer = paths.latest_checkpoint
    if pointer.exists():
        candidate = paths.checkpoints / pointer.read_text().strip()
        if CheckpointPaths(candidate).state.exists():
            return candidate
    complete = [p for p in paths.checkpoint_folders() if CheckpointPaths(p).state.exists()]
    return complete[-1] if complete else None


def load_checkpoint(
    path: Path,
    algorithms: Mapping[str, Algorithm],
    envs: Mapping[str, Any],
    algos: Mapping[str, str],
) -> Snapshot:
    """Read a checkpoint: the coordinator's snapshot, with its SB3 models on their (new) agent envs and buffers.

    The random generators are *not* restored here (building models reseeds them): call
    :func:`ind_sb3.learners.coordinator.restore_random_state` with ``snapshot.random_state`` last.

    :param path: a checkpoint folder
    :param algorithms: algorithm name -> its registry entry (whose ``load`` is the library's)
    :param envs: agent -> its new :class:`~ind_sb3.learners.coordinator.AgentVecEnv`
    :param algos: agent -> algorithm name
    :raises ConfigError: for an unreadable checkpoint or another format
    """
    checkpoint = CheckpointPaths(Path(path))
    try:
        with open(checkpoint.state, "rb") as handle:
            state = pickle.load(handle)
    except (OSError, pickle.UnpicklingError, EOFError, AttributeError) as exc:
        raise ConfigError(f"cannot read checkpoint {str(path)!r}: {exc}") from None
    if state.get("format") != FORMAT_VERSION:
        raise ConfigError(f"checkpoint {str(path)!r} has format {state.get('format')}, expected {FORMAT_VERSION}")
    snapshot: Snapshot = state["snapshot"]
    models: dict[str, BaseAlgorithm] = {}
    for agent, vec_env in envs.items():
        # force_reset=False keeps _last_obs: the pending step continues from it.
        model = algorithms[algos[agent]].load(checkpoint.model(agent), env=vec_env, device="cpu", force_reset=False)
        # One action-space object is shared by the agents (and drawn from by DQN's random actions), as in the
        # original run: use the env's, not the unpickled copy.
        model.action_space = vec_env.action_space
        model.observation_space = vec_env.observation_space
        if isinstance(model, OffPolicyAlgorithm):
            model.load_replay_buffer(checkpoint.replay_buffer(agent))
        elif isinstance(model, OnPolicyAlgorithm) and agent in state["rollout_buffers"]:
            model.rollout_buffer = state["rollout_buffers"][agent]
        models[agent] = model
    snapshot.models = models
    return snapshot
