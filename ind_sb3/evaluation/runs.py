"""Evaluating a run folder's saved models or a baseline, into a folder of the evaluation's own settings.

Every evaluation writes ``eval.csv``, ``eval_summary.yaml`` (and with a video ``eval.mp4``) into
``<folder>/eval/seed<s>__ep<n>/`` (:func:`evaluation_dir`; the folder is the run folder, or a baseline's ``--out``),
so evaluations with other settings never replace each other; the same settings again are refused unless asked.
A run's models can also be evaluated behind shields they did not train with (:func:`shield_overrides`), into
``seed<s>__ep<n>__<key>-<value>/``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import pandas as pd
import yaml

from ind_sb3.config import DEFAULT_EXPERIMENT, ConfigError, ExperimentConfig, evaluation_seeds, parse_override
from ind_sb3.envs.multi_agent import HighwayMultiAgentEnv, build_env
from ind_sb3.envs.rules import IND_SB3_ENV_KEYS
from ind_sb3.envs.scenarios import validate_env_config
from ind_sb3.evaluation.loop import (
    DEFAULT_EVAL_EPISODES,
    EvalResult,
    crash_breakdown,
    evaluate_policy,
    summarize_episodes,
)
from ind_sb3.evaluation.policies import BASELINES, ModelPolicy, Policy, check_baseline
from ind_sb3.experiment import build_experiment, load_experiment
from ind_sb3.learners.algorithms import ALGORITHMS, learner_method
from ind_sb3.results.atomic import atomic_write_text
from ind_sb3.results.run_folder import record_row
from ind_sb3.results.run_paths import RunPaths, evaluation_setting


def read_run_config(run_dir: str | Path) -> tuple[ExperimentConfig, str | None]:
    """The experiment of a training run folder, without loading its models, and the name of its one shared model
    (``None`` for one model per agent).

    :raises ConfigError: when the folder is missing or is not an ind_sb3 run folder
    """
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise ConfigError(f"run folder {str(run_dir)!r} does not exist")
    paths = RunPaths(run_dir)
    config_path = paths.config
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
    return build_experiment({k: v for k, v in data.items() if k != "agents"}), shared


def run_method(exp: ExperimentConfig, shared: str | None) -> str:
    """A run's method name on the boards: ``ps-<algo>`` for a shared model, else the learners' (``idqn``)."""
    return ALGORITHMS[exp.algo[0]].shared_method if shared else learner_method(exp.algo)


def load_run(run_dir: str | Path) -> tuple[ExperimentConfig, Policy]:
    """The experiment and the saved models of a training run folder.

    :raises ConfigError: when the folder is missing, is not an ind_sb3 run folder, or lacks a model
    """
    run_dir = Path(run_dir)
    exp, shared = read_run_config(run_dir)
    paths = RunPaths(run_dir)
    models: dict[str, Any] = {}
    for i, algo in enumerate(exp.algo):
        agent = f"agent_{i}"
        path = paths.model(shared or agent)
        if not path.is_file():
            raise ConfigError(
                f"{str(run_dir)!r} has no saved model {str(path.relative_to(run_dir))!r} (did the training finish?)"
            )
        try:
            models[agent] = ALGORITHMS[algo].load(path, device="cpu")
        except Exception as exc:
            raise ConfigError(
                f"cannot load {str(path)!r} with {ALGORITHMS[algo].sb3_class.__name__}.load: {exc}"
            ) from None
    return exp, ModelPolicy(models, run_method(exp, shared))


def baseline_experiment(config: str | None, name: str) -> ExperimentConfig:
    """The experiment baseline ``name`` drives: ``config``'s, else the built-in default (``run`` without --config).

    :raises ConfigError: for an unreadable config, or a baseline unknown or not applying to its scenario
    """
    exp = load_experiment(config) if config else load_experiment(base=DEFAULT_EXPERIMENT)
    check_baseline(name, exp.env_id, exp.env)
    return exp


def baseline_folder(exp: ExperimentConfig, name: str, out: str | Path | None = None) -> Path:
    """The folder of a baseline's evaluations and replays: ``out``, else ``runs/<experiment>__<baseline>__eval``."""
    return Path(out or f"runs/{exp.name}__{name}__eval")


class EvaluationExistsError(ConfigError):
    """An evaluation with the same settings is already in the folder (and replacing it was not asked for)."""


def evaluation_dir(
    folder: str | Path,
    seed: int,
    episodes: int,
    shields: Mapping[str, Any] | None = None,
    suffix: str = "",
) -> Path:
    """The folder of one evaluation's files: ``<folder>/eval/seed<s>__ep<n>``, one per evaluation setting
    (``__<key>-<value>`` added per test-time shield override, :func:`shield_overrides`, then ``suffix``).

    :param folder: the run folder (or a baseline's output folder)
    :param seed: the evaluation seed
    :param episodes: the number of evaluation episodes
    :param shields: test-time overrides of the env's shield keys
    :param suffix: more settings, e.g. the partners of a cross-play evaluation
        (:func:`ind_sb3.evaluation.partners.partners_tag`)
    """
    return RunPaths(Path(folder)).evaluation(evaluation_setting(seed, episodes, shields, suffix))


