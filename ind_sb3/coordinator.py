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

This is the only module that relies on how SB3 drives a VecEnv (``learn`` = ``_setup_learn`` then
``collect_rollouts`` / ``train``: ``reset()`` once, then ``step_async`` + ``step_wait`` per step).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import torch
from greenlet import GreenletExit, getcurrent, greenlet
from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.vec_env import VecEnv

from ind_sb3.env import HighwayMultiAgentEnv, max_episode_steps
from ind_sb3.metrics import EpisodeRecord, EpisodeTracker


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


_unfinished = 0  # learn() calls started by a coordinator whose end it has not received


def live_learners() -> int:
    """Models' ``learn()`` calls started by a coordinator that have not returned to it (0 after every run).

    A ``learn()`` left suspended and then garbage-collected still counts: it never returned to the coordinator.
    """
    return _unfinished


class _Worker:
    """Runs one model's ``learn()`` in its own greenlet, in lock-step with the coordinator."""

    def __init__(self, agent: str, model: BaseAlgorithm, total_timesteps: int, callback: Any = None) -> None:
        env = model.get_env()
        if not isinstance(env, AgentVecEnv):
            raise TypeError(f"{agent}'s model must be built on an AgentVecEnv, got {type(env).__name__}")
        self.agent, self.model, self.env = agent, model, env
        self.total_timesteps = total_timesteps
        self.callback = callback
        self.learning = False
        self._greenlet = greenlet(self._learn)

    def _learn(self) -> tuple[str, Any]:
        # The greenlet's return value is the last request its parent (the coordinator) receives.
        try:
            self.model.learn(total_timesteps=self.total_timesteps, callback=self.callback)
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
        coordinator = getcurrent()
        self.env._coordinator = coordinator
        self._greenlet.parent = coordinator  # where the greenlet's return value goes
        global _unfinished
        _unfinished += 1
        self.learning = True
        self._expect(self._resume(), "reset")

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

    def exchange(self, reply: Any) -> int | None:
        """Answer the model's pending request; return its next action, or None when its ``learn()`` has ended."""
        actions = self._expect(self._resume(reply), "step")
        return None if actions is None else int(np.asarray(actions).reshape(-1)[0])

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

    @property
    def elapsed(self) -> float:
        return time.perf_counter() - self.start_time

    @property
    def steps_per_second(self) -> float:
        return self.env_steps / self.elapsed if self.elapsed > 0 else 0.0


EpisodeCallback = Callable[[list[EpisodeRecord], Progress], None]


class Coordinator:
    """Trains one SB3 model per agent on one shared :class:`~ind_sb3.env.HighwayMultiAgentEnv`.

    :param env: the shared env
    :param models: one model per agent (``env.possible_agents`` order), each built on an :class:`AgentVecEnv`
        with ``seed = run seed + agent index``
    :param seed: the run seed, used for the shared env's first reset; later resets continue the env's own RNG
    :param algos: algorithm name per agent, for the episode records
    :param callbacks: optional SB3 callback per agent, passed to its ``learn()``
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
        :return: the final progress counters
        """
        if (episodes is None) == (timesteps is None):
            raise ValueError("give exactly one of episodes or timesteps")
        if episodes is not None:
            total = episodes * max_episode_steps(self.env.env_config)
        else:
            assert timesteps is not None
            total = timesteps
        env = self.env
        workers = {a: _Worker(a, m, total, self.callbacks.get(a)) for a, m in self.models.items()}
        progress = progress if progress is not None else Progress()
        progress.agent_steps = dict.fromkeys(env.possible_agents, 0)
        progress.start_time = time.perf_counter()
        tracker = EpisodeTracker(env.possible_agents, self.algos)
        try:
            for worker in workers.values():
                worker.start()
            obs, _ = env.reset(seed=self.seed)
            replies: dict[str, Any] = {a: obs[a][None] for a in env.agents}
            episode_start = time.perf_counter()
            while True:
                actions = {}
                for agent in env.agents:
                    worker = workers[agent]
                    action = worker.exchange(replies[agent]) if worker.learning else None
                    if action is None:  # this model's learn() has ended: it drives on without learning
                        action_array, _ = worker.model.predict(obs[agent][None], deterministic=True)
                        action = int(np.asarray(action_array).reshape(-1)[0])
                    actions[agent] = action
                if not any(w.learning for w in workers.values()):
                    break
                obs, rewards, terminations, truncations, infos = env.step(actions)
                progress.env_steps += 1
                finished = {record.agent: record for record in tracker.step(rewards, terminations, truncations, infos)}
                for agent, reward in rewards.items():
                    progress.agent_steps[agent] += 1
                    info = dict(infos[agent])
                    done = terminations[agent] or truncations[agent]
                    info["TimeLimit.truncated"] = truncations[agent] and not terminations[agent]
                    if done:
                        info["terminal_observation"] = obs[agent]
                        record = finished[agent]
                        info["episode"] = {
                            "r": round(record.score, 6),
                            "l": record.length,
                            "t": round(time.perf_counter() - episode_start, 6),
                        }
                    replies[agent] = (
                        obs[agent][None],
                        np.array([reward], dtype=np.float32),
                        np.array([done]),
                        [info],
                    )
                if env.agents:
                    continue
                # Shared episode over: every agent's terminal transition waits for the next episode's first
                # observation, as in a VecEnv that auto-resets.
                progress.episodes += 1
                if episodes is not None:
                    for worker in workers.values():
                        if worker.learning:
                            _follow_episode_budget(worker.model, progress.episodes / episodes)
                if on_episode is not None:
                    on_episode(tracker.records, progress)
                if episodes is not None and progress.episodes >= episodes:
                    self._deliver_last(workers, replies)
                    break
                obs, _ = env.reset()
                tracker.reset()
                episode_start = time.perf_counter()
                for agent in env.agents:
                    replies[agent] = (obs[agent][None], *replies[agent][1:])
        finally:
            for worker in workers.values():
                if worker.learning:
                    worker.stop()
        return progress

    @staticmethod
    def _deliver_last(workers: Mapping[str, _Worker], replies: Mapping[str, Any]) -> None:
        """Hand every model its final transition, then end its ``learn()`` at its next request.

        No next episode follows, so the observation slot repeats the terminal observation (SB3 only keeps it as
        ``_last_obs``, which is never used again); the transition itself carries ``terminal_observation``.
        """
        for agent, worker in workers.items():
            if worker.learning:
                worker.exchange(replies[agent])
