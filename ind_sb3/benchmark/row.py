"""A cell's leaderboard rows: its learners trained (or resumed, or reused) into their run folder and evaluated, or a
baseline evaluated; made in a worker process, or in a Ray task that works in a scratch folder of its own and returns
the run folder to the driver. The driver appends the rows (:mod:`ind_sb3.benchmark.runner`).
"""

from __future__ import annotations

import datetime
import hashlib
import os
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

import torch

from ind_sb3.benchmark.cells import (
    RULES_OFF_SUFFIX,
    Cell,
    cell_algo_name,
    cell_experiment,
    cell_hash,
    cell_identity,
    parse_method,
    rules_off,
)
from ind_sb3.config import ConfigError, ExperimentConfig
from ind_sb3.envs.multi_agent import max_episode_steps
from ind_sb3.evaluation.heldout import CurveSettings, default_eval_every
from ind_sb3.evaluation.runs import evaluate_baseline, evaluate_run_dir, evaluation_dir, write_evaluation
from ind_sb3.learners.coordinator import TrainResult
from ind_sb3.learners.training import check_resumable, train_into
from ind_sb3.results.metrics import METRICS
from ind_sb3.results.run_folder import (
    RunFolder,
    finished_summary,
    git_commit,
    pack_run_folder,
    package_versions,
    run_command,
)
from ind_sb3.results.run_paths import RunPaths, run_folder_name, timestamp


def versions_cell() -> str:
    """A board row's ``versions`` cell: Python, the packages and the CPU, ``name=version`` joined with ``;``."""
    return ";".join(f"{k}={v}" for k, v in package_versions().items())


def _now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


def _metric_cells(summary: dict[str, Any]) -> dict[str, float]:
    joint = summary["joint"]
    return {k: round(float(joint[k]), 6) for k in (*METRICS, "score_std")}


def cell_rows(cell: Cell, out: str) -> list[dict[str, Any]]:
    """Every leaderboard row of one cell: its own (:func:`cell_row`), and for learners that trained and
    were evaluated behind rules, the same models evaluated with the rules switched off on the same scenes
    (algo ``<name>-rules-off``, ``rules`` empty: the learned part alone, ranked with the baselines without rules).

    Runs in a worker process (or a Ray task); the driver appends the rows.
    """
    row = cell_row(cell, out)
    kind, _ = parse_method(cell.method)
    if kind == "baseline" or not row["rules"]:
        return [row]
    exp = cell_experiment(cell)
    start = time.perf_counter()
    _, summary = evaluate_run_dir(
        row["run_dir"], episodes=cell.eval_episodes, seed=cell.seed, overwrite=True, shields=rules_off(exp.env)
    )
    off = {
        **row,
        **_metric_cells(summary),
        "algo": row["algo"] + RULES_OFF_SUFFIX,
        "rules": "",
        "wall_time_s": round(time.perf_counter() - start, 2),
        "finished_at": _now(),
    }
    return [row, off]


def cell_row(cell: Cell, out: str) -> dict[str, Any]:
    """One cell's own leaderboard row: a learner trained (or resumed, or reused when finished) into its run folder
    under ``out`` and evaluated there, or a baseline evaluated into its folder.

    Runs in a worker process (or a Ray task); the driver appends the row.
    """
    torch.set_num_threads(1)  # one core per worker: the networks are small, the workers many
    start = time.perf_counter()
    exp = cell_experiment(cell)
    kind, _ = parse_method(cell.method)
    algo_name = cell_algo_name(cell, exp)
    train_episodes = train_steps = 0
    steps_per_s: float | None = None
    earlier_wall = 0.0  # training time spent by earlier (killed) attempts at this cell
    if kind == "baseline":
        folder = RunFolder(Path(out) / exp.name, RunFolder.stem(exp.name, [algo_name], cell.seed))
        result, summary = evaluate_baseline(cell.method, exp, episodes=cell.eval_episodes, seed=cell.seed)
        write_evaluation(
            evaluation_dir(folder.path, cell.seed, cell.eval_episodes),
            result,
            summary,
            {"policy": cell.method, "eval_seed": cell.seed, "episodes": cell.eval_episodes},
        )
    else:
        train_start = time.perf_counter()
        folder, progress, train_time = _train_cell(cell, exp, kind, Path(out), algo_name)
        earlier_wall = train_time - (time.perf_counter() - train_start)
        train_episodes, train_steps = progress
        steps_per_s = round(train_steps / train_time, 2) if train_time > 0 else None
        # The cell is not finished until its row is on the board, so its evaluation may replace an earlier one.
        result, summary = evaluate_run_dir(folder.path, episodes=cell.eval_episodes, seed=cell.seed, overwrite=True)
    return {
        **cell_identity(cell, exp),
        "train_episodes": train_episodes,
        "train_env_steps": train_steps,
        **_metric_cells(summary),
        "wall_time_s": round(time.perf_counter() - start + max(earlier_wall, 0.0), 2),
        "steps_per_s": steps_per_s,
        "versions": versions_cell(),
        "git_commit": git_commit(),
        "run_dir": str(folder.path),
        "finished_at": _now(),
    }