def shield_overrides(overrides: Sequence[str]) -> dict[str, Any]:
    """``evaluate --set env.<key>=<value>`` overrides as ``{key: value}``: ind_sb3's shield keys only
    (:data:`ind_sb3.envs.rules.IND_SB3_ENV_KEYS`), so a trained policy can be evaluated behind rules it did not
    train with on the same scenes; the traffic and everything else stay the run's.

    :raises ConfigError: for another key, naming the accepted ones
    """
    shields: dict[str, Any] = {}
    for text in overrides:
        path, value = parse_override(text)
        key = ".".join(path)
        if len(path) != 2 or path[0] != "env" or path[1] not in IND_SB3_ENV_KEYS:
            raise ConfigError(
                f"evaluate --set takes the env's shield keys only, got {key!r}; accepted: "
                + ", ".join(f"env.{k}" for k in IND_SB3_ENV_KEYS)
            )
        shields[path[1]] = value
    return shields


def check_new_files(out_dir: Path, names: tuple[str, ...], what: str, overwrite: bool = False, hint: str = "") -> None:
    """Refuse to write into a folder that already holds any of ``names`` (``what`` they are), unless ``overwrite``.

    :raises EvaluationExistsError: naming the folder, the files found and ``--force`` (then ``hint``)
    """
    existing = [name for name in names if (out_dir / name).exists()]
    if existing and not overwrite:
        raise EvaluationExistsError(
            f"{out_dir} already holds {what} ({', '.join(existing)}); give --force to replace it{hint}"
        )


def check_new_evaluation(out_dir: Path, overwrite: bool = False) -> None:
    """Refuse to evaluate into a folder that already holds an evaluation, unless ``overwrite``.

    :raises EvaluationExistsError: naming the folder and ``--force``
    """
    check_new_files(
        out_dir,
        ("eval.csv", "eval_summary.yaml", "eval.mp4"),
        "an evaluation with these settings",
        overwrite,
        ", or another --seed / --episodes",
    )


def write_evaluation(
    out_dir: Path,
    result: EvalResult,
    summary: Mapping[str, Any],
    meta: Mapping[str, Any],
    frame: pd.DataFrame | None = None,
) -> None:
    """Write ``eval.csv`` (one row per episode per agent; ``frame`` instead of ``result``'s records when given)
    and ``eval_summary.yaml`` into ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    result.out_dir = out_dir
    rows = pd.DataFrame([record_row(r) for r in result.records]) if frame is None else frame
    atomic_write_text(out_dir / "eval.csv", rows.to_csv(index=False))
    document = {**meta, "summary": dict(summary), "crashes": crash_breakdown(rows)}
    atomic_write_text(out_dir / "eval_summary.yaml", yaml.safe_dump(document, sort_keys=False))


def evaluation_env(
    exp: ExperimentConfig,
    shields: Mapping[str, Any] | None = None,
    video: bool = False,
    fast_observation: bool = True,
) -> tuple[HighwayMultiAgentEnv, dict[str, Any]]:
    """The env a run's models are evaluated in, and its config: the run's, with test-time rule overrides
    (:func:`shield_overrides`) validated against it."""
    config = validate_env_config(exp.env_id, {**exp.env, **shields}) if shields else dict(exp.env)
    env = build_env(exp.env_id, config, render_mode="rgb_array" if video else None, fast_observation=fast_observation)
    return env, config


def evaluate_run_dir(
    run_dir: str | Path,
    episodes: int = DEFAULT_EVAL_EPISODES,
    seed: int | None = None,
    video: bool = False,
    fast_observation: bool = True,
    *,
    overwrite: bool = False,
    shields: Mapping[str, Any] | None = None,
) -> tuple[EvalResult, dict[str, Any]]:
    """Evaluate a run folder's models on held-out seeds; write the results into :func:`evaluation_dir`.

    :param overwrite: replace an earlier evaluation with the same seed and episodes instead of refusing
    :param shields: test-time overrides of the env's shield keys (:func:`shield_overrides`), validated with the
        run's env config
    :raises EvaluationExistsError: when that evaluation exists and ``overwrite`` is false (before evaluating)
    """
    run_dir = Path(run_dir)
    exp, policy = load_run(run_dir)
    seed = exp.seed if seed is None else seed
    shields = dict(shields or {})
    out_dir = evaluation_dir(run_dir, seed, episodes, shields)
    check_new_evaluation(out_dir, overwrite)
    env, _ = evaluation_env(exp, shields, video=video, fast_observation=fast_observation)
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
            **({"test_time_shields": shields} if shields else {}),
        },
    )
    return result, summary


def evaluate_baseline(
    name: str,
    exp: ExperimentConfig,
    episodes: int = DEFAULT_EVAL_EPISODES,
    seed: int | None = None,
    video_path: str | Path | None = None,
    fast_observation: bool = True,
) -> tuple[EvalResult, dict[str, Any]]:
    """Evaluate a baseline policy (no training) on the experiment's env."""
    check_baseline(name, exp.env_id, exp.env)
    seed = exp.seed if seed is None else seed
    env = build_env(
        exp.env_id,
        exp.env,
        render_mode="rgb_array" if video_path else None,
        fast_observation=fast_observation,
    )
    result = evaluate_policy(BASELINES[name](seed), env, evaluation_seeds(seed, episodes), video_path=video_path)
    env.close()
    return result, summarize_episodes(result.frame())
