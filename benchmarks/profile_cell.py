"""Where the time of a benchmark cell goes: one short learner cell under the py-spy sampling profiler, split by part.

Runs one cell exactly as ``python -m ind_sb3.benchmark`` does (``ind_sb3.benchmark.runner.run_cell``: training with
SB3 logging, run-folder rows and checkpoints about every 10% of the budget, then the held-out evaluation) in a
child process sampled by py-spy, and prints the share of wall time per part: the env (simulation by part:
vehicle act, vehicle step, collision checks, polygon tests; observation; our rewards/infos), SB3 (action
selection, gradient steps, buffers, loop bookkeeping), the coordinator (greenlet switches, episode records),
logging, checkpoints, evaluation. Each sample goes to the deepest frame of its stack that names a part (see
:data:`PARTS`), so e.g. a polygon test inside a collision check inside the env step counts as a polygon test.
Also printed: the cost per env step of every training part, per evaluation episode and per checkpoint, and
(``--extrapolate-steps N``) the split of a cell with N training env steps, from those unit costs.

py-spy samples the native stack from outside the process (``--idle``: blocked time such as fsync counts too),
so unlike cProfile it does not inflate many small Python calls; its residual bias is the sampling error
(about ``sqrt(n)`` samples per part) and the attribution of native time to the calling Python line.
On a loaded machine wall time includes time the process waited for a core; the shares stay comparable.

Needs py-spy (``pip install py-spy``, not a dependency of ind_sb3). ``--stacks FILE`` re-reads an earlier
capture (``FILE`` and ``FILE.json``) instead of running. The shares (extrapolated ones with
``--extrapolate-steps``) go to ``benchmarks/results/profile_cell__<experiment>__<method>.yaml``
(:mod:`ind_sb3.results.readme_benchmarks`), which the performance page's ``bench:profile`` block shows.

Usage: ``python -m benchmarks.profile_cell [--config experiments/paper.yaml] [--method idqn] [--episodes 300]
[--eval-episodes 100] [--rate 100] [--extrapolate-steps 28000] [--stacks FILE] [--keep FILE]``
"""

from __future__ import annotations

