"""Helpers shared by several test modules (fixtures live in conftest.py), so that no test module imports another:
the repository's root, the stock env equal to a one-agent env and step-by-step comparisons of two envs, bitwise
comparisons of two simulations, scripted vehicle placement, runs and processes started from a test, the process
ids of a benchmark's own Ray cell tasks, board rows and figures, the coordinator's fast hyperparameters and library
classes, and a training run interrupted and resumed from its checkpoint."""

from __future__ import annotations

import math
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import torch
from sb3_contrib import QRDQN, TRPO, RecurrentPPO
from stable_baselines3 import A2C, DQN, PPO

from ind_sb3 import tune
from ind_sb3.benchmark.row import CELL_TASK_PID, ray_scratch_root
from ind_sb3.config import ExperimentConfig
from ind_sb3.envs import fast_sim
from ind_sb3.envs.multi_agent import HighwayMultiAgentEnv
from ind_sb3.experiment import load_experiment
from ind_sb3.learners.checkpoint import latest_checkpoint
from ind_sb3.learners.coordinator import TrainResult
from ind_sb3.learners.training import train
from ind_sb3.results.schema import SCHEMA_VERSION
from ind_sb3.tuning.settings import TuneSettings
from ind_sb3.tuning.storage import open_storage
from ind_sb3.tuning.study import create_or_load_study

#: The repository's root (experiments/, leaderboards/).
PROJECT_ROOT = Path(__file__).resolve().parents[1]


# ---- ind_sb3's env against the stock env, and two envs against each other -------------------------------------


def stock_single_agent_config(env_config: dict[str, Any]) -> dict[str, Any]:
    """The highway-env config of the stock single-agent env equal to ind_sb3's one-agent env."""
    config = dict(env_config)
    config["observation"] = dict(env_config["observation"])
    config["action"] = dict(env_config["action"])
    return config


def assert_same_episodes(env_a: Any, env_b: Any, seeds: list[int], n_actions: int) -> int:
    """Drive two multi-agent envs with the same seeded random actions; every returned value must be equal.

    :return: the number of steps compared
    """
    rng = np.random.default_rng(0)
    steps = 0
    for seed in seeds:
        obs_a, _ = env_a.reset(seed=seed)
        obs_b, _ = env_b.reset(seed=seed)
        assert obs_a.keys() == obs_b.keys() and all(np.array_equal(obs_a[a], obs_b[a]) for a in obs_a)
        while env_a.agents:
            actions = {agent: int(rng.integers(n_actions)) for agent in env_a.agents}
            result_a, result_b = env_a.step(actions), env_b.step(actions)
            steps += 1
            assert all(np.array_equal(result_a[0][a], result_b[0][a]) for a in result_a[0])
            assert result_a[1:] == result_b[1:]  # rewards, terminations, truncations, infos
            assert env_a.agents == env_b.agents
        assert not env_b.agents
    return steps


def compare_with_stock(
    env: Any, stock: Any, seeds: list[int], choose: Callable[[], Any], to_stock: Callable[[Any], Any] = int
) -> list[dict[str, Any]]:
    """Step ind_sb3's one-agent env and the stock env alike; observations, rewards and ends must be equal.

    :param choose: the next action of the agent
    :param to_stock: the stock env's form of that action
    :return: the agent's last info of every episode
    """
    last_infos = []
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        stock_obs, _ = stock.reset(seed=seed)
        assert np.array_equal(obs["agent_0"], stock_obs)
        done = False
        while not done:
            action = choose()
            obs, rewards, terminations, truncations, infos = env.step({"agent_0": action})
            stock_obs, reward, terminated, truncated, _ = stock.step(to_stock(action))
            assert np.array_equal(obs["agent_0"], stock_obs)
            assert rewards["agent_0"] == reward
            assert terminations["agent_0"] == terminated
            assert truncations["agent_0"] == (truncated and not terminated)
            done = terminated or truncated
            assert (env.agents == []) == done
        last_infos.append(infos["agent_0"])
    return last_infos


# ---- two simulations compared bit for bit (the fast simulation against highway-env's) --------------------------

#: Persistent per-vehicle state the simulation writes (beyond position, speed, heading, crashed, lane index).
EXTRA_STATE = ("target_lane_index", "target_speed", "speed_index", "timer", "hit", "impact", "action")


