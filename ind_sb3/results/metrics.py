"""Per-agent episode statistics, shared by training (the coordinator) and evaluation, and the metrics made of them.

:data:`METRIC_INFO` is the one list of evaluation metrics: evaluation summaries (:mod:`ind_sb3.evaluate`), benchmark
rows, tuning reports, leaderboard columns, rankings and their plots all take their names, directions, units and
formats from it. Adding a metric is an entry here (with the :class:`EpisodeRecord` field it averages, if it is
not a column of its own) and a schema migration (:mod:`ind_sb3.results.schema`) for the boards written before it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any, Final


@dataclasses.dataclass(frozen=True)
class Metric:
    """One evaluation metric: a per-agent, per-episode value averaged over episodes (and agents for the joint)."""

    name: str
    """Column name in evaluation summaries and leaderboards."""
    unit: str
    """What its value measures, for plot axes."""
    higher_is_better: bool = True
    """Ranking direction."""
    record_field: str | None = None
    """The :class:`EpisodeRecord` field it is the mean of (a bool field makes a rate); ``None``: the field of its
    own name, or a value :func:`ind_sb3.evaluation.loop.summarize_episodes` computes (``avg_reward``)."""
    decimals: int = 2
    """Decimals in evaluation tables."""


#: The per-agent and joint evaluation metrics, in report order.
METRIC_INFO: Final[dict[str, Metric]] = {
    m.name: m
    for m in (
        Metric("score", "joint return per episode"),
        Metric("avg_reward", "reward per step", decimals=3),
        Metric("length", "steps"),
        Metric("crash_rate", "fraction of episodes", higher_is_better=False, record_field="crashed", decimals=3),
        Metric(
            "spawn_crash_rate", "fraction of episodes", higher_is_better=False, record_field="spawn_crash", decimals=3
        ),
        Metric("success_rate", "fraction of episodes", record_field="success", decimals=3),
        Metric("mean_speed", "m/s"),
        Metric("distance", "m"),
        Metric("right_lane_share", "fraction of steps", decimals=3),
    )
}

#: The metric names, in report order: evaluation summaries, leaderboard rows and leaderboard rankings use these.
METRICS: Final[tuple[str, ...]] = tuple(METRIC_INFO)


@dataclasses.dataclass
class EpisodeRecord:
    """One agent's episode: one row of ``episodes.csv`` / ``eval.csv``."""

    episode: int
    """Index of the shared episode (0-based)."""
    agent: str
    algo: str
    score: float
    """Sum of the agent's rewards over its episode (the paper's score)."""
    length: int
    """Decision steps the agent drove before it was done."""
    crashed: bool
    spawn_crash: bool
    """Crashed in the first step: at high density an unavoidable spawn collision."""
    truncated: bool
    """Still driving at the time limit."""
    mean_speed: float
    """Mean speed [m/s] over the agent's steps."""
    distance: float
    """Distance travelled [m]."""
    right_lane_share: float
    """Share of the agent's steps that ended in the rightmost lane."""
    seed: int | None = None
    """The env seed of this episode when it was reset with one (evaluation), else None."""
    success: bool = False
    """The scenario's success (``info["success"]`` on the agent's last step), e.g. on highway uncrashed at the
    time limit. Last, with a default, so that the files of run folders written before it still read back."""
    crash_with: str = ""
    """What the agent crashed into: ``agent`` (another controlled vehicle), ``traffic`` or ``object``; empty
    without a crash (:func:`ind_sb3.envs.multi_agent.crash_partner`). After ``success``, with a default, for the
    same reason."""
    crash_side: str = ""
    """Where the crash partner was: ``ahead`` (the agent drove into its back), ``behind`` (it drove into the
    agent) or ``beside``; empty without a crash."""

    @property
    def avg_reward(self) -> float:
        """Mean reward per step."""
        return self.score / self.length if self.length else 0.0


EPISODE_COLUMNS = tuple(f.name for f in dataclasses.fields(EpisodeRecord))

#: The columns of a run folder's ``evaluations.csv`` (held-out learning curves): the shared training episodes done
#: when the policies were evaluated, then the evaluation episode's record (``episode`` is the scene's index).
EVALUATION_COLUMNS = ("train_episodes", *EPISODE_COLUMNS)


class EpisodeTracker:
    """Accumulates one shared episode's per-agent statistics from the env's step outputs."""

    def __init__(self, agents: list[str], algos: Mapping[str, str], first_episode: int = 0) -> None:
        """:param first_episode: index of the shared episode the first :meth:`reset` starts (a resumed run
        continues its count)"""
        self.agents = list(agents)
        self.algos = dict(algos)
        self.episode = first_episode - 1
        self.seed: int | None = None
        self._started = False
        self._done: dict[str, EpisodeRecord] = {}

    def reset(self, seed: int | None = None) -> None:
        """Start the next shared episode (the first call starts ``first_episode``)."""
        self._started = True
        self.episode += 1
        self.seed = seed
        self._score = dict.fromkeys(self.agents, 0.0)
        self._length = dict.fromkeys(self.agents, 0)
        self._speed = dict.fromkeys(self.agents, 0.0)
        self._right = dict.fromkeys(self.agents, 0)
        self._done = {}

    def step(
        self,
        rewards: Mapping[str, float],
        terminations: Mapping[str, bool],
        truncations: Mapping[str, bool],
        infos: Mapping[str, Mapping[str, Any]],
    ) -> list[EpisodeRecord]:
        """Add one env step; return the records of the agents whose episode ended in it."""
        if not self._started:
            raise RuntimeError("EpisodeTracker.step before reset: reset() starts each shared episode")
        finished = []
        for agent, reward in rewards.items():
            info = infos[agent]
            self._score[agent] += float(reward)
            self._length[agent] += 1
            self._speed[agent] += float(info["speed"])
            self._right[agent] += int(bool(info["right_lane"]))
            if terminations[agent] or truncations[agent]:
                length = self._length[agent]
                record = EpisodeRecord(
                    episode=self.episode,
                    agent=agent,
                    algo=self.algos[agent],
                    score=self._score[agent],
                    length=length,
                    crashed=bool(info["crashed"]),
                    spawn_crash=bool(info["spawn_crash"]),
                    truncated=bool(truncations[agent]) and not bool(terminations[agent]),
                    mean_speed=self._speed[agent] / length,
                    distance=float(info["distance"]),
                    right_lane_share=self._right[agent] / length,
                    seed=self.seed,
                    success=bool(info.get("success", False)),
                    crash_with=str(info.get("crash_with", "")),
                    crash_side=str(info.get("crash_side", "")),
                )
                self._done[agent] = record
                finished.append(record)
        return finished

    @property
    def records(self) -> list[EpisodeRecord]:
        """The records of the agents done so far in this episode, in agent order."""
        return [self._done[a] for a in self.agents if a in self._done]
