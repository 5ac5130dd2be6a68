"""Held-out evaluation of trained runs and of baselines, with per-episode rows and a summary.

``python -m ind_sb3.evaluate RUN_DIR`` evaluates a run folder's saved models; ``--baseline NAME --config YAML``
evaluates a baseline policy on an experiment's env without training.

Evaluation seeds: episode ``e`` of an evaluation with seed ``s`` resets the env with
``EVAL_SEED_BASE + s * EVAL_SEED_STRIDE + e``. Training uses the run seed (below :data:`EVAL_SEED_BASE`, checked by
the config) for its first reset and the env's own RNG afterwards, so evaluation scenes are held out. Runs and
baselines with the same seed are evaluated on the same scenes (paired comparisons); different seeds see different
scenes, so a confidence interval over seeds covers both training and scene sampling.

Results: every evaluation writes ``eval.csv``, ``eval_summary.yaml`` (and with ``--video`` ``eval.mp4``) into a
folder of its own settings, ``<folder>/eval/seed<s>__ep<n>/`` (:func:`evaluation_dir`; the folder is the run
folder, or a baseline's ``--out``), so evaluations with other settings never replace each other; evaluating with
the same settings again is refused unless ``--force`` is given.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import pandas as pd
import yaml
from gymnasium import spaces

from ind_sb3.cli import ArgumentParser
from ind_sb3.config import DEFAULT_EXPERIMENT, TRAINING_SEED_LIMIT, ConfigError, ExperimentConfig, closest
from ind_sb3.envs.multi_agent import HighwayMultiAgentEnv
from ind_sb3.experiment import build_experiment, load_experiment
from ind_sb3.learners.algorithms import ALGORITHMS, learner_method
from ind_sb3.results.metrics import METRIC_INFO, METRICS, EpisodeRecord, EpisodeTracker
from ind_sb3.results.run_folder import atomic_write_text, record_row

EVAL_SEED_BASE = TRAINING_SEED_LIMIT
EVAL_SEED_STRIDE = 10_000
DEFAULT_EVAL_EPISODES = 100


def evaluation_seeds(seed: int, episodes: int) -> list[int]:
    """The env seeds of an evaluation: a fixed block per evaluation seed, disjoint from training seeds."""
    if episodes > EVAL_SEED_STRIDE:
        raise ConfigError(f"at most {EVAL_SEED_STRIDE} evaluation episodes per seed, got {episodes}")
    start = EVAL_SEED_BASE + seed * EVAL_SEED_STRIDE
    return list(range(start, start + episodes))


# --------------------------------------------------------------------------------------------------------------
# Policies
# --------------------------------------------------------------------------------------------------------------


class Policy(Protocol):
    """Chooses every driving agent's action; ``reset`` is called after each env reset."""

    name: str

    def reset(self, env: HighwayMultiAgentEnv) -> None: ...

    def act(self, env: HighwayMultiAgentEnv, observations: Mapping[str, np.ndarray]) -> dict[str, int]: ...


class ModelPolicy:
    """Each agent's own SB3 model, acting deterministically (greedy Q for DQN, the policy's mode for PPO).

    :param models: agent -> SB3 model (several agents may share one model: parameter sharing)
    :param name: leaderboard name
    """

    def __init__(self, models: Mapping[str, Any], name: str) -> None:
        self.models = dict(models)
        self.name = name

    def reset(self, env: HighwayMultiAgentEnv) -> None:
        pass

    def act(self, env: HighwayMultiAgentEnv, observations: Mapping[str, np.ndarray]) -> dict[str, int]:
        actions = {}
        for agent, obs in observations.items():
            action, _ = self.models[agent].predict(obs[None], deterministic=True)
            actions[agent] = int(np.asarray(action).reshape(-1)[0])
        return actions


