"""Parameter-sharing baselines (ps-dqn, ps-ppo, ...): one Stable-Baselines3 model drives every vehicle.

This is the route SB3's documentation points to for multi-agent work: SuperSuit turns the PettingZoo env into one
SB3 ``VecEnv`` with one slot per agent, and a single model learns from all of them. The stack, inside out::

    HighwayMultiAgentEnv            per-agent rewards and terminations (ind_sb3.envs.multi_agent)
    EpisodeRecorder                 real per-agent episode records, first-reset seed, per-agent end flags in infos
    supersuit.black_death_v3        fixed agent set: a finished agent sees zeros, reward 0
    pettingzoo_env_to_vec_env_v1    one VecEnv slot per agent
    concat_vec_envs_v1(..., base_class="stable_baselines3")
    VecMonitor                      rollout/ep_rew_mean: each agent's score over the shared episode
    AgentEndVecEnv                  per-agent dones, TimeLimit.truncated, terminal_observation, seeding
    EpisodeBoundaryVecEnv           checkpoints at shared-episode boundaries, a resumed run's pending step

Behaviour of the standard route that the baseline keeps: our agents leave ``env.agents`` when they crash, and
SuperSuit's vector conversion needs a fixed agent set, so with ``black_death`` a finished agent keeps its slot
and sees a zero observation with reward 0 until the shared episode ends. The shared model still acts in those
slots (the actions are discarded) and learns from these absorbing zero-state transitions; they count towards
``num_timesteps``. Every vec step is therefore ``n_agents`` agent steps, alive or not.

SuperSuit 3.11 pitfalls worked around here (each checked against its source):

- ``black_death`` ends the shared episode only when every agent reports terminated *and* truncated
  (``(terminations & truncations).all()``; fixed upstream to ``|`` in SuperSuit PR #265). With our env that is
  never true while an agent drives, so the shared episode would end one extra, empty simulation step after the
  last agent finished, with all-zero terminal observations. It also replaces every agent's flags by that one
  shared flag. :class:`EpisodeRecorder` therefore reports both flags on the step the last agent finishes (the
  episode then ends on that step, with either operator) and passes the real per-agent flags in the infos.
- The SB3 wrapper folds terminated and truncated into one ``done`` and never sets ``TimeLimit.truncated``; with
  black death an agent's own end is not a ``done`` at all. :class:`AgentEndVecEnv` restores both per agent.
- ``concat_vec_envs_v1`` builds its env from a cloudpickle *copy* of the one it is given: the live recorder must
  be looked up inside the result (:func:`make_shared_vec_env`), and callbacks attached after the copy.
- The SB3 wrapper cannot be seeded (``seed()`` raises AttributeError: SuperSuit's ConcatVecEnv has none) and its
  ``reset(seed)`` drops the seed; :class:`AgentEndVecEnv` hands SB3's seed to the recorder's next reset.

Budget, as for the independent learners: ``exp.episodes`` shared episodes (a callback stops ``learn()`` on the
step the last one ends; SB3's schedules run over ``episodes * max_episode_steps * n_agents``), or
``exp.timesteps`` steps per agent (``learn(total_timesteps=timesteps * n_agents)``; PPO finishes its rollout).
The hyperparameters are the independent learners' literally, which gives them other effective values for one
model fed by ``n_agents`` slots: PPO's ``n_steps`` is per slot (a rollout holds ``n_steps * n_agents``
transitions), DQN's ``buffer_size`` and ``learning_starts`` count transitions of all agents, and ``train_freq``
counts vec steps (one gradient step per ``n_agents`` transitions with the defaults).

Checkpoints and ``--resume`` are those of the independent learners (:mod:`ind_sb3.learners.checkpoint`), taken
where SB3 receives the step that ended a shared episode (:class:`SharedLearners`): a resumed run equals the
uninterrupted one bit for bit. Every layer of the stack but the env and the recorder is stateless between
episodes (SuperSuit's wrappers build fresh arrays each step; VecMonitor's running sums are zero after the
shared episode's end), so rebuilding the stack and redoing the boundary's reset restores all of it.
"""

