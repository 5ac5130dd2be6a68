"""Replay one evaluation episode step by step: each agent's surroundings, its actions, and how it ended.

``python -m ind_sb3.replay RUN_DIR --seed S`` replays the first episode of evaluation seed ``S`` in which an agent
crashed (``--crash K``: the K-th; ``--agent agent_0``: crashes of that agent; ``--episode E``: episode E whatever
happened), exactly as ``python -m ind_sb3.evaluate RUN_DIR --seed S`` played it: the same scenes in the same order,
so ``E`` is ``eval.csv``'s ``episode``. ``--baseline NAME --config YAML`` replays a baseline on the same scenes (what
IDM/MOBIL did where a learner crashed). Spawn crashes (in an episode's first step) are not searched for: no policy
chose them.

It prints who crashed into what, and the last ``--last`` decisions of the agents that crashed (of every agent with
``--episode``): lane, speed, target speed, the gap to what is ahead in the lane, how fast it shrinks, the time to
collision, the gaps ahead and behind in the lanes beside it (where a lane change would put it), the action, the
reward. Every decision of every agent goes to ``trace.csv`` (columns:
:data:`ind_sb3.evaluation.replay.TRACE_COLUMNS`), and with ``--video`` the episode to ``replay.mp4``, both in
``<folder>/replay/seed<s>__episode<e>/`` (the folder is the run folder, or a baseline's ``--out``); replaying the
same episode again is refused unless ``--force`` is given.

``--all`` replays the first ``--within`` episodes instead (as ``evaluate --episodes`` played them) and sorts every
crash after the first step by the decision it came on (:data:`ind_sb3.evaluation.replay.CRASH_KINDS`: a cut-in
next to a car in the new lane, a late swerve, another lane change, too close to the car ahead without one, or
other), per agent; it writes ``trace.csv`` and ``crashes.csv`` to ``<folder>/replay/seed<s>__all<n>/``.

Examples::

    python -m ind_sb3.replay runs/light_traffic__dqn__s0__20261220-101500 --seed 999 --video
    python -m ind_sb3.replay RUN_DIR --seed 999 --crash 3 --agent agent_0 --last 0
    python -m ind_sb3.replay RUN_DIR --seed 999 --all           # why the 100 evaluation episodes crashed
    python -m ind_sb3.replay --baseline idm --config experiments/light_traffic.yaml --seed 999 --episode 17
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import math
from collections.abc import Callable, Sequence
from pathlib import Path

import pandas as pd

from ind_sb3.cli import ArgumentParser, check_evaluation_counts, command
from ind_sb3.config import ConfigError, ExperimentConfig, evaluation_seeds
from ind_sb3.envs.multi_agent import HighwayMultiAgentEnv, build_env
from ind_sb3.evaluation.loop import DEFAULT_EVAL_EPISODES, evaluate_policy
from ind_sb3.evaluation.policies import BASELINES, ModelPolicy, Policy
from ind_sb3.evaluation.replay import (
    CRASH_KINDS,
    Replay,
    StepTrace,
    crash_kind_table,
    crash_kinds,
    film_replay,
    replay_evaluation,
)
from ind_sb3.evaluation.runs import baseline_experiment, baseline_folder, check_new_files, load_run
from ind_sb3.extras import require
from ind_sb3.results.atomic import atomic_write_text
from ind_sb3.results.run_paths import RunPaths

SHOWN = {
    "step": "step",
    "time_s": "t [s]",
    "action": "action",
    "lane": "lane",
    "speed": "speed",
    "target_speed": "target",
    "front": "ahead",
    "front_gap": "gap [m]",
    "front_closing": "closing [m/s]",
    "front_ttc": "TTC [s]",
    "left": "left lane gaps [m]",
    "right": "right lane gaps [m]",
    "reward": "reward",
    "crash": "crash",
}


def side_gaps(front: float, rear: float) -> str:
    """``ahead / behind`` gaps in a lane beside the agent (``-``: nobody there, or no lane)."""
    return " / ".join("-" if math.isnan(gap) else f"{gap:.0f}" for gap in (front, rear))


def replay_markdown(trace: pd.DataFrame, last: int) -> str:
    """One agent's trace rows (the last ``last``; 0: all) as a table of the :data:`SHOWN` columns."""
    rows = trace if last == 0 else trace.tail(last)
    lines = ["| " + " | ".join(SHOWN.values()) + " |", "|" + "---|" * len(SHOWN)]
    for row in rows.itertuples(index=False):
        crash = f"{row.crash_with} {row.crash_side}".strip() if row.crashed else ""
        cells = {
            "step": str(row.step),
            "time_s": f"{row.time_s:g}",
            "action": str(row.action),
            "lane": str(row.lane),
            "speed": f"{row.speed:.1f}",
            "target_speed": "" if math.isnan(row.target_speed) else f"{row.target_speed:.1f}",
            "front": str(row.front),
            "front_gap": "" if math.isnan(row.front_gap) else f"{row.front_gap:.1f}",
            "front_closing": "" if math.isnan(row.front_closing) else f"{row.front_closing:+.1f}",
            "front_ttc": "" if math.isnan(row.front_ttc) else f"{row.front_ttc:.1f}",
            "left": side_gaps(row.left_front_gap, row.left_rear_gap),
            "right": side_gaps(row.right_front_gap, row.right_rear_gap),
            "reward": f"{row.reward:.3f}",
            "crash": crash,
        }
        lines.append("| " + " | ".join(cells[c] for c in SHOWN) + " |")
    return "\n".join(lines)


