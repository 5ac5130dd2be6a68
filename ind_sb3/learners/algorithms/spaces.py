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


#: The floor of the log-scale entropy coefficient, where a default point puts a default of 0.
ENT_COEF_FLOOR = 1e-8


def _minibatch(trial: Suggester, n_steps: int, low_pow: int, high_pow: int) -> int:
    # A power of two clamped to the rollout of n_steps (itself a power of two; one env collects n_steps transitions
    # per update): the minibatches tile the rollout exactly.
    return min(2 ** trial.suggest_int("batch_size_pow", low_pow, high_pow), n_steps)


def _gae_lambda(trial: Suggester) -> float:
    return round(1.0 - trial.suggest_float("one_minus_gae_lambda", 1e-3, 0.2, log=True), 6)


def _ent_coef(trial: Suggester) -> float:
    return trial.suggest_float("ent_coef", ENT_COEF_FLOOR, 0.1, log=True)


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
        "batch_size": _minibatch(trial, n_steps, 4, 8),  # 16 .. 256
        "n_epochs": trial.suggest_categorical("n_epochs", [1, 5, 10, 20]),
        "gamma": _gamma(trial),
        "gae_lambda": _gae_lambda(trial),
        "clip_range": trial.suggest_float("clip_range", 0.1, 0.4),
        "ent_coef": _ent_coef(trial),
    }
    return hyperparams, _extractor(trial)


def sample_recurrentppo(trial: Suggester) -> tuple[dict[str, Any], dict[str, Any]]:
    """RecurrentPPO: PPO's space (:func:`sample_ppo`) plus the LSTM's width, as rl-zoo's ``sample_ppo_lstm_params``.

    RecurrentPPO's ``batch_size`` counts steps (split into sequences at episode starts), so PPO's clamp to the
    rollout applies unchanged.

    :param trial: the trial that samples
    :return: ``(RecurrentPPO kwargs, extractor kwargs)``
    """
    hyperparams, extractor = sample_ppo(trial)
    # rl-zoo's choices (commented out in its sampler); a policy keyword, so it goes through policy_kwargs.
    lstm_hidden_size = trial.suggest_categorical("lstm_hidden_size", [16, 32, 64, 128, 256, 512])
    hyperparams["policy_kwargs"] = {"lstm_hidden_size": lstm_hidden_size}
    return hyperparams, extractor


def sample_a2c(trial: Suggester) -> tuple[dict[str, Any], dict[str, Any]]:
    """A2C: learning rate, rollout length, horizon, GAE, entropy, gradient clipping, CNN width.

    rl-zoo's ``sample_a2c_params``: its names, and its ranges of learning rate, entropy coefficient and gradient
    clipping; the horizon and GAE ranges of :func:`sample_ppo` (highway's short episodes); rollouts from 8 steps
    (rl-zoo's 32 and up are per env, over 8 to 16 envs, where each model here steps one).

    :param trial: the trial that samples
    :return: ``(A2C kwargs, extractor kwargs)``
    """
    hyperparams = {
        "learning_rate": trial.suggest_float("learning_rate", 1e-5, 2e-3, log=True),
        "n_steps": 2 ** trial.suggest_int("n_steps_pow", 3, 11),  # 8 .. 2048
        "gamma": _gamma(trial),
        "gae_lambda": _gae_lambda(trial),
        "ent_coef": _ent_coef(trial),
        "max_grad_norm": trial.suggest_float("max_grad_norm", 0.3, 2.0),
    }
    return hyperparams, _extractor(trial)


