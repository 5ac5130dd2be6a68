"""Shared fixtures: small, fast env configs (the paper's observation and actions, fewer vehicles, short episodes)."""

from __future__ import annotations

from typing import Any

import pytest

SMALL_ENV: dict[str, Any] = {"vehicles_count": 6, "duration": 12}


def stock_single_agent_config(env_config: dict[str, Any]) -> dict[str, Any]:
    """The highway-env config of the stock single-agent env equal to ind_sb3's one-agent env."""
    config = dict(env_config)
    config["observation"] = dict(env_config["observation"])
    config["action"] = dict(env_config["action"])
    return config


@pytest.fixture
def small_env_config() -> dict[str, Any]:
    return dict(SMALL_ENV)
