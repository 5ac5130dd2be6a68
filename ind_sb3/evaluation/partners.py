"""A run's agents evaluated beside partners they never trained with: another run's agents, or a baseline.

``python -m ind_sb3.evaluate RUN_DIR --partners SPEC`` evaluates each of RUN_DIR's agents in turn (``--agents``
chooses which) in its own slot, the other slots driven by SPEC; every pass runs on the same held-out scenes as a
plain evaluation with that seed. SPEC is one token for every other slot, or a comma list with one token per other
slot in slot order:

* a run folder: its agent of the same slot drives it (slots are positions: ``agent_1`` starts where ``agent_1``
  started in training, README: Scenarios), so a run folder as the partner of the run itself is self-play;
* ``RUN_DIR2:agent_1``: that agent of that run drives the slot (whatever the slot);
* a baseline (``idm``, ``idle``, ``slower``, ``random``, where the scenario has it): it drives the slot; IDM/MOBIL
  replaces the slot's vehicle (mixed autonomy) and the rules stand aside for it alone.

A partner run must have been trained on the same env id with the same observation and action spaces as RUN_DIR's
env; the evaluation uses RUN_DIR's env (its traffic and rules) for every slot. The results go to
``RUN_DIR/eval/seed<s>__ep<n>__partners-<partners>[__agents-<agents>]/`` (:func:`partners_tag`), never into a
partner's folder, with ``eval.csv`` (every pass's records, with the columns ``evaluated``, the pass's evaluated
agent, and ``driver``, what drove each slot) and ``eval_summary.yaml``: ``summary`` holds each evaluated agent's
own metrics in its pass and ``joint``, the mixed team's joint metrics averaged over the passes; ``passes`` each
pass's full summary; ``partners`` the spec and who drove which slot in which pass.
"""

from __future__ import annotations

import dataclasses
import hashlib
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ind_sb3.config import ConfigError, ExperimentConfig, closest, evaluation_seeds
from ind_sb3.envs.multi_agent import HighwayMultiAgentEnv
from ind_sb3.envs.rules import rules_label
from ind_sb3.envs.scenarios import road_hash
from ind_sb3.evaluation.loop import (
    DEFAULT_EVAL_EPISODES,
    EvalResult,
    evaluate_policy,
    summarize_episodes,
    summary_markdown,
)
from ind_sb3.evaluation.policies import BASELINES, IDMPolicy, MixedPolicy, ModelPolicy, Policy, check_baseline
from ind_sb3.evaluation.runs import (
    check_new_evaluation,
    evaluation_dir,
    evaluation_env,
    load_run,
    write_evaluation,
)

_AGENT = re.compile(r"agent_\d+")


@dataclasses.dataclass(frozen=True)
class Partner:
    """One token of a ``--partners`` spec."""

    token: str
    """As given."""
    baseline: str | None = None
    """A baseline's name, or ``None`` for a run folder's agent."""
    run_dir: Path | None = None
    agent: str | None = None
    """The run's agent that drives; ``None``: the agent of the slot it drives."""


def parse_partners(spec: str) -> list[Partner]:
    """``--partners`` as tokens: baseline names, run folders, ``RUN_DIR:agent_k``, comma separated.

    :raises ConfigError: for an empty token, or one that is neither a baseline nor a run folder
    """
    tokens = [token.strip() for token in spec.split(",")]
    if not spec.strip() or any(not token for token in tokens):
        raise ConfigError(
            f"--partners {spec!r} has an empty entry; give a run folder, RUN_DIR:agent_K or a baseline ("
            + ", ".join(BASELINES)
            + "), one for all other slots or one per other slot, comma separated"
        )
    partners = []
    for token in tokens:
        folder, _, agent = token.rpartition(":")
        if not (folder and _AGENT.fullmatch(agent)):
            folder, agent = token, ""
        if Path(folder).is_dir():
            partners.append(Partner(token, run_dir=Path(folder), agent=agent or None))
        elif token in BASELINES:
            partners.append(Partner(token, baseline=token))
        else:
            raise ConfigError(
                f"--partners: {token!r} is neither a run folder nor a baseline{closest(token, BASELINES)}; "
                "accepted: a run folder, RUN_DIR:agent_K, " + ", ".join(BASELINES)
            )
    return partners


