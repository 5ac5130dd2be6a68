"""Env steps per second: stock highway-env vs ind_sb3's env (fast obs + fast sim) vs fast obs only; collision checks.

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

Where fast_sim's startup probe admits its batched collision tests (``fast_sim._polygon_tests``, exact
on every CPU that passes it), a fourth env runs fast_sim with highway-env's own polygon test for the
pairs its pre-filters leave (what fast_sim does where the probe fails, and did on CPUs with a fused
multiply-add before the batch), so the gain of the batch shows in the same run. The collision checks
alone are timed on the road states every env step ends in (recorded in the planning pass): highway-env's
own loops over every pair (``Road.step``'s last lines, copied here) against fast_sim's
``_collisions`` with and without the batch, each on its own copy of every state, checking that all
three leave the same crashed flags and impacts. The results go to ``benchmarks/results/bench_env.yaml``
(:mod:`ind_sb3.results.readme_benchmarks`).

Usage: ``python benchmarks/bench_env.py [--seeds 6] [--repeats 3] [--quick]``
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import statistics
import time
from collections.abc import Callable, Iterator
from typing import Any

import gymnasium as gym
import highway_env  # noqa: F401  (registers the environments)
import numpy as np

from ind_sb3.envs import fast_sim
from ind_sb3.envs.multi_agent import HighwayMultiAgentEnv, highway_config, make_env
from ind_sb3.envs.scenarios import validate_env_config
from ind_sb3.results.readme_benchmarks import Measurement, load_average, write_result

Plan = list[list[tuple[int, ...]]]


def plan_actions(seeds: list[int], max_steps: int) -> tuple[Plan, list[Any]]:
    """Per seed, the joint actions ind_sb3's env applies to a random-action episode, until it ends; and a copy of
    the road after every step (the collision benchmark's states)."""
    env = make_env()
    plan: Plan = []
    roads: list[Any] = []
    for seed in seeds:
        rng = np.random.default_rng(seed)
        env.reset(seed=seed)
        joints: list[tuple[int, ...]] = []
        while env.agents and len(joints) < max_steps:
            actions = {agent: int(rng.integers(0, 5)) for agent in env.agents}
            joints.append(tuple(actions.get(agent, env._idle_action) for agent in env.possible_agents))
            env.step(actions)
            roads.append(copy.deepcopy(env.core.road))
        plan.append(joints)
    env.close()
    return plan, roads


@contextlib.contextmanager
def stock_polygon_test(active: bool = True) -> Iterator[None]:
    """fast_sim as where its probe fails: highway-env's handle_collisions for the pairs the pre-filters leave."""
    state = fast_sim._verify_stock()
    saved = state["exact_dot"]
    state["exact_dot"] = saved and not active
    try:
        yield
    finally:
        state["exact_dot"] = saved


def stock_collisions(road: Any, dt: float) -> None:
    """The collision loops at the end of highway-env 1.12.1's ``Road.step``."""
    for i, vehicle in enumerate(road.vehicles):
        for other in road.vehicles[i + 1 :]:
            vehicle.handle_collisions(other, dt)
        for other in road.objects:
            vehicle.handle_collisions(other, dt)


def collision_effects(road: Any) -> list[tuple[bool, bytes | None]]:
    return [(bool(v.crashed), None if v.impact is None else np.asarray(v.impact).tobytes()) for v in road.vehicles]


def bench_collisions(roads: list[Any], dt: float, repeats: int) -> list[Measurement]:
    """Time the collision checks of every recorded road state: stock loops, fast_sim with and without the batch;
    print them and return them as measurements."""
    methods: dict[str, Callable[[Any], None]] = {"stock highway-env loops": lambda road: stock_collisions(road, dt)}

    def fast(road: Any) -> None:
        road.step.__self__._collisions(dt)

    methods["fast_sim, batched tests"] = fast
    exact = fast_sim._verify_stock()["exact_dot"]
    if exact:
        methods["fast_sim, stock polygon test"] = fast
    copies = {name: [copy.deepcopy(road) for road in roads] for name in methods}
    for road in copies["stock highway-env loops"]:
        road.__dict__.pop("step", None)
    for name in list(methods)[1:]:
        for road in copies[name]:
            fast_sim._install_road(road)
    names = list(methods)
    for name in names:  # untimed first pass: the effects to compare, and fast_sim's per-road caches warm
        with stock_polygon_test(name.endswith("stock polygon test")):
            for road in copies[name]:
                methods[name](road)
    effects = {name: [collision_effects(road) for road in copies[name]] for name in names}
    times: dict[str, list[float]] = {name: [] for name in methods}
    for repeat in range(repeats):
        for name in names[repeat % len(names) :] + names[: repeat % len(names)]:
            with stock_polygon_test(name.endswith("stock polygon test")):
                start = time.process_time()
                for road in copies[name]:
                    methods[name](road)
                times[name].append((time.process_time() - start) / len(roads))
    same = all(effects[name] == effects[names[0]] for name in names)
    print(f"collision checks per frame (CPU time), {len(roads)} recorded road states x {repeats} repetitions:")
    for name in names:
        print(f"  {name:30s} {1e6 * statistics.median(times[name]):8.1f} us")
    base = times[names[0]]
    for name in names[1:]:
        ratios = [b / t for b, t in zip(base, times[name], strict=True)]
        print(f"  speed-up {name} / stock: {statistics.median(ratios):.2f}x")
    micros = {name: 1e6 * statistics.median(times[name]) for name in names}
    measurements = [
        Measurement(
            f"collision checks per frame, {len(roads)} recorded paper-setup road states (CPU time)",
            reference=micros[names[0]],
            ours=micros[names[1]],
            unit="us",
            ratio=statistics.median(b / t for b, t in zip(base, times[names[1]], strict=True)),
            same_results=same,
        )
    ]
    if exact:
        ratios = [a / b for a, b in zip(times[names[2]], times[names[1]], strict=True)]
        print(f"  speed-up of the batched tests over the stock polygon test: {statistics.median(ratios):.2f}x")
        measurements.append(
            Measurement(
                "the same, batched tests over `fast_sim` with highway-env's polygon test",
                reference=micros[names[2]],
                ours=micros[names[1]],
                unit="us",
                ratio=statistics.median(ratios),
                same_results=same,
            )
        )
    else:
        print("  (fast_sim's probe rejected the batched tests here: it uses the stock polygon test)")
    print(f"  same crashed flags and impacts in all: {'yes' if same else 'NO'}")
    return measurements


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
    load_at_start = load_average()
    if args.quick:
        args.seeds, args.repeats = 2, 1
    seeds = list(range(args.seeds))

    config = validate_env_config("highway-v0", {})
    stock = gym.make("highway-v0", config=highway_config(config))
    fast = make_env()
    obs_only = make_env(fast_simulation=False)
    plan, roads = plan_actions(seeds, args.max_steps)
    exact = fast_sim._verify_stock()["exact_dot"]
    runners: dict[str, Callable[[], tuple[int, list[np.ndarray]]]] = {
        "stock highway-env": lambda: run_stock(stock, seeds, plan),
        "ind_sb3 fast obs + fast sim": lambda: run_ours(fast, seeds, plan),
        "ind_sb3 fast obs only": lambda: run_ours(obs_only, seeds, plan),
    }
    if exact:
        runners["fast sim, stock polygon test"] = lambda: run_ours(fast, seeds, plan)
    names = list(runners)
    rates: dict[str, list[float]] = {name: [] for name in names}
    finals: dict[str, list[np.ndarray]] = {}
    for repeat in range(args.repeats):
        order = names[repeat % len(names) :] + names[: repeat % len(names)]
        for name in order:
            with stock_polygon_test(name == "fast sim, stock polygon test"):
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
    for name in names[1:3]:
        ratios = [ours / base for ours, base in zip(rates[name], rates[names[0]], strict=True)]
        print(f"  speed-up {name} / stock: {statistics.median(ratios):.2f}x")
    rate = {name: statistics.median(rates[name]) for name in names}

    def speed_up(what: str, slower: str) -> Measurement:
        """ind_sb3's env (fast obs + fast sim) against ``slower``, as the median of the per-repetition ratios."""
        ratio = statistics.median(a / b for a, b in zip(rates[names[1]], rates[slower], strict=True))
        return Measurement(what, rate[slower], rate[names[1]], "steps/s", ratio, same_results=identical)

    measurements = [
        speed_up("env steps/s, paper setup, same seeds and actions (CPU time)", names[0]),
        speed_up("of which the simulation step alone (`fast_sim`; env steps/s without and with it)", names[2]),
    ]
    print(f"  speed-up of the fast simulation alone: {measurements[1].ratio:.2f}x")
    if exact:
        batched = speed_up(
            "of which `fast_sim`'s batched collision tests (env steps/s without and with them)", names[3]
        )
        print(f"  speed-up of the batched collision tests (fast sim with / without them): {batched.ratio:.2f}x")
        measurements.append(batched)
    print(f"  same final traffic state in all: {'yes' if identical else 'NO'}")
    for env in (stock, fast, obs_only):
        env.close()
    print()
    measurements += bench_collisions(roads, 1 / config["simulation_frequency"], args.repeats)
    print(f"wrote {write_result('bench_env', measurements, load_at_start, argv)}")


if __name__ == "__main__":
    main()
