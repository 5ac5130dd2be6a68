"""One Stable-Baselines3 model per agent: hyperparameter resolution, validation and model building.

The algorithms themselves (SB3 class, defaults, search space, board names) are registered in
:mod:`ind_sb3.learners.algorithms`.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.logger import Logger, configure
from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise
from stable_baselines3.common.vec_env import VecEnv

from ind_sb3.config import ConfigError, ExperimentConfig, closest
from ind_sb3.envs.scenarios import scenario_name
from ind_sb3.features import policy_kwargs
from ind_sb3.learners.algorithms import ALGORITHMS
from ind_sb3.results.atomic import atomic_rename

#: Each algorithm's defaults outside any scenario section (``default`` in ``ind_sb3/learners/algorithms/<algo>.yml``).
DEFAULT_HYPERPARAMS: dict[str, dict[str, Any]] = {name: algo.defaults() for name, algo in ALGORITHMS.items()}

# Set by the harness, not by the user.
_RESERVED = {"self", "policy", "env", "seed", "verbose", "tensorboard_log", "_init_setup_model", "device"}

# (low, high, low inclusive, high inclusive) for the hyperparameters whose range SB3 does not check itself.
_RANGES: dict[str, tuple[float, float, bool, bool]] = {
    "learning_rate": (0, float("inf"), False, True),
    "gamma": (0, 1, False, True),
    "gae_lambda": (0, 1, True, True),
    "tau": (0, 1, False, True),
    "buffer_size": (1, float("inf"), True, True),
    "batch_size": (1, float("inf"), True, True),
    "learning_starts": (0, float("inf"), True, True),
    "n_steps": (1, float("inf"), True, True),
    "n_epochs": (1, float("inf"), True, True),
    "target_update_interval": (1, float("inf"), True, True),
    "exploration_fraction": (0, 1, True, True),
    "exploration_initial_eps": (0, 1, True, True),
    "exploration_final_eps": (0, 1, True, True),
    "clip_range": (0, float("inf"), False, True),
    "ent_coef": (0, float("inf"), True, True),
    "vf_coef": (0, float("inf"), True, True),
    "max_grad_norm": (0, float("inf"), False, True),
    "stats_window_size": (1, float("inf"), True, True),
    "rms_prop_eps": (0, float("inf"), False, True),
    "target_kl": (0, float("inf"), False, True),
    "n_critic_updates": (1, float("inf"), True, True),
    "cg_max_steps": (1, float("inf"), True, True),
    "cg_damping": (0, float("inf"), False, True),
    "line_search_shrinking_factor": (0, 1, False, False),
    "line_search_max_iter": (1, float("inf"), True, True),
    "sub_sampling_factor": (1, float("inf"), True, True),
    "noise_std": (0, float("inf"), True, True),
    "policy_delay": (1, float("inf"), True, True),
    "target_policy_noise": (0, float("inf"), True, True),
    "target_noise_clip": (0, float("inf"), True, True),
}

#: TD3's and DDPG's exploration noise as data, rl-zoo's way (``noise_type``, ``noise_std``): the noise class per
#: ``noise_type`` (null: none), built with one ``noise_std`` per action dimension by :func:`sb3_kwargs`. SB3's own
#: ``action_noise`` takes an object, which no YAML file holds.
NOISE_TYPES: dict[str, type[NormalActionNoise] | type[OrnsteinUhlenbeckActionNoise]] = {
    "normal": NormalActionNoise,
    "ornstein-uhlenbeck": OrnsteinUhlenbeckActionNoise,
}
_NOISE_KEYS: dict[str, Any] = {"noise_type": None, "noise_std": 0.0}


# Policy keywords whose range the policy does not check itself: (lowest value, what is expected).
_POLICY_RANGES: dict[str, tuple[int, str]] = {
    "n_quantiles": (1, "an integer >= 1 (quantiles of each action's return)"),
    "lstm_hidden_size": (1, "an integer >= 1 (units of the policy's LSTM)"),
    "n_lstm_layers": (1, "an integer >= 1 (stacked LSTM layers)"),
}


def accepted_hyperparams(algo: str) -> dict[str, Any]:
    """The constructor kwargs a user may set for ``algo``, with SB3's defaults."""
    signature = inspect.signature(ALGORITHMS[algo].sb3_class.__init__)
    accepted = {name: p.default for name, p in signature.parameters.items() if name not in _RESERVED}
    if "action_noise" in accepted:  # as data: noise_type and noise_std (NOISE_TYPES)
        del accepted["action_noise"]
        accepted.update(_NOISE_KEYS)
    return accepted