import argparse
import collections
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: (function name, path suffix of its file, part). A sample goes to the deepest frame of its stack listed here.
PARTS: tuple[tuple[str, str, str], ...] = (
    # our env (ind_sb3/envs/multi_agent.py, its scenario) and highway-env's
    ("step", "ind_sb3/envs/multi_agent.py", "env: our step overhead (actions, distances, bookkeeping)"),
    ("reset", "ind_sb3/envs/multi_agent.py", "env: reset (highway-env spawns traffic)"),
    ("_observe", "ind_sb3/envs/multi_agent.py", "env: observation"),
    ("_reward", "highway_env/envs/highway_env.py", "env: rewards, terminations, infos"),
    ("_is_terminated", "highway_env/envs/highway_env.py", "env: rewards, terminations, infos"),
    ("_is_truncated", "highway_env/envs/highway_env.py", "env: rewards, terminations, infos"),
    ("_agent_info", "ind_sb3/envs/multi_agent.py", "env: rewards, terminations, infos"),
    ("as_ego", "ind_sb3/envs/scenarios/base.py", "env: rewards, terminations, infos"),
    ("agent_reward", "ind_sb3/envs/scenarios/base.py", "env: rewards, terminations, infos"),
    ("agent_terminated", "ind_sb3/envs/scenarios/base.py", "env: rewards, terminations, infos"),
    ("_simulate", "highway_env/envs/common/abstract.py", "sim: other (frame loop, action types)"),
    ("act", "highway_env/envs/common/action.py", "sim: vehicle act (IDM/MOBIL, lane control)"),
    ("act", "ind_sb3/envs/fast_sim.py", "sim: vehicle act (IDM/MOBIL, lane control)"),
    ("act", "highway_env/road/road.py", "sim: vehicle act (IDM/MOBIL, lane control)"),
    ("step", "ind_sb3/envs/fast_sim.py", "sim: vehicle step (kinematics, closest lane)"),
    ("step", "highway_env/road/road.py", "sim: vehicle step (kinematics, closest lane)"),
    ("_collisions", "ind_sb3/envs/fast_sim.py", "sim: collision checks (pre-filters, bookkeeping)"),
    ("handle_collisions", "highway_env/vehicle/objects.py", "sim: polygon tests"),
    ("_polygon_batch", "ind_sb3/envs/fast_sim.py", "sim: polygon tests"),
    # Stable-Baselines3
    ("learn", "stable_baselines3/common/off_policy_algorithm.py", "SB3: loop bookkeeping (callbacks, schedules)"),
    ("learn", "stable_baselines3/common/on_policy_algorithm.py", "SB3: loop bookkeeping (callbacks, schedules)"),
    ("_sample_action", "stable_baselines3/common/off_policy_algorithm.py", "SB3: action selection"),
    ("forward", "stable_baselines3/common/policies.py", "SB3: action selection"),
    ("predict_values", "stable_baselines3/common/policies.py", "SB3: action selection"),
    ("train", "stable_baselines3/dqn/dqn.py", "SB3: DQN gradient steps"),
    ("train", "stable_baselines3/ppo/ppo.py", "SB3: PPO gradient steps"),
    ("_store_transition", "stable_baselines3/common/off_policy_algorithm.py", "SB3: buffers (store, sample, GAE)"),
    ("add", "stable_baselines3/common/buffers.py", "SB3: buffers (store, sample, GAE)"),
    ("sample", "stable_baselines3/common/buffers.py", "SB3: buffers (store, sample, GAE)"),
    ("get", "stable_baselines3/common/buffers.py", "SB3: buffers (store, sample, GAE)"),
    ("compute_returns_and_advantage", "stable_baselines3/common/buffers.py", "SB3: buffers (store, sample, GAE)"),
    ("dump", "stable_baselines3/common/logger.py", "logging (SB3 logger, run-folder rows)"),
    ("_dump_logs", "stable_baselines3/common/off_policy_algorithm.py", "logging (SB3 logger, run-folder rows)"),
    ("dump_logs", "stable_baselines3/common/on_policy_algorithm.py", "logging (SB3 logger, run-folder rows)"),
    ("record", "stable_baselines3/common/logger.py", "logging (SB3 logger, run-folder rows)"),
    ("append_episodes", "ind_sb3/results/run_folder.py", "logging (SB3 logger, run-folder rows)"),
    # the coordinator (its own loop in the main greenlet, and each model's VecEnv)
    ("learn", "ind_sb3/learners/coordinator.py", "coordinator: loop, VecEnv replies"),
    ("step_wait", "ind_sb3/learners/coordinator.py", "coordinator: loop, VecEnv replies"),
    ("_switch", "ind_sb3/learners/coordinator.py", "coordinator: greenlet switches"),
    ("step", "ind_sb3/results/metrics.py", "coordinator: episode records"),
    ("_follow_episode_budget", "ind_sb3/learners/coordinator.py", "coordinator: loop, VecEnv replies"),
    # whole phases: everything below them belongs to them
    ("_snapshot", "ind_sb3/learners/coordinator.py", "checkpoint writing"),
    ("write_checkpoint", "ind_sb3/learners/checkpoint.py", "checkpoint writing"),
    ("write_results", "ind_sb3/results/run_folder.py", "final results (models, plots, summary)"),
    ("build_models", "ind_sb3/learners/training.py", "start-up (imports, config, models)"),
    ("check_buildable", "ind_sb3/learners/training.py", "start-up (imports, config, models)"),
    ("_find_and_load", "importlib._bootstrap>", "start-up (imports, config, models)"),
)
#: Parts that own everything below them (their deeper frames are not looked at).
START_UP = "start-up (imports, config, models)"
PHASES = frozenset(("checkpoint writing", "final results (models, plots, summary)", START_UP))
EVALUATION = ("evaluate_run_dir", "ind_sb3/evaluate.py")
CELL = ("run_cell", "ind_sb3/benchmark/runner.py")
TRAINING = "training"
OTHER = "other (set-up, run folder)"


def parse_frame(frame: str) -> tuple[str, str]:
    """``'Class.name (path/file.py:12)'`` -> ``('name', 'path/file.py')``."""
    name, _, rest = frame.partition(" (")
    # py-spy names Python 3.11+ functions by their qualified name (``Class.method``)
    return name.rsplit(".", 1)[-1], rest.rsplit(":", 1)[0]


def classify(frames: list[str]) -> tuple[str, str]:
    """(phase, part) of one sampled stack, root first."""
    parsed = [parse_frame(f) for f in frames]
    evaluation = any(name == EVALUATION[0] and path.endswith(EVALUATION[1]) for name, path in parsed)
    part = ""
    for name, path in parsed:
        for marker, suffix, label in PARTS:
            if name == marker and path.endswith(suffix):
                part = label
                break
        if part in PHASES:
            break
    if evaluation:
        if part.startswith(("env:", "sim:")):
            return "evaluation", "evaluation: env step"
        if part == "SB3: action selection" or any(name == "predict" for name, _ in parsed):
            return "evaluation", "evaluation: policy (SB3 predict)"
        return "evaluation", "evaluation: other (loading models, writing results)"
    if part in PHASES:
        return part, part
    if not part:
        return OTHER, OTHER
    return TRAINING, part


