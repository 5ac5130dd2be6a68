"""Shared fixtures: small, fast env configs (the paper's observation and actions, fewer vehicles, short episodes)."""

from __future__ import annotations

import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import torch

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


@pytest.fixture
def one_torch_thread() -> Iterator[None]:
    """One torch intra-op thread: bit-for-bit comparisons need the same count on both sides, and tiny networks on a
    busy machine lose more to thread contention than they gain."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def start_run_until_episodes(out: Path, args: list[str], episodes: int = 3) -> tuple[subprocess.Popen, Path]:
    """Start ``python -m ind_sb3.run ARGS --episodes 10000 --out OUT`` and wait until ``episodes`` shared episodes
    of its 3 agents are in its episodes.csv; return the process and that file."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "ind_sb3.run", *args, "--episodes", "10000", "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        found = list(out.glob("*/episodes.csv"))
        if found and len(found[0].read_text().splitlines()) > 3 * episodes:  # header + 3 agents x episodes
            return proc, found[0]
        time.sleep(0.2)
    raise AssertionError(f"no {episodes} episodes written: {proc.communicate()}")
