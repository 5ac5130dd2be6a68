"""The run folder: the one place that writes a training run's own files.

Layout (every path is named by :class:`ind_sb3.results.run_paths.RunPaths`)::

    <out>/<experiment>__<algos>__s<seed>__<time>/
        config.yaml        the experiment (loadable with --config), with each agent's SB3 kwargs
        command.txt        the exact command
        versions.yaml      Python, package versions, git commit
        episodes.csv       one row per episode per agent, appended as episodes finish
        evaluations.csv    held-out learning curve: one row per scene per agent per evaluation (--eval-every)
        summary.yaml       budget used, wall time, steps/s
        models/agent_<i>.zip
        logs/agent_<i>/    SB3 logger output (progress.csv, TensorBoard events)
        learning_curve.png
        checkpoints/       written by ind_sb3.learners.checkpoint (the snapshot format's owner)
        eval/, replay/     written by ind_sb3.evaluation.runs and ind_sb3.replay

Every file is replaced through :mod:`ind_sb3.results.atomic` or appended in whole flushed lines.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import io
import os
import platform
import shlex
import signal
import subprocess
import sys
import threading
from collections.abc import Iterable, Iterator, Mapping, Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

import yaml

from ind_sb3.config import ConfigError
from ind_sb3.results.atomic import atomic_path, atomic_write_bytes, atomic_write_text
from ind_sb3.results.metrics import EPISODE_COLUMNS, EVALUATION_COLUMNS, EpisodeRecord
from ind_sb3.results.run_paths import RunPaths, run_folder_name

PACKAGES = (
    "ind_sb3",
    "stable_baselines3",
    "sb3_contrib",
    "highway_env",
    "gymnasium",
    "torch",
    "numpy",
    "pettingzoo",
    "supersuit",
    "optuna",
    "pandas",
)


def package_versions() -> dict[str, str]:
    """Versions of Python and of the packages a result depends on, and the CPU (:func:`cpu_label`): a learner's
    floating-point sums, and so its weights and scores, are bit-identical only on the same kind of CPU."""
    versions = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name.replace("_", "-"))
        except metadata.PackageNotFoundError:
            versions[name] = "not installed"
    versions["cpu"] = cpu_label()
    return versions


def cpu_label() -> str:
    """The CPU's model name and the instruction set torch's kernels use here (e.g. ``AMD EPYC/AVX2``), without the
    characters a board's ``versions`` cell separates with."""
    import torch

    model = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    label = f"{model}/{torch.backends.cpu.get_cpu_capability()}"
    return label.replace(";", " ").replace("=", " ").replace(",", " ")


#: What makes a checkout's code differ from its commit: uncommitted changes elsewhere (the boards a benchmark
#: appends to, the README, study results) leave the commit a row records clean.
CODE_PATHS = ("ind_sb3", "pyproject.toml", "constraints.txt")


def git_commit(root: Path | None = None) -> str:
    """The commit of the ind_sb3 checkout, with ``-dirty`` when its code (:data:`CODE_PATHS`) has uncommitted
    changes, or ``unknown``.

    :param root: the checkout (default: the one this package is imported from)
    """
    root = root or Path(__file__).resolve().parent.parent.parent
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, timeout=10, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no", "--", *CODE_PATHS],
            cwd=root,
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return commit + ("-dirty" if dirty else "")


@contextlib.contextmanager
def held_interrupts(notice: str) -> Iterator[list[int]]:
    """Run a block that must not be cut in half: a Ctrl-C during it is noted (and ``notice`` printed), not raised.

    Yields the list of the signals received; the caller decides what to skip afterwards. Outside the main thread
    (where Python cannot set signal handlers) the block runs unprotected.
    """
    pressed: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield pressed
        return

    def note(signum: int, _frame: Any) -> None:
        if not pressed:
            print(notice, file=sys.stderr, flush=True)
        pressed.append(signum)

    previous = signal.signal(signal.SIGINT, note)
    try:
        yield pressed
    finally:
        signal.signal(signal.SIGINT, previous if previous is not None else signal.default_int_handler)


def _csv_text(rows: Iterable[Mapping[str, Any]], columns: Iterable[str], header: bool) -> str:
    buffer = io.StringIO()
    # extrasaction="ignore": a file keeps the columns it was started with (see RunFolder._columns).
    writer = csv.DictWriter(buffer, fieldnames=list(columns), lineterminator="\n", extrasaction="ignore")
    if header:
        writer.writeheader()
    writer.writerows(rows)
    return buffer.getvalue()


