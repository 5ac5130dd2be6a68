"""Held-out evaluation of trained runs and of baselines, with per-episode rows and a summary.

``python -m ind_sb3.evaluate RUN_DIR`` evaluates a run folder's saved models; ``--baseline NAME --config YAML``
evaluates a baseline policy on an experiment's env without training.

Examples::

    python -m ind_sb3.evaluate runs/default__dqn__s0__20261215-101500                # 100 held-out episodes
    python -m ind_sb3.evaluate runs/default__dqn__s0__20261215-101500 --episodes 10 --video   # and eval.mp4
    python -m ind_sb3.evaluate RUN_DIR --set env.headway_shield=3       # the same models behind a rule
    python -m ind_sb3.evaluate --baseline idm --config experiments/paper.yaml --seed 0   # IDM/MOBIL
    python -m ind_sb3.evaluate RUN_DIR --partners RUN_DIR2          # each agent beside another run's agents
    python -m ind_sb3.evaluate RUN_DIR --partners idm --agents agent_0   # agent_0 among IDM/MOBIL vehicles

Evaluation seeds: episode ``e`` of an evaluation with seed ``s`` resets the env with env seed
1,000,000 + 10,000 s + e. Training uses the run seed (below 1,000,000, checked by
the config) for its first reset and the env's own RNG afterwards, so evaluation scenes are held out. Runs and
baselines with the same seed are evaluated on the same scenes (paired comparisons); different seeds see different
scenes, so a confidence interval over seeds covers both training and scene sampling.

Results: every evaluation writes ``eval.csv`` (one row per episode per agent), ``eval_summary.yaml`` (and with
``--video`` ``eval.mp4``) into a folder of its own settings, ``<folder>/eval/seed<s>__ep<n>/`` (the folder is the
run folder, or a baseline's ``--out``), so evaluations with other settings never replace each other; evaluating
with the same settings again is refused unless ``--force`` is given.

Test-time rules: ``--set env.<key>=<value>`` (run folders only; the env's rule keys ``lane_change_shield``,
``lane_change_shield_merges``, ``headway_shield``, ``headway_shield_anticipate``, ``headway_shield_stop``)
evaluates the run's models behind rules they did not train with,
on the same scenes, into ``seed<s>__ep<n>__<key>-<value>/``.

Partners (cross-play, mixed autonomy): ``--partners SPEC`` evaluates each of the run's agents in turn (``--agents``
chooses which) in its own slot, the other slots driven by SPEC: a run folder (its agent of each slot),
``RUN_DIR2:agent_1`` (that agent), or a baseline (``idm``, ``idle``, ``slower``, ``random``); one token for every
other slot or a comma list with one per other slot in slot order. Partners must observe and act as the run's
agents do (one line says what differs). Results go to ``seed<s>__ep<n>__partners-<...>/``, with the partners in
its ``eval_summary.yaml``; nothing is written into a partner's folder (:mod:`ind_sb3.evaluation.partners`).
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ind_sb3.cli import ArgumentParser, check_evaluation_counts, command
from ind_sb3.config import ConfigError
from ind_sb3.evaluation.loop import (
    DEFAULT_EVAL_EPISODES,
    EvalResult,
    crash_breakdown,
    crash_markdown,
    summary_markdown,
)
from ind_sb3.evaluation.partners import evaluate_with_partners, partners_markdown
from ind_sb3.evaluation.policies import BASELINES
from ind_sb3.evaluation.runs import (
    baseline_experiment,
    baseline_folder,
    check_new_evaluation,
    evaluate_baseline,
    evaluate_run_dir,
    evaluation_dir,
    shield_overrides,
    write_evaluation,
)
from ind_sb3.extras import require


def build_parser() -> ArgumentParser:
    parser = ArgumentParser(
        prog="python -m ind_sb3.evaluate",
        description=__doc__,
    )
    parser.add_argument(
        "run_dir",
        nargs="?",
        metavar="RUN_DIR",
        help="a run folder written by python -m ind_sb3.run (runs/<experiment>__<algos>__s<seed>__<time>/)",
    )
    parser.add_argument(
        "--baseline", metavar="NAME", help="evaluate a baseline policy instead: " + ", ".join(BASELINES)
    )
    parser.add_argument(
        "--config",
        metavar="YAML",
        help="with --baseline: the experiment YAML (default: the built-in default experiment, the same as "
        "python -m ind_sb3.run without --config; experiments/paper.yaml is the paper's setup)",
    )
    parser.add_argument("--episodes", type=int, default=DEFAULT_EVAL_EPISODES, metavar="N", help="evaluation episodes")
    parser.add_argument(
        "--seed",
        type=int,
        metavar="S",
        help="evaluation seed: which held-out scenes (default: the run's seed; the same seed gives the same scenes)",
    )
    parser.add_argument(
        "--out",
        metavar="DIR",
        help="with --baseline: the folder whose eval/seed<s>__ep<n>/ gets the results "
        "(default: runs/<experiment>__<baseline>__eval)",
    )
    _add_run_folder_options(parser)
    parser.add_argument("--video", action="store_true", help="write eval.mp4 of the first evaluation episode")
    parser.add_argument(
        "--force",
        action="store_true",
        help="replace an earlier evaluation with the same seed and episodes (default: refuse)",
    )
    return parser


def _add_run_folder_options(parser: argparse.ArgumentParser) -> None:
    """What only a run folder's evaluation takes: rules at test time, partners."""
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="env.KEY=VALUE",
        help="with a run folder: a rule at test time, e.g. env.lane_change_shield=true or env.headway_shield=3 "
        "(repeatable)",
    )
    parser.add_argument(
        "--partners",
        metavar="SPEC",
        help="with a run folder: who drives the other slots while each evaluated agent drives its own: a run "
        "folder, RUN_DIR2:agent_K or a baseline (" + ", ".join(BASELINES) + "); one for all other slots, or a "
        "comma list with one per other slot in slot order",
    )
    parser.add_argument(
        "--agents",
        nargs="+",
        metavar="AGENT",
        help="with --partners: the run's agents evaluated, each in turn (default: every one), e.g. agent_0",
    )


