"""Round-robin coordinator: one shared highway-env, one Stable-Baselines3 model per agent, SB3's own ``learn()``.

Each model runs its own, unmodified ``model.learn(total_timesteps)`` against :class:`AgentVecEnv`, a one-env
``VecEnv`` whose ``reset`` / ``step_wait`` are served by the coordinator. Every step, each driving agent in turn
gets the result of the last joint step (its own observation, reward, termination and info, with exact VecEnv
semantics), does whatever SB3 does at that point (store the transition, train on its own schedule, sample the
next action) and hands back its next action; then the shared env steps once with the joint action.

Learning therefore happens in SB3's own code paths, whatever the algorithm: replay buffers, rollouts, GAE,
schedules, target updates, exploration and logging are SB3's. Each model's ``learn()`` runs in its own greenlet
(a coroutine with its own call stack, in the caller's thread): the coordinator switches to an agent's greenlet,
which runs until it asks the env for the next step and switches back. Exactly one of them runs at any time, so
runs are deterministic, and the hand-off costs a function call, not a thread switch (threads handing off to
each other across cores made one-agent training about 20% slower than SB3's own ``learn()`` on an idle
2-core machine).

Checkpoints: at a shared-episode boundary every model is suspended inside ``step_wait`` of its last step, with
SB3's loop state in the locals of its ``collect_rollouts`` frame (steps collected since the last gradient step,
the sampled action, an on-policy model's value and log-probability, RecurrentPPO's LSTM states).
:meth:`Coordinator.learn` hands a :class:`Snapshot` of that state to its ``checkpoint`` callback, and resumes
from one: each restored model re-enters its own
``learn(reset_num_timesteps=False)``, replays its pending action instead of sampling it again, finishes the
interrupted rollout (DQN's ``train_freq`` phase, PPO's partly filled rollout buffer) and continues, so a resumed
run computes what the uninterrupted one does.

This is the only module that relies on how SB3 drives a VecEnv (``learn`` = ``_setup_learn`` then
``collect_rollouts`` / ``train``: ``reset()`` once, then ``step_async`` + ``step_wait`` per step) and on the
names inside SB3's ``collect_rollouts``.
"""

from __future__ import annotations

import copy
import dataclasses
import random
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from types import FrameType
from typing import Any

import numpy as np
import torch
from greenlet import GreenletExit, getcurrent, greenlet
from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
from stable_baselines3.common.type_aliases import RolloutReturn, TrainFreq, TrainFrequencyUnit
from stable_baselines3.common.vec_env import VecEnv

from ind_sb3.envs.multi_agent import HighwayMultiAgentEnv, max_episode_steps
from ind_sb3.envs.shaping import TRAINING_REWARD, training_reward
from ind_sb3.results.metrics import EpisodeRecord, EpisodeTracker


class _StopLearning(BaseException):
    """Raised inside an agent's ``learn()`` to end it when the coordinator's budget is spent.

    A ``BaseException`` so that no ``except Exception`` in user callbacks swallows it.
    """


_STOP = object()


def _switch(target: greenlet, *value: Any) -> Any:
    """Switch to ``target`` with ``value`` (nothing to start it); return what this greenlet is resumed with.

    Torch's grad mode is per thread, so it is saved and restored around the switch: a model that switches out
    inside a ``no_grad`` block does not turn gradients off for the others.
    """
    grad_enabled = torch.is_grad_enabled()
    try:
        return target.switch(*value)
    finally:
        torch.set_grad_enabled(grad_enabled)