def outcome_line(replay: Replay) -> str:
    """``episode 4 of evaluation seed 999 (env seed ...): agent_0 crashed into traffic ahead at step 11, ...``."""
    parts = []
    for r in replay.records:
        if r.crashed:
            what = "crashed at spawn" if r.spawn_crash else f"crashed into {r.crash_with} {r.crash_side}"
            parts.append(f"{r.agent} {what} at step {r.length} (score {r.score:.2f})")
        else:
            parts.append(f"{r.agent} drove {r.length} steps uncrashed (score {r.score:.2f})")
    return f"episode {replay.episode} of evaluation seed {replay.eval_seed} (env seed {replay.env_seed}): " + (
        "; ".join(parts)
    )


def build_parser() -> ArgumentParser:
    parser = ArgumentParser(prog="python -m ind_sb3.replay", description=__doc__)
    parser.add_argument("run_dir", nargs="?", help="a run folder written by python -m ind_sb3.run")
    parser.add_argument("--baseline", help="replay a baseline instead: " + ", ".join(BASELINES))
    parser.add_argument("--config", help="with --baseline: the experiment YAML (default: the built-in default)")
    parser.add_argument("--seed", type=int, help="evaluation seed (default: the run's seed, as evaluate's)")
    which = parser.add_mutually_exclusive_group()
    which.add_argument("--episode", type=int, help="the episode index to replay (eval.csv's episode)")
    which.add_argument("--crash", type=int, default=1, help="replay the K-th episode with a crash (1: the first)")
    which.add_argument(
        "--all", action="store_true", help="replay the first --within episodes and sort all their crashes by kind"
    )
    parser.add_argument("--agent", help="only that agent's crashes, and only its decisions printed (e.g. agent_0)")
    parser.add_argument(
        "--within", type=int, default=DEFAULT_EVAL_EPISODES, help="episodes searched for the crash (--all: replayed)"
    )
    parser.add_argument("--last", type=int, default=10, help="decisions printed per agent (0: all)")
    parser.add_argument("--video", action="store_true", help="also write replay.mp4 of the episode")
    parser.add_argument("--out", help="with --baseline: the folder whose replay/ gets the files")
    parser.add_argument("--force", action="store_true", help="replace an earlier replay of the same episode")
    return parser


def _check_options(args: argparse.Namespace) -> None:
    """The one-line refusals of the command line's combinations."""
    check_evaluation_counts(None, args.seed)
    if args.last < 0:
        raise ConfigError(f"--last must be an integer >= 0 (0: every decision), got {args.last}")
    if (args.run_dir is None) == (args.baseline is None):
        raise ConfigError("give a run folder, or --baseline NAME (" + ", ".join(BASELINES) + ")")
    if args.all and (args.video or args.agent):
        raise ConfigError("--all sorts the crashes of every agent in many episodes: without --video or --agent")
    if args.video:
        require("video")
    if args.all and args.within < 1:
        raise ConfigError(f"--within must be an integer >= 1, got {args.within}")


@dataclasses.dataclass
class _Replayed:
    """What is replayed: a fresh policy for each pass, on the experiment of the run folder or the baseline."""

    exp: ExperimentConfig
    folder: Path
    seed: int
    make_policy: Callable[[], Policy]
    algos: dict[str, str] | None


def _replayed(args: argparse.Namespace) -> _Replayed:
    if args.baseline is not None:
        exp = baseline_experiment(args.config, args.baseline)
        seed = exp.seed if args.seed is None else args.seed
        policy = functools.partial(BASELINES[args.baseline], seed)
        return _Replayed(exp, baseline_folder(exp, args.baseline, args.out), seed, policy, None)
    exp, loaded = load_run(args.run_dir)
    assert isinstance(loaded, ModelPolicy)
    algos = {f"agent_{i}": algo for i, algo in enumerate(exp.algo)}
    seed = exp.seed if args.seed is None else args.seed
    return _Replayed(exp, Path(args.run_dir), seed, functools.partial(ModelPolicy, loaded.models, loaded.name), algos)