def slot_partners(partners: Sequence[Partner], agents: Sequence[str], evaluated: str) -> dict[str, Partner]:
    """Who drives each slot but ``evaluated``'s: one partner for all of them, or one per slot in slot order.

    :raises ConfigError: when the count is neither
    """
    others = [agent for agent in agents if agent != evaluated]
    if len(partners) == 1:
        return dict.fromkeys(others, partners[0])
    if len(partners) != len(others):
        raise ConfigError(
            f"--partners names {len(partners)} partners for {len(others)} other slots ({', '.join(others)} beside "
            f"{evaluated}); give one for all of them or one per slot, in slot order"
        )
    return dict(zip(others, partners, strict=True))


def evaluated_agents(names: Sequence[str] | None, agents: Sequence[str]) -> list[str]:
    """``--agents`` (comma or space separated) as agent names, in slot order; default every agent.

    :raises ConfigError: for an unknown agent
    """
    if not names:
        return list(agents)
    chosen = [name.strip() for text in names for name in text.split(",") if name.strip()]
    unknown = [name for name in chosen if name not in agents]
    if unknown or not chosen:
        raise ConfigError(f"--agents: unknown agent {', '.join(unknown) or '(none)'}; accepted: {', '.join(agents)}")
    return [agent for agent in agents if agent in chosen]


def partners_tag(partners: Sequence[Partner], evaluated: Sequence[str], agents: Sequence[str]) -> str:
    """The evaluation folder's suffix: ``__partners-<tokens>`` (a run folder by its name, with a short hash of
    the resolved folders so that two folders of one name never share it), ``__agents-<evaluated>`` unless all."""
    names = []
    for partner in partners:
        if partner.run_dir is None:
            names.append(str(partner.baseline))
        else:
            names.append(partner.run_dir.resolve().name + (f"-{partner.agent}" if partner.agent else ""))
    runs = [str(p.run_dir.resolve()) + ":" + str(p.agent) for p in partners if p.run_dir is not None]
    digest = "-" + hashlib.sha1("\n".join(runs).encode()).hexdigest()[:8] if runs else ""
    tag = "__partners-" + "+".join(names) + digest
    if list(evaluated) != list(agents):
        tag += "__agents-" + "+".join(evaluated)
    return tag


@dataclasses.dataclass
class _PartnerRun:
    exp: ExperimentConfig
    models: dict[str, Any]


def _check_partner(
    run_dir: Path, partner: _PartnerRun, agent: str, slot: str, exp: ExperimentConfig, env: HighwayMultiAgentEnv
) -> None:
    """Refuse a partner run's agent that cannot drive ``slot`` of ``exp``'s env, in one line."""
    if agent not in partner.models:
        raise ConfigError(f"--partners: {run_dir} has no {agent} (it has {', '.join(partner.models)})")
    if partner.exp.env_id != exp.env_id:
        raise ConfigError(
            f"--partners: {run_dir} was trained on {partner.exp.env_id}, the evaluated run on {exp.env_id}; "
            "partners must come from the same env id"
        )
    model = partner.models[agent]
    for what in ("observation", "action"):
        theirs = getattr(model, f"{what}_space")
        ours = env.observation_space(slot) if what == "observation" else env.action_space(slot)
        if theirs != ours:
            own = exp.env.get(what, {})
            other = partner.exp.env.get(what, {})
            keys = sorted(k for k in set(own) | set(other) if own.get(k) != other.get(k)) if own != other else []
            detail = f" (env.{what} differs in {', '.join(keys)})" if keys else ""
            raise ConfigError(
                f"--partners: {run_dir}:{agent} takes {what}s {theirs}, slot {slot} of the evaluated env gives "
                f"{ours}{detail}; partners must share the observation and action settings"
            )


