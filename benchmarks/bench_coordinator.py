"""Coordinator overhead: one-agent training through ``ind_sb3.learners.training.train`` vs SB3's ``model.learn(T)``.

Both sides use the same env implementation (ind_sb3's env with one controlled vehicle, fast observation
and simulation) and the same hyperparameters, seeds and budget ``T``. ``train(exp)`` drives the model's
``learn()`` through the round-robin coordinator and its ``AgentVecEnv``; the baseline wraps the same env's
single-agent view in a ``gymnasium.Env`` adapter, SB3's ``Monitor`` and ``DummyVecEnv``, and calls
``model.learn(T)`` itself. Each side's time covers building the env and the model and learning, after one
short untimed warm-up run of each side (imports, first allocations). Repetitions are interleaved (order
alternating); the median throughput ratio ``coordinator / SB3`` (1.0 = no overhead) is printed per
algorithm, for wall-clock and for process CPU time, with whether both sides ended with the same weights, and
written to ``benchmarks/results/bench_coordinator.yaml`` (:mod:`ind_sb3.results.readme_benchmarks`).

Torch runs with ``--torch-threads`` intra-op threads (default 1) on both sides, as ``python -m ind_sb3.run``
does: with two OpenMP threads on a busy 2-core machine a gradient step of these tiny networks was measured
up to 30-40 times slower, which would swamp any coordinator overhead.

Usage: ``python benchmarks/bench_coordinator.py [--repeats 2] [--dqn-steps 600] [--ppo-steps 1024] [--quick]``
"""

from __future__ import annotations

import argparse
import statistics
import time
from typing import Any

import gymnasium
import numpy as np
import torch
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv

from ind_sb3.config import ExperimentConfig
from ind_sb3.envs.multi_agent import HighwayMultiAgentEnv
from ind_sb3.experiment import load_experiment
from ind_sb3.learners.agents import build_model
from ind_sb3.learners.training import train
from ind_sb3.results.readme_benchmarks import Measurement, load_average, write_result

#: One learning vehicle among the paper's traffic, short episodes so that resets are part of the measurement.
ENV: dict[str, Any] = {"controlled_vehicles": 1, "duration": 20}


class SingleAgentView(gymnasium.Env):
    """The only agent of a one-vehicle :class:`HighwayMultiAgentEnv` as a plain gymnasium env."""

    def __init__(self, env: HighwayMultiAgentEnv) -> None:
        self.env = env
        self.agent = env.possible_agents[0]
        self.observation_space = env.observation_space(self.agent)
        self.action_space = env.action_space(self.agent)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        obs, infos = self.env.reset(seed=seed, options=options)
        return obs[self.agent], infos[self.agent]

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        agent = self.agent
        obs, rewards, terminations, truncations, infos = self.env.step({agent: int(action)})
        return obs[agent], rewards[agent], terminations[agent], truncations[agent], infos[agent]


def experiment(algo: str, steps: int) -> ExperimentConfig:
    return load_experiment(base={"name": "bench-coordinator", "env": ENV, "algo": algo, "timesteps": steps})


Timing = tuple[float, float]  # wall-clock seconds, process CPU seconds


def run_coordinator(algo: str, steps: int) -> tuple[Timing, BaseAlgorithm]:
    wall, cpu = time.perf_counter(), time.process_time()
    result = train(experiment(algo, steps))
    return (time.perf_counter() - wall, time.process_time() - cpu), result.models["agent_0"]


def run_sb3(algo: str, steps: int) -> tuple[Timing, BaseAlgorithm]:
    exp = experiment(algo, steps)
    wall, cpu = time.perf_counter(), time.process_time()
    env = HighwayMultiAgentEnv(exp.env_id, exp.env)
    vec_env = DummyVecEnv([lambda: Monitor(SingleAgentView(env))])
    hyperparams = exp.hyperparams.get(algo)
    model = build_model(algo, vec_env, seed=exp.seed, hyperparams=hyperparams, extractor=exp.extractor)
    model.set_logger(Logger(folder=None, output_formats=[]))  # as train() does without a log folder
    model.learn(total_timesteps=steps)
    timing = (time.perf_counter() - wall, time.process_time() - cpu)
    env.close()
    return timing, model


def same_weights(a: BaseAlgorithm, b: BaseAlgorithm) -> bool:
    state_a, state_b = a.policy.state_dict(), b.policy.state_dict()
    return state_a.keys() == state_b.keys() and all(bool((state_a[k] == state_b[k]).all()) for k in state_a)


def main(argv: list[str] | None = None) -> None:
    """Time both ways of training, interleaved, and print the throughput ratios."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=2, help="interleaved repetitions per side")
    parser.add_argument("--dqn-steps", type=int, default=600, help="DQN learn() budget T")
    parser.add_argument("--ppo-steps", type=int, default=1024, help="PPO learn() budget T (n_steps is 512)")
    parser.add_argument("--torch-threads", type=int, default=1, help="torch intra-op threads, both sides")
    parser.add_argument("--quick", action="store_true", help="1 repetition, smaller budgets")
    args = parser.parse_args(argv)
    load_at_start = load_average()
    if args.quick:
        args.repeats, args.dqn_steps, args.ppo_steps = 1, 300, 512
    torch.set_num_threads(args.torch_threads)

    print(
        "coordinator overhead, one agent, same env, hyperparameters, seeds and T on both sides,"
        f" {args.torch_threads} torch thread(s):"
    )
    measurements = []
    for algo, steps in (("dqn", args.dqn_steps), ("ppo", args.ppo_steps)):
        times: dict[str, list[Timing]] = {"coordinator": [], "sb3": []}
        models: dict[str, BaseAlgorithm] = {}
        if algo == "dqn":  # imports and first allocations, once (64 steps: before DQN learning starts)
            for warm_up in (run_coordinator, run_sb3):
                warm_up(algo, 64)
        for repeat in range(args.repeats):
            order = ("coordinator", "sb3") if repeat % 2 == 0 else ("sb3", "coordinator")
            for side in order:
                runner = run_coordinator if side == "coordinator" else run_sb3
                timing, models[side] = runner(algo, steps)
                times[side].append(timing)
        ratio = {
            clock: statistics.median(
                sb3[k] / ours[k] for ours, sb3 in zip(times["coordinator"], times["sb3"], strict=True)
            )
            for k, clock in enumerate(("wall", "cpu"))
        }
        rates = {
            clock: {side: steps / statistics.median(t[k] for t in timings) for side, timings in times.items()}
            for k, clock in enumerate(("wall", "cpu"))
        }
        rate = rates["wall"]
        same = same_weights(models["coordinator"], models["sb3"])
        print(
            f"  {algo.upper()} T={steps}: train() {rate['coordinator']:5.1f} steps/s,"
            f" SB3 learn() {rate['sb3']:5.1f} steps/s (wall);"
            f" throughput ratio coordinator/SB3 {ratio['wall']:.3f} wall-clock,"
            f" {ratio['cpu']:.3f} CPU time; same final weights: {'yes' if same else 'no'}"
        )
        for clock, label in (("wall", "wall-clock"), ("cpu", "CPU time")):
            measurements.append(
                Measurement(
                    f"one-agent {algo.upper()} training, SB3 `learn()` and the coordinator's `train()` on the same"
                    f" env, {steps} steps ({label})",
                    reference=rates[clock]["sb3"],
                    ours=rates[clock]["coordinator"],
                    unit="steps/s",
                    ratio=ratio[clock],
                    same_results=same,
                )
            )
    print(f"wrote {write_result('bench_coordinator', measurements, load_at_start, argv)}")


if __name__ == "__main__":
    main()