def in_cell(frames: tuple[str, ...]) -> bool:
    """Whether a sample was taken inside ``run_cell`` or in a model's greenlet (which has a stack of its own),
    not in the interpreter's start-up or module imports."""
    parsed = [parse_frame(frame) for frame in frames]
    if parsed and parsed[0][0] != "_run_module_as_main":
        return parsed[0] == ("_learn", "ind_sb3/learners/coordinator.py")
    return any(n == CELL[0] and p.endswith(CELL[1]) for n, p in parsed)


def read_stacks(path: Path) -> collections.Counter[tuple[str, ...]]:
    """py-spy ``--format raw --threads`` output: the samples of the thread with the most samples (the main one)."""
    by_thread: dict[str, collections.Counter[tuple[str, ...]]] = collections.defaultdict(collections.Counter)
    for line in path.read_text().splitlines():
        stack, _, count = line.rpartition(" ")
        if not stack:
            continue
        frames = stack.split(";")
        by_thread[frames[0]][tuple(frames[1:])] += int(count)
    main = max(by_thread.values(), key=lambda c: sum(c.values()))
    return main


def report(
    stacks: collections.Counter[tuple[str, ...]], counts: dict, extrapolate_steps: int | None
) -> tuple[dict[str, float], dict[str, object]]:
    """Print the split of the sampled run, unit costs and an optional extrapolation; return the shares per part
    (extrapolated ones when asked), largest first, and the cell's counts."""
    outside = sum(n for frames, n in stacks.items() if not in_cell(frames))
    stacks = collections.Counter({frames: n for frames, n in stacks.items() if in_cell(frames)})
    total = sum(stacks.values())
    wall = counts["wall_time_s"]
    seconds_per_sample = wall / total
    parts: collections.Counter[tuple[str, str]] = collections.Counter()
    for frames, n in stacks.items():
        parts[classify(list(frames))] += n
    steps, eval_episodes, checkpoints = counts["train_env_steps"], counts["eval_episodes"], counts["checkpoints"]
    print(
        f"{counts['config']} {counts['method']}: {counts['episodes']} training episodes ({steps} env steps), "
        f"{checkpoints} checkpoints, {eval_episodes} evaluation episodes; {wall:.0f} s wall, {total} samples"
        f" (and {outside} before the cell: interpreter start-up, module imports)"
    )
    print(f"\n{'part':58s} {'share':>6s} {'seconds':>8s} {'unit cost':>16s}")
    phase_order = (
        TRAINING,
        "checkpoint writing",
        "evaluation",
        "final results (models, plots, summary)",
        START_UP,
        OTHER,
    )
    projected: dict[str, float] = {}
    for phase in phase_order:
        rows = sorted(((p, n) for (ph, p), n in parts.items() if ph == phase), key=lambda r: -r[1])
        for part, n in rows:
            seconds = n * seconds_per_sample
            if phase == TRAINING:
                unit, per = f"{1000 * seconds / max(steps, 1):7.2f} ms/step", seconds / max(steps, 1)
                projected[part] = per * (extrapolate_steps or 0)
            elif phase == "evaluation":
                unit = f"{seconds / max(eval_episodes, 1):7.3f} s/episode"
                projected[part] = seconds
            elif phase == "checkpoint writing":
                unit = f"{seconds / max(checkpoints, 1):7.3f} s/ckpt"
                projected[part] = seconds  # about ten checkpoints per cell whatever its budget
            else:
                unit = ""
                projected[part] = seconds
            print(f"{part:58s} {100 * n / total:5.1f}% {seconds:8.1f} {unit:>16s}")
    groups = collections.Counter()
    for (phase, part), n in parts.items():
        key = part.split(":")[0] if phase == TRAINING else phase
        groups[key] += n
    print("\nby group: " + ", ".join(f"{k} {100 * n / total:.1f}%" for k, n in groups.most_common()))
    shares = {part: n / total for (_, part), n in parts.most_common()}
    cell = {
        "config": counts["config"],
        "method": counts["method"],
        "episodes": counts["episodes"],
        "train_env_steps": steps,
        "wall_s": round(wall, 1),
        "samples": total,
    }
    if extrapolate_steps:
        whole = sum(projected.values())
        print(f"\nextrapolated to a cell with {extrapolate_steps} training env steps ({whole:.0f} s, same machine):")
        for part, seconds in sorted(projected.items(), key=lambda r: -r[1]):
            print(f"  {part:56s} {100 * seconds / whole:5.1f}% {seconds:8.1f} s")
        shares = {part: seconds / whole for part, seconds in sorted(projected.items(), key=lambda r: -r[1])}
        cell |= {"extrapolate_steps": extrapolate_steps, "extrapolated_wall_s": round(whole, 1)}
    return shares, cell