class AgentVecEnv(VecEnv):
    """One agent's view of the shared env as a single-env SB3 ``VecEnv``.

    Called from the agent's greenlet: ``reset`` and ``step_wait`` switch to the coordinator with a request and
    return the agent's slice of the shared env that the coordinator resumes them with.

    :param observation_space: the agent's observation space
    :param action_space: the agent's action space
    """

    render_mode = None

    def __init__(self, observation_space: spaces.Space, action_space: spaces.Space) -> None:
        self._coordinator: greenlet | None = None
        self._actions: np.ndarray | None = None
        super().__init__(1, observation_space, action_space)

    def _ask(self, kind: str, payload: Any) -> Any:
        if self._coordinator is None:
            raise RuntimeError("an AgentVecEnv is driven by a Coordinator: call Coordinator.learn, not model.learn")
        reply = _switch(self._coordinator, (kind, payload))
        if reply is _STOP:
            raise _StopLearning
        return reply

    def reset(self) -> np.ndarray:
        return self._ask("reset", None)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict]]:
        return self._ask("step", self._actions)

    def close(self) -> None:
        pass

    # The shared env is the coordinator's: seeding and attribute access do not reach it from a model.
    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        return [seed]

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        return [getattr(self, attr_name)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any) -> list:
        raise NotImplementedError(f"env_method({method_name!r}) is not available on a coordinated agent env")

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False]


def _follow_episode_budget(model: BaseAlgorithm, fraction_done: float) -> None:
    """Make an off-policy model's schedules (exploration, learning rate) run over the episode budget.

    SB3 schedules progress as ``num_timesteps / _total_timesteps``, and the steps an agent takes in K episodes are
    unknown in advance (crashes end episodes early). After every shared episode the total is re-projected from
    the steps so far, so that progress equals the share of episodes done, never moving backwards. On-policy
    models take their total from ``learn()``'s argument; their schedules are constant in ind_sb3's configs.
    """
    # Called at the end of a shared episode, before each model has received its terminal transition.
    steps = model.num_timesteps + 1
    current = steps / max(model._total_timesteps, 1)
    target = min(1.0, max(fraction_done, current))
    model._total_timesteps = max(steps, round(steps / target))


@dataclasses.dataclass
class PendingStep:
    """Where one model's ``learn()`` stands while it waits for the result of a step: what resuming needs.

    Read from the locals of SB3's ``collect_rollouts`` frame (the loop counters and the sampled action live
    nowhere else), plus the model attributes that ``learn(reset_num_timesteps=False)`` would overwrite.
    """

    kind: str
    """``"off_policy"`` or ``"on_policy"``."""
    actions: np.ndarray
    """The action sent to the env (already sampled: a resumed model replays it instead of sampling again)."""
    buffer_actions: np.ndarray | None = None
    """Off-policy: the action as stored in the replay buffer."""
    collected_steps: int = 0
    """Steps (off-policy: since the last gradient step; on-policy: in the rollout buffer) before this one."""
    collected_episodes: int = 0
    """Off-policy: episodes collected since the last gradient step."""
    values: Any = None
    """On-policy: the value estimate computed with the action (a tensor)."""
    log_probs: Any = None
    """On-policy: the action's log-probability (a tensor)."""
    lstm_states: Any = None
    """Recurrent on-policy (RecurrentPPO): the LSTM states computed with the action (``RNNStates``)."""
    last_lstm_states: Any = None
    """Recurrent on-policy: ``model._last_lstm_states``, the states before the step (the rollout buffer stores
    them with it); loading a model resets them to zeros."""
    total_timesteps: int = 0
    """``model._total_timesteps`` (the episode budget re-projects it; ``_setup_learn`` would reset it)."""


def _collect_rollouts_locals(frame: FrameType | None, model: BaseAlgorithm) -> dict[str, Any]:
    """The locals of ``model.collect_rollouts`` in the call stack that ``frame`` is the top of."""
    while frame is not None:
        if frame.f_code.co_name == "collect_rollouts" and frame.f_locals.get("self") is model:
            return dict(frame.f_locals)
        frame = frame.f_back
    raise RuntimeError("the model is not waiting inside collect_rollouts: it cannot be checkpointed here")


def pending_step(runner: greenlet, model: BaseAlgorithm) -> PendingStep:
    """Capture a suspended model's position in SB3's training loop (its ``learn()`` runs in ``runner``)."""
    return _pending_step(_collect_rollouts_locals(runner.gr_frame, model), model)


