"""The paper's CNN over the Kinematics observation matrix, as a Stable-Baselines3 features extractor."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import torch as th
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from ind_sb3.config import ConfigError, closest

EXTRACTOR_DEFAULTS: dict[str, Any] = {
    "n_filters": 64,
    "kernel_size": 2,
    "features_dim": 64,
    "negative_slope": 0.01,
}


class KinematicsCNN(BaseFeaturesExtractor):
    """Conv2d(1 -> n_filters, kernel k x k), LeakyReLU, Flatten, Linear(-> features_dim), ReLU.

    Abi Hana, "Multi-Agent Reinforcement Learning Benchmark on Highway Environment for Autonomous Driving":
    64 feature maps with a 2x2 kernel over the V x F Kinematics matrix, then a 64-unit ReLU layer. The Q-value head
    (DQN), the quantile head (QR-DQN) or the policy and value heads (PPO, A2C, TRPO) are the library's own linear
    heads on top (``net_arch=[]``); RecurrentPPO puts its LSTMs (actor and critic) between the CNN and those heads.

    :param observation_space: a ``(vehicles, features)`` Box
    :param n_filters: number of convolution feature maps (the paper: 64)
    :param kernel_size: side of the square kernel (the paper: 2)
    :param features_dim: width of the ReLU layer (the paper: 64)
    :param negative_slope: LeakyReLU slope
    """

    def __init__(
        self,
        observation_space: spaces.Box,
        n_filters: int = 64,
        kernel_size: int = 2,
        features_dim: int = 64,
        negative_slope: float = 0.01,
    ) -> None:
        super().__init__(observation_space, features_dim)
        vehicles, features = observation_space.shape
        if kernel_size > min(vehicles, features):
            raise ConfigError(
                f"extractor.kernel_size={kernel_size} does not fit the {vehicles} x {features} observation "
                "(vehicles x features)"
            )
        self.cnn = nn.Sequential(
            nn.Conv2d(1, n_filters, kernel_size=kernel_size),
            nn.LeakyReLU(negative_slope),
            nn.Flatten(),
        )
        flat = n_filters * (vehicles - kernel_size + 1) * (features - kernel_size + 1)
        self.linear = nn.Sequential(nn.Linear(flat, features_dim), nn.ReLU())

    def forward(self, observations: th.Tensor) -> th.Tensor:
        # (batch, V, F) -> (batch, 1, V, F): the matrix is a one-channel image.
        return self.linear(self.cnn(observations.unsqueeze(1)))


def validate_extractor_kwargs(kwargs: Mapping[str, Any]) -> None:
    """Reject unknown or non-positive extractor settings with one clear line."""
    for key, value in kwargs.items():
        if key not in EXTRACTOR_DEFAULTS:
            raise ConfigError(
                f"unknown extractor key {key!r}{closest(key, EXTRACTOR_DEFAULTS)}; accepted: "
                + ", ".join(EXTRACTOR_DEFAULTS)
            )
        if key == "negative_slope":
            if isinstance(value, bool) or not isinstance(value, int | float) or value < 0:
                raise ConfigError(f"extractor.negative_slope must be a number >= 0, got {value!r}")
        elif isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ConfigError(f"extractor.{key} must be an integer >= 1, got {value!r}")


def policy_kwargs(extractor: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """SB3 ``policy_kwargs`` putting :class:`KinematicsCNN` under SB3's linear heads."""
    kwargs = {**EXTRACTOR_DEFAULTS, **(extractor or {})}
    return {"features_extractor_class": KinematicsCNN, "features_extractor_kwargs": kwargs, "net_arch": []}