@command()
def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    _check_options(args)
    what = _replayed(args)
    probe = what.make_policy()
    driver = probe.name if getattr(probe, "drives_itself", False) else None
    env = build_env(what.exp.env_id, what.exp.env, render_mode="rgb_array" if args.video else None)
    if args.all:
        return _replay_all(what.make_policy, env, what.folder, what.seed, args.within, what.algos, driver, args.force)
    if args.episode is not None:
        _check_new(_replay_dir(what.folder, what.seed, args.episode), args.force)
    replay = replay_evaluation(
        what.make_policy,
        env,
        what.seed,
        episode=args.episode,
        crash=args.crash,
        agent=args.agent,
        within=args.within,
        algos=what.algos,
        driver=driver,
    )
    out = _replay_dir(what.folder, what.seed, replay.episode)
    if args.episode is None:  # the episode the search found: known only now
        _check_new(out, args.force)
    if args.video:
        film_replay(what.make_policy, env, replay, out / "replay.mp4", what.algos, driver)
    env.close()
    _write_and_print(replay, out, args)
    return 0


def _write_and_print(replay: Replay, out: Path, args: argparse.Namespace) -> None:
    """``trace.csv``, the outcome and the decisions of the agents shown."""
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "trace.csv", replay.trace.to_csv(index=False))
    print(outcome_line(replay))
    if args.agent:
        shown = [args.agent]
    elif args.episode is None:
        shown = replay.crashed_agents()
    else:
        shown = [r.agent for r in replay.records]
    for agent in shown:
        rows = replay.trace[replay.trace["agent"] == agent]
        print(
            f"\n{agent} ({len(rows)} decisions" + (f", the last {args.last}" if 0 < args.last < len(rows) else "") + ")"
        )
        print(replay_markdown(rows, args.last))
    print(f"\nwrote: {out / 'trace.csv'}" + (f", {out / 'replay.mp4'}" if args.video else ""))


def _replay_all(
    make_policy: Callable[[], Policy],
    env: HighwayMultiAgentEnv,
    folder: Path,
    seed: int,
    episodes: int,
    algos: dict[str, str] | None,
    driver: str | None,
    force: bool,
) -> int:
    """``--all``: trace ``episodes`` episodes of evaluation seed ``seed`` and print their crashes by kind."""
    out = RunPaths(folder).replay(f"seed{seed}__all{episodes}")
    check_new_files(out, ("trace.csv", "crashes.csv"), "a replay of these episodes", force)
    trace = StepTrace(driver)
    result = evaluate_policy(make_policy(), env, evaluation_seeds(seed, episodes), algos, observer=trace)
    env.close()
    frame = trace.frame()
    crashes = crash_kinds(frame)
    table = crash_kind_table(crashes, list(env.possible_agents))
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "trace.csv", frame.to_csv(index=False))
    atomic_write_text(out / "crashes.csv", crashes.to_csv(index=False))
    spawn = sum(r.spawn_crash for r in result.records)
    print(
        f"{episodes} episodes of evaluation seed {seed}: {len(crashes)} crashes after the first step in "
        f"{len(result.records)} agent-episodes ({spawn} spawn crashes not counted), by the decision crashed on:\n"
    )
    print("| kind | " + " | ".join(table.columns) + " | what |")
    print("|---|" + "---:|" * len(table.columns) + "---|")
    for kind, row in table.iterrows():
        print(f"| {kind} | " + " | ".join(str(int(n)) for n in row) + f" | {CRASH_KINDS[str(kind)]} |")
    if frame["shielded"].any():
        changes = frame["action"].isin(["LANE_LEFT", "LANE_RIGHT"]).sum()
        print(
            f"\nlane_change_shield refused {int(frame['shielded'].sum())} of the {int(changes)} lane changes asked for "
            f"({len(frame)} decisions) and drove them as IDLE"
        )
    if frame["braked"].any():
        print(f"\nheadway_shield drove {int(frame['braked'].sum())} of the {len(frame)} decisions as SLOWER")
    if frame["stopped"].any():
        print(
            f"\nheadway_shield_stop braked {int(frame['stopped'].sum())} SLOWER decisions to the slower car ahead's "
            "speed, below the lowest target speed"
        )
    print(f"\nwrote: {out / 'trace.csv'}, {out / 'crashes.csv'}")
    return 0


def _replay_dir(folder: Path, seed: int, episode: int) -> Path:
    return RunPaths(folder).replay(f"seed{seed}__episode{episode}")


def _check_new(out: Path, force: bool) -> None:
    check_new_files(out, ("trace.csv", "replay.mp4"), "a replay of this episode", force)


if __name__ == "__main__":
    raise SystemExit(main())