def pending_step_in_progress(model: BaseAlgorithm) -> PendingStep:
    """Capture the position in SB3's training loop of a model whose ``collect_rollouts`` is below the caller in
    the current call stack (called from inside its env's ``step_wait``, as the parameter-sharing checkpoint is)."""
    return _pending_step(_collect_rollouts_locals(sys._getframe(1), model), model)


def _pending_step(loop: Mapping[str, Any], model: BaseAlgorithm) -> PendingStep:
    total = int(model._total_timesteps)
    if isinstance(model, OffPolicyAlgorithm):
        return PendingStep(
            kind="off_policy",
            actions=np.array(loop["actions"]),
            buffer_actions=np.array(loop["buffer_actions"]),
            collected_steps=int(loop["num_collected_steps"]),
            collected_episodes=int(loop["num_collected_episodes"]),
            total_timesteps=total,
        )
    if isinstance(model, OnPolicyAlgorithm):
        recurrent = "lstm_states" in loop  # RecurrentPPO's own collect_rollouts
        return PendingStep(
            kind="on_policy",
            actions=np.array(loop["actions"]),
            collected_steps=int(loop["n_steps"]),
            values=loop["values"].clone(),
            log_probs=loop["log_probs"].clone(),
            total_timesteps=total,
            lstm_states=copy.deepcopy(loop["lstm_states"]) if recurrent else None,
            last_lstm_states=copy.deepcopy(getattr(model, "_last_lstm_states", None)) if recurrent else None,
        )
    raise TypeError(f"cannot checkpoint a {type(model).__name__}: neither on- nor off-policy")


def resume_at(model: BaseAlgorithm, pending: PendingStep) -> None:
    """Make the next ``learn(reset_num_timesteps=False)`` continue the interrupted step and rollout.

    Its first ``collect_rollouts`` replays the pending action (no sampling, so the RNGs stay where the checkpoint
    left them), collects only what the interrupted rollout still needed and reports the whole rollout's counts,
    so gradient steps, ``train_freq`` phase and PPO's rollout boundaries fall where they did. The patches are
    instance attributes that remove themselves on first use.
    """
    patched: Any = model  # the patches below are instance attributes SB3's classes do not declare
    original = patched.collect_rollouts

    if pending.kind == "off_policy":

        def replay_sample(*args: Any, **kwargs: Any) -> tuple[np.ndarray, np.ndarray]:
            del patched._sample_action
            assert pending.buffer_actions is not None
            return pending.actions, pending.buffer_actions

        def first_off_policy_rollout(*args: Any, **kwargs: Any) -> RolloutReturn:
            del patched.collect_rollouts
            model._total_timesteps = pending.total_timesteps
            freq: TrainFreq = kwargs["train_freq"]
            done = pending.collected_steps if freq.unit == TrainFrequencyUnit.STEP else pending.collected_episodes
            kwargs["train_freq"] = TrainFreq(freq.frequency - done, freq.unit)
            patched._sample_action = replay_sample
            rollout = original(*args, **kwargs)
            return RolloutReturn(
                rollout.episode_timesteps + pending.collected_steps,
                rollout.n_episodes + pending.collected_episodes,
                rollout.continue_training,
            )

        patched.collect_rollouts = first_off_policy_rollout
        return

    policy: Any = model.policy

    def replay_forward(*args: Any, **kwargs: Any) -> tuple[Any, ...]:
        del policy.forward
        replayed = (torch.as_tensor(pending.actions), pending.values, pending.log_probs)
        return replayed if pending.lstm_states is None else (*replayed, pending.lstm_states)

    def first_on_policy_rollout(env: VecEnv, callback: Any, rollout_buffer: Any, n_rollout_steps: int) -> bool:
        del patched.collect_rollouts
        model._total_timesteps = pending.total_timesteps
        if pending.last_lstm_states is not None:
            patched._last_lstm_states = pending.last_lstm_states

        def keep_collected_steps() -> None:  # instead of the reset at the rollout's start
            del rollout_buffer.reset

        rollout_buffer.reset = keep_collected_steps
        policy.forward = replay_forward
        return original(env, callback, rollout_buffer, n_rollout_steps - pending.collected_steps)

    patched.collect_rollouts = first_on_policy_rollout


