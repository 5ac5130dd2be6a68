"""``python -m ind_sb3.zoo``: trained agents of board rows, committed with a model card, ready to evaluate.

Examples::

    python -m ind_sb3.zoo list                                # what the zoo holds
    python -m ind_sb3.zoo evaluate light_traffic/idqn-tuned-fine-obs-ttc-shields-anticipate --episodes 10 --video
    python -m ind_sb3.zoo evaluate light_traffic/idqn-tuned-fine-obs-ttc-shields-anticipate/s6 --partners idm
    python -m ind_sb3.zoo add leaderboards/merge.csv iqrdqn --runs runs/benchmark/merge/merge__iqrdqn__s*
    python -m ind_sb3.crossplay leaderboards/light_traffic.csv idqn-tuned-fine-obs-ttc-shields-anticipate  # zoo runs

``add`` copies the run folders of a board row's seeds into ``zoo/<board>/<algo>/s<seed>/`` (the files an
evaluation needs: ``config.yaml``, ``models/``, ``summary.yaml``, ``versions.yaml``, ``command.txt``, the held-out
curve ``evaluations.csv`` and the row's own evaluation ``eval/seed<s>__ep<n>/``) and writes the row's model card,
``zoo/<board>/<algo>/README.md``, with a frame of one of its evaluation episodes (``frame.png``): what was trained
on which road and behind which rules, the row's IQM over its seeds with intervals, every seed's board numbers, the
hyperparameters, the commands that made each seed, the package versions, and the commands that evaluate,
reproduce and cross-play it. A zoo entry is named ``BOARD/ALGO`` (its lowest seed) or ``BOARD/ALGO/s<seed>``.
A run is taken only if it is the row's run: the same experiment, board name, seed, road and rules, and its own
evaluation of the row's scenes gives the row's score to the board's digits. A zoo folder is a run folder:
``evaluate``, ``replay`` and ``crossplay`` take it as they take any other; ``zoo evaluate NAME`` is ``evaluate`` on
it (its results go to the zoo run's ``eval/``, which git ignores but for the row's own evaluation). From Python,
:func:`load_zoo` gives a zoo run's experiment and one ready SB3 model per agent. Existing zoo entries are kept
unless ``--force``.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import re
import shutil
import sys
import tempfile
import zipfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import yaml

import ind_sb3.evaluate as evaluate_command
from ind_sb3.cli import ArgumentParser, command
from ind_sb3.config import ConfigError, ExperimentConfig, evaluation_seeds
from ind_sb3.envs.rules import IND_SB3_ENV_KEYS, rules_label
from ind_sb3.envs.scenarios import road_hash
from ind_sb3.evaluation.loop import evaluate_policy
from ind_sb3.evaluation.runs import evaluation_dir, evaluation_env, load_run, read_run_config, run_method
from ind_sb3.extras import require
from ind_sb3.results.atomic import atomic_path, atomic_write_bytes, atomic_write_text
from ind_sb3.results.board_io import read_leaderboard
from ind_sb3.results.run_files import run_file, runs_root
from ind_sb3.results.run_paths import INSIDE, RunPaths
from ind_sb3.results.schema import LeaderboardError
from ind_sb3.results.stats import BOOTSTRAP_REPS, aggregate_runs
from ind_sb3.results.zoo_folders import zoo_entries, zoo_seed_runs

__all__ = [
    "ZOO_DIR",
    "ZOO_LIMIT_BYTES",
    "add_to_zoo",
    "load_zoo",
    "main",
    "model_card",
    "parse_name",
    "row_runs",
    "write_cards",
    "zoo_bytes",
    "zoo_run",
    "zoo_runs",
]

#: The zoo of the project: ``zoo/<board>/<algo>/s<seed>/``.
ZOO_DIR = Path(__file__).resolve().parents[1] / "zoo"

#: What a zoo run keeps of its run folder (the rest, training logs and checkpoints, stays behind).
KEPT = tuple(
    str(p) for p in (INSIDE.config, INSIDE.summary, INSIDE.versions, INSIDE.command, INSIDE.evaluations, INSIDE.models)
)


def zoo_runs(board: str, algo: str, zoo: Path = ZOO_DIR) -> dict[int, Path]:
    """Seed -> zoo run folder of a board row (``board`` the board's stem); empty when the zoo has none."""
    return zoo_seed_runs(zoo, board, algo)


def parse_name(name: str) -> tuple[str, str, int | None]:
    """A zoo entry's name, ``BOARD/ALGO`` or ``BOARD/ALGO/s<seed>``, as (board, algo, seed or None).

    :raises ConfigError: for any other form
    """
    parts = name.strip("/").split("/")
    if len(parts) == 3 and parts[2][:1] == "s" and parts[2][1:].isdigit() and all(parts[:2]):
        return parts[0], parts[1], int(parts[2][1:])
    if len(parts) == 2 and all(parts):
        return parts[0], parts[1], None
    raise ConfigError(
        f"zoo name {name!r}: expected BOARD/ALGO or BOARD/ALGO/s<seed>, e.g. merge__ep1000/idqn/s3 "
        "(python -m ind_sb3.zoo list shows the zoo's)"
    )


def zoo_run(name: str, zoo: Path = ZOO_DIR) -> Path:
    """The zoo run folder of a name (:func:`parse_name`; without a seed, the entry's lowest seed).

    :raises ConfigError: when the zoo has no such run, naming what it has
    """
    board, algo, seed = parse_name(name)
    runs = zoo_runs(board, algo, zoo)
    if not runs or (seed is not None and seed not in runs):
        have = ", ".join(f"{b}/{a}" for b, a in _entries(zoo)) or "nothing"
        what = f"{board}/{algo}" + (f" seed {seed}" if seed is not None else "")
        raise ConfigError(f"the zoo has no {what} (it has {have}; python -m ind_sb3.zoo list)")
    return runs[min(runs) if seed is None else seed]


def load_zoo(name: str, zoo: Path = ZOO_DIR) -> tuple[ExperimentConfig, dict[str, Any]]:
    """A zoo run's experiment and its SB3 models, ready to act (agent -> model; ``model.predict(obs)``), e.g.
    ``load_zoo("light_traffic/idqn-tuned-fine-obs-ttc-shields-anticipate/s5")``; without ``/s<seed>`` the entry's
    lowest seed.

    :raises ConfigError: for a malformed name, or when the zoo has no such run, naming what it has
    """
    exp, policy = load_run(zoo_run(name, zoo))
    return exp, dict(getattr(policy, "models", {}))


def _entries(zoo: Path) -> list[tuple[str, str]]:
    return [(board, algo) for board, algo, _ in zoo_entries(zoo)]


def _board_name(run: Path) -> tuple[str, int, str, str, str]:
    """A run folder's (experiment, seed, board name, road hash, rules)."""
    exp, shared = read_run_config(run)
    method = run_method(exp, shared)
    name = f"{method}-{exp.tag}" if exp.tag else method
    return exp.name, exp.seed, name, road_hash(exp.env_id, exp.env), rules_label(exp.env)


def row_runs(
    board: pd.DataFrame, algo: str, runs: Sequence[str] | None = None, minimum: int = 2, zoo: Path | None = None
) -> dict[int, Path]:
    """Seed -> run folder of the board row ``algo``: ``runs`` checked against the rows, else each row's
    ``run_dir`` where it is on this machine, else the zoo's run of that seed; seeds with neither are left out (a
    fresh clone has the zoo's seeds of a row, not the machine's that made the others), with a line on stderr.

    :param minimum: the fewest seeds accepted
    :raises ConfigError: for an algo not on the board, rows of several roads, a ``--runs`` folder that is not one
        of the row's runs, or fewer than ``minimum`` seeds with a folder (naming the missing ones and how to get them)
    """
    rows = board[board["algo"] == algo]
    if rows.empty:
        learners = sorted(set(board.loc[board["train_episodes"] > 0, "algo"]))
        raise ConfigError(f"{algo!r} is not on {board.attrs.get('source')}; its learners: {', '.join(learners)}")
    roads = rows[["experiment", "rules", "road_hash"]].drop_duplicates()
    if len(roads) > 1:
        raise ConfigError(f"{algo!r} has rows of {len(roads)} roads or rules sets on the board; cross-play needs one")
    experiment, rules, road = roads.iloc[0]
    seeds = sorted(int(s) for s in rows["seed"])
    found: dict[int, Path] = {}
    if runs:
        for text in runs:
            folder = Path(text)
            got = _board_name(folder)
            if got[0] != experiment or got[2] != algo or got[1] not in seeds or got[3] != road or got[4] != rules:
                raise ConfigError(
                    f"--runs: {folder} is {got[2]} seed {got[1]} of {got[0]} (road {got[3]}, rules "
                    f"{got[4] or 'none'}), not one of the row's runs ({algo}, seeds {', '.join(map(str, seeds))}, "
                    f"road {road})"
                )
            found[got[1]] = folder
    else:
        root = runs_root(board)
        source = board.attrs.get("source")
        zoo_found = zoo_runs(Path(source).stem, algo, zoo or ZOO_DIR) if source else {}
        for _, row in rows.iterrows():
            config = run_file(row["run_dir"], root, INSIDE.config)
            if config is not None and RunPaths(config.parent).models.is_dir():
                found[int(row["seed"])] = config.parent
            elif int(row["seed"]) in zoo_found:
                found[int(row["seed"])] = zoo_found[int(row["seed"])]
        missing = sorted({s for s in seeds if s not in found})
        if missing:
            where = (
                f"no run folder on this machine for {algo} seed(s) {', '.join(map(str, missing))} (their run_dir "
                "is not here and the zoo has none)"
            )
            if len(found) < minimum:
                raise ConfigError(f"{where}; give --runs RUN_DIR ..., or retrain them with python -m ind_sb3.benchmark")
            print(f"{where}: left out; seeds {', '.join(map(str, sorted(found)))} go on", file=sys.stderr)
    if len(found) < minimum:
        raise ConfigError(f"this needs at least {minimum} seeds of {algo}; found {len(found)}")
    return dict(sorted(found.items()))


def _check_is_the_rows_run(run: Path, row: Mapping[str, Any]) -> None:
    """Refuse a run whose own evaluation of the row's scenes does not give the row's score."""
    summary = evaluation_dir(run, int(row["seed"]), int(row["eval_episodes"])) / "eval_summary.yaml"
    if not summary.is_file():
        raise ConfigError(
            f"{run} has no evaluation of the row's scenes ({summary.relative_to(run)}); not the row's run folder"
        )
    score = float(yaml.safe_load(summary.read_text())["summary"]["joint"]["score"])
    if round(score, 6) != round(float(row["score"]), 6):
        raise ConfigError(
            f"{run} scores {score:.6f} on the row's scenes, the board's row {float(row['score']):.6f}: "
            "not the row's run (another code version or config?)"
        )


#: The most the zoo may hold in git, in bytes (``tests/test_zoo.py`` checks the committed zoo against it).
ZOO_LIMIT_BYTES = 25 * 2**20

#: An evaluation folder of a zoo run that is committed: the row's own (``seed<s>__ep<n>``, no partners).
_OWN_EVALUATION = re.compile(r"seed\d+__ep\d+")


def zoo_bytes(folder: Path) -> int:
    """The bytes of what git holds of a zoo (or of one zoo run): every file but the hidden temporary ones and the
    evaluations beyond the rows' own (``eval/`` is git-ignored but for those, added with ``git add -f``)."""
    total = 0
    for path in folder.rglob("*"):
        parts = path.relative_to(folder).parts
        if not path.is_file() or any(part.startswith(".") for part in parts):
            continue
        if "eval" in parts[:-1]:
            inner = parts[parts.index("eval") + 1 : -1]
            if len(inner) != 1 or not _OWN_EVALUATION.fullmatch(inner[0]):
                continue
        total += path.stat().st_size
    return total


def _stage_run(run: Path, staging: Path, row: Mapping[str, Any]) -> None:
    """Copy what a zoo run keeps of ``run`` into the new folder ``staging``."""
    staging.mkdir(parents=True)
    for name in KEPT:
        source = run / name
        if source.is_dir():
            shutil.copytree(source, staging / name, copy_function=_copy_model)
        elif source.is_file():
            shutil.copy2(source, staging / name)
    own = evaluation_dir(run, int(row["seed"]), int(row["eval_episodes"]))
    shutil.copytree(own, evaluation_dir(staging, int(row["seed"]), int(row["eval_episodes"])))


def _copy_runs(runs: Mapping[Path, tuple[Path, Mapping[str, Any]]], zoo: Path, limit: int) -> None:
    """Copy what zoo runs keep of their run folders (target -> (run, row)) in one step each (:func:`atomic_path`:
    a killed copy leaves hidden temporary folders beside the old targets, never a half zoo run), only if the zoo
    then stays within ``limit`` bytes; otherwise nothing changes.

    :raises ConfigError: if the zoo would hold more than ``limit`` bytes
    """
    with contextlib.ExitStack() as stack:
        staged = {target: stack.enter_context(atomic_path(target, sync_dir=True)) for target in runs}
        for target, staging in staged.items():
            run, row = runs[target]
            _stage_run(run, staging, row)
        before = zoo_bytes(zoo) if zoo.is_dir() else 0
        replaced = sum(zoo_bytes(target) for target in runs if target.is_dir())
        after = before - replaced + sum(zoo_bytes(staging) for staging in staged.values())
        if after > limit:
            raise ConfigError(
                f"the zoo would hold {after / 2**20:.1f} MB, over its {limit / 2**20:g} MB limit (these seeds: "
                f"{(after - before + replaced) / 2**20:.1f} MB); add fewer seeds (--runs) or remove an entry first"
            )


#: The member of an SB3 model zip that holds its optimiser's state.
OPTIMIZER_MEMBER = "policy.optimizer.pth"
#: The member that holds the policy's weights, target networks included.
POLICY_MEMBER = "policy.pth"
#: What ends the name of a target network in an SB3 policy (DQN's ``q_net_target``, QR-DQN's
#: ``quantile_net_target``, SAC's ``critic_target``, TD3's and DDPG's ``actor_target`` and ``critic_target``).
TARGET_SUFFIX = "_target"


def _online_counterpart(key: str, state: Mapping[str, Any]) -> str | None:
    """The online network's entry a target network's entry copies (``q_net_target.x`` -> ``q_net.x``), if any."""
    module, _, rest = key.partition(".")
    if not module.endswith(TARGET_SUFFIX) or not rest:
        return None
    online = f"{module[: -len(TARGET_SUFFIX)]}.{rest}"
    if online in state and state[online].shape == state[key].shape and state[online].dtype == state[key].dtype:
        return online
    return None


def _slim_member(name: str, data: bytes) -> bytes:
    """A model zip's member as the zoo keeps it: the optimiser without its running statistics (Adam's moments, as
    many numbers as the weights) and each target network stored as its online network (one copy of the weights on
    disk); acting reads neither."""
    if name not in (OPTIMIZER_MEMBER, POLICY_MEMBER):
        return data
    import torch  # a model zip's tensors

    state = torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)
    if name == OPTIMIZER_MEMBER:
        state["state"] = {}
    else:
        for key in list(state):
            online = _online_counterpart(key, state)
            if online is not None:
                state[key] = state[online]  # the same tensor: torch.save writes its storage once
    buffer = io.BytesIO()
    torch.save(state, buffer)
    return buffer.getvalue()


