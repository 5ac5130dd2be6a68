"""The paper's CNN extractor: shapes, use inside every registered algorithm's policy, save and load."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from gymnasium import spaces
from sb3_contrib import QRDQN
from stable_baselines3 import DQN, PPO

from ind_sb3.features import KinematicsCNN
from ind_sb3.learners.agents import build_model
from ind_sb3.learners.coordinator import AgentVecEnv

OBS = spaces.Box(-np.inf, np.inf, shape=(5, 6), dtype=np.float32)
ACT = spaces.Discrete(5)


def test_paper_architecture_and_shapes():
    cnn = KinematicsCNN(OBS)
    conv, act, flat = cnn.cnn
    assert isinstance(conv, torch.nn.Conv2d) and conv.in_channels == 1 and conv.out_channels == 64
    assert conv.kernel_size == (2, 2) and isinstance(act, torch.nn.LeakyReLU) and isinstance(flat, torch.nn.Flatten)
    linear, relu = cnn.linear
    assert linear.in_features == 64 * 4 * 5 and linear.out_features == 64 and isinstance(relu, torch.nn.ReLU)
    out = cnn(torch.zeros(7, 5, 6))
    assert out.shape == (7, 64) and (out >= 0).all()


@pytest.mark.parametrize(
    ("kwargs", "flat"),
    [({"n_filters": 16, "features_dim": 32}, 16 * 4 * 5), ({"kernel_size": 3}, 64 * 3 * 4)],
)
def test_configurable_width(kwargs, flat):
    cnn = KinematicsCNN(OBS, **kwargs)
    assert cnn.linear[0].in_features == flat
    assert cnn(torch.zeros(2, 5, 6)).shape == (2, kwargs.get("features_dim", 64))


def test_kernel_larger_than_observation_is_rejected():
    with pytest.raises(ValueError, match=r"extractor\.kernel_size=7 does not fit the 5 x 6 observation"):
        KinematicsCNN(OBS, kernel_size=7)


def test_dqn_q_head_and_ppo_policy_head(tmp_path):
    obs = np.random.default_rng(0).normal(size=(3, 5, 6)).astype(np.float32)
    dqn = build_model("dqn", AgentVecEnv(OBS, ACT), seed=0)
    assert isinstance(dqn.q_net.features_extractor, KinematicsCNN)
    assert isinstance(dqn.q_net_target.features_extractor, KinematicsCNN)
    assert dqn.q_net.features_extractor is not dqn.q_net_target.features_extractor
    q_values = dqn.q_net(torch.as_tensor(obs))
    assert q_values.shape == (3, 5)
    assert dqn.q_net.q_net[0].in_features == 64  # Q head directly on the 64 ReLU units

    ppo = build_model("ppo", AgentVecEnv(OBS, ACT), seed=0)
    assert isinstance(ppo.policy.features_extractor, KinematicsCNN)
    distribution = ppo.policy.get_distribution(torch.as_tensor(obs))
    probs = distribution.distribution.probs
    assert probs.shape == (3, 5) and torch.allclose(probs.sum(-1), torch.ones(3))
    assert ppo.policy.predict_values(torch.as_tensor(obs)).shape == (3, 1)

    for model, cls in ((dqn, DQN), (ppo, PPO)):
        path = tmp_path / f"{cls.__name__}.zip"
        model.save(path)
        loaded = cls.load(path, device="cpu")
        extractor = loaded.q_net.features_extractor if cls is DQN else loaded.policy.features_extractor
        assert isinstance(extractor, KinematicsCNN)
        expected, _ = model.predict(obs, deterministic=True)
        got, _ = loaded.predict(obs, deterministic=True)
        assert np.array_equal(expected, got)


def test_qrdqn_quantile_head_and_its_target_copy(tmp_path):
    obs = np.random.default_rng(1).normal(size=(3, 5, 6)).astype(np.float32)
    qrdqn = build_model("qrdqn", AgentVecEnv(OBS, ACT), seed=0)
    assert isinstance(qrdqn.quantile_net.features_extractor, KinematicsCNN)
    assert isinstance(qrdqn.quantile_net_target.features_extractor, KinematicsCNN)
    assert qrdqn.quantile_net.features_extractor is not qrdqn.quantile_net_target.features_extractor
    assert qrdqn.n_quantiles == 25  # qrdqn.yml's policy_kwargs, not the library's 200
    (head,) = qrdqn.quantile_net.quantile_net  # net_arch=[]: one linear layer on the 64 ReLU units
    assert head.in_features == 64 and head.out_features == 5 * 25
    assert qrdqn.quantile_net(torch.as_tensor(obs)).shape == (3, 25, 5)

    path = tmp_path / "QRDQN.zip"
    qrdqn.save(path)
    loaded = QRDQN.load(path, device="cpu")
    assert isinstance(loaded.quantile_net.features_extractor, KinematicsCNN) and loaded.n_quantiles == 25
    expected, _ = qrdqn.predict(obs, deterministic=True)
    got, _ = loaded.predict(obs, deterministic=True)
    assert np.array_equal(expected, got)


@pytest.mark.parametrize("algo", ["a2c", "trpo"])
def test_a2c_and_trpo_policy_and_value_heads_on_one_cnn(algo, tmp_path):
    obs = np.random.default_rng(2).normal(size=(3, 5, 6)).astype(np.float32)
    model = build_model(algo, AgentVecEnv(OBS, ACT), seed=0)
    assert isinstance(model.policy.features_extractor, KinematicsCNN)
    # net_arch=[]: the linear heads sit directly on the 64 ReLU units.
    assert model.policy.action_net.in_features == 64 and model.policy.action_net.out_features == 5
    assert model.policy.value_net.in_features == 64
    assert model.policy.predict_values(torch.as_tensor(obs)).shape == (3, 1)
    path = tmp_path / f"{algo}.zip"
    model.save(path)
    loaded = type(model).load(path, device="cpu")
    assert isinstance(loaded.policy.features_extractor, KinematicsCNN)
    assert np.array_equal(model.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0])


def test_recurrentppo_lstm_between_the_cnn_and_the_heads(tmp_path):
    obs = np.random.default_rng(3).normal(size=(3, 5, 6)).astype(np.float32)
    model = build_model("recurrentppo", AgentVecEnv(OBS, ACT), seed=0)
    policy = model.policy
    assert isinstance(policy.features_extractor, KinematicsCNN)
    # recurrentppo.yml's lstm_hidden_size 64 over the CNN's 64 features, a critic LSTM of its own, linear heads.
    for lstm in (policy.lstm_actor, policy.lstm_critic):
        assert lstm.input_size == 64 and lstm.hidden_size == 64 and lstm.num_layers == 1
    assert policy.action_net.in_features == 64 and policy.value_net.in_features == 64
    # The state carries across steps: the same observation after another one gives another state.
    first, state = model.predict(obs[:1], episode_start=np.array([True]), deterministic=True)
    _, again = model.predict(obs[:1], state=state, episode_start=np.array([False]), deterministic=True)
    assert state[0].shape == (1, 1, 64) and not np.array_equal(state[0], again[0])

    path = tmp_path / "recurrentppo.zip"
    model.save(path)
    loaded = type(model).load(path, device="cpu")
    assert isinstance(loaded.policy.features_extractor, KinematicsCNN)
    got, got_state = loaded.predict(obs[:1], episode_start=np.array([True]), deterministic=True)
    assert np.array_equal(first, got) and np.array_equal(state[0], got_state[0])
