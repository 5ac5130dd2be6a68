"""Env steps per second: stock highway-env vs ind_sb3's env (fast obs + fast sim) vs fast obs only.

Paper setup: highway-v0, 3 controlled vehicles, 10 other vehicles, density 5, Kinematics features
[presence, x, y, vx, vy, cos_h], DiscreteMetaAction, 15 Hz simulation, 1 Hz policy.

The three envs step the same seeds and the same joint actions for the same number of steps: an
untimed planning pass on ind_sb3's env records, per seed, the joint actions it applies to a random
policy's episode (finished agents idle) until the shared episode ends; every env then replays these
(the stock env keeps simulating after its own vehicle-0 termination), so all three do the same
simulation work, and the script checks that they end in the same traffic state. Repetitions are
interleaved, rotating the order, so that machine noise hits all three alike; rates use the process's
CPU time (other processes on a shared machine then matter less) and the ratios are computed per
repetition, then their median is printed.

Usage: ``python benchmarks/bench_env.py [--seeds 6] [--repeats 3] [--quick]``
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import highway_env  # noqa: F401  (registers the environments)
import numpy as np

from ind_sb3.config import validate_env_config
from ind_sb3.env import HighwayMultiAgentEnv, highway_config, make_env

Plan = list[list[tuple[int, ...]]]


def plan_actions(seeds: list[int], max_steps: int) -> Plan:
    """Per seed, the joint actions ind_sb3's env applies to a random-action episode, until it ends."""
    env = make_env()
    plan: Plan = []
    for seed in seeds:
        rng = np.random.default_rng(seed)
        env.reset(seed=seed)
        joints: list[tuple[int, ...]] = []
        while env.agents and len(joints) < max_steps:
            actions = {agent: int(rng.integers(0, 5)) for agent in env.agents}
            joints.append(tuple(actions.get(agent, env._idle_action) for agent in env.possible_agents))
            env.step(actions)
        plan.append(joints)
    env.close()
    return plan


def run_stock(env: Any, seeds: list[int], plan: Plan) -> tuple[int, list[np.ndarray]]:
    """Replay the plan on the stock gymnasium env; returns the steps done and the final positions per seed."""
    steps, finals = 0, []
    for seed, joints in zip(seeds, plan, strict=True):
        env.reset(seed=seed)
        for joint in joints:
            env.step(joint)
            steps += 1
        finals.append(np.array([v.position for v in env.unwrapped.road.vehicles]))
    return steps, finals


def run_ours(env: HighwayMultiAgentEnv, seeds: list[int], plan: Plan) -> tuple[int, list[np.ndarray]]:
    """Replay the plan on an ind_sb3 env (same joint actions, through its PettingZoo API)."""
    steps, finals = 0, []
    for seed, joints in zip(seeds, plan, strict=True):
        env.reset(seed=seed)
        for joint in joints:
            env.step({agent: joint[i] for i, agent in enumerate(env.possible_agents) if agent in env.agents})
            steps += 1
        finals.append(np.array([v.position for v in env.core.road.vehicles]))
    return steps, finals


def main(argv: list[str] | None = None) -> None:
    """Time the three envs side by side and print steps/s and the speed-ups."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=6, help="episodes (one per seed) per repetition")
    parser.add_argument("--repeats", type=int, default=3, help="interleaved repetitions")
    parser.add_argument("--max-steps", type=int, default=40, help="decision steps per episode at most")
    parser.add_argument("--quick", action="store_true", help="2 seeds, 1 repetition")
    args = parser.parse_args(argv)
    if args.quick:
        args.seeds, args.repeats = 2, 1
    seeds = list(range(args.seeds))

    config = validate_env_config("highway-v0", {})
    stock = gym.make("highway-v0", config=highway_config(config))
    fast = make_env()
    obs_only = make_env(fast_simulation=False)
    plan = plan_actions(seeds, args.max_steps)
    runners: dict[str, Callable[[], tuple[int, list[np.ndarray]]]] = {
        "stock highway-env": lambda: run_stock(stock, seeds, plan),
        "ind_sb3 fast obs + fast sim": lambda: run_ours(fast, seeds, plan),
        "ind_sb3 fast obs only": lambda: run_ours(obs_only, seeds, plan),
    }
    names = list(runners)
    rates: dict[str, list[float]] = {name: [] for name in names}
    finals: dict[str, list[np.ndarray]] = {}
    for repeat in range(args.repeats):
        order = names[repeat % 3 :] + names[: repeat % 3]
        for name in order:
            start = time.process_time()
            steps, finals[name] = runners[name]()
            rates[name].append(steps / (time.process_time() - start))
    reference = finals[names[0]]
    pairs = [(a, b) for name in names for a, b in zip(reference, finals[name], strict=True)]
    identical = all(np.array_equal(a, b) for a, b in pairs)
    total_steps = sum(len(joints) for joints in plan)
    print(f"env steps/s (CPU time), paper setup, {len(seeds)} seeds x {args.repeats} repetitions,")
    print(f"{total_steps} env steps per repetition and env:")
    for name in names:
        print(f"  {name:30s} {statistics.median(rates[name]):8.1f} steps/s")
    for name in names[1:]:
        ratios = [ours / base for ours, base in zip(rates[name], rates[names[0]], strict=True)]
        print(f"  speed-up {name} / stock: {statistics.median(ratios):.2f}x")
    ratios = [a / b for a, b in zip(rates[names[1]], rates[names[2]], strict=True)]
    print(f"  speed-up of the fast simulation alone: {statistics.median(ratios):.2f}x")
    print(f"  same final traffic state in all three: {'yes' if identical else 'NO'}")
    for env in (stock, fast, obs_only):
        env.close()


if __name__ == "__main__":
    main()
