"""Parameter-sharing baselines: one SB3 model for every agent through SuperSuit, with real per-agent records."""

from __future__ import annotations

import collections
from typing import Any

import numpy as np
import pandas as pd
import pytest
import yaml

from ind_sb3.config import ExperimentConfig
from ind_sb3.envs.multi_agent import HighwayMultiAgentEnv, max_episode_steps
from ind_sb3.evaluation.runs import evaluate_run_dir, load_run
from ind_sb3.experiment import load_experiment
from ind_sb3.learners.shared import AGENT_END, make_shared_vec_env
from ind_sb3.learners.training import train, train_into
from ind_sb3.results.metrics import EpisodeRecord
from ind_sb3.results.run_folder import RunFolder

TINY_ENV: dict[str, Any] = {"vehicles_count": 5, "duration": 6}
TINY_HYPERPARAMS: dict[str, dict[str, Any]] = {
    "dqn": {"learning_starts": 10},
    "ppo": {"n_steps": 16, "batch_size": 8, "n_epochs": 2},
    "qrdqn": {"learning_starts": 10},
    "a2c": {"n_steps": 4},
    "trpo": {"n_steps": 8, "batch_size": 8},
    "recurrentppo": {"n_steps": 8, "batch_size": 8, "n_epochs": 2, "policy_kwargs": {"lstm_hidden_size": 8}},
}
#: The env's own step, unpatched: the replays below must not log themselves.
ENV_STEP = HighwayMultiAgentEnv.step


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def experiment(**overrides: Any) -> ExperimentConfig:
    data: dict[str, Any] = {
        "name": "ps-test",
        "env": dict(TINY_ENV),
        "episodes": 3,
        "seed": 3,
        "hyperparams": TINY_HYPERPARAMS,
    }
    data.update(overrides)
    return load_experiment(base=data)


@pytest.fixture
def action_log(monkeypatch: pytest.MonkeyPatch) -> list[dict[str, int]]:
    """Every joint action the shared env is stepped with during training, in order.

    Patched on the class, so it also sees the copy of the env that SuperSuit's vector conversion makes.
    """
    log: list[dict[str, int]] = []

    def logging_step(self: HighwayMultiAgentEnv, actions: Any) -> Any:
        log.append({agent: int(action) for agent, action in actions.items()})
        return ENV_STEP(self, actions)

    monkeypatch.setattr(HighwayMultiAgentEnv, "step", logging_step)
    return log


def replay(exp: ExperimentConfig, actions_log: list[dict[str, int]], model: Any = None) -> list[dict[str, Any]]:
    """Replay logged joint actions in a fresh env whose first reset uses the run seed; per-agent episode sums.

    With ``model``, also check at every step that each driving agent's logged action is ``model``'s greedy action
    for that agent's own observation.
    """
    env = HighwayMultiAgentEnv(exp.env_id, exp.env)
    obs, _ = env.reset(seed=exp.seed)
    episode, finished = 0, []
    score: collections.defaultdict[str, float] = collections.defaultdict(float)
    length: collections.Counter[str] = collections.Counter()
    for actions in actions_log:
        assert set(actions) == set(env.agents)
        if model is not None:
            for agent in env.agents:
                greedy, _ = model.predict(obs[agent][None], deterministic=True)
                assert actions[agent] == int(greedy[0]), f"{agent}'s action is not the shared model's"
        obs, rewards, terminations, truncations, _ = ENV_STEP(env, actions)
        for agent, reward in rewards.items():
            score[agent] += float(reward)
            length[agent] += 1
            if terminations[agent] or truncations[agent]:
                finished.append(
                    {
                        "episode": episode,
                        "agent": agent,
                        "score": score[agent],
                        "length": length[agent],
                        "crashed": bool(terminations[agent]),
                        "truncated": bool(truncations[agent]),
                    }
                )
        if not env.agents:
            obs, _ = env.reset()
            episode += 1
            score.clear()
            length.clear()
    env.close()
    return finished


def as_rows(records: list[EpisodeRecord]) -> list[dict[str, Any]]:
    return [
        {
            "episode": r.episode,
            "agent": r.agent,
            "score": r.score,
            "length": r.length,
            "crashed": r.crashed,
            "truncated": r.truncated,
        }
        for r in records
    ]