def record(
    shares: dict[str, float], cell: dict[str, object], load_at_start: list[float], argv: list[str] | None
) -> None:
    """Write the shares to the cell's results file."""
    from ind_sb3.results.readme_benchmarks import write_result

    name = f"profile_cell__{Path(str(cell['config'])).stem}__{cell['method']}"
    rounded = {part: round(share, 4) for part, share in shares.items()}
    path = write_result("profile_cell", [], load_at_start, argv, name=name, shares=rounded, cell=cell)
    print(f"wrote {path}")


def work(args: argparse.Namespace) -> None:
    """The profiled child: one benchmark cell into a temporary folder; its counts to ``args.counts``."""
    from ind_sb3.benchmark.cells import Cell
    from ind_sb3.benchmark.runner import run_cell
    from ind_sb3.config import load_yaml
    from ind_sb3.learners.checkpoint import default_checkpoint_every

    name = load_yaml(args.config)["name"]
    cell = Cell(args.config, name, args.method, args.seed, args.episodes, None, args.eval_episodes)
    out = Path(tempfile.mkdtemp(prefix="profile_cell_"))
    try:
        start = time.perf_counter()
        row = run_cell(cell, str(out / "runs"), str(out / "boards"))
        wall = time.perf_counter() - start
    finally:
        shutil.rmtree(out, ignore_errors=True)
    every = default_checkpoint_every(args.episodes, None, 1)
    counts = {
        "config": args.config,
        "method": args.method,
        "episodes": args.episodes,
        "train_env_steps": int(row["train_env_steps"]),
        "eval_episodes": args.eval_episodes,
        "checkpoints": (args.episodes - 1) // every,
        "wall_time_s": wall,
        "score": row["score"],
    }
    Path(args.counts).write_text(json.dumps(counts))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default="experiments/paper.yaml", help="experiment YAML")
    parser.add_argument("--method", default="idqn", help="idqn or ippo (or a per-agent list like dqn,ppo,dqn)")
    parser.add_argument("--episodes", type=int, default=300, help="training episodes")
    parser.add_argument("--eval-episodes", type=int, default=100, help="held-out evaluation episodes")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--rate", type=int, default=100, help="py-spy samples per second")
    parser.add_argument("--extrapolate-steps", type=int, help="print the split of a cell with this many env steps")
    parser.add_argument("--stacks", help="analyse this earlier capture (and its .json counts) instead of running")
    parser.add_argument("--keep", help="keep the capture in this file (and its counts in FILE.json)")
    parser.add_argument("--counts", help=argparse.SUPPRESS)
    parser.add_argument("--work", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.work:
        work(args)
        return
    from ind_sb3.results.readme_benchmarks import load_average

    load_at_start = load_average()
    if args.stacks:
        stacks_path = Path(args.stacks)
        counts = json.loads(Path(args.stacks + ".json").read_text())
        record(*report(read_stacks(stacks_path), counts, args.extrapolate_steps), load_at_start, argv)
        return
    py_spy = shutil.which("py-spy") or str(Path(sys.executable).with_name("py-spy"))
    if not Path(py_spy).exists():
        sys.exit("profile_cell needs py-spy: pip install py-spy")
    with tempfile.TemporaryDirectory() as tmp:
        stacks_path = Path(args.keep) if args.keep else Path(tmp) / "stacks.txt"
        counts_path = Path(str(stacks_path) + ".json")
        child = [sys.executable, "-m", "benchmarks.profile_cell", "--work", "--counts", str(counts_path)]
        child += ["--config", args.config, "--method", args.method, "--episodes", str(args.episodes)]
        child += ["--eval-episodes", str(args.eval_episodes), "--seed", str(args.seed)]
        command = [py_spy, "record", "--idle", "--threads", "--rate", str(args.rate), "--format", "raw"]
        command += ["--output", str(stacks_path), "--", *child]
        subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
        shares, cell = report(read_stacks(stacks_path), json.loads(counts_path.read_text()), args.extrapolate_steps)
    record(shares, cell, load_at_start, argv)


if __name__ == "__main__":
    main()