@command()
def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    check_evaluation_counts(args.episodes, args.seed)
    if (args.run_dir is None) == (args.baseline is None):
        raise ConfigError("give a run folder, or --baseline NAME (" + ", ".join(BASELINES) + ")")
    shields = shield_overrides(args.overrides)
    if args.video:
        require("video")
    if args.agents and args.partners is None:
        raise ConfigError("--agents chooses the evaluated agents of a --partners evaluation; give --partners")
    if args.baseline is not None:
        result, summary, out = _baseline(args, shields)
    elif args.partners is not None:
        return _with_partners(args, shields)
    else:
        result, summary = evaluate_run_dir(
            args.run_dir, args.episodes, args.seed, video=args.video, overwrite=args.force, shields=shields
        )
        assert result.out_dir is not None
        out = result.out_dir
    print(summary_markdown(summary))
    print("\ncrashes by partner and side (README: Semantics, precisely):")
    print(crash_markdown(crash_breakdown(result.frame())))
    print(f"\n{len(result.records)} agent-episodes, {result.env_steps} env steps in {result.wall_time_s:.1f} s")
    _print_written(out, args.video)
    return 0


def _baseline(args: argparse.Namespace, shields: Mapping[str, Any]) -> tuple[EvalResult, dict[str, Any], Path]:
    """``--baseline NAME``: the baseline on its experiment, into ``<out>/eval/seed<s>__ep<n>/``."""
    if shields:
        raise ConfigError("--set is for run folders; a baseline's shields are its --config's env keys")
    if args.partners is not None:
        raise ConfigError("--partners is for run folders: a baseline drives every slot itself")
    exp = baseline_experiment(args.config, args.baseline)
    seed = exp.seed if args.seed is None else args.seed
    out = evaluation_dir(baseline_folder(exp, args.baseline, args.out), seed, args.episodes)
    check_new_evaluation(out, args.force)
    result, summary = evaluate_baseline(
        args.baseline,
        exp,
        args.episodes,
        args.seed,
        video_path=out / "eval.mp4" if args.video else None,
    )
    write_evaluation(out, result, summary, {"policy": args.baseline, "eval_seed": seed, "episodes": args.episodes})
    return result, summary, out


def _with_partners(args: argparse.Namespace, shields: Mapping[str, Any]) -> int:
    """``--partners SPEC``: each evaluated agent of the run beside the partners, the tables printed."""
    frame, document, out = evaluate_with_partners(
        args.run_dir,
        args.partners,
        args.agents,
        args.episodes,
        args.seed,
        shields=shields,
        overwrite=args.force,
        video=args.video,
    )
    print(partners_markdown(document))
    print("\ncrashes by partner and side, all passes (README: Semantics, precisely):")
    print(crash_markdown(crash_breakdown(frame)))
    print(f"\n{len(frame)} agent-episodes in {len(document['passes'])} passes")
    _print_written(out, args.video)
    return 0


def _print_written(out: Path, video: bool) -> None:
    print(f"wrote: {out / 'eval.csv'}, {out / 'eval_summary.yaml'}" + (f", {out / 'eval.mp4'}" if video else ""))


if __name__ == "__main__":
    raise SystemExit(main())