def sample_trpo(trial: Suggester) -> tuple[dict[str, Any], dict[str, Any]]:
    """TRPO: critic learning rate, rollout and critic minibatch sizes, horizon, GAE, KL bound, conjugate-gradient
    and critic steps, CNN width (rl-zoo's ``sample_trpo_params``: its names and choices, ``cg_max_steps`` with
    sb3-contrib's default 15 among them, and ind_sb3's log-scale horizon).

    :param trial: the trial that samples
    :return: ``(TRPO kwargs, extractor kwargs)``
    """
    n_steps = 2 ** trial.suggest_int("n_steps_pow", 3, 11)  # 8 .. 2048
    hyperparams = {
        "learning_rate": trial.suggest_float("learning_rate", 1e-5, 1e-2, log=True),
        "n_steps": n_steps,
        "batch_size": _minibatch(trial, n_steps, 3, 9),  # the critic's, 8 .. 512 (clamped as in rl-zoo)
        "gamma": _gamma(trial),
        "gae_lambda": trial.suggest_categorical("gae_lambda", [0.8, 0.9, 0.92, 0.95, 0.98, 0.99, 1.0]),
        "target_kl": trial.suggest_categorical("target_kl", [0.1, 0.05, 0.03, 0.02, 0.01, 0.005, 0.001]),
        "n_critic_updates": trial.suggest_categorical("n_critic_updates", [5, 10, 20, 25, 30]),
        "cg_max_steps": trial.suggest_categorical("cg_max_steps", [5, 10, 15, 20, 25, 30]),
    }
    return hyperparams, _extractor(trial)


#: rl-zoo's ``net_arch`` choices for SAC, TD3 and DDPG: the hidden layers of the actor and of each critic, over
#: the CNN's features (and, for a critic, the action).
OFF_POLICY_NET_ARCHS: dict[str, list[int]] = {"small": [64, 64], "medium": [256, 256], "big": [400, 300]}


def _continuous_off_policy(trial: Suggester) -> dict[str, Any]:
    # What rl-zoo's sample_sac_params, sample_td3_params and sample_ddpg_params share: its names, its choices of
    # tau, train_freq (with gradient_steps = train_freq) and net_arch, and the learning-rate range up to 2e-3 (rl-zoo
    # goes to 1); ind_sb3's log-scale horizon, and DQN's replay-buffer, warm-up and batch choices (budgets of
    # thousands of steps per model, where rl-zoo's 10,000 to 20,000 warm-up steps would be the whole run).
    train_freq = trial.suggest_categorical("train_freq", [1, 4, 8, 16, 32, 64, 128, 256, 512])
    net_arch = trial.suggest_categorical("net_arch", list(OFF_POLICY_NET_ARCHS))
    return {
        "learning_rate": trial.suggest_float("learning_rate", 1e-5, 2e-3, log=True),
        "gamma": _gamma(trial),
        "batch_size": 2 ** trial.suggest_int("batch_size_pow", 4, 8),  # 16 .. 256
        "buffer_size": trial.suggest_categorical("buffer_size", [5_000, 15_000, 50_000, 100_000]),
        "learning_starts": trial.suggest_categorical("learning_starts", [50, 200, 500, 1000, 2000]),
        "tau": trial.suggest_categorical("tau", [0.001, 0.005, 0.01, 0.02, 0.05, 0.08]),
        "train_freq": train_freq,
        "gradient_steps": train_freq,
        "policy_kwargs": {"net_arch": list(OFF_POLICY_NET_ARCHS[net_arch])},
    }


def sample_sac(trial: Suggester) -> tuple[dict[str, Any], dict[str, Any]]:
    """SAC: learning rate, horizon, batch, replay buffer, warm-up, Polyak coefficient, replay ratio, head widths, CNN
    width; the entropy coefficient and its target stay SB3's ``auto`` (learned), as in rl-zoo's
    ``sample_sac_params``. rl-zoo's ``log_std_init`` is left out: it only acts with gSDE, which ind_sb3 does not use.

    :param trial: the trial that samples
    :return: ``(SAC kwargs, extractor kwargs)``
    """
    return _continuous_off_policy(trial), _extractor(trial)


def _action_noise(trial: Suggester) -> dict[str, Any]:
    # rl-zoo's choices; ind_sb3's agents.action_noise builds SB3's noise object from them.
    return {
        "noise_type": trial.suggest_categorical("noise_type", ["ornstein-uhlenbeck", "normal", None]),
        "noise_std": trial.suggest_float("noise_std", 0.0, 1.0),
    }


