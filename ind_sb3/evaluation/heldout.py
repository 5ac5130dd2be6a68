"""Held-out learning curves: the policies being trained, evaluated on fixed held-out scenes during training.

At 0 shared episodes (the untrained models), after every ``every``-th shared episode and at the end of the budget,
the current models act deterministically (:class:`ind_sb3.evaluation.policies.ModelPolicy`) for one episode on each
of a fixed set of scenes, in an env of their own: ``evaluation_seeds(CURVE_EVAL_SEED, episodes)``. The rows go to
the run folder's ``evaluations.csv`` (:meth:`ind_sb3.results.run_folder.RunFolder.append_evaluations`); the
leaderboard draws sample-efficiency curves from them (the protocol of marl-eval and BenchMARL). The curve is an
evaluation schedule of :func:`ind_sb3.learners.training.train` (:class:`~ind_sb3.learners.training.EvaluationSchedule`,
as a tuning trial's pruning evaluations are), given to a run folder's training as :class:`CurveSettings`: the
learners sit below the evaluation and never import it. Training is unchanged by these evaluations: they run at a
shared-episode boundary, while every model's ``learn()`` waits for its next step; a deterministic ``predict`` draws
from no random generator, and the evaluation env has its own.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping, Sequence
from typing import Any, Protocol

from ind_sb3.config import ExperimentConfig, evaluation_seeds
from ind_sb3.envs.multi_agent import HighwayMultiAgentEnv, build_env
from ind_sb3.evaluation.loop import evaluate_policy
from ind_sb3.evaluation.policies import ModelPolicy
from ind_sb3.learners.checkpoint import default_checkpoint_every
from ind_sb3.learners.coordinator import Progress
from ind_sb3.results.metrics import EpisodeRecord

#: The evaluation seed of the curves' scenes (see :func:`ind_sb3.config.evaluation_seeds`): the benchmark's
#: final evaluations use the cell seed (0..997) and tuning uses 999
#: (:data:`ind_sb3.tuning.settings.TUNING_EVAL_SEED`).
CURVE_EVAL_SEED = 998

#: Held-out scenes per point of the curve.
DEFAULT_CURVE_EPISODES = 10


def default_eval_every(episodes: int | None, timesteps: int | None, max_steps: int) -> int:
    """About ten points per run: every 10% of an episode budget (a timestep budget in full-length episodes)."""
    return default_checkpoint_every(episodes, timesteps, max_steps)  # the same tenth of the budget


class EvaluationSink(Protocol):
    """Where the curve's rows go: :class:`ind_sb3.results.run_folder.RunFolder`."""

    def append_evaluations(self, train_episodes: int, records: Iterable[EpisodeRecord]) -> None: ...

    def keep_evaluations_upto(self, train_episodes: int) -> list[int]: ...


class HeldOutCurve:
    """Evaluates the models of one training run on the curve's held-out scenes at its points.

    :param exp: the experiment (its env, and its episode budget, whose point :meth:`finish` evaluates)
    :param every: shared episodes between points (>= 1)
    :param sink: receives each point's rows
    :param episodes: scenes per point
    :param fast_observation: the evaluation env's observation (identical values either way)
    :param done: ``train_episodes`` of the points already in ``sink`` (a resumed run): never evaluated again
    """

    def __init__(
        self,
        exp: ExperimentConfig,
        every: int,
        sink: EvaluationSink,
        episodes: int = DEFAULT_CURVE_EPISODES,
        fast_observation: bool = True,
        done: Sequence[int] = (),
    ) -> None:
        if every < 1:
            raise ValueError(f"every must be >= 1, got {every}")
        self.exp = exp
        self.every = every
        self.sink = sink
        self.seeds = evaluation_seeds(CURVE_EVAL_SEED, episodes)
        self.fast_observation = fast_observation
        self.done = set(done)
        self._env: HighwayMultiAgentEnv | None = None
        self._policy: ModelPolicy | None = None
        self._algos: dict[str, str] = {}

    def start(self, models: Mapping[str, Any], algos: Mapping[str, str], episodes_done: int = 0) -> None:
        """Bind the models being trained and evaluate the untrained point (a fresh run only).

        :param models: agent -> the SB3 model training it (one object for all agents with parameter sharing)
        :param algos: agent -> algorithm name, for the rows
        :param episodes_done: shared episodes already trained (a run resumed from a checkpoint)
        """
        self._env = build_env(self.exp.env_id, self.exp.env, fast_observation=self.fast_observation)
        self._policy = ModelPolicy(models, "curve")
        self._algos = dict(algos)
        if episodes_done == 0:
            self._point(0)

    def on_episode(self, progress: Progress) -> None:
        """At a shared-episode boundary: evaluate if it is a point (the budget's last one waits for :meth:`finish`,
        which sees the models after their last transitions)."""
        episodes = progress.episodes
        if episodes % self.every == 0 and (self.exp.episodes is None or episodes < self.exp.episodes):
            self._point(episodes)

    def finish(self, progress: Progress) -> None:
        """After training: the point at the end of the budget, with the final models.

        A timestep budget ends inside a shared episode: the point counts the episodes completed, and replaces a
        point evaluated at that count before the last partial episode.
        """
        episodes = progress.episodes
        if episodes in self.done:
            self.sink.keep_evaluations_upto(episodes - 1)
            self.done.discard(episodes)
        self._point(episodes)

    def close(self) -> None:
        if self._env is not None:
            self._env.close()
            self._env = None

    def _point(self, train_episodes: int) -> None:
        if train_episodes in self.done:
            return
        assert self._env is not None and self._policy is not None, "HeldOutCurve.start() binds the models first"
        result = evaluate_policy(self._policy, self._env, self.seeds, algos=self._algos)
        self.sink.append_evaluations(train_episodes, result.records)
        self.done.add(train_episodes)


@dataclasses.dataclass(frozen=True)
class CurveSettings:
    """A run folder's held-out curve (:class:`~ind_sb3.learners.training.RunEvaluations` of
    :func:`~ind_sb3.learners.training.train_into`): a point every ``every`` shared episodes, 0 for none, each on
    ``episodes`` scenes."""

    every: int = 0
    episodes: int = DEFAULT_CURVE_EPISODES

    def record(self) -> dict[str, int]:
        """The settings the run's record keeps, so that a resume continues with them."""
        return {"eval_every": self.every, "curve_episodes": self.episodes}

    def schedule(
        self, exp: ExperimentConfig, sink: EvaluationSink, fast_observation: bool, done: Sequence[int]
    ) -> HeldOutCurve | None:
        """The curve of one run (``None`` without points), its rows into ``sink``; ``done``: the points the run
        folder already has (a resumed run)."""
        if self.every <= 0:
            return None
        return HeldOutCurve(exp, self.every, sink, self.episodes, fast_observation, done=done)
