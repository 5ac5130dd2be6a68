"""The coordinator: determinism, per-agent transitions and schedules (its exact SB3 fidelity with one agent is each
scenario's contract check, ``tests/scenario_checks.py``)."""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
import pandas as pd
import pytest
import torch
from sb3_contrib import RecurrentPPO

from ind_sb3.experiment import load_experiment
from ind_sb3.learners.coordinator import live_learners
from ind_sb3.learners.training import build_models, train

from .helpers import FAST_HYPERPARAMS, state_dicts_equal


def experiment(algo, env, **budget):
    return load_experiment(
        base={"name": "t", "env": env, "algo": algo, "seed": 3, "hyperparams": FAST_HYPERPARAMS, **budget}
    )


def test_same_command_twice_gives_same_episodes():
    env = {"vehicles_count": 6, "vehicles_density": 2, "duration": 8}
    runs = [train(experiment("dqn,ppo,dqn", env, episodes=4)) for _ in range(2)]
    a, b = ([r.__dict__ for r in run.records] for run in runs)
    assert a == b and len(a) == 12
    assert state_dicts_equal(runs[0].models["agent_1"].policy, runs[1].models["agent_1"].policy)
    other_seed = load_experiment(
        base={
            "name": "t",
            "env": env,
            "algo": "dqn,ppo,dqn",
            "seed": 4,
            "hyperparams": FAST_HYPERPARAMS,
            "episodes": 4,
        }
    )
    assert [r.__dict__ for r in train(other_seed).records] != a


def test_each_model_gets_only_its_own_transitions():
    """A crashed agent adds nothing until the next shared episode: buffer size == steps it actually drove."""
    env = {"vehicles_count": 8, "vehicles_density": 3, "duration": 10}
    result = train(experiment("dqn", env, episodes=5))
    df = pd.DataFrame([r.__dict__ for r in result.records])
    assert df["crashed"].any() and (df["length"] < 10).any()
    for agent, model in result.models.items():
        driven = int(df[df["agent"] == agent]["length"].sum())
        assert model.num_timesteps == driven == result.progress.agent_steps[agent]
        assert model.replay_buffer.size() == driven
        # One episode end per episode; time-limit ends are flagged as timeouts (SB3 then bootstraps them).
        assert int(model.replay_buffer.dones[:driven, 0].sum()) == int((df["agent"] == agent).sum())
        timeouts = model.replay_buffer.timeouts[:driven, 0]
        assert int(timeouts.sum()) == int(df[df["agent"] == agent]["truncated"].sum())
    assert len({m.num_timesteps for m in result.models.values()}) > 1


def test_episode_budget_drives_dqn_exploration_by_episodes():
    from ind_sb3.envs.multi_agent import HighwayMultiAgentEnv
    from ind_sb3.learners.coordinator import Coordinator

    env_config = {"vehicles_count": 6, "vehicles_density": 3, "duration": 10}
    hyperparams = {"dqn": {**FAST_HYPERPARAMS["dqn"], "exploration_fraction": 0.5, "exploration_final_eps": 0.1}}
    exp = load_experiment(
        base={"name": "t", "env": env_config, "algo": "dqn", "episodes": 8, "seed": 0, "hyperparams": hyperparams}
    )
    env = HighwayMultiAgentEnv(exp.env_id, exp.env)
    models = build_models(exp, env)
    rates: list[float] = []
    Coordinator(env, models, seed=0).learn(
        episodes=8, on_episode=lambda records, progress: rates.append(models["agent_0"].exploration_rate)
    )
    for model in models.values():
        # Crashes end episodes early: far fewer steps than 8 x 10, yet the schedule ran to its end.
        assert model.num_timesteps < 80
        assert model._total_timesteps == model.num_timesteps
        assert model._n_updates > 0
    assert len(rates) == 8 and rates[0] < 1.0
    assert all(b <= a + 1e-12 for a, b in itertools.pairwise(rates)), rates
    # Half of the episodes done = the end of exploration (fraction 0.5), give or take the steps of one episode.
    assert rates[4] < 0.3 and rates[-1] == pytest.approx(0.1)


def test_timestep_budget_is_per_model():
    env = {"vehicles_count": 6, "vehicles_density": 3, "duration": 10}
    result = train(experiment("ppo,dqn", {**env, "controlled_vehicles": 2}, timesteps=40))
    assert result.models["agent_0"].num_timesteps == 64  # PPO finishes its 32-step rollout
    assert result.models["agent_1"].num_timesteps == 40