def _train_freq_ok(value: Any) -> bool:
    return (isinstance(value, int) and not isinstance(value, bool) and value >= 1) or (
        isinstance(value, list | tuple)
        and len(value) == 2
        and isinstance(value[0], int)
        and value[0] >= 1
        and value[1] in ("step", "episode")
    )


#: Keys whose values are not of their SB3 default's type: key -> (whether a value is accepted, what is accepted).
_OWN_CHECKS: dict[str, tuple[Callable[[Any], bool], str]] = {
    "train_freq": (_train_freq_ok, "an integer >= 1 or [n, 'step'|'episode']"),
    "noise_type": (lambda v: v is None or v in NOISE_TYPES, f"one of {', '.join(NOISE_TYPES)}, or null (no noise)"),
    "gradient_steps": (
        lambda v: not isinstance(v, bool) and isinstance(v, int) and (v >= 1 or v == -1),
        "an integer >= 1, or -1 (as many as steps)",
    ),
}


def _check_type(algo: str, key: str, value: Any, default: Any) -> None:
    where = f"{algo}.{key}"
    if key in _OWN_CHECKS:
        accepts, accepted = _OWN_CHECKS[key]
        if not accepts(value):
            raise ConfigError(f"invalid hyperparameter {where}={value!r}: {accepted}")
        return
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ConfigError(f"invalid hyperparameter {where}={value!r}: true or false")
    elif isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int | float) or int(value) != value:
            raise ConfigError(f"invalid hyperparameter {where}={value!r}: an integer")
    elif isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"invalid hyperparameter {where}={value!r}: a number")
    elif key == "policy_kwargs" and not isinstance(value, Mapping):
        raise ConfigError(f"invalid hyperparameter {where}={value!r}: a mapping")
    if key in _RANGES and isinstance(value, int | float):
        _check_range(where, value, *_RANGES[key])


def _check_range(where: str, value: float, low: float, high: float, low_in: bool, high_in: bool) -> None:
    if value < low or value > high or (value == low and not low_in) or (value == high and not high_in):
        lo, hi = ("[" if low_in else "(") + f"{low:g}", f"{high:g}" + ("]" if high_in else ")")
        raise ConfigError(f"invalid hyperparameter {where}={value!r}: must be in {lo}, {hi}")


def policy_keywords(algo: str) -> set[str]:
    """The keywords of ``algo``'s policy (what ``policy_kwargs`` may hold, e.g. QR-DQN's ``n_quantiles``)."""
    algorithm = ALGORITHMS[algo]
    policy_class = algorithm.sb3_class.policy_aliases[algorithm.policy]
    return set(inspect.signature(policy_class.__init__).parameters) - {"self", "observation_space", "action_space"}


def _check_policy_kwargs(algo: str, policy: Mapping[str, Any]) -> None:
    for key, (low, kind) in _POLICY_RANGES.items():
        if key in policy:
            value = policy[key]
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ConfigError(f"invalid hyperparameter {algo}.policy_kwargs.{key}={value!r}: {kind}")


def validate_hyperparams(algo: str, hyperparams: Mapping[str, Any]) -> None:
    """Reject unknown, mistyped or out-of-range SB3 constructor kwargs with one clear line."""
    accepted = accepted_hyperparams(algo)
    for key, value in hyperparams.items():
        if key not in accepted:
            reserved = " (set by ind_sb3: use the run's --seed / --out)" if key in _RESERVED else ""
            if key in policy_keywords(algo):
                reserved = f" (a keyword of {algo}'s policy: set {algo}.policy_kwargs.{key})"
            raise ConfigError(
                f"unknown {algo} hyperparameter {key!r}{reserved}{closest(key, accepted)}; accepted: "
                + ", ".join(sorted(accepted))
            )
        _check_type(algo, key, value, accepted[key])
        if key == "policy_kwargs":
            _check_policy_kwargs(algo, value)


def resolved_hyperparams(
    algo: str, hyperparams: Mapping[str, Any] | None = None, scenario: str | None = None
) -> dict[str, Any]:
    """ind_sb3's defaults for ``algo`` (in ``scenario``) with the user's overrides: what a run folder records.

    ``policy_kwargs`` merges key by key, so overriding one policy keyword keeps the defaults' others (QR-DQN's
    ``n_quantiles``).
    """
    defaults = ALGORITHMS[algo].defaults(scenario)
    resolved = {**defaults, **(hyperparams or {})}
    default_policy = defaults.get("policy_kwargs")
    user_policy = (hyperparams or {}).get("policy_kwargs")
    if isinstance(default_policy, Mapping) and isinstance(user_policy, Mapping):
        resolved["policy_kwargs"] = {**default_policy, **user_policy}
    return resolved