def _whole_rows(path: Path) -> list[dict[str, str]]:
    """The complete rows of a CSV file this module appends to: a torn last line (a kill during the write) is left
    out; a missing file has none."""
    if not path.exists():
        return []
    lines = path.read_text().splitlines(keepends=True)
    if lines and not lines[-1].endswith("\n"):
        lines = lines[:-1]
    return [row for row in csv.DictReader(lines) if None not in row and all(v is not None for v in row.values())]


def _columns(path: Path, current: Sequence[str]) -> Sequence[str]:
    """The columns to write to ``path``: its own header's when it has one of known columns, else ``current``.

    A run folder started before a column existed (``success``) is resumed in its own format, so that its older
    rows are never given a value they did not record.
    """
    if not path.exists() or path.stat().st_size == 0:
        return current
    with open(path, newline="") as handle:
        header = next(csv.reader(handle), [])
    return header if header and set(header) <= set(current) else current


def _append_text(path: Path, text: str) -> None:
    """Append whole lines to a file in one write, flushed to disk."""
    with open(path, "ab") as handle:
        handle.write(text.encode())
        handle.flush()
        os.fsync(handle.fileno())


def _record_from_row(row: Mapping[str, str]) -> EpisodeRecord:
    """An ``episodes.csv`` row back as a record (the inverse of :func:`record_row`, up to rounding); a column that
    files written before its field existed lack (``success``) takes the field's default."""
    values: dict[str, Any] = {}
    for field in dataclasses.fields(EpisodeRecord):
        if field.name not in row and field.default is not dataclasses.MISSING:
            continue
        raw = row[field.name]
        kind = str(field.type)
        if kind == "bool":
            values[field.name] = raw == "True"
        elif kind == "int":
            values[field.name] = int(raw)
        elif kind == "float":
            values[field.name] = float(raw)
        elif kind.startswith("int |"):
            values[field.name] = int(raw) if raw not in ("", "None") else None
        else:
            values[field.name] = raw
    return EpisodeRecord(**values)


def record_row(record: EpisodeRecord) -> dict[str, Any]:
    row = dataclasses.asdict(record)
    return {k: (round(v, 6) if isinstance(v, float) else v) for k, v in row.items()}


def run_command(argv: Sequence[str]) -> list[str]:
    """The command line of ``python -m ind_sb3.run`` with these arguments (this interpreter).

    What a run folder's ``command.txt`` holds: ``run`` records its own arguments, and a benchmark cell the
    arguments of the one ``run`` that trains the same cell alone.
    """
    return [sys.executable, "-m", "ind_sb3.run", *argv]


def finished_summary(run_dir: str | Path) -> dict[str, Any] | None:
    """The ``summary.yaml`` of a run that finished its budget, or None (no summary yet, or an interrupted run's).

    The one test of "this run is done" that ``run --resume`` and the benchmark's cell reuse both apply.
    """
    path = RunPaths(Path(run_dir)).summary
    if not path.exists():
        return None
    summary = yaml.safe_load(path.read_text()) or {}
    return None if summary.get("interrupted", False) else summary


def pack_run_folder(path: str | Path) -> dict[str, bytes]:
    """A run folder's files by their path inside it, without its checkpoints: what a Ray task returns to the driver
    that has no shared filesystem with it (the checkpoints stay on the worker, for a retry there)."""
    root = Path(path)
    checkpoints = RunPaths(root).checkpoints
    return {
        str(file.relative_to(root)): file.read_bytes()
        for file in sorted(root.rglob("*"))
        if file.is_file() and not file.is_relative_to(checkpoints)
    }


def unpack_run_folder(path: str | Path, files: Mapping[str, bytes]) -> Path:
    """Write the files of :func:`pack_run_folder` into the run folder ``path``, each atomically; return ``path``."""
    root = Path(path)
    for name, data in files.items():
        target = root / name
        target.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(target, data)
    return root