from __future__ import annotations

import copy
import dataclasses
import time
import warnings
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
from pettingzoo.utils.wrappers import BaseParallelWrapper
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper, VecMonitor
from stable_baselines3.common.vec_env.base_vec_env import VecEnvObs, VecEnvStepReturn

from ind_sb3.config import ConfigError, ExperimentConfig
from ind_sb3.envs.multi_agent import AgentID, HighwayMultiAgentEnv, max_episode_steps
from ind_sb3.envs.scenarios import scenario_name
from ind_sb3.envs.shaping import TRAINING_REWARD, TrainingReward, build_training_env, training_reward
from ind_sb3.experiment import experiment_record
from ind_sb3.learners.agents import build_model, resolved_hyperparams, set_logger
from ind_sb3.learners.algorithms import ALGORITHMS
from ind_sb3.learners.checkpoint import load_checkpoint
from ind_sb3.learners.coordinator import (
    CheckpointCallback,
    EpisodeCallback,
    Progress,
    Snapshot,
    capture_random_state,
    pending_step_in_progress,
    restore_env_random_state,
    restore_model_random_state,
    resume_at,
    sent_action,
)
from ind_sb3.results.metrics import EpisodeRecord, EpisodeTracker

#: Name of the shared model in a run folder (``models/shared.zip``, ``logs/shared/``).
SHARED_MODEL = "shared"

#: Info key set by :class:`EpisodeRecorder` on the step an agent's own episode ends: "terminated" or "truncated".
AGENT_END = "ind_sb3.agent_end"


class EpisodeRecorder(BaseParallelWrapper):
    """Records every agent's real episode and annotates its end, before SuperSuit's black death hides both.

    Scores are sums of the env's own rewards while the agent drove (never black death's zeros). When the last
    agent finishes, both flags of every agent that stepped are reported True, so that SuperSuit's black death ends
    the shared episode on that step (see the module docstring); the real flags travel in the infos under
    :data:`AGENT_END`.

    :param env: the multi-agent highway env
    :param algo: algorithm name written in the records

    The model learns from each agent's training reward where a shaping layer put one in the step's info
    (:class:`ind_sb3.envs.shaping.TrainingRewardWrapper`); the records keep the env's reward.
    """

    def __init__(self, env: HighwayMultiAgentEnv, algo: str) -> None:
        super().__init__(env)
        self.tracker = EpisodeTracker(env.possible_agents, dict.fromkeys(env.possible_agents, algo))
        self.next_seed: int | None = None
        """Seed for the next reset that gets none (SB3's ``VecEnv.seed`` semantics); used once."""
        self.records: list[EpisodeRecord] = []
        """Records of every finished shared episode, in order."""
        self.progress = Progress(agent_steps=dict.fromkeys(env.possible_agents, 0))
        self.on_episode: EpisodeCallback | None = None
        self.generator_before_reset: dict[str, Any] = {}
        """The env generator's state before the latest unseeded reset (the traffic of the episode it started)."""

    @property
    def agents(self) -> list[AgentID]:
        return self.env.agents

    @property
    def possible_agents(self) -> list[AgentID]:
        return self.env.possible_agents

    def reset(
        self, seed: int | None = None, options: dict | None = None
    ) -> tuple[dict[AgentID, np.ndarray], dict[AgentID, dict]]:
        if seed is None:
            seed, self.next_seed = self.next_seed, None
        if seed is None:  # what a checkpoint taken at this boundary restores to redo this reset
            self.generator_before_reset = self.env.core.np_random.bit_generator.state
        observations, infos = self.env.reset(seed=seed, options=options)
        self.tracker.reset()
        return observations, infos

    def step(self, actions: Mapping[AgentID, Any]) -> tuple[dict, dict, dict, dict, dict]:
        observations, rewards, terminations, truncations, infos = self.env.step(actions)
        self.progress.env_steps += 1
        # Every slot of the shared model gets one transition per vec step, driving or not.
        for agent in self.possible_agents:
            self.progress.agent_steps[agent] += 1
        self.tracker.step(rewards, terminations, truncations, infos)
        rewards = {agent: training_reward(r, infos[agent]) for agent, r in rewards.items()}
        infos = {agent: {k: v for k, v in info.items() if k != TRAINING_REWARD} for agent, info in infos.items()}
        for agent in rewards:
            if terminations[agent]:
                infos[agent][AGENT_END] = "terminated"
            elif truncations[agent]:
                infos[agent][AGENT_END] = "truncated"
        if self.env.agents:
            return observations, rewards, terminations, truncations, infos
        records = self.tracker.records
        self.records.extend(records)
        self.progress.episodes += 1
        if self.on_episode is not None:
            self.on_episode(records, self.progress)
        done = dict.fromkeys(rewards, True)
        return observations, rewards, done, dict(done), infos