class ConstantPolicy:
    """Every agent always takes the same meta-action (IDLE keeps lane and speed, SLOWER brakes)."""

    def __init__(self, action_name: str) -> None:
        self.action_name = action_name
        self.name = action_name.lower()

    def reset(self, env: HighwayMultiAgentEnv) -> None:
        pass

    def act(self, env: HighwayMultiAgentEnv, observations: Mapping[str, np.ndarray]) -> dict[str, int]:
        index = env.core.action_type.agents_action_types[0].actions_indexes[self.action_name]
        return dict.fromkeys(observations, int(index))


class RandomPolicy:
    """Uniformly random discrete actions from a seeded generator."""

    name = "random"

    def __init__(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)

    def reset(self, env: HighwayMultiAgentEnv) -> None:
        pass

    def act(self, env: HighwayMultiAgentEnv, observations: Mapping[str, np.ndarray]) -> dict[str, int]:
        space = env.action_space(env.possible_agents[0])
        assert isinstance(space, spaces.Discrete)
        n_actions = int(space.n)
        return {agent: int(self.rng.integers(n_actions)) for agent in observations}


class IDMPolicy:
    """highway-env's rule-based driver: IDM (longitudinal) + MOBIL (lane changes) drives every controlled vehicle.

    At each reset every controlled vehicle is replaced by the scenario's rule-based vehicle in the same state
    (:meth:`ind_sb3.envs.scenarios.base.Scenario.rule_based_vehicle`; on highway, ``IDMVehicle`` with the top speed of
    the discrete meta-actions, the reward's full speed, as its desired speed); it then drives itself inside the
    simulation and the actions passed to it are ignored.
    """

    name = "idm"

    def reset(self, env: HighwayMultiAgentEnv) -> None:
        env.replace_controlled_vehicles()  # the scenario's rule-based driver

    def act(self, env: HighwayMultiAgentEnv, observations: Mapping[str, np.ndarray]) -> dict[str, int]:
        return dict.fromkeys(observations, env.scenario.idle_action())


BASELINES: dict[str, Callable[[int], Policy]] = {
    "random": RandomPolicy,
    "idle": lambda seed: ConstantPolicy("IDLE"),
    "slower": lambda seed: ConstantPolicy("SLOWER"),
    "idm": lambda seed: IDMPolicy(),
}


# --------------------------------------------------------------------------------------------------------------
# Evaluation
# --------------------------------------------------------------------------------------------------------------


@dataclasses.dataclass
class EvalResult:
    records: list[EpisodeRecord]
    wall_time_s: float
    env_steps: int
    out_dir: Path | None = None
    """Where the evaluation's files were written, if they were."""

    def frame(self) -> pd.DataFrame:
        return pd.DataFrame([dataclasses.asdict(r) for r in self.records])


class _FrameRecorder:
    """Collects a frame of every simulation step, one panel per controlled vehicle stacked vertically.

    Plugged into highway-env's video hook (``set_record_video_wrapper``), so the frames between two decisions are
    captured too and the video is smooth.
    """

    def __init__(self, env: HighwayMultiAgentEnv) -> None:
        self.env = env
        self.frames: list[np.ndarray] = []
        self.frames_per_sec = 15

    # Panel's own vehicle orange, the other controlled vehicles green, crashed ones darker; traffic keeps
    # highway-env's colours (blue, crashed red).
    OWN, OWN_CRASHED, OTHER, OTHER_CRASHED = (255, 140, 0), (160, 60, 0), (50, 200, 0), (20, 90, 0)

    def _capture_frame(self) -> None:
        core = self.env.core
        panels = []
        for vehicle in core.controlled_vehicles:
            for other in core.controlled_vehicles:
                own = other is vehicle
                other.color = (
                    (self.OWN_CRASHED if own else self.OTHER_CRASHED)
                    if other.crashed
                    else (self.OWN if own else self.OTHER)
                )
            core.viewer.observer_vehicle = vehicle
            panels.append(core.render())
        for other in core.controlled_vehicles:
            other.color = None
        core.viewer.observer_vehicle = None
        self.frames.append(np.concatenate(panels, axis=0))


