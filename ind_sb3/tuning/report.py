"""A study's outputs: ``trials.csv`` and its plots, the best trial exported as an experiment YAML (recording the
study and trial it came from, so that another study's export is never replaced), and the summary printed at the end.
"""

from __future__ import annotations

import json
import re
import sys
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import optuna
import yaml
from optuna.trial import TrialState

from ind_sb3.config import ConfigError, load_yaml
from ind_sb3.experiment import build_experiment
from ind_sb3.learners.algorithms import ALGORITHMS
from ind_sb3.results.atomic import atomic_write_text
from ind_sb3.tuning.settings import TuneSettings
from ind_sb3.tuning.storage import shown_url


def write_report(study: optuna.Study, out: Path) -> list[Path]:
    """``trials.csv``, ``history.png`` and (with at least two completed trials) ``importance.png``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from optuna.visualization.matplotlib import plot_optimization_history, plot_param_importances

    out.mkdir(parents=True, exist_ok=True)
    written = []
    atomic_write_text(out / "trials.csv", study.trials_dataframe().to_csv(index=False))
    written.append(out / "trials.csv")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the matplotlib backend of optuna.visualization is "experimental"
        plot_optimization_history(study)  # draws on a new current figure
        plt.savefig(out / "history.png", dpi=120, bbox_inches="tight")
        plt.close("all")
        written.append(out / "history.png")
        importance = out / "importance.png"
        completed = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
        try:
            if len(completed) < 2:
                raise ValueError("needs at least 2 completed trials")
            # PED-ANOVA is built into Optuna; the default fANOVA evaluator needs scikit-learn.
            evaluator = optuna.importance.PedAnovaImportanceEvaluator()
            plot_param_importances(study, evaluator=evaluator)
            plt.savefig(importance, dpi=120, bbox_inches="tight")
            plt.close("all")
            written.append(importance)
        except (ValueError, RuntimeError, ZeroDivisionError) as exc:
            plt.close("all")
            importance.unlink(missing_ok=True)  # a stale plot of fewer trials would mislead
            print(f"importance.png not written: {exc}", file=sys.stderr)
    return written


#: Header line of an exported YAML recording the study and trial it came from, as JSON after the prefix.
EXPORT_ORIGIN_PREFIX = "# ind_sb3 export origin: "
# Exports written before EXPORT_ORIGIN_PREFIX existed name their study and trial in prose only.
_PROSE_ORIGIN = re.compile(
    r"^# Study '(?P<study>[^']+)' .*\bis trial (?P<trial>\d+), joint score (?P<value>-?\d+(?:\.\d+)?)", re.MULTILINE
)


def export_origin(text: str) -> dict[str, Any] | None:
    """The study and trial an exported YAML came from, read from its header; None if it records none.

    :returns: ``study``, ``trial``, ``value`` (a float, or the text of an older header's rounded score) and,
        for current exports, ``storage`` and ``started`` (the trial's start time, ISO 8601)
    """
    for line in text.splitlines():
        if line.startswith(EXPORT_ORIGIN_PREFIX):
            try:
                origin = json.loads(line[len(EXPORT_ORIGIN_PREFIX) :])
            except json.JSONDecodeError:
                return None
            return origin if isinstance(origin, dict) and {"study", "trial", "value"} <= set(origin) else None
    match = _PROSE_ORIGIN.search(text)
    if match is None:
        return None
    return {"study": match["study"], "trial": int(match["trial"]), "value": match["value"]}


def study_holds(study: optuna.Study, origin: Mapping[str, Any]) -> bool:
    """Whether ``study`` is the study an export came from: same name, and the exported trial is in it.

    The trial must be complete with the recorded value (to the recorded decimals for older headers) and start
    time: a new study under the same name, even one replaying the same trials, started its trials later.
    """
    if origin.get("study") != study.study_name:
        return False
    trial = next((t for t in study.get_trials(deepcopy=False) if t.number == origin.get("trial")), None)
    if trial is None or trial.state != TrialState.COMPLETE or trial.value is None:
        return False
    value = origin["value"]
    if isinstance(value, str):
        decimals = len(value.partition(".")[2])
        same_value = f"{trial.value:.{decimals}f}" == value
    else:
        same_value = trial.value == value
    started = origin.get("started")
    if started is not None:
        same_value = same_value and trial.datetime_start is not None and trial.datetime_start.isoformat() == started
    return same_value


def check_export_target(study: optuna.Study, settings: TuneSettings) -> None:
    """Refuse to replace an existing export of another study, unless ``settings.replace_export``.

    The study an export came from (:func:`export_origin`) may replace it: a resumed study, or ``--report``.

    :raises ConfigError: naming the file, the study it came from, and how to replace it anyway
    """
    path = Path(settings.export)
    if settings.replace_export or not path.exists():
        return
    try:
        origin = export_origin(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError):
        origin = None
    if origin is not None and study_holds(study, origin):
        return
    holds = (
        "records no study it came from"
        if origin is None
        else f"holds trial {origin['trial']} of study {origin['study']!r}"
    )
    raise ConfigError(
        f"{path} {holds}, not a trial of this study ({settings.study!r} on {shown_url(settings.storage)}): "
        f"not replacing it; give --export {path} (or --force) to replace it, or --export PATH to write elsewhere"
    )


def export_best(study: optuna.Study, settings: TuneSettings) -> Path | None:
    """Write the best trial as an experiment YAML: the original YAML with algo, hyperparams, extractor, tag.

    With ``--per-agent`` each agent's set is its ``per_agent`` entry (the top-level sets are ``agent_0``'s), so the
    file trains exactly the best trial's agents. The header records the study and trial
    (:data:`EXPORT_ORIGIN_PREFIX`).
    Returns None when no trial completed.

    :raises ConfigError: when the file holds another study's export (see :func:`check_export_target`)
    """
    if not study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)):
        return None
    check_export_target(study, settings)
    best = study.best_trial
    data = load_yaml(settings.config)
    data.pop("agents", None)
    data["algo"] = settings.algo
    data["hyperparams"] = {settings.algo: dict(best.user_attrs["hyperparams"])}
    data["extractor"] = dict(best.user_attrs["extractor"])
    data["tag"] = "tuned-per-agent" if settings.per_agent else "tuned"
    data.pop("per_agent", None)  # a trial trains the sampled sets, never the YAML's own per-agent settings
    if settings.per_agent:
        data["per_agent"] = {
            agent: {
                "hyperparams": dict(best.user_attrs["per_agent_hyperparams"][agent]),
                "extractor": dict(best.user_attrs["per_agent_extractor"][agent]),
            }
            for agent in best.user_attrs["per_agent_hyperparams"]
        }
    build_experiment(data)  # the file must load: fail here rather than in the user's next run
    exp = settings.experiment_config()
    budget = f"{exp.episodes} training episodes" if exp.episodes is not None else f"{exp.timesteps} timesteps"
    finished = len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.PRUNED)))
    learner = ALGORITHMS[settings.algo].independent_method
    lines = [
        f"Tuned {learner} hyperparameters for experiment {exp.name!r}, written by python -m ind_sb3.tune.",
        f"Study {settings.study!r} ({shown_url(settings.storage)}): best of {finished} finished trials is "
        f"trial {best.number}, joint score {best.value:.4f}",
        f"(last of {settings.evals} evaluations on {settings.eval_episodes} held-out episodes, evaluation "
        f"seed {settings.eval_seed}, after {budget} per trial with seed {exp.seed}).",
        f"Command: {settings.command}",
        f"Everything but algo, hyperparams, extractor and tag is {settings.config}'s content.",
        f"Benchmark: python -m ind_sb3.benchmark --config {settings.export} --algos {learner} "
        f"(leaderboard name {learner}-{data['tag']}).",
    ]
    origin = {
        "study": settings.study,
        "storage": shown_url(settings.storage),
        "trial": best.number,
        "value": best.value,
        "started": best.datetime_start.isoformat() if best.datetime_start is not None else None,
    }
    if settings.per_agent:
        lines.append("--per-agent study: each agent's set is its per_agent entry (the top-level sets are agent_0's).")
    header = "".join(f"# {line}\n" for line in lines) + EXPORT_ORIGIN_PREFIX + json.dumps(origin) + "\n"
    path = Path(settings.export)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, header + yaml.safe_dump(data, sort_keys=False))
    return path


def print_summary(study: optuna.Study, settings: TuneSettings, budget: int | None) -> None:
    counts = {state: len(study.get_trials(deepcopy=False, states=(state,))) for state in TrialState}
    text = ", ".join(f"{n} {state.name.lower()}" for state, n in counts.items() if n)
    of_budget = f" (budget {budget} finished trials)" if budget is not None else ""
    print(f"study {settings.study!r}: {text or 'no trials'}{of_budget}")
    if counts[TrialState.COMPLETE]:
        best = study.best_trial
        print(f"best: trial {best.number}, joint score {best.value:.4f}")
        for key, value in best.user_attrs["hyperparams"].items():
            print(f"  {key}: {value}")
        print(f"  extractor: {best.user_attrs['extractor']}")