class AgentEndVecEnv(VecEnvWrapper):
    """Gives SB3 each agent's own episode end, with ``TimeLimit.truncated`` from the PettingZoo truncation.

    On the step an agent's episode ends (:data:`AGENT_END` in its info) its slot gets ``done``, its real last
    observation as ``terminal_observation``, and ``TimeLimit.truncated`` True for a time-limit end, False for a
    crash, so SB3 bootstraps time-limit ends (DQN's replay ``timeouts``, PPO's ``gamma * V(terminal)``) and not
    crashes. Until the shared episode ends the slot then shows black death's zero observation. At the shared end
    the slots of agents that finished earlier keep SuperSuit's ``done`` with a zero terminal observation: the
    absorbing zero state, worth 0.

    Also the seeding point: ``seed(s)`` makes the next reset of the shared env use ``s``, as SB3 expects of a
    ``VecEnv`` (``model.set_random_seed`` calls ``env.seed``), which SuperSuit's own wrapper cannot do.

    :param venv: SuperSuit's SB3 VecEnv (optionally inside a VecMonitor)
    :param recorder: the live :class:`EpisodeRecorder` inside ``venv``
    """

    def __init__(self, venv: VecEnv, recorder: EpisodeRecorder) -> None:
        super().__init__(venv)
        self.recorder = recorder

    def seed(self, seed: int | None = None) -> list[int | None]:
        # One shared env behind all slots: one seed, not SB3's seed + slot index.
        self.recorder.next_seed = seed
        return [seed] * self.num_envs

    def reset(self) -> VecEnvObs:
        return self.venv.reset()

    def step_wait(self) -> VecEnvStepReturn:
        observations, rewards, dones, infos = self.venv.step_wait()
        observations = np.array(observations)
        dones = np.array(dones, dtype=bool)
        for i, info in enumerate(infos):
            end = info.get(AGENT_END)
            if end is None:
                continue
            info["TimeLimit.truncated"] = end == "truncated"
            if not dones[i]:  # the shared episode goes on: SuperSuit would end this agent's episode later
                dones[i] = True
                info["terminal_observation"] = observations[i].copy()
                observations[i] = 0.0
        return observations, rewards, dones, infos


def make_shared_vec_env(
    env_id: str,
    env_config: Mapping[str, Any],
    algo: str,
    fast_observation: bool = True,
    training_reward: TrainingReward | None = None,
) -> tuple[AgentEndVecEnv, EpisodeRecorder]:
    """The shared env as one SB3 VecEnv with a slot per agent, through SuperSuit's standard conversion.

    :param env_id: highway-env id
    :param env_config: full env config (:func:`ind_sb3.config.validate_env_config`)
    :param algo: algorithm name for the episode records
    :param fast_observation: use the vectorised Kinematics observation (identical values)
    :param training_reward: the training-only penalties (:mod:`ind_sb3.envs.shaping`; default none)
    :return: the VecEnv and the live recorder inside it (records, progress, next reset seed)
    """
    import supersuit

    env = build_training_env(env_id, env_config, training_reward or TrainingReward(), fast_observation)
    vec = supersuit.pettingzoo_env_to_vec_env_v1(supersuit.black_death_v3(EpisodeRecorder(env, algo)))
    with warnings.catch_warnings():
        # SB3's VecEnv asks SuperSuit's ConcatVecEnv for render_mode, which it lacks; None is right here.
        warnings.filterwarnings("ignore", message=".*render_mode.*")
        sb3_vec = supersuit.concat_vec_envs_v1(vec, 1, num_cpus=0, base_class="stable_baselines3")
        recorder = _live_recorder(sb3_vec)
        env.close()  # concat_vec_envs_v1 runs a cloudpickle copy; this original is never stepped
        return AgentEndVecEnv(VecMonitor(sb3_vec), recorder), recorder


