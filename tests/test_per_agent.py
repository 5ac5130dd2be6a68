"""Settings of single agents (an experiment's ``per_agent``): each agent's model gets its own hyperparameters and
extractor over the experiment's, exactly as a ``--per-agent`` tuning trial builds them; bad entries are one-line
errors."""

from __future__ import annotations

from typing import Any

import pytest
import torch

from ind_sb3.config import ConfigError
from ind_sb3.experiment import agent_settings, agent_specs
from ind_sb3.learners.training import check_buildable, train
from ind_sb3.results.hashes import config_hash

from .helpers import CHECKPOINT_HYPERPARAMS, checkpoint_experiment, same_weights

REAR = {"agent_1": {"hyperparams": {"gamma": 0.5, "learning_rate": 3e-3}, "extractor": {"n_filters": 8}}}


def experiment(per_agent: Any = None, **changes: Any):
    return checkpoint_experiment(**{"episodes": 4, "per_agent": per_agent, **changes})


def test_an_agents_entry_changes_its_model_only():
    exp = experiment({"agent_2": {"hyperparams": {"gamma": 0.5}, "extractor": {"n_filters": 8}}})
    settings = agent_settings(exp)
    assert settings["agent_2"][0] == {**CHECKPOINT_HYPERPARAMS["dqn"], "gamma": 0.5}
    assert settings["agent_0"][0] == CHECKPOINT_HYPERPARAMS["dqn"] and settings["agent_2"][1] == {"n_filters": 8}
    specs = {spec["agent"]: spec["kwargs"] for spec in agent_specs(exp)}
    assert specs["agent_2"]["gamma"] == 0.5 and specs["agent_0"]["gamma"] != 0.5
    torch.set_num_threads(1)
    models = train(exp).models
    assert models["agent_2"].gamma == 0.5 and models["agent_0"].gamma != 0.5
    assert models["agent_2"].policy.q_net.features_extractor.cnn[0].out_channels == 8
    assert models["agent_0"].policy.q_net.features_extractor.cnn[0].out_channels == 64


def test_per_agent_settings_train_what_a_per_agent_tuning_trial_trains():
    torch.set_num_threads(1)
    exp = experiment(REAR, algo="dqn")
    from_yaml = train(exp)
    plain = experiment(algo="dqn")
    params = {agent: (dict(CHECKPOINT_HYPERPARAMS["dqn"]), {}) for agent in ("agent_0", "agent_1", "agent_2")}
    params["agent_1"] = ({**CHECKPOINT_HYPERPARAMS["dqn"], **REAR["agent_1"]["hyperparams"]}, {"n_filters": 8})
    from_params = train(plain, params=params)
    for agent, model in from_yaml.models.items():
        assert same_weights(model, from_params.models[agent]), agent
    assert [r.__dict__ for r in from_yaml.records] == [r.__dict__ for r in from_params.records]


def test_per_agent_is_part_of_the_setup_hash():
    assert config_hash(vars(experiment())) == config_hash(vars(experiment({})))
    assert config_hash(vars(experiment(REAR))) != config_hash(vars(experiment()))


@pytest.mark.parametrize(
    ("per_agent", "message"),
    [
        ({"agent_3": {"hyperparams": {"gamma": 0.5}}}, "per_agent: unknown agent 'agent_3'.*agent_0, agent_1, agent_2"),
        ({"agent_0": {"gamma": 0.5}}, "unknown per_agent.agent_0 key 'gamma'"),
        ({"agent_1": {"hyperparams": {"exploration_fraction": 0.5}}}, r"per_agent.agent_1.hyperparams \(ppo\)"),
        ({"agent_0": {"extractor": {"n_filter": 8}}}, r"per_agent.agent_0.extractor \(dqn\): unknown extractor key"),
        ({"agent_0": "fast"}, "per_agent.agent_0 must be a mapping"),
        (["agent_0"], "per_agent must map agent names"),
    ],
)
def test_bad_entries_are_one_line_errors(per_agent, message):
    with pytest.raises(ConfigError, match=message) as error:
        experiment(per_agent)
    assert "\n" not in str(error.value)


def test_an_entry_that_cannot_build_is_named_and_sharing_refuses_per_agent():
    with pytest.raises(ConfigError, match=r"^per_agent.agent_1: extractor.kernel_size=9 is larger") as error:
        check_buildable(experiment({"agent_1": {"extractor": {"kernel_size": 9}}}))
    assert "\n" not in str(error.value)
    with pytest.raises(ConfigError, match="per_agent: not with parameter sharing"):
        check_buildable(experiment(REAR, algo="dqn"), shared=True)