def _copy_model(source: str, target: str) -> None:
    """Copy a file; a model zip slimmed by :func:`_slim_member`. The online weights, the optimiser's settings and
    everything else are kept, so the zoo model loads, acts and evaluates as the run's; training it on starts the
    optimiser's moments anew from a target network equal to the online one."""
    if not source.endswith(".zip"):
        shutil.copy2(source, target)
        return
    with zipfile.ZipFile(source) as old, zipfile.ZipFile(target, "w") as new:
        for info in old.infolist():
            new.writestr(info, _slim_member(info.filename, old.read(info)))


def _yaml_block(data: Any) -> str:
    return "```yaml\n" + yaml.safe_dump(data, sort_keys=False).rstrip() + "\n```"


def _seed_table(rows: pd.DataFrame, runs: Mapping[int, Path]) -> list[str]:
    """The board's numbers of each seed in the zoo, as a markdown table."""
    lines = [
        "| seed | score | crash rate | success rate | training episodes | env steps | git commit |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for _, r in rows.sort_values("seed").iterrows():
        if int(r["seed"]) in runs:
            lines.append(
                f"| {int(r['seed'])} | {r['score']:.2f} | {r['crash_rate']:.3f} | {r['success_rate']:.3f} | "
                f"{int(r['train_episodes'])} | {int(r['train_env_steps'])} | `{str(r['git_commit'])[:10]}` |"
            )
    return lines


def _learners_record(config: Mapping[str, Any]) -> dict[str, Any]:
    """What a run's ``config.yaml`` says of its learners: algorithm, hyperparameters, extractor, budget."""
    return {
        "algo": config.get("algo"),
        **({"shared": config["shared"]} if "shared" in config else {}),
        "hyperparams": config.get("hyperparams", {}),
        "extractor": config.get("extractor", {}),
        "episodes": config.get("episodes"),
        "timesteps": config.get("timesteps"),
    }


def _interval_table(board: pd.DataFrame, algos: Sequence[str]) -> list[str]:
    """IQM over each row's seeds with its 95% stratified-bootstrap interval, as on the board pages."""
    lines = [
        "| row | seeds | score | crash rate | success rate |",
        "| --- | --- | --- | --- | --- |",
    ]
    for algo in algos:
        rows = _latest_per_seed(board[board["algo"] == algo])
        if rows.empty:
            continue
        cells = []
        for metric, digits in (("score", 2), ("crash_rate", 3), ("success_rate", 3)):
            s = aggregate_runs(rows[metric].to_numpy(dtype=float), reps=BOOTSTRAP_REPS)
            cells.append(f"{s.iqm:.{digits}f} [{s.iqm_ci_low:.{digits}f}, {s.iqm_ci_high:.{digits}f}]")
        seeds = ", ".join(str(int(seed)) for seed in sorted(rows["seed"]))
        lines.append(f"| `{algo}` | {seeds} | " + " | ".join(cells) + " |")
    return lines


def _latest_per_seed(rows: pd.DataFrame) -> pd.DataFrame:
    """A row's last line of each seed (a seed benchmarked again counts once, as its latest)."""
    return rows.drop_duplicates("seed", keep="last")


def _rules_section(config: Mapping[str, Any], rules: str) -> list[str]:
    """What the road does beside the learned policy: the rule keys it sets, and where they are explained."""
    if not rules:
        return ["No rules: every action is the learned policy's own."]
    env = config.get("env", {})
    keys = {key: env[key] for key in IND_SB3_ENV_KEYS if key in env}
    return [
        f"Behind the rules `{rules}`: the road checks and may replace each action before the simulation steps "
        "(a hybrid of the learned policy and hand-written rules). What each rule reads beyond the agent's own "
        "observation, and what it may do: [rules](../../../docs/rules.md). The keys of this road:",
        "",
        _yaml_block(keys),
        "",
        "The board puts the row beside the trivial baselines behind the same rules and, where it was evaluated, "
        "beside the same models with the rules switched off (`-rules-off`, the table above).",
    ]


def _made_by(runs: Mapping[int, Path]) -> list[str]:
    """Each zoo seed's command (its run folder's ``command.txt``)."""
    lines = ["```bash"]
    for seed, run in sorted(runs.items()):
        command_file = RunPaths(run).command
        text = command_file.read_text().strip() if command_file.is_file() else "(no command.txt)"
        lines.append(f"# seed {seed}\n{text}")
    return [*lines, "```"]


def _use_section(board: Path, algo: str, seed: int) -> list[str]:
    name = f"{board.stem}/{algo}"
    return [
        "```bash",
        f"python -m ind_sb3.zoo evaluate {name}/s{seed} --episodes 10 --video        # watch it drive (eval.mp4)",
        f"python -m ind_sb3.zoo evaluate {name}/s{seed} --partners idm --agents agent_0   # among IDM/MOBIL",
        f"python -m ind_sb3.crossplay leaderboards/{board.name} {algo}            # seeds beside each other",
        f"python -m ind_sb3.reproduce leaderboards/{board.name} {algo} --seed {seed}  # train it again",
        "```",
        "",
        "```python",
        "from ind_sb3.zoo import load_zoo",
        "",
        f'exp, models = load_zoo("{name}/s{seed}")  # models["agent_0"].predict(obs) acts for agent_0',
        "```",
    ]


def model_card(board: Path, algo: str, rows: pd.DataFrame, runs: Mapping[int, Path], full: pd.DataFrame) -> str:
    """The model card of a zoo row: road and rules, the row's intervals, every seed's numbers, hyperparameters,
    the commands that made it, versions, and how to use it. ``full`` is the whole board (the row's
    ``-rules-off`` companion is read from it)."""
    paths = RunPaths(runs[min(runs)])
    config = yaml.safe_load(paths.config.read_text())
    versions = paths.versions.read_text().strip() if paths.versions.is_file() else ""
    row = rows.iloc[0]
    rel = f"zoo/{board.stem}/{algo}"
    frame = [f"![an evaluation frame of seed {min(runs)}: one panel per agent](frame.png)", ""]
    lines = [
        f"# {algo} on the {board.stem} board",
        "",
        f"Trained agents of the board row `{algo}` of `leaderboards/{board.name}` (experiment `{row['experiment']}`, "
        f"env `{config.get('env_id')}`, rules: {row['rules'] or 'none'}, road hash `{row['road_hash']}`, training "
        f"budget {row['train_budget']}). The zoo holds seed(s) {', '.join(map(str, sorted(runs)))}, one folder "
        f"per seed: `{rel}/s<seed>/`, each a run folder (`config.yaml`, `models/`, the held-out curve and the "
        "row's own evaluation).",
        "",
        *(frame if (runs[min(runs)].parent / "frame.png").is_file() else []),
        "## Use",
        "",
        *_use_section(board, algo, min(runs)),
        "",
        "## The row on the board",
        "",
        f"IQM over the row's seeds with 95% stratified-bootstrap intervals ({BOOTSTRAP_REPS} resamples), "
        f"{int(row['eval_episodes'])} held-out episodes per seed, each seed on the scenes of its own evaluation seed:",
        "",
        *_interval_table(full, [algo, f"{algo}-rules-off"]),
        "",
        "The zoo's seeds, as on the board:",
        "",
        *_seed_table(rows, runs),
        "",
        f"The rankings with the baselines beside it: `python -m ind_sb3.leaderboard leaderboards/{board.name}`.",
        "",
        "## Rules",
        "",
        *_rules_section(config, str(row["rules"] or "")),
        "",
        "## Algorithm and hyperparameters",
        "",
        _yaml_block(_learners_record(config)),
        "",
        "## Road",
        "",
        _yaml_block({"env_id": config.get("env_id"), "env": config.get("env", {})}),
        "",
        "## How each seed was made",
        "",
        *_made_by(runs),
        "",
        "## Versions",
        "",
        "```yaml\n" + versions + "\n```",
        "",
    ]
    return "\n".join(lines)


def write_frame(run: Path, target: Path, at: float = 0.4) -> None:
    """A frame of the run's first evaluation episode (on its own evaluation seed's first scene), ``at`` of the way
    through it, one panel per agent, as a PNG."""
    require("video")
    import imageio.v2 as imageio  # the video extra

    exp, policy = load_run(run)
    env, _ = evaluation_env(exp, video=True)
    with tempfile.TemporaryDirectory() as tmp:
        video = Path(tmp) / "eval.mp4"
        algos = dict(zip(env.possible_agents, exp.algo, strict=True))
        evaluate_policy(policy, env, evaluation_seeds(exp.seed, 1), algos=algos, video_path=video)
        env.close()
        frames = [np.asarray(f) for f in imageio.get_reader(video)]  # type: ignore[attr-defined]
    buffer = io.BytesIO()
    imageio.imwrite(buffer, frames[int(at * (len(frames) - 1))], format="png")
    atomic_write_bytes(target, buffer.getvalue())


def add_to_zoo(
    board_path: Path,
    algo: str,
    runs: Sequence[str],
    zoo: Path = ZOO_DIR,
    force: bool = False,
    frame: bool = True,
    limit: int = ZOO_LIMIT_BYTES,
) -> list[Path]:
    """Copy the row's run folders into the zoo and write its model card (and, with ``frame``, an evaluation frame
    of its lowest seed: :func:`write_frame`); returns the zoo runs written.

    :raises ConfigError: for a run that is not the row's, zoo runs that exist (without ``force``), or a zoo that
        would then hold more than ``limit`` bytes (:func:`zoo_bytes`)
    """
    board = read_leaderboard(board_path)
    found = row_runs(board, algo, runs, minimum=1)
    rows = board[board["algo"] == algo]
    for seed, run in found.items():
        _check_is_the_rows_run(run, rows[rows["seed"] == seed].iloc[-1])
    folder = zoo / board_path.stem / algo
    existing = [str(folder / f"s{seed}") for seed in found if (folder / f"s{seed}").exists()]
    if existing and not force:
        raise ConfigError(f"the zoo already holds {', '.join(existing)}; give --force to replace them")
    targets = {folder / f"s{seed}": (run, rows[rows["seed"] == seed].iloc[-1]) for seed, run in found.items()}
    _copy_runs(targets, zoo, limit)
    written = list(targets)
    every = zoo_runs(board_path.stem, algo, zoo)
    if frame:
        write_frame(every[min(every)], folder / "frame.png")
    atomic_write_text(folder / "README.md", model_card(board_path, algo, rows, every, board))
    return written


def write_cards(zoo: Path = ZOO_DIR, leaderboards: Path = Path("leaderboards")) -> list[Path]:
    """Write every zoo entry's model card again from its board (``leaderboards/<board>.csv``), e.g. after more
    seeds of its row landed on the board; returns the cards written.

    :raises ConfigError: for an entry whose board is not there
    """
    written = []
    for board_name, algo in _entries(zoo):
        board_path = leaderboards / f"{board_name}.csv"
        if not board_path.is_file():
            raise ConfigError(f"no board {board_path} for the zoo entry {board_name}/{algo} (--leaderboards DIR)")
        board = read_leaderboard(board_path)
        card = zoo / board_name / algo / "README.md"
        rows = board[board["algo"] == algo]
        atomic_write_text(card, model_card(board_path, algo, rows, zoo_runs(board_name, algo, zoo), board))
        written.append(card)
    return written


def _build_parser() -> ArgumentParser:
    parser = ArgumentParser(prog="python -m ind_sb3.zoo", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    listing = commands.add_parser("list", help="the zoo's rows and seeds")
    listing.add_argument("--zoo", default=str(ZOO_DIR), help="the zoo folder")
    run = commands.add_parser(
        "evaluate",
        help="python -m ind_sb3.evaluate on a zoo run, e.g. zoo evaluate "
        "light_traffic/idqn-tuned-fine-obs-ttc-shields-anticipate --episodes 10 --video",
    )
    run.add_argument("--zoo", default=str(ZOO_DIR), help="the zoo folder (before NAME)")
    run.add_argument("name", metavar="NAME", help="BOARD/ALGO (its lowest seed) or BOARD/ALGO/s<seed>")
    run.add_argument(
        "options",
        nargs=argparse.REMAINDER,
        help="evaluate's options: --episodes N, --seed S, --video, --partners SPEC, --agents ..., --set ..., --force",
    )
    cards = commands.add_parser("cards", help="write every zoo entry's model card again from its board")
    cards.add_argument("--zoo", default=str(ZOO_DIR), help="the zoo folder")
    cards.add_argument("--leaderboards", default="leaderboards", help="the boards' folder (default: leaderboards)")
    add = commands.add_parser("add", help="copy a board row's run folders into the zoo, with its model card")
    add.add_argument("board", metavar="BOARD", help="a leaderboard CSV, e.g. leaderboards/merge.csv")
    add.add_argument("algo", metavar="ALGO", help="a learner row's algo on it, e.g. idqn")
    add.add_argument("--runs", nargs="+", required=True, metavar="RUN_DIR", help="the row's run folders")
    add.add_argument("--zoo", default=str(ZOO_DIR), help="the zoo folder")
    add.add_argument("--force", action="store_true", help="replace zoo runs that exist")
    add.add_argument("--no-frame", action="store_true", help="no evaluation frame (frame.png) on the card")
    return parser


def _list(zoo: Path) -> int:
    entries = _entries(zoo)
    if not entries:
        print(f"the zoo ({zoo}) is empty")
        return 0
    print("| board | algo | seeds | model card |\n|---|---|---|---|")
    for board, algo in entries:
        seeds = ", ".join(map(str, zoo_runs(board, algo, zoo)))
        print(f"| {board} | {algo} | {seeds} | {zoo / board / algo / 'README.md'} |")
    return 0


@command(errors=(ConfigError, LeaderboardError))
def main(argv: Sequence[str] | None = None) -> int:
    args = _build_parser().parse_args(argv)
    zoo = Path(args.zoo)
    if args.command == "evaluate":
        return evaluate_command.main([str(zoo_run(args.name, zoo)), *args.options])
    if args.command == "add":
        written = add_to_zoo(Path(args.board), args.algo, args.runs, zoo, args.force, frame=not args.no_frame)
        print("wrote: " + ", ".join(map(str, written)) + f", {zoo / Path(args.board).stem / args.algo / 'README.md'}")
        return 0
    if args.command == "cards":
        for path in write_cards(zoo, Path(args.leaderboards)):
            print(f"wrote: {path}")
        return 0
    return _list(zoo)


if __name__ == "__main__":
    raise SystemExit(main())