def assert_same(a: Any, b: Any, where: str) -> None:
    """Bitwise equality: same type, same value, same sign of zero (NaN equals NaN)."""
    assert type(a) is type(b), f"{where}: {type(a).__name__} != {type(b).__name__}"
    if isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.shape == b.shape, where
        assert a.tobytes() == b.tobytes(), f"{where}: {a!r} != {b!r}"
    elif isinstance(a, float | np.floating):
        same = (a != a and b != b) or (a == b and math.copysign(1.0, a) == math.copysign(1.0, b))
        assert same, f"{where}: {a!r} != {b!r}"
    elif isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for key in a:
            assert_same(a[key], b[key], f"{where}[{key!r}]")
    elif isinstance(a, tuple | list):
        assert len(a) == len(b), where
        for k, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f"{where}[{k}]")
    else:
        assert a == b, f"{where}: {a!r} != {b!r}"


def assert_same_traffic(core_a: Any, core_b: Any, where: str) -> None:
    """Every vehicle's position, speed, heading, crashed flag, lane index, lane object and extra state."""
    vehicles_a, vehicles_b = core_a.road.vehicles, core_b.road.vehicles
    assert [type(v) for v in vehicles_a] == [type(v) for v in vehicles_b], where
    lanes_a, lanes_b = core_a.road.network.lanes_list(), core_b.road.network.lanes_list()
    for i, (a, b) in enumerate(zip(vehicles_a, vehicles_b, strict=True)):
        at = f"{where} vehicle {i}"
        for name in ("position", "speed", "heading", "crashed", "lane_index"):
            assert_same(getattr(a, name), getattr(b, name), f"{at} {name}")
        assert np.array_equal(a.position, b.position) and a.speed == b.speed and a.heading == b.heading
        assert lanes_a.index(a.lane) == lanes_b.index(b.lane), f"{at} lane"
        for name in EXTRA_STATE:
            assert hasattr(a, name) == hasattr(b, name), f"{at} {name}"
            if hasattr(a, name):
                assert_same(getattr(a, name), getattr(b, name), f"{at} {name}")


def assert_same_rng(core_a: Any, core_b: Any) -> None:
    assert core_a.np_random.bit_generator.state == core_b.np_random.bit_generator.state
    assert core_a.road.np_random.bit_generator.state == core_b.road.np_random.bit_generator.state


def assert_fast_path_active(core: Any) -> None:
    """The road has the fast methods and nothing forces the stock fallback (classes, lanes, vehicles)."""
    fast = core.road.__dict__["step"].__self__
    assert isinstance(fast, fast_sim._FastRoad) and fast.road is core.road
    assert core.road.__dict__["act"].__self__ is fast
    assert fast._road_ok()
    assert all(fast._supported(v) for v in core.road.vehicles)
    assert all(fast._geometry(lane) is not None for lane in core.road.network.lanes_list())


def run_pair(
    fast: HighwayMultiAgentEnv,
    slow: HighwayMultiAgentEnv,
    seeds: list[int],
    episodes: int,
    max_steps: int,
    keep_going: bool = False,
    expect_fast: bool = True,
) -> dict[str, int]:
    """Drive both ind_sb3 envs with the same seeds and random actions; compare everything at every step.

    The first episode of a seed is reset with the seed, the next ones without (the env RNG continues). With
    ``keep_going`` the simulation continues (all agents idle) after the shared episode ended.
    Returns counts (crashed vehicles at episode ends, lane changes decided by traffic) to check coverage.
    """
    assert fast_sim.is_installed(fast.core) and not fast_sim.is_installed(slow.core)
    stats = {"crashed": 0, "lane_changes": 0, "steps": 0}
    for seed in seeds:
        rng = np.random.default_rng(seed)
        for episode in range(episodes):
            reset_seed = seed if episode == 0 else None
            obs_f, info_f = fast.reset(seed=reset_seed)
            obs_s, info_s = slow.reset(seed=reset_seed)
            where = f"seed {seed} episode {episode}"
            assert_same(obs_f, obs_s, f"{where} reset obs")
            assert_same(info_f, info_s, f"{where} reset info")
            assert_same_traffic(fast.core, slow.core, f"{where} reset")
            if expect_fast:
                assert_fast_path_active(fast.core)
            for t in range(max_steps):
                if not fast.agents and not keep_going:
                    break
                targets = [getattr(v, "target_lane_index", None) for v in fast.core.road.vehicles]
                actions = {agent: int(rng.integers(0, 5)) for agent in fast.agents}
                result_f = fast.step(actions)
                result_s = slow.step(actions)
                # obs, rewards, terminations, truncations, infos
                assert_same(result_f, result_s, f"{where} step {t}")
                assert_same_traffic(fast.core, slow.core, f"{where} step {t}")
                assert fast.agents == slow.agents
                traffic = [v not in fast.core.controlled_vehicles for v in fast.core.road.vehicles]
                stats["lane_changes"] += sum(
                    other and before != v.target_lane_index
                    for v, before, other in zip(fast.core.road.vehicles, targets, traffic, strict=True)
                )
                stats["steps"] += 1
            stats["crashed"] += sum(v.crashed for v in fast.core.road.vehicles)
        assert_same_rng(fast.core, slow.core)
    return stats