def evaluate_policy(
    policy: Policy,
    env: HighwayMultiAgentEnv,
    seeds: Sequence[int],
    algos: Mapping[str, str] | None = None,
    video_path: str | Path | None = None,
    progress: Callable[[int], None] | None = None,
) -> EvalResult:
    """Run one episode per seed with ``policy`` and record every agent's episode.

    :param policy: the policy of every agent
    :param env: the env (built with ``render_mode="rgb_array"`` when a video is wanted)
    :param seeds: one env seed per episode
    :param algos: agent -> name for the records (default: the policy's name)
    :param video_path: MP4 of the first episode, every controlled vehicle in its own panel
    :param progress: called with the number of finished episodes
    """
    algos = dict(algos or dict.fromkeys(env.possible_agents, policy.name))
    tracker = EpisodeTracker(env.possible_agents, algos)
    tracker.episode = -1
    records: list[EpisodeRecord] = []
    recorder = None
    steps = 0
    start = time.perf_counter()
    for n, seed in enumerate(seeds):
        obs, _ = env.reset(seed=int(seed))
        tracker.reset(seed=int(seed))
        policy.reset(env)
        if video_path is not None and n == 0:
            recorder = _FrameRecorder(env)
            env.render()
            env.core.set_record_video_wrapper(recorder)
            recorder._capture_frame()
        while env.agents:
            actions = policy.act(env, obs)
            obs, rewards, terminations, truncations, infos = env.step(actions)
            steps += 1
            tracker.step(rewards, terminations, truncations, infos)
            if recorder is not None:
                recorder._capture_frame()
        records.extend(tracker.records)
        if recorder is not None:
            env.core._record_video_wrapper = None
            _write_video(recorder.frames, Path(video_path), fps=env.core.config["simulation_frequency"])  # type: ignore[arg-type]
            recorder = None
        if progress is not None:
            progress(n + 1)
    return EvalResult(records=records, wall_time_s=time.perf_counter() - start, env_steps=steps)