def env_action(space: spaces.Space, actions: Any) -> Any:
    """One agent's action from what its model hands a one-env VecEnv: an int (Discrete), else an array of the
    action space's shape (Box)."""
    if isinstance(space, spaces.Discrete):
        return int(np.asarray(actions).reshape(-1)[0])
    return np.asarray(actions).reshape(space.shape)


def sent_action(model: BaseAlgorithm, pending: PendingStep) -> np.ndarray:
    """What the model sent to the env for its pending step: an on-policy model keeps its raw Gaussian sample and
    sends it clipped to a Box action space (as SB3's ``collect_rollouts`` does); the rest send what they keep."""
    space = model.action_space
    if pending.kind != "on_policy" or not isinstance(space, spaces.Box):
        return pending.actions
    if model.policy.squash_output:
        return model.policy.unscale_action(pending.actions)
    return np.clip(pending.actions, space.low, space.high)


def _rollout_state(model: BaseAlgorithm) -> tuple[Any, np.ndarray]:
    """The policy state and episode-start flag with which a model's ``predict`` continues its own rollout.

    For a recurrent policy (RecurrentPPO) its actor's LSTM state and the episode start flag of the observation it
    last received, so that a model whose ``learn()`` has ended drives on exactly as its policy would have; SB3's
    other policies keep no state (None).
    """
    lstm_states = getattr(model, "_last_lstm_states", None)
    starts = np.asarray(getattr(model, "_last_episode_starts", np.zeros(1)), dtype=bool).reshape(1)
    if lstm_states is None:
        return None, starts
    return tuple(state.cpu().numpy() for state in lstm_states.pi), starts


@dataclasses.dataclass
class RandomState:
    """Every random number generator a training run draws from, as plain picklable state."""

    python: Any
    numpy: Any
    torch: Any
    env: Any
    """The shared env's generator (``core.np_random``): traffic of the episodes still to come."""
    action_spaces: dict[str, Any]
    """Each agent's action space generator (DQN's random actions), by agent."""


def capture_random_state(env: HighwayMultiAgentEnv, models: Mapping[str, BaseAlgorithm]) -> RandomState:
    return RandomState(
        python=random.getstate(),
        numpy=np.random.get_state(),
        torch=torch.get_rng_state(),
        env=env.core.np_random.bit_generator.state,
        action_spaces={a: m.action_space.np_random.bit_generator.state for a, m in models.items()},
    )


def restore_random_state(state: RandomState, env: HighwayMultiAgentEnv, models: Mapping[str, BaseAlgorithm]) -> None:
    restore_env_random_state(state, env)
    restore_model_random_state(state, models)


def restore_env_random_state(state: RandomState, env: HighwayMultiAgentEnv) -> None:
    """The shared env's generator only (the traffic of the episodes still to come)."""
    generator = np.random.Generator(np.random.PCG64())
    generator.bit_generator.state = state.env
    env.core.np_random = generator


def restore_model_random_state(state: RandomState, models: Mapping[str, BaseAlgorithm]) -> None:
    """Python's, NumPy's and torch's global generators and each model's action-space generator."""
    random.setstate(state.python)
    np.random.set_state(state.numpy)
    torch.set_rng_state(state.torch)
    for agent, model in models.items():
        model.action_space.np_random.bit_generator.state = state.action_spaces[agent]


@dataclasses.dataclass
class Snapshot:
    """The coordinator's state at a shared-episode boundary, before the next episode's reset.

    Everything but the models' own SB3 state (weights, optimiser, counters, replay and rollout buffers), which
    the checkpoint writer saves from :attr:`models`.
    """

    episodes: int
    env_steps: int
    agent_steps: dict[str, int]
    learning: dict[str, bool]
    """Whether each model's ``learn()`` is still running (a model past its timestep budget drives on)."""
    pending: dict[str, PendingStep]
    """The suspended step of each learning model."""
    replies: dict[str, Any]
    """Each learning model's terminal transition (reward, done, info), delivered with the next reset."""
    random_state: RandomState
    wall_time_s: float = 0.0
    """Training wall time up to the boundary, over every earlier segment of a resumed run too."""
    models: Mapping[str, BaseAlgorithm] = dataclasses.field(repr=False, default_factory=dict)


