"""The evaluation loop: a policy on held-out scenes, per-agent episode records and their summary.

Evaluation seeds (:func:`ind_sb3.config.evaluation_seeds`): episode ``e`` of an evaluation with seed ``s`` resets
the env with ``EVAL_SEED_BASE + s * EVAL_SEED_STRIDE + e``. Training uses the run seed (below
:data:`~ind_sb3.config.EVAL_SEED_BASE`, checked by the config) for its first reset and the env's own RNG
afterwards, so evaluation scenes are held out. Runs and baselines with the same seed are evaluated on the same scenes
(paired comparisons); different seeds see different scenes, so a confidence interval over seeds covers both training
and scene sampling.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol

import pandas as pd

from ind_sb3.envs.multi_agent import HighwayMultiAgentEnv
from ind_sb3.evaluation.policies import Policy
from ind_sb3.evaluation.video import _FrameRecorder, _write_video
from ind_sb3.results.metrics import METRIC_INFO, METRICS, EpisodeRecord, EpisodeTracker

DEFAULT_EVAL_EPISODES = 100


@dataclasses.dataclass
class EvalResult:
    records: list[EpisodeRecord]
    wall_time_s: float
    env_steps: int
    out_dir: Path | None = None
    """Where the evaluation's files were written, if they were."""

    def frame(self) -> pd.DataFrame:
        return pd.DataFrame([dataclasses.asdict(r) for r in self.records])


class StepObserver(Protocol):
    """Watches an evaluation step by step (:func:`evaluate_policy`'s ``observer``; a replay's trace is one)."""

    def episode_start(self, env: HighwayMultiAgentEnv, episode: int, seed: int) -> None:
        """After the env's reset and the policy's: shared episode ``episode`` starts with env seed ``seed``."""

    def before_step(self, env: HighwayMultiAgentEnv, actions: Mapping[str, Any]) -> None:
        """The policy chose ``actions`` (one per driving agent); the env has not stepped yet."""

    def after_step(
        self,
        env: HighwayMultiAgentEnv,
        rewards: Mapping[str, float],
        infos: Mapping[str, Mapping[str, Any]],
    ) -> None:
        """The env stepped: each agent's reward and info of the step."""


def evaluate_policy(
    policy: Policy,
    env: HighwayMultiAgentEnv,
    seeds: Sequence[int],
    algos: Mapping[str, str] | None = None,
    video_path: str | Path | None = None,
    progress: Callable[[int], None] | None = None,
    *,
    first_episode: int = 0,
    observer: StepObserver | None = None,
) -> EvalResult:
    """Run one episode per seed with ``policy`` and record every agent's episode.

    Calls over consecutive slices of one seed list with the same policy object (``first_episode`` the slice's
    start) give the records of one call over the whole list.

    :param policy: the policy of every agent
    :param env: the env (built with ``render_mode="rgb_array"`` when a video is wanted)
    :param seeds: one env seed per episode
    :param algos: agent -> name for the records (default: the policy's name)
    :param video_path: MP4 of the first episode, every controlled vehicle in its own panel
    :param progress: called with the number of finished episodes
    :param first_episode: the ``episode`` index of the first seed's records
    :param observer: told of every reset and step
    """
    algos = dict(algos or dict.fromkeys(env.possible_agents, policy.name))
    tracker = EpisodeTracker(env.possible_agents, algos, first_episode=first_episode)
    records: list[EpisodeRecord] = []
    recorder = None
    steps = 0
    start = time.perf_counter()
    for n, seed in enumerate(seeds):
        obs, _ = env.reset(seed=int(seed))
        tracker.reset(seed=int(seed))
        policy.reset(env)
        if observer is not None:
            observer.episode_start(env, tracker.episode, int(seed))
        if video_path is not None and n == 0:
            recorder = _FrameRecorder(env)
            env.render()
            env.core.set_record_video_wrapper(recorder)
            recorder._capture_frame()
        while env.agents:
            actions = policy.act(env, obs)
            if observer is not None:
                observer.before_step(env, actions)
            obs, rewards, terminations, truncations, infos = env.step(actions)
            steps += 1
            tracker.step(rewards, terminations, truncations, infos)
            if observer is not None:
                observer.after_step(env, rewards, infos)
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


def crash_breakdown(records: pd.DataFrame) -> dict[str, dict[str, int]]:
    """Crashes by partner and side, per agent: ``{"agent ahead": {"agent_0": 3, ...}, ...}``, spawn crashes apart.

    The keys are ``"<crash_with> <crash_side>"`` (:class:`~ind_sb3.results.metrics.EpisodeRecord`) in
    descending count, every agent listed (0 where it had none); ``"spawn"`` counts the crashes in an episode's first
    step, which no policy chose. Records of files written before the fields existed have no partner: ``"unknown"``.
    """
    crashed = records[records["crashed"].astype(bool)] if not records.empty else records
    if crashed.empty:
        return {}
    agents = sorted(records["agent"].unique())
    spawn = crashed["spawn_crash"].astype(bool)
    with_ = crashed.get("crash_with", pd.Series("", index=crashed.index)).fillna("").astype(str)
    side = crashed.get("crash_side", pd.Series("", index=crashed.index)).fillna("").astype(str)
    kind = (with_ + " " + side).str.strip().replace("", "unknown").where(~spawn, "spawn")
    counts = pd.crosstab(kind, crashed["agent"]).reindex(columns=agents, fill_value=0)
    order = counts.sum(axis=1).sort_values(ascending=False, kind="stable").index
    return {str(k): {a: int(counts.at[k, a]) for a in agents} for k in order}


def crash_markdown(breakdown: Mapping[str, Mapping[str, int]]) -> str:
    """:func:`crash_breakdown` as a table: one row per kind of crash, one column per agent, then the total."""
    if not breakdown:
        return "no crash"
    agents = list(next(iter(breakdown.values())))
    lines = ["| crash | " + " | ".join(agents) + " | all |", "|" + "---|" * (len(agents) + 2)]
    for kind, counts in breakdown.items():
        lines.append(f"| {kind} | " + " | ".join(str(counts[a]) for a in agents) + f" | {sum(counts.values())} |")
    return "\n".join(lines)


def summary_markdown(summary: Mapping[str, Mapping[str, Any]]) -> str:
    header = "| agent | algo | " + " | ".join(METRICS) + " |"
    lines = [header, "|" + "---|" * (len(METRICS) + 2)]
    for agent, values in summary.items():
        cells = [f"{values[m]:.{METRIC_INFO[m].decimals}f}" for m in METRICS]
        lines.append(f"| {agent} | {values.get('algo', '')} | " + " | ".join(cells) + " |")
    return "\n".join(lines)