def _write_video(frames: list[np.ndarray], path: Path, fps: int) -> None:
    import imageio.v2 as imageio

    path.parent.mkdir(parents=True, exist_ok=True)
    # Even sizes for the H.264 encoder.
    height, width = (frames[0].shape[0] // 2) * 2, (frames[0].shape[1] // 2) * 2
    writer: Any
    with imageio.get_writer(path, fps=fps, codec="libx264", macro_block_size=1) as writer:
        for frame in frames:
            writer.append_data(np.ascontiguousarray(frame[:height, :width]))


def summarize_episodes(records: pd.DataFrame) -> dict[str, dict[str, Any]]:
    """Per agent and joint means of the evaluation metrics.

    The joint score of an episode is the mean of the agents' scores (the paper's score summed the agents' mean
    reward over the episode); ``joint`` averages it over episodes, with ``score_std`` its spread.
    """
    df = records.copy()
    df["avg_reward"] = df["score"] / df["length"].clip(lower=1)
    for metric in METRIC_INFO.values():
        if metric.record_field is not None:
            df[metric.name] = df[metric.record_field].astype(float)
    metrics = list(METRICS)
    summary: dict[str, dict[str, Any]] = {}
    for agent, group in df.groupby("agent", sort=True):
        summary[str(agent)] = {name: float(group[name].mean()) for name in metrics}
        summary[str(agent)]["algo"] = group["algo"].iloc[0]
    per_episode = df.groupby("episode")[metrics].mean()
    joint: dict[str, Any] = {name: float(per_episode[name].mean()) for name in metrics}
    joint["score_std"] = float(per_episode["score"].std(ddof=1)) if len(per_episode) > 1 else 0.0
    joint["episodes"] = len(per_episode)
    summary["joint"] = joint
    return summary


def summary_markdown(summary: Mapping[str, Mapping[str, Any]]) -> str:
    header = "| agent | algo | " + " | ".join(METRICS) + " |"
    lines = [header, "|" + "---|" * (len(METRICS) + 2)]
    for agent, values in summary.items():
        cells = [f"{values[m]:.{METRIC_INFO[m].decimals}f}" for m in METRICS]
        lines.append(f"| {agent} | {values.get('algo', '')} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


# --------------------------------------------------------------------------------------------------------------
# Run folders
# --------------------------------------------------------------------------------------------------------------


def load_run(run_dir: str | Path) -> tuple[ExperimentConfig, Policy]:
    """The experiment and the saved models of a training run folder.

    :raises ConfigError: when the folder is missing or is not an ind_sb3 run folder
    """
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise ConfigError(f"run folder {str(run_dir)!r} does not exist")
    config_path = run_dir / "config.yaml"
    if not config_path.is_file():
        raise ConfigError(
            f"{str(run_dir)!r} is not an ind_sb3 run folder: no config.yaml (expected the folder "
            "written by python -m ind_sb3.run or the benchmark)"
        )
    try:
        data = yaml.safe_load(config_path.read_text())
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        raise ConfigError(f"cannot read {str(config_path)!r} as YAML") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{str(config_path)!r} is not an ind_sb3 experiment config")
    shared = data.pop("shared", None)
    exp = build_experiment({k: v for k, v in data.items() if k != "agents"})
    models: dict[str, Any] = {}
    for i, algo in enumerate(exp.algo):
        agent = f"agent_{i}"
        path = run_dir / "models" / (f"{shared}.zip" if shared else f"{agent}.zip")
        if not path.is_file():
            raise ConfigError(
                f"{str(run_dir)!r} has no saved model {str(path.relative_to(run_dir))!r} (did the training finish?)"
            )
        try:
            models[agent] = ALGORITHMS[algo].sb3_class.load(path, device="cpu")
        except Exception as exc:
            raise ConfigError(f"cannot load {str(path)!r} with SB3 {algo.upper()}: {exc}") from None
    name = ALGORITHMS[exp.algo[0]].shared_method if shared else learner_method(exp.algo)
    return exp, ModelPolicy(models, name)


class EvaluationExistsError(ConfigError):
    """An evaluation with the same settings is already in the folder (and replacing it was not asked for)."""


def evaluation_dir(folder: str | Path, seed: int, episodes: int) -> Path:
    """The folder of one evaluation's files: ``<folder>/eval/seed<s>__ep<n>``, one per evaluation setting.

    :param folder: the run folder (or a baseline's output folder)
    :param seed: the evaluation seed
    :param episodes: the number of evaluation episodes
    """
    return Path(folder) / "eval" / f"seed{seed}__ep{episodes}"


def check_new_evaluation(out_dir: Path, overwrite: bool = False) -> None:
    """Refuse to evaluate into a folder that already holds an evaluation, unless ``overwrite``.

    :raises EvaluationExistsError: naming the folder and ``--force``
    """
    if overwrite:
        return
    existing = [name for name in ("eval.csv", "eval_summary.yaml", "eval.mp4") if (out_dir / name).exists()]
    if existing:
        raise EvaluationExistsError(
            f"{out_dir} already holds an evaluation with these settings ({', '.join(existing)}); "
            "give --force to replace it, or another --seed / --episodes"
        )


def write_evaluation(out_dir: Path, result: EvalResult, summary: Mapping[str, Any], meta: Mapping[str, Any]) -> None:
    """Write ``eval.csv`` (one row per episode per agent) and ``eval_summary.yaml`` into ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    result.out_dir = out_dir
    rows = pd.DataFrame([record_row(r) for r in result.records])
    atomic_write_text(out_dir / "eval.csv", rows.to_csv(index=False))
    atomic_write_text(
        out_dir / "eval_summary.yaml", yaml.safe_dump({**meta, "summary": dict(summary)}, sort_keys=False)
    )


def evaluate_run_dir(
    run_dir: str | Path,
    episodes: int = DEFAULT_EVAL_EPISODES,
    seed: int | None = None,
    video: bool = False,
    fast_observation: bool = True,
    *,
    overwrite: bool = False,
) -> tuple[EvalResult, dict[str, Any]]:
    """Evaluate a run folder's models on held-out seeds; write the results into :func:`evaluation_dir`.

    :param overwrite: replace an earlier evaluation with the same seed and episodes instead of refusing
    :raises EvaluationExistsError: when that evaluation exists and ``overwrite`` is false (before evaluating)
    """
    run_dir = Path(run_dir)
    exp, policy = load_run(run_dir)
    seed = exp.seed if seed is None else seed
    out_dir = evaluation_dir(run_dir, seed, episodes)
    check_new_evaluation(out_dir, overwrite)
    env = HighwayMultiAgentEnv(
        exp.env_id, exp.env, render_mode="rgb_array" if video else None, fast_observation=fast_observation
    )
    algos = dict(zip(env.possible_agents, exp.algo, strict=True))
    result = evaluate_policy(
        policy,
        env,
        evaluation_seeds(seed, episodes),
        algos=algos,
        video_path=out_dir / "eval.mp4" if video else None,
    )
    env.close()
    summary = summarize_episodes(result.frame())
    write_evaluation(
        out_dir,
        result,
        summary,
        {
            "policy": policy.name,
            "eval_seed": seed,
            "episodes": episodes,
            "seeds": f"{evaluation_seeds(seed, 1)[0]}..",
        },
    )
    return result, summary


def check_baseline(name: str, env_id: str) -> None:
    """Refuse an unknown baseline, or one the env id's scenario does not list (say, ``idle`` on racetrack-v0).

    :raises ConfigError: naming the baselines accepted there
    """
    from ind_sb3.envs.scenarios import scenario_class

    if name not in BASELINES:
        raise ConfigError(f"unknown baseline {name!r}{closest(name, BASELINES)}; accepted: " + ", ".join(BASELINES))
    scenario = scenario_class(env_id)
    if name not in scenario.baselines:
        raise ConfigError(
            f"baseline {name!r} does not apply to {env_id} (the {scenario.name} scenario); accepted there: "
            + ", ".join(scenario.baselines)
        )


def evaluate_baseline(
    name: str,
    exp: ExperimentConfig,
    episodes: int = DEFAULT_EVAL_EPISODES,
    seed: int | None = None,
    video_path: str | Path | None = None,
    fast_observation: bool = True,
) -> tuple[EvalResult, dict[str, Any]]:
    """Evaluate a baseline policy (no training) on the experiment's env."""
    check_baseline(name, exp.env_id)
    seed = exp.seed if seed is None else seed
    env = HighwayMultiAgentEnv(
        exp.env_id,
        exp.env,
        render_mode="rgb_array" if video_path else None,
        fast_observation=fast_observation,
    )
    result = evaluate_policy(BASELINES[name](seed), env, evaluation_seeds(seed, episodes), video_path=video_path)
    env.close()
    return result, summarize_episodes(result.frame())


# --------------------------------------------------------------------------------------------------------------
# CLI
# --------------------------------------------------------------------------------------------------------------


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
        if args.baseline is not None:
            # Without --config: the same experiment as python -m ind_sb3.run without --config.
            exp = load_experiment(args.config) if args.config else load_experiment(base=DEFAULT_EXPERIMENT)
            check_baseline(args.baseline, exp.env_id)
            seed = exp.seed if args.seed is None else args.seed
            out = evaluation_dir(args.out or f"runs/{exp.name}__{args.baseline}__eval", seed, args.episodes)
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
                args.run_dir, args.episodes, args.seed, video=args.video, overwrite=args.force
            )
            assert result.out_dir is not None
            out = result.out_dir
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(summary_markdown(summary))
    print(f"\n{len(result.records)} agent-episodes, {result.env_steps} env steps in {result.wall_time_s:.1f} s")
    print(f"wrote: {out / 'eval.csv'}, {out / 'eval_summary.yaml'}" + (f", {out / 'eval.mp4'}" if args.video else ""))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
