"""Optuna search spaces of the learners, one ``sample_<algo>(trial)`` and one default point per algorithm.

rl-baselines3-zoo style: each function samples *raw* values (``one_minus_gamma`` on a log scale, batch sizes
as powers of two), then converts them into Stable-Baselines3 constructor kwargs. It returns
``(hyperparams, extractor)``: kwargs over the algorithm's defaults
(:meth:`ind_sb3.learners.algorithms.Algorithm.defaults`) and
:class:`ind_sb3.features.KinematicsCNN` kwargs over its defaults (the paper's 2x2 kernel is kept: only the
widths are tuned). Every set a space can produce passes :func:`ind_sb3.learners.agents.validate_hyperparams` by
construction (``tests/test_tune.py`` samples each space to check it).
:data:`ind_sb3.learners.algorithms.ALGORITHMS` names each algorithm's space and default point.

The ranges suit highway-v0's short horizon (episodes of a few dozen decisions, ``gamma`` 0.8 in highway-env's
own examples) and budgets of a few hundred to a few thousand shared episodes.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, Protocol


class Suggester(Protocol):
    """What a search space needs from a trial (``optuna.Trial``, ``FixedTrial``, :class:`PrefixedTrial`)."""

    def suggest_float(self, name: str, low: float, high: float, *, log: bool = False) -> float: ...

    def suggest_int(self, name: str, low: int, high: int, *, log: bool = False) -> int: ...

    def suggest_categorical(self, name: str, choices: Sequence[Any]) -> Any: ...


class PrefixedTrial:
    """A trial whose parameter names carry a prefix, so one trial can sample one set per agent.

    :param trial: the Optuna trial
    :param prefix: prepended to every parameter name, e.g. ``"agent_0."``
    """

    def __init__(self, trial: Suggester, prefix: str) -> None:
        self.trial = trial
        self.prefix = prefix

    def suggest_float(self, name: str, low: float, high: float, *, log: bool = False) -> float:
        return self.trial.suggest_float(self.prefix + name, low, high, log=log)

    def suggest_int(self, name: str, low: int, high: int, *, log: bool = False) -> int:
        return self.trial.suggest_int(self.prefix + name, low, high, log=log)

    def suggest_categorical(self, name: str, choices: Sequence[Any]) -> Any:
        return self.trial.suggest_categorical(self.prefix + name, choices)


Space = Callable[[Suggester], tuple[dict[str, Any], dict[str, Any]]]


def _gamma(trial: Suggester) -> float:
    # 1 - gamma on a log scale: the effective horizon 1 / (1 - gamma) matters, and it changes as much from
    # 0.99 to 0.999 as from 0.9 to 0.99.
    return round(1.0 - trial.suggest_float("one_minus_gamma", 1e-3, 0.3, log=True), 6)


def _extractor(trial: Suggester) -> dict[str, Any]:
    return {
        "n_filters": 2 ** trial.suggest_int("n_filters_pow", 4, 7),  # 16 .. 128 (the paper: 64)
        "features_dim": 2 ** trial.suggest_int("features_dim_pow", 5, 8),  # 32 .. 256 (the paper: 64)
    }


def sample_dqn(trial: Suggester) -> tuple[dict[str, Any], dict[str, Any]]:
    """DQN: learning rate, horizon, replay buffer, exploration, target updates, replay ratio, CNN width.

    :param trial: the trial that samples
    :return: ``(DQN kwargs, extractor kwargs)``
    """
    train_freq = trial.suggest_categorical("train_freq", [1, 2, 4, 8])
    # Gradient steps per train_freq env steps, as rl-zoo's subsample_steps: at most one update per env step.
    subsample_steps = trial.suggest_categorical("subsample_steps", [1, 2, 4])
    hyperparams = {
        "learning_rate": trial.suggest_float("learning_rate", 5e-5, 5e-3, log=True),
        "gamma": _gamma(trial),
        "batch_size": 2 ** trial.suggest_int("batch_size_pow", 4, 7),  # 16 .. 128
        "buffer_size": trial.suggest_categorical("buffer_size", [5_000, 15_000, 50_000, 100_000]),
        "learning_starts": trial.suggest_categorical("learning_starts", [50, 200, 500, 1000, 2000]),
        "exploration_fraction": trial.suggest_float("exploration_fraction", 0.05, 0.5),
        "exploration_final_eps": trial.suggest_float("exploration_final_eps", 0.01, 0.2),
        "target_update_interval": trial.suggest_categorical("target_update_interval", [10, 50, 100, 500, 1000]),
        "train_freq": train_freq,
        "gradient_steps": max(train_freq // subsample_steps, 1),
    }
    return hyperparams, _extractor(trial)


def sample_qrdqn(trial: Suggester) -> tuple[dict[str, Any], dict[str, Any]]:
    """QR-DQN: DQN's space (:func:`sample_dqn`) plus the number of quantiles, as rl-zoo's ``sample_qrdqn_params``.

    :param trial: the trial that samples
    :return: ``(QRDQN kwargs, extractor kwargs)``
    """
    hyperparams, extractor = sample_dqn(trial)
    # rl-zoo's range; n_quantiles is a policy keyword, so it goes through policy_kwargs.
    hyperparams["policy_kwargs"] = {"n_quantiles": trial.suggest_int("n_quantiles", 5, 200)}
    return hyperparams, extractor


def sample_ppo(trial: Suggester) -> tuple[dict[str, Any], dict[str, Any]]:
    """PPO: learning rate, rollout length, minibatch size, epochs, horizon, GAE, clipping, entropy, CNN width.

    The minibatch size is clamped to the rollout length (one env collects ``n_steps`` transitions per update,
    and SB3 cannot draw a minibatch larger than that); both are powers of two, so the minibatches tile the
    rollout exactly.

    :param trial: the trial that samples
    :return: ``(PPO kwargs, extractor kwargs)``
    """
    n_steps = 2 ** trial.suggest_int("n_steps_pow", 6, 11)  # 64 .. 2048
    hyperparams = {
        "learning_rate": trial.suggest_float("learning_rate", 1e-5, 3e-3, log=True),
        "n_steps": n_steps,
        "batch_size": min(2 ** trial.suggest_int("batch_size_pow", 4, 8), n_steps),  # 16 .. 256
        "n_epochs": trial.suggest_categorical("n_epochs", [1, 5, 10, 20]),
        "gamma": _gamma(trial),
        "gae_lambda": round(1.0 - trial.suggest_float("one_minus_gae_lambda", 1e-3, 0.2, log=True), 6),
        "clip_range": trial.suggest_float("clip_range", 0.1, 0.4),
        "ent_coef": trial.suggest_float("ent_coef", 1e-8, 0.1, log=True),
    }
    return hyperparams, _extractor(trial)


_WIDTHS = {"n_filters_pow": 6, "features_dim_pow": 6}  # the paper's 64 maps and 64 units

# The raw values under which each space gives ind_sb3's defaults (the ``default`` section of each ``<algo>.yml``,
# the paper's CNN). A new study runs this point as its first trial (``optuna.Study.enqueue_trial``), so its best
# trial is never worse than the defaults on the study's own objective, and the trials table shows what tuning
# gained. PPO's ``ent_coef`` 0 is outside the log scale; its point has the scale's floor, 1e-8.

#: DQN's defaults in :func:`sample_dqn`'s raw values.
DQN_DEFAULT_POINT: dict[str, Any] = {
    "train_freq": 1,
    "subsample_steps": 1,
    "learning_rate": 5e-4,
    "one_minus_gamma": 0.2,
    "batch_size_pow": 5,
    "buffer_size": 15_000,
    "learning_starts": 200,
    "exploration_fraction": 0.3,
    "exploration_final_eps": 0.05,
    "target_update_interval": 50,
    **_WIDTHS,
}

#: QR-DQN's defaults (qrdqn.yml) in :func:`sample_qrdqn`'s raw values.
QRDQN_DEFAULT_POINT: dict[str, Any] = {**DQN_DEFAULT_POINT, "n_quantiles": 25}

#: PPO's defaults in :func:`sample_ppo`'s raw values.
PPO_DEFAULT_POINT: dict[str, Any] = {
    "n_steps_pow": 9,
    "learning_rate": 5e-4,
    "batch_size_pow": 6,
    "n_epochs": 10,
    "one_minus_gamma": 0.2,
    "one_minus_gae_lambda": 0.05,
    "clip_range": 0.2,
    "ent_coef": 1e-8,
    **_WIDTHS,
}