def sample_td3(trial: Suggester) -> tuple[dict[str, Any], dict[str, Any]]:
    """TD3: :func:`sample_sac`'s space plus the exploration noise (rl-zoo's ``sample_td3_params``: ``noise_type``
    and ``noise_std``); TD3's target smoothing and policy delay stay SB3's.

    :param trial: the trial that samples
    :return: ``(TD3 kwargs, extractor kwargs)``
    """
    return {**_continuous_off_policy(trial), **_action_noise(trial)}, _extractor(trial)


def sample_ddpg(trial: Suggester) -> tuple[dict[str, Any], dict[str, Any]]:
    """DDPG: TD3's space (rl-zoo's ``sample_ddpg_params`` is the same as its ``sample_td3_params``).

    :param trial: the trial that samples
    :return: ``(DDPG kwargs, extractor kwargs)``
    """
    return sample_td3(trial)


_WIDTHS = {"n_filters_pow": 6, "features_dim_pow": 6}  # the paper's 64 maps and 64 units

# The raw values under which each space gives ind_sb3's defaults (the ``default`` section of each ``<algo>.yml``,
# the paper's CNN). A new study runs this point as its first trial (``optuna.Study.enqueue_trial``), so its best
# trial is never worse than the defaults on the study's own objective, and the trials table shows what tuning
# gained. An ``ent_coef`` default of 0 (PPO, A2C, RecurrentPPO) is outside the log scale; its point has the
# scale's floor, :data:`ENT_COEF_FLOOR`.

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
    "ent_coef": ENT_COEF_FLOOR,
    **_WIDTHS,
}

#: RecurrentPPO's defaults (recurrentppo.yml) in :func:`sample_recurrentppo`'s raw values.
RECURRENTPPO_DEFAULT_POINT: dict[str, Any] = {**PPO_DEFAULT_POINT, "batch_size_pow": 7, "lstm_hidden_size": 64}

#: A2C's defaults (a2c.yml) in :func:`sample_a2c`'s raw values.
A2C_DEFAULT_POINT: dict[str, Any] = {
    "learning_rate": 7e-4,
    "n_steps_pow": 6,
    "one_minus_gamma": 0.2,
    "one_minus_gae_lambda": 0.05,
    "ent_coef": ENT_COEF_FLOOR,
    "max_grad_norm": 0.5,
    **_WIDTHS,
}

#: TRPO's defaults (trpo.yml) in :func:`sample_trpo`'s raw values.
TRPO_DEFAULT_POINT: dict[str, Any] = {
    "learning_rate": 5e-4,
    "n_steps_pow": 9,
    "batch_size_pow": 6,
    "one_minus_gamma": 0.2,
    "gae_lambda": 0.95,
    "target_kl": 0.01,
    "n_critic_updates": 10,
    "cg_max_steps": 15,
    **_WIDTHS,
}

_OFF_POLICY_CONTINUOUS_POINT: dict[str, Any] = {
    "train_freq": 1,
    "learning_rate": 3e-4,
    "one_minus_gamma": 0.2,
    "batch_size_pow": 6,
    "buffer_size": 15_000,
    "learning_starts": 200,
    "tau": 0.005,
    "net_arch": "small",
    **_WIDTHS,
}

#: SAC's defaults (sac.yml) in :func:`sample_sac`'s raw values.
SAC_DEFAULT_POINT: dict[str, Any] = dict(_OFF_POLICY_CONTINUOUS_POINT)

#: TD3's defaults (td3.yml) in :func:`sample_td3`'s raw values.
TD3_DEFAULT_POINT: dict[str, Any] = {
    **_OFF_POLICY_CONTINUOUS_POINT,
    "learning_rate": 1e-3,
    "noise_type": "normal",
    "noise_std": 0.1,
}

#: DDPG's defaults (ddpg.yml) in :func:`sample_ddpg`'s raw values.
DDPG_DEFAULT_POINT: dict[str, Any] = dict(TD3_DEFAULT_POINT)