def _partner_runs(partners: Sequence[Partner]) -> dict[Path, _PartnerRun]:
    runs: dict[Path, _PartnerRun] = {}
    for partner in partners:
        if partner.run_dir is not None and partner.run_dir not in runs:
            exp, policy = load_run(partner.run_dir)
            assert isinstance(policy, ModelPolicy)
            runs[partner.run_dir] = _PartnerRun(exp, policy.models)
    return runs


def _pass_policy(
    evaluated: str,
    own: ModelPolicy,
    slots: Mapping[str, Partner],
    runs: Mapping[Path, _PartnerRun],
    exp: ExperimentConfig,
    env: HighwayMultiAgentEnv,
    seed: int,
) -> tuple[MixedPolicy, dict[str, str], dict[str, str]]:
    """The policy of one pass, with each slot's record name (algo) and driver."""
    policies: dict[str, Policy] = {evaluated: ModelPolicy({evaluated: own.models[evaluated]}, own.name)}
    index = env.possible_agents.index(evaluated)
    algos = {evaluated: exp.algo[index]}
    drivers = {evaluated: "evaluated"}
    baselines: dict[str, list[str]] = {}
    for slot, partner in slots.items():
        if partner.baseline is not None:
            baselines.setdefault(partner.baseline, []).append(slot)
            algos[slot] = drivers[slot] = partner.baseline
            continue
        assert partner.run_dir is not None
        run = runs[partner.run_dir]
        agent = partner.agent or slot
        _check_partner(partner.run_dir, run, agent, slot, exp, env)
        policies[slot] = ModelPolicy({slot: run.models[agent]}, f"{partner.run_dir}:{agent}")
        algos[slot] = run.exp.algo[int(agent.removeprefix("agent_"))]
        drivers[slot] = f"{partner.run_dir}:{agent}"
    for name, names in baselines.items():
        check_baseline(name, exp.env_id, exp.env)
        baseline = IDMPolicy(names) if name == "idm" else BASELINES[name](seed)
        policies.update(dict.fromkeys(names, baseline))
    ordered = {agent: policies[agent] for agent in env.possible_agents}
    return MixedPolicy(ordered, own.name), algos, drivers


def _mean_joint(passes: Mapping[str, Mapping[str, Mapping[str, Any]]]) -> dict[str, Any]:
    """The passes' joint metrics averaged (each pass has the same episodes)."""
    joints = [summary["joint"] for summary in passes.values()]
    averaged: dict[str, Any] = {
        key: float(np.mean([joint[key] for joint in joints])) for key in joints[0] if key != "episodes"
    }
    averaged["episodes"] = joints[0]["episodes"]
    return averaged


def _partners_record(
    spec: str,
    chosen: Sequence[str],
    slots_driven: Mapping[str, Mapping[str, str]],
    runs: Mapping[Path, _PartnerRun],
    road: str,
) -> dict[str, Any]:
    """The ``partners`` entry of ``eval_summary.yaml``: the spec, who drove each slot, the partner runs, the road."""
    return {
        "spec": spec,
        "evaluated": list(chosen),
        "slots": dict(slots_driven),
        "runs": {
            str(path): {
                "algo": list(run.exp.algo),
                "seed": run.exp.seed,
                "rules": rules_label(run.exp.env),
                "road_hash": road_hash(run.exp.env_id, run.exp.env),
            }
            for path, run in runs.items()
        },
        "road_hash": road,
    }