def _live_recorder(sb3_vec: Any) -> EpisodeRecorder:
    """The recorder inside SuperSuit's SB3 VecEnv (SB3VecEnvWrapper -> ConcatVecEnv -> MarkovVectorEnv -> ...)."""
    try:
        recorder = sb3_vec.venv.vec_envs[0].par_env.env
    except AttributeError:
        recorder = None
    if not isinstance(recorder, EpisodeRecorder):
        raise RuntimeError(
            "unexpected SuperSuit VecEnv layout: cannot find the episode recorder inside it "
            "(ind_sb3.learners.shared was written against supersuit 3.11)"
        )
    return recorder


class SharedEpisodeBudget(BaseCallback):
    """Ends ``learn()`` on the step the given number of shared episodes has ended.

    Like SB3's own ``StopTrainingOnMaxEpisodes``, the stopping step's transitions are not stored (SB3 asks its
    callbacks before it stores the step).

    :param recorder: the live recorder counting shared episodes
    :param episodes: number of shared episodes
    """

    def __init__(self, recorder: EpisodeRecorder, episodes: int) -> None:
        super().__init__()
        self.recorder = recorder
        self.episodes = episodes

    def _on_step(self) -> bool:
        return bool(self.recorder.progress.episodes < self.episodes)


def shared_config(exp: ExperimentConfig, algo: str) -> dict[str, Any]:
    """The run folder's ``config.yaml`` of a parameter-sharing run, loadable by
    :func:`ind_sb3.evaluation.runs.load_run`.

    The experiment with ``algo`` for every agent and its full hyperparameters (so the run reruns the same if the
    defaults change), plus ``shared: "shared"`` naming the one model; every agent's recorded seed is the run seed,
    the shared model's seed.
    """
    full = resolved_hyperparams(algo, exp.hyperparams.get(algo), scenario_name(exp.env_id))
    data = experiment_record(dataclasses.replace(exp, algo=[algo] * exp.n_agents, hyperparams={algo: full}))
    for spec in data["agents"]:
        spec["seed"] = exp.seed
    data["shared"] = SHARED_MODEL
    return data


class EpisodeBoundaryVecEnv(VecEnvWrapper):
    """The outermost layer: where SB3 sees a shared-episode boundary, and where a checkpoint is taken and resumed.

    After the vec step whose shared episode ended (SuperSuit has already reset the env for the next one) and
    before SB3 receives that step's result, it calls :attr:`on_boundary` with the result: the model is then inside
    its ``collect_rollouts``, waiting for this step, as an independent learner is at a checkpoint. A resumed run's
    first step is served from the checkpoint instead (:meth:`replay`): the model replays its pending action and
    gets the result it was waiting for, without stepping the env.

    :param venv: the parameter-sharing VecEnv (:class:`AgentEndVecEnv`)
    :param recorder: the live :class:`EpisodeRecorder` inside it, which counts the shared episodes
    """

    def __init__(self, venv: VecEnv, recorder: EpisodeRecorder) -> None:
        super().__init__(venv)
        self.recorder = recorder
        self.on_boundary: Callable[[VecEnvStepReturn], None] | None = None
        self._replay: tuple[np.ndarray, VecEnvStepReturn] | None = None

    def replay(self, actions: np.ndarray, step_return: VecEnvStepReturn) -> None:
        """Serve the next step, which must send ``actions``, with ``step_return`` (a checkpoint's pending step)."""
        self._replay = (np.asarray(actions), step_return)

    def reset(self) -> VecEnvObs:
        return self.venv.reset()

    def step_async(self, actions: np.ndarray) -> None:
        if self._replay is None:
            self.venv.step_async(actions)
        elif not np.array_equal(np.asarray(actions), self._replay[0]):
            raise RuntimeError("the restored shared model did not replay its pending action")

    def step_wait(self) -> VecEnvStepReturn:
        if self._replay is not None:
            step_return, self._replay = self._replay[1], None
            return step_return
        episodes = self.recorder.progress.episodes
        step_return = self.venv.step_wait()
        if self.on_boundary is not None and self.recorder.progress.episodes > episodes:
            self.on_boundary(step_return)
        return step_return