# ---- scripted scenes on the straight highway ------------------------------------------------------------------

#: DiscreteMetaAction indices.
LANE_RIGHT, IDLE, FASTER, SLOWER = 2, 1, 3, 4


def place(vehicle: Any, lane: int, x: float, speed: float) -> None:
    """Put ``vehicle`` on lane ``lane`` of the straight highway at ``x``, driving at ``speed`` (and aiming at it)."""
    road_lane = vehicle.road.network.get_lane(("0", "1", lane))
    vehicle.lane_index = vehicle.target_lane_index = ("0", "1", lane)
    vehicle.lane = road_lane
    vehicle.position = road_lane.position(x, 0)
    vehicle.heading = road_lane.heading_at(x)
    vehicle.speed = speed
    if hasattr(vehicle, "target_speed"):
        vehicle.target_speed = speed


def replay_all_dense(tmp_path: Path, baseline: str, env_line: str) -> pd.DataFrame:
    """The trace of ``replay --all`` of a baseline over 4 episodes of denser short traffic, ``env_line`` added to
    its env."""
    from ind_sb3.replay import main

    config = tmp_path / "dense.yaml"
    config.write_text(
        f"name: dense\nepisodes: 1\nenv:\n  vehicles_count: 12\n  vehicles_density: 2\n  duration: 10\n  {env_line}\n"
    )
    args = ["--baseline", baseline, "--config", str(config), "--all", "--within", "4", "--out", str(tmp_path)]
    assert main(args) == 0
    return pd.read_csv(tmp_path / "replay" / "seed0__all4" / "trace.csv")


# ---- a training run started from a test -----------------------------------------------------------------------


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


# ---- processes released together -------------------------------------------------------------------------------

Job = TuneSettings | list[str]
"""What a process does once released: open the storage and the study (settings), or run ``tune.main(argv)``
(``{process}`` in an argument becomes the process's index, e.g. for an ``--out`` of its own)."""


def _run_when_released(process: int, jobs: list[Job], barrier: Any, results: Any) -> None:
    """One of :func:`run_together`'s processes: per job, wait at the barrier for the others, then run the job."""
    import contextlib
    import io

    import torch

    torch.set_num_threads(1)  # N processes share this machine's cores, as N machines would have their own
    for number, job in enumerate(jobs):
        output = io.StringIO()
        try:
            barrier.wait(timeout=120)
            with contextlib.redirect_stdout(output), contextlib.redirect_stderr(output):
                if isinstance(job, TuneSettings):
                    create_or_load_study(job, open_storage(job))
                    code = 0
                else:
                    code = tune.main([arg.replace("{process}", str(process)) for arg in job])
        except Exception as exc:  # reported to the test, which fails with it
            code = -1
            output.write(f"{type(exc).__name__}: {exc}")
        results.put((number, code, output.getvalue()))


def run_together(jobs: list[Job], processes: int) -> list[list[tuple[int, str]]]:
    """Run each job in ``processes`` processes released at the same moment (a barrier); one job after another.

    Returns, per job, every process's exit code (``tune.main``'s, 0 for an opened study, -1 for an exception)
    and output.
    """
    import multiprocessing

    # A fork server that imported ind_sb3.tune once starts each process in milliseconds, where spawn would
    # import torch in every process; its processes still share no state (DB connections) with the tests'.
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload(["ind_sb3.tune"])
    barrier, results = context.Barrier(processes), context.Queue()
    children = [
        context.Process(target=_run_when_released, args=(process, jobs, barrier, results))
        for process in range(processes)
    ]
    for child in children:
        child.start()
    try:
        outcomes = [results.get(timeout=300) for _ in range(processes * len(jobs))]
    finally:
        for child in children:
            child.join(timeout=30)
            if child.is_alive():
                child.kill()
    return [[(code, output) for number, code, output in outcomes if number == job] for job in range(len(jobs))]