def evaluate_with_partners(
    run_dir: str | Path,
    spec: str,
    agents: Sequence[str] | None = None,
    episodes: int = DEFAULT_EVAL_EPISODES,
    seed: int | None = None,
    *,
    shields: Mapping[str, Any] | None = None,
    overwrite: bool = False,
    video: bool = False,
) -> tuple[pd.DataFrame, dict[str, Any], Path]:
    """Evaluate ``run_dir``'s agents beside ``spec``'s partners (module docstring); write the evaluation folder.

    :param agents: the evaluated agents (``--agents``; default: each in turn)
    :param shields: test-time rule overrides of the evaluated run's env
        (:func:`~ind_sb3.evaluation.runs.shield_overrides`)
    :param overwrite: replace an earlier evaluation with the same settings instead of refusing
    :param video: ``eval.mp4`` of the first pass's first episode
    :returns: every pass's records (with ``evaluated`` and ``driver``), the ``eval_summary.yaml`` document, and
        the folder
    :raises ConfigError: for a bad spec, an incompatible partner, or an evaluation that exists
    """
    run_dir = Path(run_dir)
    exp, own = load_run(run_dir)
    assert isinstance(own, ModelPolicy)
    seed = exp.seed if seed is None else seed
    partners = parse_partners(spec)
    runs = _partner_runs(partners)
    probe, env_config = evaluation_env(exp, shields)
    everyone = list(probe.possible_agents)
    chosen = evaluated_agents(agents, everyone)
    plans = {agent: slot_partners(partners, everyone, agent) for agent in chosen}
    for agent in chosen:  # every partner checked before anything runs
        _pass_policy(agent, own, plans[agent], runs, exp, probe, seed)
    probe.close()
    out_dir = evaluation_dir(run_dir, seed, episodes, shields, suffix=partners_tag(partners, chosen, everyone))
    check_new_evaluation(out_dir, overwrite)
    frames, passes, slots_driven, records, steps, wall = [], {}, {}, [], 0, 0.0
    for n, agent in enumerate(chosen):
        env, _ = evaluation_env(exp, shields, video=video and n == 0)
        policy, algos, drivers = _pass_policy(agent, own, plans[agent], runs, exp, env, seed)
        video_path = out_dir / "eval.mp4" if video and n == 0 else None
        result = evaluate_policy(policy, env, evaluation_seeds(seed, episodes), algos=algos, video_path=video_path)
        env.close()
        frame = result.frame()
        passes[agent] = summarize_episodes(frame)
        frames.append(frame.assign(evaluated=agent, driver=frame["agent"].map(drivers)))
        slots_driven[agent] = drivers
        records.extend(result.records)
        steps += result.env_steps
        wall += result.wall_time_s
    summary: dict[str, Any] = {agent: passes[agent][agent] for agent in chosen}
    summary["joint"] = _mean_joint(passes)
    meta = {
        "policy": own.name,
        "eval_seed": seed,
        "episodes": episodes,
        "seeds": f"{evaluation_seeds(seed, 1)[0]}..",
        **({"test_time_shields": dict(shields)} if shields else {}),
        "partners": _partners_record(spec, chosen, slots_driven, runs, road_hash(exp.env_id, env_config)),
        "passes": passes,
    }
    result = EvalResult(records=records, wall_time_s=wall, env_steps=steps)
    table = pd.concat(frames, ignore_index=True)
    write_evaluation(out_dir, result, summary, meta, frame=table)
    return table, {**meta, "summary": summary}, out_dir


def partners_markdown(document: Mapping[str, Any]) -> str:
    """Each pass's per-agent table, the evaluated agent marked, who drove each slot, then the summary."""
    parts = []
    slots = document["partners"]["slots"]
    for agent, summary in document["passes"].items():
        marked = {(f"{a} (evaluated)" if a == agent else a): v for a, v in summary.items()}
        drivers = ", ".join(f"{slot}: {driver}" for slot, driver in slots[agent].items() if slot != agent)
        parts.append(f"pass {agent} evaluated, partners {drivers}:\n" + summary_markdown(marked))
    evaluated = {
        (f"{a} (evaluated)" if a != "joint" else "joint (team, mean of passes)"): v
        for a, v in document["summary"].items()
    }
    parts.append("summary:\n" + summary_markdown(evaluated))
    return "\n\n".join(parts)