class SharedLearners:
    """One SB3 model shared by every agent (``ps-<algo>``: ps-dqn, ps-ppo, ...), trained by SB3's own ``learn()`` on
    SuperSuit's VecEnv; what :func:`ind_sb3.learners.training.train` drives with ``shared=True``.

    The model is built like an independent learner's (:func:`ind_sb3.learners.agents.build_model`: same extractor and
    hyperparameters, ``exp.algo[0]``'s) with the run seed, and the shared env's first reset uses the run seed; later
    resets continue the env's own RNG, as for the independent learners.

    Checkpoints are taken at shared-episode boundaries by :class:`EpisodeBoundaryVecEnv`, with what an independent
    learner's hold (:class:`~ind_sb3.learners.coordinator.Snapshot`): the model with its replay or rollout buffer,
    where its ``learn()`` stands (read from its ``collect_rollouts`` below in the call stack), the result of the
    step it waits for, the episode counters and every random generator, the env's as it was before SuperSuit's
    reset into the next episode. A resume rebuilds the SuperSuit stack, redoes that reset from the restored
    generator (the same first observations, checked) and continues the model's ``learn()`` from its pending step.

    :param exp: a validated experiment (``exp.algo[0]`` drives every agent)
    :param fast_observation: use the vectorised Kinematics observation (identical values)
    """

    def __init__(self, exp: ExperimentConfig, fast_observation: bool = True) -> None:
        if (exp.episodes is None) == (exp.timesteps is None):
            raise ConfigError("give exactly one training budget: episodes (shared episodes) or timesteps (per agent)")
        self.exp = exp
        self.algo = exp.algo[0]
        vec_env, self.recorder = make_shared_vec_env(
            exp.env_id, exp.env, self.algo, fast_observation=fast_observation, training_reward=TrainingReward.of(exp)
        )
        self.vec_env = EpisodeBoundaryVecEnv(vec_env, self.recorder)
        agents = self.recorder.possible_agents
        self.algos = dict.fromkeys(agents, self.algo)
        self.models: dict[str, BaseAlgorithm] = {}
        """Every agent mapped to the one shared model."""

    @property
    def model(self) -> BaseAlgorithm:
        return self.models[self.recorder.possible_agents[0]]

    def build(self, log_dir: Callable[[str], Any] | None = None) -> None:
        exp = self.exp
        # Seeds Python, NumPy, torch and the action space, and (through AgentEndVecEnv.seed) the first reset.
        model = build_model(
            self.algo,
            self.vec_env,
            seed=exp.seed,
            hyperparams=exp.hyperparams.get(self.algo),
            extractor=exp.extractor,
            scenario=scenario_name(exp.env_id),
        )
        set_logger(model, log_dir, SHARED_MODEL)
        self.models = dict.fromkeys(self.recorder.possible_agents, model)

    def restore(self, checkpoint: Path, log_dir: Callable[[str], Any] | None = None) -> Snapshot:
        """Load a checkpoint's model and state and bring the env to the boundary it was taken at."""
        envs, algos = {SHARED_MODEL: self.vec_env}, {SHARED_MODEL: self.algo}
        with warnings.catch_warnings():  # SB3 asks the VecEnv for render_mode again (see make_shared_vec_env)
            warnings.filterwarnings("ignore", message=".*render_mode.*")
            snapshot = load_checkpoint(checkpoint, {self.algo: ALGORITHMS[self.algo]}, envs, algos)
        model = snapshot.models[SHARED_MODEL]
        set_logger(model, log_dir, SHARED_MODEL)
        self.models = dict.fromkeys(self.recorder.possible_agents, model)
        # Loading reseeded the model's env (SB3's set_random_seed), which would seed the next reset: the run's
        # seeded first reset is long past.
        self.recorder.next_seed = None
        self.recorder.tracker = EpisodeTracker(self.recorder.possible_agents, self.algos, snapshot.episodes)
        restore_env_random_state(snapshot.random_state, self.recorder.env)
        step_return = snapshot.replies[SHARED_MODEL]
        if not np.array_equal(np.asarray(self.vec_env.reset()), step_return[0]):
            raise RuntimeError(f"{checkpoint}: the env's reset does not give the first observations it saved")
        restore_model_random_state(snapshot.random_state, {SHARED_MODEL: model})
        self.vec_env.replay(sent_action(model, snapshot.pending[SHARED_MODEL]), step_return)
        return snapshot

    def learn(
        self,
        on_episode: EpisodeCallback,
        progress: Progress,
        checkpoint: CheckpointCallback | None = None,
        checkpoint_every: int | None = None,
        resume: Snapshot | None = None,
    ) -> Progress:
        """Train the shared model until the budget is spent (see the module docstring), calling ``on_episode``
        after every shared episode and ``checkpoint`` after every ``checkpoint_every``-th (never the last)."""
        exp, model, recorder = self.exp, self.model, self.recorder
        if exp.episodes is not None:
            total = exp.episodes * max_episode_steps(exp.env) * exp.n_agents
        else:
            assert exp.timesteps is not None
            total = exp.timesteps * exp.n_agents
        progress.episodes = resume.episodes if resume is not None else 0
        progress.env_steps = progress.start_env_steps = resume.env_steps if resume is not None else 0
        agents = recorder.possible_agents
        progress.agent_steps = dict(resume.agent_steps) if resume is not None else dict.fromkeys(agents, 0)
        progress.wall_time_before = resume.wall_time_s if resume is not None else 0.0
        # Attached to the live recorder: SuperSuit's pickled copy would have copied the callback's closure.
        recorder.progress = progress
        recorder.on_episode = on_episode
        if checkpoint is not None:
            if checkpoint_every is None or checkpoint_every < 1:
                raise ValueError("a checkpoint callback needs checkpoint_every >= 1")
            self.vec_env.on_boundary = lambda step: self._at_boundary(step, checkpoint, checkpoint_every)
        callback = SharedEpisodeBudget(recorder, exp.episodes) if exp.episodes is not None else None
        progress.start_time = time.perf_counter()
        if resume is None:
            model.learn(total_timesteps=total, callback=callback)
        else:
            resume_at(model, resume.pending[SHARED_MODEL])
            model.learn(total_timesteps=total - model.num_timesteps, callback=callback, reset_num_timesteps=False)
        return progress

    def _at_boundary(self, step_return: VecEnvStepReturn, checkpoint: CheckpointCallback, every: int) -> None:
        progress = self.recorder.progress
        if progress.episodes % every != 0 or (self.exp.episodes is not None and progress.episodes >= self.exp.episodes):
            return  # not a checkpoint, or the budget's last episode (learn() ends on this step)
        model = self.model
        random_state = capture_random_state(self.recorder.env, {SHARED_MODEL: model})
        random_state.env = self.recorder.generator_before_reset
        checkpoint(
            Snapshot(
                episodes=progress.episodes,
                env_steps=progress.env_steps,
                agent_steps=dict(progress.agent_steps),
                learning={SHARED_MODEL: True},
                pending={SHARED_MODEL: pending_step_in_progress(model)},
                replies={SHARED_MODEL: copy.deepcopy(step_return)},
                random_state=random_state,
                wall_time_s=progress.wall_time,
                models={SHARED_MODEL: model},
            )
        )

    def close(self) -> None:
        self.vec_env.close()


def shared_title(exp: ExperimentConfig) -> str:
    """The learning curve's title of a parameter-sharing run."""
    method = ALGORITHMS[exp.algo[0]].shared_method
    return f"{exp.name}: {method}, one model for {exp.n_agents} agents, {exp.env_id}, seed {exp.seed}"
