"""One trial: sample its hyperparameters, train one model per agent through the one training path
(:func:`ind_sb3.learners.training.train`) with the trial's evaluation schedule, report the evaluations to the
pruner; diverged training (NaN or infinite values) prunes the trial.
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import optuna
from stable_baselines3.common.base_class import BaseAlgorithm

from ind_sb3.config import ExperimentConfig, evaluation_seeds
from ind_sb3.envs.multi_agent import HighwayMultiAgentEnv, build_env
from ind_sb3.envs.scenarios import scenario_name
from ind_sb3.evaluation.loop import evaluate_policy, summarize_episodes
from ind_sb3.evaluation.policies import ModelPolicy
from ind_sb3.features import EXTRACTOR_DEFAULTS, validate_extractor_kwargs
from ind_sb3.learners.agents import resolved_hyperparams, validate_hyperparams
from ind_sb3.learners.algorithms import ALGORITHMS, spaces
from ind_sb3.learners.coordinator import Progress
from ind_sb3.learners.training import train
from ind_sb3.results.metrics import METRICS
from ind_sb3.tuning.settings import BUDGET_STATES, TuneSettings, per_trial_budget
from ind_sb3.tuning.study import evaluation_points, worker_id

AgentParams = tuple[dict[str, Any], dict[str, Any]]
"""One agent's full SB3 kwargs (ind_sb3's defaults with the sampled values) and extractor kwargs
(:data:`ind_sb3.learners.training.AgentParams`)."""


def sample_agent_params(
    trial: spaces.Suggester, algo: str, agents: Sequence[str], per_agent: bool, scenario: str | None = None
) -> dict[str, AgentParams]:
    """Sample the trial's hyperparameters: one set for all agents, or one per agent (``agent_i.<param>``).

    :raises ConfigError: when the search space produced a set SB3 would reject (a bug in
        :mod:`ind_sb3.learners.algorithms.spaces`)
    """
    space = ALGORITHMS[algo].space
    if per_agent:
        sampled = {agent: space(spaces.PrefixedTrial(trial, f"{agent}.")) for agent in agents}
    else:
        shared = space(trial)
        sampled = dict.fromkeys(agents, shared)
    params: dict[str, AgentParams] = {}
    for agent, (hyperparams, extractor) in sampled.items():
        validate_hyperparams(algo, hyperparams)
        validate_extractor_kwargs(extractor)
        params[agent] = (resolved_hyperparams(algo, hyperparams, scenario), {**EXTRACTOR_DEFAULTS, **extractor})
    return params


class Diverged(Exception):
    """Training produced NaN or infinite values (losses, action probabilities, weights)."""


_NON_FINITE = re.compile(r"\b(nan|inf|infinity)\b", re.IGNORECASE)


def _is_divergence(exc: BaseException) -> bool:
    # torch distributions raise ValueError ("... found invalid values: tensor([[nan, ...") and
    # torch.multinomial RuntimeError ("probability tensor contains either inf, nan or element < 0") when a
    # network blew up.
    return isinstance(exc, ValueError | RuntimeError | FloatingPointError) and bool(_NON_FINITE.search(str(exc)))


def _check_finite(models: Mapping[str, BaseAlgorithm]) -> None:
    # A DQN whose Q-network went NaN raises nothing: argmax over NaN still returns an action.
    for agent, model in models.items():
        for name, tensor in model.policy.state_dict().items():
            if tensor.is_floating_point() and not bool(tensor.isfinite().all()):
                raise Diverged(f"{agent}'s {name} has non-finite values")


def evaluate_models(
    policy: ModelPolicy, env: HighwayMultiAgentEnv, seeds: Sequence[int], algos: Mapping[str, str]
) -> dict[str, dict[str, float]]:
    """Deterministic evaluation on the given scenes; :func:`ind_sb3.evaluation.loop.summarize_episodes` of it."""
    return summarize_episodes(evaluate_policy(policy, env, seeds, algos=algos).frame())


EvaluationCallback = Callable[[int, dict[str, dict[str, float]]], None]


class TrialEvaluations:
    """A trial's evaluation schedule (an :class:`ind_sb3.learners.training.EvaluationSchedule`): the models'
    deterministic evaluation on the tuning scenes at each of ``points``, handed to ``on_evaluation``.

    An intermediate point is evaluated at the first shared-episode boundary at or past it (long episodes can pass
    several points at once: one evaluation, at the latest of them); the last point after training.
    ``on_evaluation(step, summary)`` may raise (to prune): training then stops and the exception propagates.

    :param exp: the experiment (its env, and its budget: points count shared episodes, or timesteps per model)
    :param points: training progress at each evaluation
    :param seeds: evaluation env seeds
    :param on_evaluation: called with the point and :func:`evaluate_models`'s summary
    """

    def __init__(
        self, exp: ExperimentConfig, points: Sequence[int], seeds: Sequence[int], on_evaluation: EvaluationCallback
    ) -> None:
        self.exp = exp
        self.pending = list(points[:-1])
        self.last = points[-1]
        self.seeds = seeds
        self.on_evaluation = on_evaluation
        self._env: HighwayMultiAgentEnv | None = None
        self._models: Mapping[str, BaseAlgorithm] = {}
        self._algos: dict[str, str] = {}
        self._policy: ModelPolicy | None = None

    def start(self, models: Mapping[str, Any], algos: Mapping[str, str], episodes_done: int = 0) -> None:
        self._env = build_env(self.exp.env_id, self.exp.env)
        self._models, self._algos = models, dict(algos)
        self._policy = ModelPolicy(models, "-".join(sorted(set(self.exp.algo))))

    def on_episode(self, progress: Progress) -> None:
        done = progress.episodes if self.exp.episodes is not None else min(progress.agent_steps.values())
        passed = [point for point in self.pending if done >= point]
        if passed:
            del self.pending[: len(passed)]
            self._evaluate(passed[-1])

    def finish(self, progress: Progress) -> None:
        self._evaluate(self.last)

    def close(self) -> None:
        if self._env is not None:
            self._env.close()
            self._env = None

    def _evaluate(self, step: int) -> None:
        assert self._env is not None and self._policy is not None, "TrialEvaluations.start() binds the models first"
        _check_finite(self._models)
        self.on_evaluation(step, evaluate_models(self._policy, self._env, self.seeds, self._algos))


def train_trial(
    exp: ExperimentConfig,
    params: Mapping[str, AgentParams],
    points: Sequence[int],
    seeds: Sequence[int],
    on_evaluation: EvaluationCallback,
    progress: Progress | None = None,
) -> Progress:
    """Train one trial's models (one per agent, :func:`ind_sb3.learners.training.train`), evaluating them at
    ``points`` of the budget (:class:`TrialEvaluations`).

    :param exp: the experiment (its budget, seed and env; ``exp.algo`` per agent)
    :param params: each agent's hyperparameters
    :param points: training progress at each evaluation (shared episodes, or timesteps per model)
    :param seeds: evaluation env seeds
    :param on_evaluation: called with the point and :func:`evaluate_models`'s summary
    :param progress: counters updated in place, so a caller still has them when training stops early
    :raises Diverged: when training produced non-finite values
    """
    progress = progress if progress is not None else Progress()
    try:
        train(exp, evaluations=TrialEvaluations(exp, points, seeds, on_evaluation), params=params, progress=progress)
    except (ValueError, RuntimeError, FloatingPointError) as exc:
        if _is_divergence(exc):
            raise Diverged(str(exc).strip().splitlines()[0]) from exc
        raise
    return progress


class OverBudget(Exception):
    """A trial started after other workers used up the budget: it fails, uncounted, and the worker stops."""


class Objective:
    """The Optuna objective: the last evaluation's joint score of a training run with the trial's parameters.

    :param settings: the tuning settings
    """

    def __init__(self, settings: TuneSettings) -> None:
        self.settings = settings

    def _check_budget(self, trial: optuna.Trial) -> None:
        # MaxTrialsCallback stops a worker after a trial; two workers finishing at the same moment can both
        # see budget left and both start one. Trial numbers are unique, so the lower numbers win.
        ahead = sum(1 for t in trial.study.get_trials(deepcopy=False, states=BUDGET_STATES) if t.number < trial.number)
        if ahead >= self.settings.trials:
            trial.set_user_attr("over_budget", True)
            trial.study.stop()
            raise OverBudget(f"trial {trial.number} started after the budget of {self.settings.trials} was used")

    def __call__(self, trial: optuna.Trial) -> float:
        trial.set_user_attr("worker", worker_id())
        trial.set_user_attr("worker_trial", trial.number)
        self._check_budget(trial)
        settings = self.settings
        exp = settings.experiment_config()
        agents = [f"agent_{i}" for i in range(exp.n_agents)]
        params = sample_agent_params(trial, settings.algo, agents, settings.per_agent, scenario_name(exp.env_id))
        trial.set_user_attr("hyperparams", params[agents[0]][0])
        trial.set_user_attr("extractor", params[agents[0]][1])
        if settings.per_agent:
            trial.set_user_attr("per_agent_hyperparams", {a: p[0] for a, p in params.items()})
            trial.set_user_attr("per_agent_extractor", {a: p[1] for a, p in params.items()})
        points = evaluation_points(per_trial_budget(exp), settings.evals)
        seeds = evaluation_seeds(settings.eval_seed, settings.eval_episodes)
        scores: list[float] = []
        crash_rates: list[float] = []

        def report(step: int, summary: dict[str, dict[str, float]]) -> None:
            score = float(summary["joint"]["score"])
            scores.append(score)
            crash_rates.append(float(summary["joint"]["crash_rate"]))
            trial.set_user_attr("eval_steps", points[: len(scores)])
            trial.set_user_attr("scores", [s if math.isfinite(s) else str(s) for s in scores])
            trial.set_user_attr("crash_rates", crash_rates)
            for name in (m for m in METRICS if m in summary["joint"]):  # user_attrs_<metric> columns of trials.csv
                trial.set_user_attr(name, float(summary["joint"][name]))
            if not math.isfinite(score):
                trial.set_user_attr("pruned_reason", f"non-finite score {score} at step {step}")
                raise optuna.TrialPruned(f"non-finite score {score} at step {step}")
            trial.report(score, step)
            if step != points[-1] and trial.should_prune():
                trial.set_user_attr("pruned_reason", f"{settings.pruner} pruner at step {step}")
                raise optuna.TrialPruned(f"score {score:.3f} at step {step}")

        progress = Progress()
        start = time.perf_counter()
        try:
            train_trial(exp, params, points, seeds, report, progress)
        except Diverged as exc:
            trial.set_user_attr("pruned_reason", f"diverged: {exc}")
            raise optuna.TrialPruned(f"diverged: {exc}") from None
        finally:
            trial.set_user_attr("wall_time_s", round(time.perf_counter() - start, 2))
            trial.set_user_attr("train_episodes", progress.episodes)
            trial.set_user_attr("train_env_steps", progress.env_steps)
        return scores[-1]