def resolve_hyperparams(exp: ExperimentConfig) -> None:
    """Write ind_sb3's defaults into ``exp.hyperparams``, so a run folder reruns the same if the defaults change."""
    scenario = scenario_name(exp.env_id)
    exp.hyperparams = {
        algo: resolved_hyperparams(algo, exp.hyperparams.get(algo), scenario) for algo in sorted(set(exp.algo))
    }


def model_kwargs(
    algo: str,
    hyperparams: Mapping[str, Any] | None = None,
    extractor: Mapping[str, Any] | None = None,
    scenario: str | None = None,
) -> dict[str, Any]:
    """The SB3 constructor kwargs of one agent: ind_sb3's defaults, the user's overrides, the paper's CNN.

    :param scenario: the scenario whose section of the algorithm's defaults applies (None: the ``default`` one)
    """
    kwargs = resolved_hyperparams(algo, hyperparams, scenario)
    for key in (
        "buffer_size",
        "batch_size",
        "learning_starts",
        "n_steps",
        "n_epochs",
        "target_update_interval",
        "n_critic_updates",
        "cg_max_steps",
        "policy_delay",
    ):
        if key in kwargs:
            kwargs[key] = int(kwargs[key])
    if isinstance(kwargs.get("train_freq"), list):
        kwargs["train_freq"] = tuple(kwargs["train_freq"])
    user_policy_kwargs = dict(kwargs.pop("policy_kwargs", None) or {})
    kwargs["policy_kwargs"] = {**policy_kwargs(extractor), **user_policy_kwargs}
    return kwargs


def sb3_kwargs(kwargs: Mapping[str, Any], action_space: spaces.Space) -> dict[str, Any]:
    """:func:`model_kwargs` as the SB3 constructor takes them: ``noise_type`` and ``noise_std`` become SB3's
    ``action_noise`` (zero mean, ``noise_std`` on every dimension of the Box ``action_space``; none without a
    ``noise_type``).
    """
    kwargs = dict(kwargs)
    noise_type, noise_std = kwargs.pop("noise_type", None), kwargs.pop("noise_std", 0.0)
    if noise_type is not None and isinstance(action_space, spaces.Box):  # (on other spaces SB3 refuses the algorithm)
        n_actions = int(np.prod(action_space.shape))
        kwargs["action_noise"] = NOISE_TYPES[noise_type](
            mean=np.zeros(n_actions), sigma=float(noise_std) * np.ones(n_actions)
        )
    return kwargs


def build_model(
    algo: str,
    env: VecEnv,
    seed: int | None,
    hyperparams: Mapping[str, Any] | None = None,
    extractor: Mapping[str, Any] | None = None,
    verbose: int = 0,
    scenario: str | None = None,
) -> BaseAlgorithm:
    """Build one agent's SB3 model on its own single-agent view of the shared env.

    :param algo: a key of :data:`ALGORITHMS`
    :param env: the agent's VecEnv (one env)
    :param seed: the model's seed (the run seed plus the agent index); None leaves the global RNGs alone
    :param hyperparams: constructor kwargs over the algorithm's defaults
    :param extractor: :class:`ind_sb3.features.KinematicsCNN` kwargs
    :param scenario: the scenario whose section of the algorithm's defaults applies (None: the ``default`` one)
    :raises ConfigError: when SB3 itself rejects the hyperparameters, or the extractor does not fit the observation
    """
    kwargs = sb3_kwargs(model_kwargs(algo, hyperparams, extractor, scenario), env.action_space)
    try:
        algorithm = ALGORITHMS[algo]
        return algorithm.sb3_class(algorithm.policy, env, seed=seed, verbose=verbose, device="cpu", **kwargs)
    except ConfigError:  # the extractor's own message names its key
        raise
    except (AssertionError, ValueError, TypeError) as exc:
        raise ConfigError(
            f"invalid {algo} hyperparameters: {str(exc).strip().splitlines()[0] if str(exc) else exc!r}"
        ) from None


def set_logger(model: BaseAlgorithm, log_dir: Callable[[str], Any] | None, name: str) -> None:
    """Give a model its SB3 logger: CSV and TensorBoard in ``log_dir(name)``, or nothing when ``log_dir`` is None.

    A resumed run's folder already holds a ``progress.csv``, which SB3's CSV logger would truncate: it is kept as
    ``progress.part<k>.csv``.
    """
    if log_dir is None:
        model.set_logger(Logger(folder=None, output_formats=[]))
        return
    folder = Path(log_dir(name))
    progress_csv = folder / "progress.csv"
    if progress_csv.exists():
        part = 1
        while (folder / f"progress.part{part}.csv").exists():
            part += 1
        atomic_rename(progress_csv, folder / f"progress.part{part}.csv")
    model.set_logger(configure(str(folder), ["csv", "tensorboard"]))
