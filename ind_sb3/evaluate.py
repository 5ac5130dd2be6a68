"""Held-out evaluation of trained runs and of baselines, with per-episode rows and a summary.

``python -m ind_sb3.evaluate RUN_DIR`` evaluates a run folder's saved models; ``--baseline NAME --config YAML``
evaluates a baseline policy on an experiment's env without training.

Evaluation seeds: episode ``e`` of an evaluation with seed ``s`` resets the env with
``EVAL_SEED_BASE + s * EVAL_SEED_STRIDE + e``. Training uses the run seed (below :data:`EVAL_SEED_BASE`, checked by
the config) for its first reset and the env's own RNG afterwards, so evaluation scenes are held out. Runs and
baselines with the same seed are evaluated on the same scenes (paired comparisons); different seeds see different
scenes, so a confidence interval over seeds covers both training and scene sampling.

Results: every evaluation writes ``eval.csv``, ``eval_summary.yaml`` (and with ``--video`` ``eval.mp4``) into a
folder of its own settings, ``<folder>/eval/seed<s>__ep<n>/`` (:func:`ind_sb3.evaluation.runs.evaluation_dir`; the
folder is the run folder, or a baseline's ``--out``), so evaluations with other settings never replace each other;
evaluating with the same settings again is refused unless ``--force`` is given.

Test-time shields: ``--set env.<key>=<value>`` (run folders only; the env's shield keys,
:data:`ind_sb3.envs.scenarios.IND_SB3_ENV_KEYS`) evaluates the run's models behind rules they did not train with,
on the same scenes, into ``seed<s>__ep<n>__<key>-<value>/``.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from ind_sb3.cli import ArgumentParser
from ind_sb3.config import ConfigError
from ind_sb3.evaluation.loop import DEFAULT_EVAL_EPISODES, crash_breakdown, crash_markdown, summary_markdown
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


def main(argv: Sequence[str] | None = None) -> int:
    parser = ArgumentParser(
        prog="python -m ind_sb3.evaluate",
        description=__doc__,
    )
    parser.add_argument("run_dir", nargs="?", help="a run folder written by python -m ind_sb3.run")
    parser.add_argument("--baseline", help="evaluate a baseline instead: " + ", ".join(BASELINES))
    parser.add_argument(
        "--config",
        help="with --baseline: the experiment YAML (default: the built-in default experiment, the same as "
        "python -m ind_sb3.run without --config; experiments/paper.yaml is the paper's setup)",
    )
    parser.add_argument("--episodes", type=int, default=DEFAULT_EVAL_EPISODES, help="evaluation episodes")
    parser.add_argument("--seed", type=int, help="evaluation seed (default: the run's seed)")
    parser.add_argument(
        "--out",
        help="with --baseline: the folder whose eval/seed<s>__ep<n>/ gets the results "
        "(default: runs/<experiment>__<baseline>__eval)",
    )
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="env.KEY=VALUE",
        help="with a run folder: a test-time shield (env.lane_change_shield, env.headway_shield, ...; repeatable)",
    )
    parser.add_argument("--video", action="store_true", help="write eval.mp4 of the first evaluation episode")
    parser.add_argument(
        "--force",
        action="store_true",
        help="replace an earlier evaluation with the same seed and episodes (default: refuse)",
    )
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:
        return int(exc.code or 0)
    try:
        if args.episodes < 1:
            raise ConfigError(f"--episodes must be an integer >= 1, got {args.episodes}")
        if args.seed is not None and args.seed < 0:
            raise ConfigError(f"--seed must be an integer >= 0, got {args.seed}")
        if (args.run_dir is None) == (args.baseline is None):
            raise ConfigError("give a run folder, or --baseline NAME (" + ", ".join(BASELINES) + ")")
        shields = shield_overrides(args.overrides)
        if args.baseline is not None:
            if shields:
                raise ConfigError("--set is for run folders; a baseline's shields are its --config's env keys")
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
            write_evaluation(
                out, result, summary, {"policy": args.baseline, "eval_seed": seed, "episodes": args.episodes}
            )
        else:
            result, summary = evaluate_run_dir(
                args.run_dir, args.episodes, args.seed, video=args.video, overwrite=args.force, shields=shields
            )
            assert result.out_dir is not None
            out = result.out_dir
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(summary_markdown(summary))
    print("\ncrashes by partner and side (README: Semantics, precisely):")
    print(crash_markdown(crash_breakdown(result.frame())))
    print(f"\n{len(result.records)} agent-episodes, {result.env_steps} env steps in {result.wall_time_s:.1f} s")
    print(f"wrote: {out / 'eval.csv'}, {out / 'eval_summary.yaml'}" + (f", {out / 'eval.mp4'}" if args.video else ""))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
