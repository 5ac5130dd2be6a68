"""Time highway-env's ``KinematicObservation`` against ``ind_sb3.envs.observation.KinematicsObserver``.

Paper setup: highway-v0, 3 controlled vehicles, 10 other vehicles, density 5, features
[presence, x, y, vx, vy, cos_h], 5 observed vehicles. Both observers are timed side by side on the same
traffic states, along one random-action trajectory, and their outputs are checked for equality. The result
goes to ``benchmarks/results/bench_observation.yaml`` (:mod:`ind_sb3.results.readme_benchmarks`).

Usage: ``python benchmarks/bench_observation.py [--steps 60] [--repeats 5] [--seed 0]``
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import gymnasium as gym
import highway_env  # noqa: F401  (registers the environments)
import numpy as np

from ind_sb3.envs.observation import KinematicsObserver
from ind_sb3.results.readme_benchmarks import Measurement, load_average, write_result

OBSERVATION_CONFIG: dict[str, Any] = {
    "type": "Kinematics",
    "features": ["presence", "x", "y", "vx", "vy", "cos_h"],
    "vehicles_count": 5,
}
ENV_CONFIG: dict[str, Any] = {
    "controlled_vehicles": 3,
    "vehicles_count": 10,
    "vehicles_density": 5,
    "observation": {"type": "MultiAgentObservation", "observation_config": OBSERVATION_CONFIG},
    "action": {"type": "MultiAgentAction", "action_config": {"type": "DiscreteMetaAction"}},
}


def main(argv: list[str] | None = None) -> None:
    """Step the paper env and print the mean observe() time per env step of both implementations."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=60, help="env steps (random actions)")
    parser.add_argument("--repeats", type=int, default=5, help="observe() calls per step and implementation")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    load_at_start = load_average()

    env = gym.make("highway-v0", config=ENV_CONFIG)
    env.reset(seed=args.seed)
    unwrapped: Any = env.unwrapped
    observer = KinematicsObserver(unwrapped, OBSERVATION_CONFIG)
    rng = np.random.default_rng(args.seed)
    stock_time = ours_time = 0.0
    mismatches = 0
    for _ in range(args.steps):
        _, _, terminated, truncated, _ = env.step(tuple(int(a) for a in rng.integers(0, 5, size=3)))
        if terminated or truncated:
            env.reset(seed=int(rng.integers(1 << 30)))
            observer.reset()
        vehicles = unwrapped.controlled_vehicles
        # Alternate the order so that neither implementation benefits from warm caches.
        for repeat in range(args.repeats):
            for first in (repeat % 2 == 0, repeat % 2 == 1):
                start = time.perf_counter()
                if first:
                    expected = unwrapped.observation_type.observe()
                    stock_time += time.perf_counter() - start
                else:
                    actual = observer.observe(vehicles)
                    ours_time += time.perf_counter() - start
        mismatches += sum(not np.array_equal(e, a) for e, a in zip(expected, actual, strict=True))
    calls = args.steps * args.repeats
    stock_ms, ours_ms = 1e3 * stock_time / calls, 1e3 * ours_time / calls
    print(f"observe() per env step, 3 observers, {calls} calls each:")
    print(f"  highway-env KinematicObservation: {stock_ms:8.3f} ms")
    print(f"  ind_sb3 KinematicsObserver:       {ours_ms:8.3f} ms")
    print(f"  speed-up: {stock_ms / ours_ms:.1f}x   mismatching observations: {mismatches}")
    env.close()
    measurement = Measurement(
        "Kinematics observation, 3 agents, per env step (wall-clock)",
        stock_ms,
        ours_ms,
        "ms",
        stock_ms / ours_ms,
        same_results=mismatches == 0,
    )
    print(f"wrote {write_result('bench_observation', [measurement], load_at_start, argv)}")


if __name__ == "__main__":
    main()