class RunFolder:
    """Creates a new run folder (never reusing one) and writes every file in it.

    :param out: parent folder
    :param name: folder name stem; a suffix is added when a folder of that name already exists
    """

    def __init__(self, out: str | Path, name: str) -> None:
        out = Path(out)
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ConfigError(f"cannot create output folder {str(out)!r}: {exc.strerror or exc}") from None
        if not os.access(out, os.W_OK | os.X_OK):
            raise ConfigError(f"output folder {str(out)!r} is not writable; give a writable --out")
        for attempt in range(1000):
            path = out / (name if attempt == 0 else f"{name}-{attempt}")
            try:
                path.mkdir()
            except FileExistsError:
                continue
            except OSError as exc:
                raise ConfigError(f"cannot create run folder in {str(out)!r}: {exc.strerror or exc}") from None
            break
        else:
            raise ConfigError(f"too many run folders named {name!r} in {str(out)!r}")
        self.path = path
        self.paths = RunPaths(path)
        """Every path inside the folder."""
        self.paths.models.mkdir()
        self.paths.logs.mkdir()
        self._episodes_header = True
        self.save_interrupted = False
        """True when a Ctrl-C arrived during :meth:`write_results`: models and summary written, curve skipped."""

    @classmethod
    def create(cls, path: str | Path) -> RunFolder:
        """A new run folder at exactly ``path`` (its parent is created; ``path`` itself must not exist)."""
        path = Path(path)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.mkdir()
        except OSError as exc:
            raise ConfigError(f"cannot create run folder {str(path)!r}: {exc.strerror or exc}") from None
        folder = cls.reopen(path)
        return folder

    @classmethod
    def reopen(cls, path: str | Path) -> RunFolder:
        """An existing run folder, to continue writing it (``--resume``); never creates one."""
        folder = cls.__new__(cls)
        folder.path = Path(path)
        folder.paths = RunPaths(folder.path)
        folder.paths.models.mkdir(exist_ok=True)
        folder.paths.logs.mkdir(exist_ok=True)
        folder._episodes_header = not folder.episodes_csv.exists() or folder.episodes_csv.stat().st_size == 0
        folder.save_interrupted = False
        return folder

    def keep_episodes_before(self, episodes: int) -> list[EpisodeRecord]:
        """Cut ``episodes.csv`` back to the whole rows of shared episodes ``0 .. episodes-1``; return them.

        A resumed run continues from a checkpoint taken after ``episodes`` shared episodes: the rows written
        after it (and a torn last line from a kill) are dropped, so every episode ends up exactly once per agent.
        """
        kept = [r for r in map(_record_from_row, _whole_rows(self.episodes_csv)) if r.episode < episodes]
        columns = _columns(self.episodes_csv, EPISODE_COLUMNS)
        atomic_write_text(self.episodes_csv, _csv_text((record_row(r) for r in kept), columns, header=True))
        self._episodes_header = False
        return kept

    def keep_evaluations_upto(self, train_episodes: int) -> list[int]:
        """Cut ``evaluations.csv`` back to the held-out evaluations made after at most ``train_episodes``
        shared episodes; return their ``train_episodes``, ascending.

        A resumed run continues from a checkpoint taken after ``train_episodes`` shared episodes; an evaluation at
        that boundary was written before the checkpoint and is kept, later ones (and a torn last line) are dropped.
        """
        if not self.evaluations_csv.exists():
            return []
        kept = [row for row in _whole_rows(self.evaluations_csv) if int(row["train_episodes"]) <= train_episodes]
        columns = _columns(self.evaluations_csv, EVALUATION_COLUMNS)
        atomic_write_text(self.evaluations_csv, _csv_text(kept, columns, header=True))
        return sorted({int(row["train_episodes"]) for row in kept})

    @staticmethod
    def stem(experiment: str, algos: list[str], seed: int) -> str:
        """A new run's folder name, stamped with the current time
        (:func:`~ind_sb3.results.run_paths.run_folder_name`)."""
        return run_folder_name(experiment, algos, seed)

    def log_dir(self, agent: str) -> Path:
        return self.paths.log_dir(agent)

    def model_path(self, agent: str) -> Path:
        return self.paths.model(agent)

    @property
    def episodes_csv(self) -> Path:
        return self.paths.episodes

    @property
    def evaluations_csv(self) -> Path:
        return self.paths.evaluations

    def write_start(self, config: Mapping[str, Any], command: Sequence[str]) -> None:
        """Record the run's config, the command that reruns it (``command.txt``) and the versions it ran with.

        :param command: the full command line, e.g. :func:`run_command` of the run's arguments
        """
        atomic_write_text(self.paths.config, yaml.safe_dump(dict(config), sort_keys=False))
        atomic_write_text(self.paths.command, shlex.join(command) + "\n")
        versions = {**package_versions(), "git_commit": git_commit()}
        atomic_write_text(self.paths.versions, yaml.safe_dump(versions, sort_keys=False))

    def append_episodes(self, records: Iterable[EpisodeRecord]) -> None:
        """Append finished episodes; each call is one write of whole lines, flushed to disk."""
        columns = _columns(self.episodes_csv, EPISODE_COLUMNS)
        text = _csv_text((record_row(r) for r in records), columns, header=self._episodes_header)
        self._episodes_header = False
        _append_text(self.episodes_csv, text)

    def append_evaluations(self, train_episodes: int, records: Iterable[EpisodeRecord]) -> None:
        """Append one held-out evaluation (one row per scene per agent) in one write of whole lines, flushed.

        :param train_episodes: shared training episodes done when the policies were evaluated
        :param records: the evaluation's records (``episode`` is the scene's index)
        """
        header = not self.evaluations_csv.exists() or self.evaluations_csv.stat().st_size == 0
        rows = ({"train_episodes": int(train_episodes), **record_row(r)} for r in records)
        columns = _columns(self.evaluations_csv, EVALUATION_COLUMNS)
        _append_text(self.evaluations_csv, _csv_text(rows, columns, header=header))

    def save_model(self, agent: str, model: Any) -> Path:
        """Save an SB3 model atomically (a temporary file, then a rename)."""
        path = self.model_path(agent)
        with atomic_path(path, suffix=".zip") as tmp:  # SB3 adds .zip to a path without it
            model.save(tmp)
        return path

    def write_summary(self, summary: Mapping[str, Any]) -> None:
        atomic_write_text(self.paths.summary, yaml.safe_dump(dict(summary), sort_keys=False))

    def write_results(
        self, result: Any, wall_time_s: float, title: str, summary: Mapping[str, Any] | None = None
    ) -> list[Path]:
        """Write what a finished (or interrupted) training leaves: models, ``summary.yaml``, the learning curve.

        A Ctrl-C during the models and the summary waits until they are written; the curve (the slow part) is then
        skipped, and a Ctrl-C while it is drawn skips it too (:attr:`save_interrupted` says so), so a second Ctrl-C
        after the one that stopped training never leaves a half-written run folder.

        :param result: an :class:`ind_sb3.learners.coordinator.TrainResult`; agents that share one model object
            (parameter sharing) get one file, ``models/shared.zip``
        :param wall_time_s: training wall time
        :param title: learning-curve title
        :param summary: extra ``summary.yaml`` entries
        :return: the model files and the curve, as written
        """
        models = result.models
        shared = len(models) > 1 and len({id(m) for m in models.values()}) == 1
        named = {"shared": next(iter(models.values()))} if shared else dict(models)
        progress = result.progress
        with held_interrupts("Ctrl-C: finishing the models and summary.yaml first, then stopping") as pressed:
            written = [self.save_model(name, model) for name, model in named.items()]
            self.write_summary(
                {
                    **(summary or {}),
                    "interrupted": result.interrupted,
                    "episodes": progress.episodes,
                    "env_steps": progress.env_steps,
                    "agent_timesteps": {name: int(model.num_timesteps) for name, model in named.items()},
                    "wall_time_s": round(wall_time_s, 2),
                    "steps_per_s": round(progress.env_steps / wall_time_s, 2) if wall_time_s > 0 else 0.0,
                }
            )
        if not result.records:
            return written
        curve = self.paths.learning_curve
        if pressed:
            self.save_interrupted = True
        else:
            try:
                # pandas and matplotlib (learning_curve's) are slow imports: inside the try, a Ctrl-C during them
                # skips the curve like one during the plot; and only a run that draws a curve pays for them.
                import pandas as pd  # slow, see above

                from ind_sb3.results import learning_curve  # slow, see above

                with atomic_path(curve, suffix=".png") as tmp:  # matplotlib picks the format by the extension
                    learning_curve.plot_learning_curve(
                        pd.DataFrame([dataclasses.asdict(r) for r in result.records]), tmp, title
                    )
                return [*written, curve]
            except KeyboardInterrupt:  # the temporary file is removed by atomic_path
                self.save_interrupted = True
        print(
            f"Ctrl-C: models and summary.yaml saved, learning curve skipped (episodes.csv has its data): {self.path}",
            file=sys.stderr,
        )
        return written