def sort_rows(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return sorted(rows, key=lambda row: (row["episode"], row["agent"]))


def parameters(model: Any) -> dict[str, np.ndarray]:
    return {name: value.detach().cpu().numpy().copy() for name, value in model.policy.state_dict().items()}


def test_one_model_chooses_every_agents_action(action_log: list[dict[str, int]]) -> None:
    # Greedy and never trained: every action of training must be this one model's argmax for that agent's own
    # observation. A linear convolution (slope 1) makes the untrained argmax depend on the observation, so that
    # agents driving together disagree and an action routed to the wrong agent is caught.
    exp = experiment(
        algo="dqn",
        extractor={"negative_slope": 1.0},
        hyperparams={
            "dqn": {
                "learning_starts": 0,
                "exploration_initial_eps": 0.0,
                "exploration_final_eps": 0.0,
                "train_freq": [10_000, "step"],
            }
        },
    )
    result = train(exp, shared=True)
    model = result.models["agent_0"]
    assert all(m is model for m in result.models.values())
    vec_env = model.get_env()
    assert vec_env is not None and vec_env.num_envs == exp.n_agents
    replay(exp, action_log, model=model)
    assert any(len(set(actions.values())) > 1 for actions in action_log), "agents always agree: test not telling"


def test_records_are_the_envs_own_rewards_and_first_reset_uses_the_run_seed(action_log: list[dict[str, int]]) -> None:
    exp = experiment(algo="ppo")
    result = train(exp, shared=True)
    expected = replay(exp, action_log)
    assert sort_rows(as_rows(result.records)) == sort_rows(expected)
    # An agent that crashed early must not be charged the shared episode's length (black death's zero steps).
    shared_length = {e: max(r.length for r in result.records if r.episode == e) for e in range(3)}
    assert any(r.crashed and r.length < shared_length[r.episode] for r in result.records)
    # VecMonitor's rollout/ep_rew_mean sees each agent's score; the last step's infos end learn() unlogged.
    episode_infos = result.models["agent_0"].ep_info_buffer
    assert episode_infos is not None
    logged = sorted(info["r"] for info in episode_infos)
    scores = sorted(r.score for r in result.records if r.episode < 2)
    assert logged == pytest.approx(scores, abs=1e-4)


@pytest.mark.parametrize("algo", ["dqn", "ppo", "qrdqn", "a2c", "trpo", "recurrentppo"])
def test_episode_budget_stops_on_the_last_episodes_final_step(algo: str) -> None:
    exp = experiment(algo=algo, episodes=3)
    calls: list[list[EpisodeRecord]] = []
    result = train(exp, shared=True, on_episode=lambda records, progress: calls.append(list(records)))
    assert result.progress.episodes == 3
    assert [len(c) for c in calls] == [exp.n_agents] * 3
    assert [r for c in calls for r in c] == result.records
    assert sorted({r.episode for r in result.records}) == [0, 1, 2]
    # No extra (empty) step per episode and none after the last one.
    assert result.progress.env_steps == sum(max(r.length for r in c) for c in calls)
    assert result.models["agent_0"].num_timesteps == result.progress.env_steps * exp.n_agents
    if algo != "ppo":  # PPO's first rollout (16 steps x 3 slots) is not full yet
        assert result.models["agent_0"]._n_updates > 0  # one model learned from the agents' slots


def test_timestep_budget_counts_steps_per_agent() -> None:
    exp = experiment(algo="dqn", episodes=None, timesteps=8)
    result = train(exp, shared=True)
    assert result.progress.env_steps == 8
    assert result.models["agent_0"].num_timesteps == 8 * exp.n_agents


def test_agent_ends_are_dones_and_only_time_limit_ends_are_truncated() -> None:
    exp = experiment()
    vec_env, recorder = make_shared_vec_env(exp.env_id, exp.env, "dqn")
    vec_env.seed(11)
    vec_env.reset()
    rng = np.random.default_rng(0)
    horizon = max_episode_steps(exp.env)
    ends = {"terminated": 0, "truncated": 0}
    finished: set[int] = set()
    step = 0
    while recorder.progress.episodes < 4:
        observations, rewards, dones, infos = vec_env.step(rng.integers(0, 5, size=exp.n_agents))
        obs = np.asarray(observations)
        step += 1
        ended_now = {i for i, info in enumerate(infos) if AGENT_END in info}
        shared_end = len(finished | ended_now) == exp.n_agents
        for i, info in enumerate(infos):
            if i in ended_now:
                assert dones[i]
                assert info["TimeLimit.truncated"] is (info[AGENT_END] == "truncated")
                if info["TimeLimit.truncated"]:
                    assert step == horizon
                assert np.any(info["terminal_observation"]), "terminal observation must be the real one"
                if not shared_end:
                    assert not np.any(obs[i]), "black death: a finished agent sees zeros"
                ends[info[AGENT_END]] += 1
            elif i in finished:  # black death: zero reward, zero observation, done only at the shared end
                assert rewards[i] == 0.0
                assert not info.get("TimeLimit.truncated", False)
                assert bool(dones[i]) is shared_end
                assert not np.any(info["terminal_observation"] if shared_end else obs[i])
            else:
                assert not dones[i]
        finished |= ended_now
        if shared_end:
            assert np.any(obs), "after the shared end every slot shows the next episode's first observation"
            finished.clear()
            step = 0
    vec_env.close()
    assert ends["terminated"] == sum(r.crashed for r in recorder.records) > 0
    assert ends["truncated"] == sum(r.truncated for r in recorder.records) > 0


def test_dqn_replay_buffer_bootstraps_time_limit_ends_only() -> None:
    exp = experiment(algo="dqn", episodes=4)
    result = train(exp, shared=True)
    model: Any = result.models["agent_0"]
    buffer = model.replay_buffer
    dones, timeouts = buffer.dones[: buffer.pos].astype(bool), buffer.timeouts[: buffer.pos].astype(bool)
    next_obs = buffer.next_observations[: buffer.pos]
    real_next = np.any(next_obs.reshape(*dones.shape, -1), axis=-1)
    # learn() stops before SB3 stores the last step: the final step of the last episode is not in the buffer.
    last = max(r.episode for r in result.records)
    last_length = max(r.length for r in result.records if r.episode == last)
    stored = [r for r in result.records if r.episode < last or r.length < last_length]
    assert not np.any(timeouts & ~dones)
    assert int(np.sum(timeouts)) == sum(r.truncated for r in stored) > 0
    assert np.all(real_next[timeouts]), "time-limit ends must bootstrap from the real last observation"
    assert int(np.sum(dones & ~timeouts & real_next)) == sum(r.crashed for r in stored) > 0


def test_same_seed_same_run_other_seed_other_run() -> None:
    first, second = train(experiment(algo="dqn"), shared=True), train(experiment(algo="dqn"), shared=True)
    assert first.records == second.records
    a, b = parameters(first.models["agent_0"]), parameters(second.models["agent_0"])
    assert all(np.array_equal(a[name], b[name]) for name in a)
    other = train(experiment(algo="dqn", seed=4), shared=True)
    assert other.records != first.records


def test_run_folder_loads_and_evaluates(tmp_path: Any) -> None:
    exp = experiment(algo="ppo", episodes=2)
    folder = RunFolder(tmp_path, "ps-ppo-run")
    result, _ = train_into(folder, exp, [], shared=True)
    path = folder.path
    for name in (
        "config.yaml",
        "command.txt",
        "versions.yaml",
        "episodes.csv",
        "summary.yaml",
        "learning_curve.png",
        "models/shared.zip",
        "logs/shared/progress.csv",
    ):
        assert (path / name).is_file(), name
    assert not (path / "models" / "agent_0.zip").exists()
    config = yaml.safe_load((path / "config.yaml").read_text())
    assert config["shared"] == "shared"
    assert config["algo"] == ["ppo"] * exp.n_agents
    assert config["hyperparams"]["ppo"]["n_steps"] == 16
    episodes = pd.read_csv(path / "episodes.csv")
    assert list(episodes["score"]) == pytest.approx([r.score for r in result.records], abs=1e-6)
    summary = yaml.safe_load((path / "summary.yaml").read_text())
    assert summary["episodes"] == 2
    assert summary["env_steps"] == result.progress.env_steps
    assert summary["agent_timesteps"] == {"shared": result.progress.env_steps * exp.n_agents}

    loaded_exp, policy = load_run(path)
    assert policy.name == "ps-ppo"
    assert loaded_exp.algo == ["ppo"] * exp.n_agents
    trained = parameters(result.models["agent_0"])
    for agent in [f"agent_{i}" for i in range(exp.n_agents)]:
        loaded = parameters(policy.models[agent])  # type: ignore[attr-defined]
        assert all(np.array_equal(trained[name], loaded[name]) for name in trained)
    evaluation, eval_summary = evaluate_run_dir(path, episodes=3)
    assert len(evaluation.records) == 3 * exp.n_agents
    assert eval_summary["joint"]["episodes"] == 3
    assert (path / "eval" / f"seed{exp.seed}__ep3" / "eval.csv").is_file()


def test_a_shared_recurrent_model_keeps_one_lstm_state_per_agent(tmp_path: Any) -> None:
    """ps-recurrentppo: SuperSuit's slots are RecurrentPPO's envs (one LSTM state each), and the evaluation carries
    one state per agent through each episode."""
    exp = experiment(algo="recurrentppo", episodes=3)
    result, _ = train_into(RunFolder(tmp_path, "ps-recurrentppo-run"), exp, [], shared=True)
    model = result.models["agent_0"]
    assert model._n_updates > 0 and model._last_lstm_states.pi[0].shape == (1, exp.n_agents, 8)
    _, policy = load_run(tmp_path / "ps-recurrentppo-run")
    assert policy.name == "ps-recurrentppo"
    env = HighwayMultiAgentEnv(exp.env_id, exp.env)
    observations, _ = env.reset(seed=0)
    policy.reset(env)
    carried: dict[str, Any] = policy._states  # type: ignore[attr-defined]
    states: dict[str, Any] = {agent: None for agent in observations}
    for step in range(3):
        actions = policy.act(env, observations)
        for agent, obs in observations.items():  # what the one shared model computes for each agent on its own
            expected, states[agent] = policy.models[agent].predict(  # type: ignore[attr-defined]
                obs[None], state=states[agent], episode_start=np.array([step == 0]), deterministic=True
            )
            assert actions[agent] == int(expected[0])
            assert all(np.array_equal(a, b) for a, b in zip(carried[agent], states[agent], strict=True))
        observations, *_ = env.step(actions)
    assert len({states[a][0].tobytes() for a in states}) == len(states)  # each agent its own state
    env.reset(seed=1)
    policy.reset(env)  # a new episode starts from zeros
    assert policy._states == {}  # type: ignore[attr-defined]
    env.close()