_unfinished = 0  # learn() calls started by a coordinator whose end it has not received


def live_learners() -> int:
    """Models' ``learn()`` calls started by a coordinator that have not returned to it (0 after every run).

    A ``learn()`` left suspended and then garbage-collected still counts: it never returned to the coordinator.
    """
    return _unfinished


class _Worker:
    """Runs one model's ``learn()`` in its own greenlet, in lock-step with the coordinator.

    :param resume: where a restored model's interrupted ``learn()`` stood; it then continues with
        ``reset_num_timesteps=False`` from that step instead of starting with a reset
    """

    def __init__(
        self,
        agent: str,
        model: BaseAlgorithm,
        total_timesteps: int,
        callback: Any = None,
        resume: PendingStep | None = None,
    ) -> None:
        env = model.get_env()
        if not isinstance(env, AgentVecEnv):
            raise TypeError(f"{agent}'s model must be built on an AgentVecEnv, got {type(env).__name__}")
        self.agent, self.model, self.env = agent, model, env
        self.total_timesteps = total_timesteps
        self.callback = callback
        self.resume = resume
        self.learning = False
        self._greenlet = greenlet(self._learn)

    def _learn(self) -> tuple[str, Any]:
        # The greenlet's return value is the last request its parent (the coordinator) receives.
        try:
            if self.resume is None:
                self.model.learn(total_timesteps=self.total_timesteps, callback=self.callback)
            else:
                # _setup_learn adds num_timesteps to the total: the loop bound stays the original run's.
                resume_at(self.model, self.resume)
                self.model.learn(
                    total_timesteps=self.total_timesteps - self.model.num_timesteps,
                    callback=self.callback,
                    reset_num_timesteps=False,
                )
        except _StopLearning:
            return ("stopped", None)
        except GreenletExit:  # the greenlet is being collected: let it end
            raise
        except BaseException as exc:
            return ("error", exc)
        finally:
            self.env._coordinator = None
        return ("finished", None)

    def _resume(self, *reply: Any) -> tuple[str, Any]:
        return _switch(self._greenlet, *reply)

    def start(self) -> None:
        """Run the model's ``learn()`` up to its first request: a reset, or a restored model's pending step."""
        coordinator = getcurrent()
        self.env._coordinator = coordinator
        self._greenlet.parent = coordinator  # where the greenlet's return value goes
        global _unfinished
        _unfinished += 1
        self.learning = True
        if self.resume is None:
            self._expect(self._resume(), "reset")
            return
        actions = self._expect(self._resume(), "step")
        if actions is None or not np.array_equal(np.asarray(actions), sent_action(self.model, self.resume)):
            raise RuntimeError(f"{self.agent}: the restored model did not replay its pending action")

    def _expect(self, request: tuple[str, Any], kind: str) -> Any:
        global _unfinished
        got, payload = request
        if got in ("error", "finished", "stopped"):  # this learn() has ended
            self.learning = False
            _unfinished -= 1
            if got == "error":
                raise payload
            return None
        if got != kind:
            raise RuntimeError(f"{self.agent}: SB3 asked for {got!r} where the coordinator expected {kind!r}")
        return payload

    def exchange(self, reply: Any) -> Any:
        """Answer the model's pending request; return its next action, or None when its ``learn()`` has ended."""
        actions = self._expect(self._resume(reply), "step")
        return None if actions is None else env_action(self.model.action_space, actions)

    def pending(self) -> PendingStep:
        """The model's suspended step (it is waiting for that step's result)."""
        return pending_step(self._greenlet, self.model)

    def stop(self) -> None:
        """End a model's ``learn()`` that is waiting on the coordinator."""
        if self.learning:
            self._expect(self._resume(_STOP), "stopped")