def cell_run_dir(cell: Cell, exp: ExperimentConfig, out: Path, algo_name: str) -> Path:
    """A learner cell's run folder: one fixed path per cell, so that a rerun finds (and resumes) it."""
    return out / exp.name / run_folder_name(exp.name, algo_name, cell.seed, cell_hash(cell, exp))


def _train_cell(
    cell: Cell, exp: ExperimentConfig, kind: str, out: Path, algo_name: str
) -> tuple[RunFolder, tuple[int, int], float]:
    """Train a learner cell into its run folder: resume it if a killed run left it unfinished, reuse it if it is
    finished (a kill during the evaluation), else start it. Returns the folder, (episodes, env steps) trained
    and the training wall time.
    """
    path = cell_run_dir(cell, exp, out, algo_name)
    resume = False
    if path.exists():
        summary = finished_summary(path)
        if summary is not None and any(RunPaths(path).models.glob("*.zip")):
            return RunFolder.reopen(path), (int(summary["episodes"]), int(summary["env_steps"])), summary["wall_time_s"]
        try:
            check_resumable(path)
            resume = True
        except ConfigError:  # not resumable (say, edited by hand): keep it, train in a fresh folder beside it
            path = path.with_name(path.name + "__" + timestamp())
    folder = RunFolder.reopen(path) if resume else RunFolder.create(path)
    start = time.perf_counter()
    trained = _train_into(folder, exp, kind, cell, resume=resume)
    wall = trained.progress.wall_time_before + time.perf_counter() - start
    return folder, (trained.progress.episodes, trained.progress.env_steps), wall


def _train_into(folder: RunFolder, exp: ExperimentConfig, kind: str, cell: Cell, resume: bool = False) -> TrainResult:
    """Train a learner into its run folder exactly as the ``python -m ind_sb3.run`` command it records."""
    shared = kind == "shared"
    eval_every = cell.eval_every
    if eval_every is None:
        eval_every = default_eval_every(exp.episodes, exp.timesteps, max_episode_steps(exp.env))
    budget = ["--episodes", str(exp.episodes)] if exp.episodes is not None else ["--timesteps", str(exp.timesteps)]
    argv = ["--config", cell.config_path, "--algo", exp.algo[0] if shared else ",".join(exp.algo)]
    argv += ["--seed", str(exp.seed), *budget, *(["--shared"] if shared else [])]
    argv += ["--eval-every", str(eval_every), "--curve-episodes", str(cell.curve_episodes)]
    # The one `python -m ind_sb3.run` that trains this cell alone, recorded as the folder's command.txt.
    result, _ = train_into(
        folder,
        exp,
        run_command(argv),
        shared=shared,
        resume=resume,
        curve=CurveSettings(eval_every, cell.curve_episodes),
    )
    return result


# ---- a cell as a Ray task -------------------------------------------------------------------------------------

CELL_TASK_PID = "task.pid"


def ray_scratch_root(out: str | Path) -> Path:
    """The folder of this machine where the Ray cell tasks of a benchmark writing to ``out`` run and keep their
    checkpoints: ``<temporary directory>/ind_sb3-ray-<uid>/<hash of the resolved out path>``.

    Per user and per driver output folder: a retry of a cell on the same node finds its folder again, while two
    benchmarks with different ``--out`` (or two users) never share one.
    """
    digest = hashlib.sha256(str(Path(out).resolve()).encode()).hexdigest()[:16]
    return Path(tempfile.gettempdir()) / f"ind_sb3-ray-{os.getuid()}" / digest


def ray_scratch_dir(cell: Cell, out: str | Path) -> Path:
    """The scratch folder of one cell under :func:`ray_scratch_root`; a task running the cell writes its process
    id into ``CELL_TASK_PID`` there."""
    identity = hashlib.sha256(f"{cell!r}{cell.config_text}".encode()).hexdigest()[:12]
    return ray_scratch_root(out) / run_folder_name(cell.experiment, cell.method, cell.seed, identity)


def _cell_task(job: tuple[Cell, str, bool]) -> tuple[list[dict[str, Any]], str | None, dict[str, bytes]]:
    """One cell as a Ray task: its rows (:func:`cell_rows`), and (unless the run folders are on a shared
    filesystem) the run folder's path relative to ``out`` and its files, which the driver writes.

    The cell runs in its folder of :func:`ray_scratch_dir` (without a shared filesystem, so that a retry on the
    same node resumes a learner from its checkpoint; the checkpoints stay there), and the task writes its process
    id into that folder's ``CELL_TASK_PID`` while it runs, so that whoever started the benchmark can find the
    processes of its own cells.
    """
    cell, out, shared_fs = job
    work = ray_scratch_dir(cell, out)
    work.mkdir(parents=True, exist_ok=True)
    (work / CELL_TASK_PID).write_text(f"{os.getpid()}\n")
    if shared_fs:
        rows = cell_rows(cell, out)
        shutil.rmtree(work, ignore_errors=True)
        return rows, None, {}
    rows = cell_rows(cell, str(work))
    folder = Path(rows[0]["run_dir"])
    files = pack_run_folder(folder)
    relative = str(folder.relative_to(work))
    shutil.rmtree(work, ignore_errors=True)
    return rows, relative, files