# ---- a benchmark's own Ray cell tasks --------------------------------------------------------------------------

#: What Ray puts in the command line of a worker process while it runs a benchmark cell.
CELL_TASK_TITLE = "ray::_cell_task"


def is_cell_task(pid: int) -> bool:
    """Whether process ``pid`` exists and its command line says it is running a benchmark cell task now."""
    try:
        cmdline = Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return False
    return CELL_TASK_TITLE.encode() in cmdline


def cell_task_pids(out: Path, pattern: str = "*") -> dict[Path, int]:
    """The process ids that the Ray cell tasks of the benchmark writing to ``out`` recorded in their scratch
    folders (those whose name matches ``pattern``), keyed by folder; only processes that still run a cell task."""
    found: dict[Path, int] = {}
    for folder in sorted(ray_scratch_root(out).glob(pattern)):
        try:
            pid = int((folder / CELL_TASK_PID).read_text())
        except (OSError, ValueError):
            continue
        if is_cell_task(pid):
            found[folder] = pid
    return found


# ---- a board with run folders ---------------------------------------------------------------------------------


def tiny_board(root: Path, seeds: tuple[int, ...] = (0, 1, 2)) -> Path:
    """A benchmark board with one learner row, ``idqn`` (2 agents, one training episode, 2 evaluation
    episodes), of ``seeds``, and their run folders under ``root``; returns the board's CSV."""
    import yaml

    from ind_sb3.benchmark import main as benchmark_main

    config = root / "tiny.yaml"
    config.write_text(
        yaml.safe_dump(
            {
                "name": "tiny",
                "env": {"vehicles_count": 5, "duration": 4, "controlled_vehicles": 2},
                "algo": "dqn",
                "episodes": 1,
            }
        )
    )
    args = ["--config", str(config), "--algos", "idqn", "--seeds", *map(str, seeds), "--eval-episodes", "2"]
    args += ["--workers", "1", "--out", str(root / "runs"), "--leaderboards", str(root / "lb"), "--no-progress"]
    assert benchmark_main([*args, "--eval-every", "0"]) == 0
    return root / "lb" / "tiny__eval2.csv"


# ---- board rows and figures ------------------------------------------------------------------------------------

#: The first bytes of every PNG file.
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def make_row(**overrides: Any) -> dict[str, Any]:
    """A complete, plausible leaderboard row; keyword arguments replace fields."""
    row: dict[str, Any] = {
        "experiment": "highway3",
        "algo": "dqn",
        "seed": 0,
        "train_budget": "500 episodes",
        "train_episodes": 500,
        "train_env_steps": 20000,
        "eval_episodes": 10,
        "score": 21.5,
        "score_std": 3.25,
        "avg_reward": 0.71,
        "length": 38.5,
        "crash_rate": 0.2,
        "spawn_crash_rate": 0.0333,
        "success_rate": 0.8,
        "mean_speed": 24.8,
        "distance": 950.0,
        "right_lane_share": 0.41,
        "wall_time_s": 812.4,
        "steps_per_s": 24.6,
        "versions": "stable-baselines3=2.7.0;highway-env=1.12.0",
        "git_commit": "1a6b2f5",
        "config_hash": "c0ffee",
        "rules": "",
        "road_hash": "r0ad",
        "run_dir": "",
        "finished_at": "2025-06-01T12:00:00+00:00",
        "schema": SCHEMA_VERSION,
    }
    row.update(overrides)
    return row


def assert_png(path: Path) -> None:
    """A PNG figure of a plausible size, not a blank canvas."""
    from matplotlib.image import imread

    assert path.read_bytes()[:8] == PNG_SIGNATURE
    image = imread(path)
    assert image.shape[0] > 200 and image.shape[1] > 400
    assert image.std() > 0.01  # not a blank canvas


# ---- the coordinator checked against the libraries -------------------------------------------------------------