@dataclasses.dataclass
class Progress:
    """What the coordinator has done so far; handed to the ``on_episode`` callback."""

    episodes: int = 0
    env_steps: int = 0
    agent_steps: dict[str, int] = dataclasses.field(default_factory=dict)
    start_time: float = dataclasses.field(default_factory=time.perf_counter)
    start_env_steps: int = 0
    """Env steps done before :attr:`start_time` (by the run a resumed one continues)."""
    wall_time_before: float = 0.0
    """Training wall time before :attr:`start_time` (the earlier segments of a resumed run)."""

    @property
    def wall_time(self) -> float:
        """Training wall time over every segment of the run."""
        return self.wall_time_before + self.elapsed

    @property
    def elapsed(self) -> float:
        return time.perf_counter() - self.start_time

    @property
    def steps_per_second(self) -> float:
        return (self.env_steps - self.start_env_steps) / self.elapsed if self.elapsed > 0 else 0.0


EpisodeCallback = Callable[[list[EpisodeRecord], Progress], None]
CheckpointCallback = Callable[[Snapshot], None]


def _starting_progress(progress: Progress | None, resume: Snapshot | None, agents: Sequence[str]) -> Progress:
    """The counters a ``learn()`` starts from (a resumed run's, or zeros), updated in place in ``progress`` if given."""
    progress = progress if progress is not None else Progress()
    progress.episodes = resume.episodes if resume is not None else 0
    progress.env_steps = progress.start_env_steps = resume.env_steps if resume is not None else 0
    progress.agent_steps = dict(resume.agent_steps) if resume is not None else dict.fromkeys(agents, 0)
    progress.wall_time_before = resume.wall_time_s if resume is not None else 0.0
    progress.start_time = time.perf_counter()
    return progress


@dataclasses.dataclass
class _Loop:
    """The state of one :meth:`Coordinator.learn` between two steps of the shared env."""

    workers: dict[str, _Worker]
    progress: Progress
    tracker: EpisodeTracker
    obs: dict[str, Any]
    replies: dict[str, Any]
    """Each agent's answer to its model's pending request: the observation, or a step's VecEnv result."""
    episode_start: float
    driving_on: dict[str, tuple[Any, np.ndarray]] = dataclasses.field(default_factory=dict)
    """The policy state and episode start of each model whose ``learn()`` has ended and that drives on."""