def test_a_recurrent_model_past_its_budget_drives_on_with_its_lstm_state(monkeypatch):
    """RecurrentPPO done with its timesteps drives on from the LSTM state its rollout reached (not from zeros),
    carries the state from step to step and starts from zeros at each new episode."""
    calls: list[tuple[Any, np.ndarray, Any]] = []
    predict = RecurrentPPO.predict

    def recording(self, observation, state=None, episode_start=None, deterministic=False):
        action, new_state = predict(self, observation, state, episode_start, deterministic)
        calls.append((state, np.array(episode_start), new_state))
        return action, new_state

    monkeypatch.setattr(RecurrentPPO, "predict", recording)
    hyperparams = {**FAST_HYPERPARAMS, "recurrentppo": {**FAST_HYPERPARAMS["recurrentppo"], "n_steps": 8}}
    exp = load_experiment(
        base={
            "name": "t",
            "env": {"vehicles_count": 6, "vehicles_density": 1, "duration": 10, "controlled_vehicles": 2},
            "algo": "recurrentppo,ppo",
            "seed": 3,
            "hyperparams": hyperparams,
            "timesteps": 9,
        }
    )
    result = train(exp)
    recurrent = result.models["agent_0"]
    assert recurrent.num_timesteps == 16 and result.models["agent_1"].num_timesteps == 32
    assert len(calls) >= 10  # it drove on while PPO finished its 32-step rollout
    first_state, first_start, _ = calls[0]
    assert all(np.array_equal(a, b.numpy()) for a, b in zip(first_state, recurrent._last_lstm_states.pi, strict=True))
    assert np.array_equal(first_start, recurrent._last_episode_starts)
    assert np.abs(first_state[0]).sum() > 0
    for (_, _, previous), (state, start, _) in itertools.pairwise(calls):
        if start[0]:  # a new episode: from zeros
            assert state is None
        else:
            assert state is previous


def test_models_log_through_sb3_logger(tmp_path):
    env = {"vehicles_count": 6, "vehicles_density": 2, "duration": 8, "controlled_vehicles": 2}
    exp = experiment("dqn,ppo", env, episodes=8)
    train(exp, log_dir=lambda agent: tmp_path / agent)
    for agent in ("agent_0", "agent_1"):
        progress = pd.read_csv(tmp_path / agent / "progress.csv")
        assert "rollout/ep_rew_mean" in progress.columns
        assert progress["rollout/ep_rew_mean"].notna().any()
        assert list((tmp_path / agent).glob("events.out.tfevents.*"))


def test_models_are_seeded_by_agent_index():
    exp = experiment("dqn", {"vehicles_count": 4}, episodes=1)
    from ind_sb3.envs.multi_agent import HighwayMultiAgentEnv

    models = build_models(exp, HighwayMultiAgentEnv(exp.env_id, exp.env))
    assert [m.seed for m in models.values()] == [3, 4, 5]
    weights = [next(iter(m.policy.state_dict().values())) for m in models.values()]
    assert not torch.equal(weights[0], weights[1])


def test_model_error_reaches_the_caller():
    class Boom(RuntimeError):
        pass

    from stable_baselines3.common.callbacks import BaseCallback

    class Explode(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps >= 5:
                raise Boom("diverged")
            return True

    from ind_sb3.envs.multi_agent import HighwayMultiAgentEnv
    from ind_sb3.learners.coordinator import Coordinator

    exp = experiment("dqn", {"vehicles_count": 4, "controlled_vehicles": 2}, episodes=3)
    env = HighwayMultiAgentEnv(exp.env_id, exp.env)
    models = build_models(exp, env)
    coordinator = Coordinator(env, models, seed=0, callbacks={"agent_1": Explode()})
    with pytest.raises(Boom, match="diverged"):
        coordinator.learn(episodes=3)
    assert np.isfinite(models["agent_0"].num_timesteps)
    assert live_learners() == 0  # agent_0's learn(), suspended when agent_1 raised, was ended too


@pytest.mark.parametrize("interrupt", [KeyboardInterrupt, SystemExit])
def test_interrupt_inside_a_model_stops_every_learn(interrupt):
    from stable_baselines3.common.callbacks import BaseCallback

    class Interrupt(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps >= 3:
                raise interrupt()
            return True

    from ind_sb3.envs.multi_agent import HighwayMultiAgentEnv
    from ind_sb3.learners.coordinator import Coordinator

    exp = experiment("dqn", {"vehicles_count": 4, "controlled_vehicles": 2}, episodes=2)
    env = HighwayMultiAgentEnv(exp.env_id, exp.env)
    coordinator = Coordinator(env, build_models(exp, env), seed=0, callbacks={"agent_0": Interrupt()})
    with pytest.raises(interrupt):
        coordinator.learn(episodes=2)
    assert live_learners() == 0


def test_grad_mode_is_per_model_across_switches():
    """A model that hands over inside ``torch.no_grad()`` does not switch gradients off for the coordinator."""
    from greenlet import getcurrent, greenlet

    from ind_sb3.learners.coordinator import _switch

    seen = []
    main = getcurrent()

    def model() -> None:
        with torch.no_grad():
            _switch(main, "in no_grad")
            seen.append(torch.is_grad_enabled())  # back in the model: still inside its no_grad block

    child = greenlet(model)
    assert _switch(child) == "in no_grad"
    assert torch.is_grad_enabled()
    _switch(child, None)
    assert seen == [False] and child.dead and torch.is_grad_enabled()