#: Small SB3 settings per algorithm, so that a run of a few dozen steps already trains (learning starts after 20
#: steps, rollouts of 8 or 32).
FAST_HYPERPARAMS = {
    "dqn": {"learning_starts": 20, "batch_size": 8, "target_update_interval": 10, "buffer_size": 500},
    "ppo": {"n_steps": 32, "batch_size": 16, "n_epochs": 2},
    "qrdqn": {"learning_starts": 20, "batch_size": 8, "target_update_interval": 10, "buffer_size": 500},
    "a2c": {"n_steps": 8},
    "trpo": {"n_steps": 32, "batch_size": 16},
    "recurrentppo": {"n_steps": 32, "batch_size": 16, "n_epochs": 2, "policy_kwargs": {"lstm_hidden_size": 8}},
}
#: The library classes (and policies) the one-agent runs are checked against, written out rather than taken from
#: the registry.
LIBRARY_CLASSES = {
    "dqn": (DQN, "MlpPolicy"),
    "ppo": (PPO, "MlpPolicy"),
    "qrdqn": (QRDQN, "MlpPolicy"),
    "a2c": (A2C, "MlpPolicy"),
    "trpo": (TRPO, "MlpPolicy"),
    "recurrentppo": (RecurrentPPO, "MlpLstmPolicy"),
}


def state_dicts_equal(a: torch.nn.Module, b: torch.nn.Module) -> bool:
    """Two modules with the same parameter names and bitwise equal tensors."""
    sa, sb = a.state_dict(), b.state_dict()
    return sa.keys() == sb.keys() and all(torch.equal(sa[k], sb[k]) for k in sa)


# ---- a run interrupted and resumed --------------------------------------------------------------------------


# DQN and QR-DQN with train_freq 3 (a checkpoint falls inside their collection phase) and an episode-unit
# train_freq, PPO, TRPO and RecurrentPPO with 32-step rollouts and A2C with 8-step ones (a checkpoint falls
# inside a partly filled rollout buffer).
CHECKPOINT_OFF_POLICY = {
    "learning_starts": 20,
    "batch_size": 8,
    "target_update_interval": 10,
    "buffer_size": 500,
    "train_freq": 3,
}
CHECKPOINT_HYPERPARAMS = {
    "dqn": CHECKPOINT_OFF_POLICY,
    "ppo": {"n_steps": 32, "batch_size": 16, "n_epochs": 2},
    "qrdqn": {**CHECKPOINT_OFF_POLICY, "policy_kwargs": {"n_quantiles": 7}},
    "a2c": {"n_steps": 8},
    "trpo": {"n_steps": 32, "batch_size": 16},
    "recurrentppo": {"n_steps": 32, "batch_size": 16, "n_epochs": 2, "policy_kwargs": {"lstm_hidden_size": 8}},
}
CHECKPOINT_ENV = {"controlled_vehicles": 3, "vehicles_count": 6, "vehicles_density": 2, "duration": 10}


def checkpoint_experiment(
    algo: str = "dqn,ppo,dqn", episodes: int | None = 8, hyperparams: dict | None = None, **extra: Any
) -> ExperimentConfig:
    """Three agents on a short dense road, ``seed`` 3, with :data:`CHECKPOINT_HYPERPARAMS` unless given;
    ``extra``: more experiment keys (None values left out)."""
    data = {
        "name": "t",
        "env": CHECKPOINT_ENV,
        "algo": algo,
        "seed": 3,
        "hyperparams": hyperparams or CHECKPOINT_HYPERPARAMS,
        "episodes": episodes,
    }
    return load_experiment(base={**data, **{k: v for k, v in extra.items() if v is not None}})


def same_weights(a: Any, b: Any) -> bool:
    """Two SB3 models with bitwise equal policy weights."""
    sa, sb = a.policy.state_dict(), b.policy.state_dict()
    return sa.keys() == sb.keys() and all(torch.equal(sa[k], sb[k]) for k in sa)


class Kill(KeyboardInterrupt):
    """Ends a training run from its episode callback, as Ctrl-C would."""


def resumed_after_interrupt(
    experiment: Callable[[], ExperimentConfig], checkpoint_dir: Path, shared: bool = False
) -> TrainResult:
    """Train ``experiment()`` (with ``shared``: one model for all agents) with a checkpoint every 3 shared episodes,
    interrupted after episode 4, then resume a new run of it from the checkpoint at episode 3; return the resumed
    run's result."""

    def stop_after_four(records: Any, progress: Any) -> None:
        if progress.episodes == 4:
            raise Kill

    first = train(
        experiment(), on_episode=stop_after_four, checkpoint_dir=checkpoint_dir, checkpoint_every=3, shared=shared
    )
    assert first.interrupted
    checkpoint = latest_checkpoint(checkpoint_dir)
    assert checkpoint is not None and checkpoint.name == "episode_000003"
    return train(experiment(), resume_from=checkpoint, shared=shared)
