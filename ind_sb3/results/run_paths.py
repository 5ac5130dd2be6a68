"""Every path inside a run folder, and the run folder's name: the one place that spells them.

A run folder (``runs/<experiment>__<algos>__s<seed>__<time>/``)::

    config.yaml, command.txt, versions.yaml   written at the start (RunFolder.write_start)
    episodes.csv, evaluations.csv             appended as training goes
    summary.yaml, learning_curve.png          written at the end
    models/<agent>.zip                        the SB3 models (models/shared.zip: parameter sharing)
    logs/<agent>/                             SB3's logger output
    checkpoints/run.yaml                      what a resume must match (ind_sb3.learners.checkpoint)
    checkpoints/latest                        the name of the newest complete checkpoint
    checkpoints/episode_<000120>/             one checkpoint: manifest.yaml, state.pkl, models/, replay/
    eval/seed<s>__ep<n>[...]/                 one evaluation setting (ind_sb3.evaluation.runs.evaluation_dir)
    replay/seed<s>__episode<e>/, replay/seed<s>__all<n>/   replays (python -m ind_sb3.replay)

:class:`RunPaths` only names paths, it creates nothing: readers of a run folder (evaluation, replay, resume,
the benchmark) use it as well as its writer, :class:`ind_sb3.results.run_folder.RunFolder`.
"""

from __future__ import annotations

import dataclasses
import datetime
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

CHECKPOINTS = "checkpoints"
_CHECKPOINT_PREFIX = "episode_"


def timestamp() -> str:
    """The current local time as a run folder's name ends: ``YYYYmmdd-HHMMSS``."""
    return datetime.datetime.now().strftime("%Y%m%d-%H%M%S")


def run_folder_name(experiment: str, method: str | Sequence[str], seed: int, tag: str | None = None) -> str:
    """A run folder's name: ``<experiment>__<method>__s<seed>__<tag>``.

    :param experiment: the experiment's name (or what the runs are grouped by, e.g. a board's)
    :param method: the method's name, or each agent's algorithm (one name when they are all the same, else joined
        with ``-``)
    :param seed: the run seed
    :param tag: what tells runs of the same cell apart: the start time (:func:`timestamp`, the default) or a
        cell's identity hash
    """
    if not isinstance(method, str):
        method = method[0] if len(set(method)) == 1 else "-".join(method)
    return f"{experiment}__{method}__s{seed}__{tag if tag is not None else timestamp()}"


def evaluation_setting(seed: int, episodes: int, shields: Mapping[str, Any] | None = None, suffix: str = "") -> str:
    """The name of one evaluation setting's folder under ``eval/``: ``seed<s>__ep<n>``, then ``__<key>-<value>``
    per test-time shield override (sorted by key), then ``suffix`` (e.g. a cross-play evaluation's partners)."""
    extra = "".join(f"__{key}-{str(value).lower()}" for key, value in sorted((shields or {}).items()))
    return f"seed{seed}__ep{episodes}{extra}{suffix}"


@dataclasses.dataclass(frozen=True)
class CheckpointPaths:
    """The files of one checkpoint folder (``checkpoints/episode_<n>/``)."""

    root: Path

    @property
    def manifest(self) -> Path:
        """Episodes, env steps and each model's timesteps, for people."""
        return self.root / "manifest.yaml"

    @property
    def state(self) -> Path:
        """The coordinator's pickled snapshot; its presence marks a complete checkpoint."""
        return self.root / "state.pkl"

    @property
    def models(self) -> Path:
        return self.root / "models"

    def model(self, agent: str) -> Path:
        return self.models / f"{agent}.zip"

    @property
    def replay_buffers(self) -> Path:
        return self.root / "replay"

    def replay_buffer(self, agent: str) -> Path:
        """An off-policy model's replay buffer (SB3's ``save_replay_buffer``)."""
        return self.replay_buffers / f"{agent}.pkl"


@dataclasses.dataclass(frozen=True)
class RunPaths:
    """The paths inside one run folder (see the module's layout).

    :param root: the run folder
    """

    root: Path

    def __post_init__(self) -> None:
        object.__setattr__(self, "root", Path(self.root))

    @property
    def config(self) -> Path:
        return self.root / "config.yaml"

    @property
    def command(self) -> Path:
        return self.root / "command.txt"

    @property
    def versions(self) -> Path:
        return self.root / "versions.yaml"

    @property
    def episodes(self) -> Path:
        return self.root / "episodes.csv"

    @property
    def evaluations(self) -> Path:
        return self.root / "evaluations.csv"

    @property
    def summary(self) -> Path:
        return self.root / "summary.yaml"

    @property
    def learning_curve(self) -> Path:
        return self.root / "learning_curve.png"

    @property
    def models(self) -> Path:
        return self.root / "models"

    def model(self, name: str) -> Path:
        """A saved model: ``models/<agent>.zip``, or ``models/shared.zip`` for a parameter-sharing run."""
        return self.models / f"{name}.zip"

    @property
    def logs(self) -> Path:
        return self.root / "logs"

    def log_dir(self, agent: str) -> Path:
        return self.logs / agent

    @property
    def checkpoints(self) -> Path:
        return self.root / CHECKPOINTS

    @property
    def run_record(self) -> Path:
        """``checkpoints/run.yaml``: the resume hash, budget and curve settings written at the run's start."""
        return self.checkpoints / "run.yaml"

    @property
    def latest_checkpoint(self) -> Path:
        """``checkpoints/latest``: the name of the newest complete checkpoint."""
        return self.checkpoints / "latest"

    def checkpoint(self, episodes: int) -> CheckpointPaths:
        """The checkpoint taken after ``episodes`` shared episodes: ``checkpoints/episode_<episodes:06d>/``."""
        return CheckpointPaths(self.checkpoints / f"{_CHECKPOINT_PREFIX}{episodes:06d}")

    def checkpoint_folders(self) -> list[Path]:
        """The folders under ``checkpoints/`` named like a checkpoint, complete or not, oldest first."""
        return sorted(self.checkpoints.glob(f"{_CHECKPOINT_PREFIX}*"))

    @staticmethod
    def is_checkpoint_name(name: str) -> bool:
        return name.startswith(_CHECKPOINT_PREFIX)

    def evaluation(self, setting: str) -> Path:
        """One evaluation setting's folder, ``eval/<setting>/`` (the setting's name: :func:`evaluation_setting`)."""
        return self.root / "eval" / setting

    def evaluation_csv(self, seed: int, episodes: int) -> Path:
        """The ``eval.csv`` of the evaluation a board row reports (its evaluation seed and episodes, no
        overrides)."""
        return self.evaluation(evaluation_setting(seed, episodes)) / "eval.csv"

    def replay(self, name: str) -> Path:
        """One replay's folder, ``replay/<name>/`` (``seed<s>__episode<e>`` or ``seed<s>__all<n>``)."""
        return self.root / "replay" / name


#: The paths inside a run folder relative to it (``INSIDE.config`` is ``config.yaml``): for readers that find a run
#: folder by a board row's ``run_dir`` (:func:`ind_sb3.results.run_files.run_file`).
INSIDE = RunPaths(Path())