class Coordinator:
    """Trains one SB3 model per agent on one shared :class:`~ind_sb3.envs.multi_agent.HighwayMultiAgentEnv`.

    :param env: the shared env
    :param models: one model per agent (``env.possible_agents`` order), each built on an :class:`AgentVecEnv`
        with ``seed = run seed + agent index``
    :param seed: the run seed, used for the shared env's first reset; later resets continue the env's own RNG
    :param algos: algorithm name per agent, for the episode records
    :param callbacks: optional SB3 callback per agent, passed to its ``learn()``

    Each model learns from its agent's training reward where a shaping layer put one in the step's info
    (:class:`ind_sb3.envs.shaping.TrainingRewardWrapper`), else from the env's reward; episode records keep the
    env's reward.
    """

    def __init__(
        self,
        env: HighwayMultiAgentEnv,
        models: Mapping[str, BaseAlgorithm],
        seed: int,
        algos: Mapping[str, str] | None = None,
        callbacks: Mapping[str, Any] | None = None,
    ) -> None:
        missing = set(env.possible_agents) - set(models)
        if missing:
            raise ValueError(f"no model for agents {sorted(missing)}")
        self.env = env
        self.models = {a: models[a] for a in env.possible_agents}
        self.seed = seed
        self.algos = dict(algos or {a: type(m).__name__.lower() for a, m in self.models.items()})
        self.callbacks = dict(callbacks or {})

    def learn(
        self,
        episodes: int | None = None,
        timesteps: int | None = None,
        on_episode: EpisodeCallback | None = None,
        progress: Progress | None = None,
        checkpoint: CheckpointCallback | None = None,
        checkpoint_every: int | None = None,
        resume: Snapshot | None = None,
    ) -> Progress:
        """Train every model until the budget is spent.

        :param episodes: number of shared episodes; ``learn()`` is given ``episodes * max_episode_steps`` (the
            most steps an agent can take) and off-policy schedules (DQN's exploration) follow the share of
            episodes done (see :func:`_follow_episode_budget`)
        :param timesteps: per model, what ``learn(total_timesteps=timesteps)`` means in SB3 (PPO finishes its
            rollout); a model that is done drives on with its deterministic policy, without learning, until
            every model is done
        :param on_episode: called with the per-agent records of every finished shared episode
        :param progress: counters to update in place (so a caller keeps them if training is interrupted)
        :param checkpoint: called with a :class:`Snapshot` after every ``checkpoint_every``-th shared episode
            (after ``on_episode``, never after the last one)
        :param checkpoint_every: shared episodes between checkpoints
        :param resume: a snapshot to continue from, with :attr:`models` restored to the state saved with it
            (and the random generators restored by :func:`restore_random_state`)
        :return: the final progress counters
        """
        if (episodes is None) == (timesteps is None):
            raise ValueError("give exactly one of episodes or timesteps")
        if checkpoint is not None and (checkpoint_every is None or checkpoint_every < 1):
            raise ValueError("a checkpoint callback needs checkpoint_every >= 1")
        if episodes is not None:
            total = episodes * max_episode_steps(self.env.env_config)
        else:
            assert timesteps is not None
            total = timesteps
        pending = resume.pending if resume is not None else {}
        workers = {a: _Worker(a, m, total, self.callbacks.get(a), pending.get(a)) for a, m in self.models.items()}
        progress = _starting_progress(progress, resume, self.env.possible_agents)
        tracker = EpisodeTracker(self.env.possible_agents, self.algos, first_episode=progress.episodes)
        tracker.reset()  # the episode the env's first reset (inside the first learn()) starts
        try:
            loop = self._start(workers, progress, tracker, resume)
            while True:
                actions = self._joint_actions(loop)
                if not any(w.learning for w in workers.values()):
                    break
                self._step(loop, actions)
                if self.env.agents:
                    continue
                # Shared episode over: every agent's terminal transition waits for the next episode's first
                # observation, as in a VecEnv that auto-resets.
                if self._episode_over(loop, episodes, on_episode, checkpoint, checkpoint_every):
                    break
                self._next_episode(loop)
        finally:
            for worker in workers.values():
                if worker.learning:
                    worker.stop()
        return progress

    def _start(
        self, workers: dict[str, _Worker], progress: Progress, tracker: EpisodeTracker, resume: Snapshot | None
    ) -> _Loop:
        """Run every model's ``learn()`` up to its first request, reset the env, and answer with the observations."""
        env = self.env
        for agent, worker in workers.items():
            if resume is None or resume.learning[agent]:
                worker.start()
        if resume is None:
            obs, _ = env.reset(seed=self.seed)
            replies: dict[str, Any] = {a: obs[a][None] for a in env.agents}
        else:
            obs, _ = env.reset()  # the env's generator was restored to the boundary's state
            replies = {a: (obs[a][None], *resume.replies[a]) for a in resume.replies}
        return _Loop(workers, progress, tracker, obs, replies, episode_start=time.perf_counter())

    def _joint_actions(self, loop: _Loop) -> dict[str, Any]:
        """Every agent's action: its model's next one, or (a model whose ``learn()`` has ended) its deterministic
        policy's, driving on without learning."""
        actions = {}
        for agent in self.env.agents:
            worker = loop.workers[agent]
            action = worker.exchange(loop.replies[agent]) if worker.learning else None
            if action is None:  # this model's learn() has ended: it drives on without learning
                if agent not in loop.driving_on:
                    loop.driving_on[agent] = _rollout_state(worker.model)
                state, starts = loop.driving_on[agent]
                action_array, state = worker.model.predict(
                    loop.obs[agent][None], state=state, episode_start=starts, deterministic=True
                )
                loop.driving_on[agent] = (state, np.zeros(1, dtype=bool))
                action = env_action(worker.model.action_space, action_array)
            actions[agent] = action
        return actions

    def _step(self, loop: _Loop, actions: dict[str, Any]) -> None:
        """Step the env with the joint action; each agent's reply is its step's VecEnv result."""
        loop.obs, rewards, terminations, truncations, infos = self.env.step(actions)
        progress = loop.progress
        progress.env_steps += 1
        finished = {record.agent: record for record in loop.tracker.step(rewards, terminations, truncations, infos)}
        for agent, reward in rewards.items():
            progress.agent_steps[agent] += 1
            learned = training_reward(reward, infos[agent])
            info = {key: value for key, value in infos[agent].items() if key != TRAINING_REWARD}
            done = terminations[agent] or truncations[agent]
            info["TimeLimit.truncated"] = truncations[agent] and not terminations[agent]
            if done:
                info["terminal_observation"] = loop.obs[agent]
                record = finished[agent]
                info["episode"] = {
                    "r": round(record.score, 6),
                    "l": record.length,
                    "t": round(time.perf_counter() - loop.episode_start, 6),
                }
            loop.replies[agent] = (
                loop.obs[agent][None],
                np.array([learned], dtype=np.float32),
                np.array([done]),
                [info],
            )

    def _episode_over(
        self,
        loop: _Loop,
        episodes: int | None,
        on_episode: EpisodeCallback | None,
        checkpoint: CheckpointCallback | None,
        checkpoint_every: int | None,
    ) -> bool:
        """Count the shared episode, report it, and checkpoint at a boundary; True when the budget is spent."""
        progress, workers = loop.progress, loop.workers
        progress.episodes += 1
        if episodes is not None:
            for worker in workers.values():
                if worker.learning:
                    _follow_episode_budget(worker.model, progress.episodes / episodes)
        if on_episode is not None:
            on_episode(loop.tracker.records, progress)
        if episodes is not None and progress.episodes >= episodes:
            self._deliver_last(workers, loop.replies)
            return True
        if checkpoint is not None and progress.episodes % checkpoint_every == 0:  # type: ignore[operator]
            checkpoint(self._snapshot(workers, loop.replies, progress))
        return False

    def _next_episode(self, loop: _Loop) -> None:
        """Reset the env; each agent's pending reply gets the new episode's first observation."""
        loop.obs, _ = self.env.reset()
        loop.tracker.reset()
        loop.episode_start = time.perf_counter()
        loop.driving_on = {a: (None, np.ones(1, dtype=bool)) for a in loop.driving_on}
        for agent in self.env.agents:
            loop.replies[agent] = (loop.obs[agent][None], *loop.replies[agent][1:])

    def _snapshot(self, workers: Mapping[str, _Worker], replies: Mapping[str, Any], progress: Progress) -> Snapshot:
        learning = {a: w.learning for a, w in workers.items()}
        return Snapshot(
            episodes=progress.episodes,
            env_steps=progress.env_steps,
            agent_steps=dict(progress.agent_steps),
            learning=learning,
            pending={a: w.pending() for a, w in workers.items() if w.learning},
            replies={a: tuple(replies[a][1:]) for a in workers if learning[a]},
            random_state=capture_random_state(self.env, self.models),
            wall_time_s=progress.wall_time,
            models=self.models,
        )

    @staticmethod
    def _deliver_last(workers: Mapping[str, _Worker], replies: Mapping[str, Any]) -> None:
        """Hand every model its final transition, then end its ``learn()`` at its next request.

        No next episode follows, so the observation slot repeats the terminal observation (SB3 only keeps it as
        ``_last_obs``, which is never used again); the transition itself carries ``terminal_observation``.
        """
        for agent, worker in workers.items():
            if worker.learning:
                worker.exchange(replies[agent])


@dataclasses.dataclass
class TrainResult:
    """What a training run returns: each agent's model, the progress counters and every finished episode.

    Agents of a parameter-sharing run share one model object.
    """

    models: dict[str, BaseAlgorithm]
    progress: Progress
    records: list[EpisodeRecord]
    interrupted: bool = False
    """True when Ctrl-C ended training early: the models are those trained so far."""
