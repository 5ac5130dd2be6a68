"""A curriculum over traffic (``ind_sb3.envs.curriculum``): phases change the training env's traffic at the episodes
they name, a resumed run continues through them as the uninterrupted run does, and bad phases are one-line errors."""

from __future__ import annotations

from typing import Any

import pytest
import torch

from ind_sb3.config import ConfigError
from ind_sb3.envs.curriculum import traffic_at
from ind_sb3.envs.multi_agent import HighwayMultiAgentEnv
from ind_sb3.experiment import load_experiment
from ind_sb3.learners.training import check_buildable, train
from ind_sb3.results.hashes import config_hash

from .helpers import CHECKPOINT_ENV, checkpoint_experiment, resumed_after_interrupt, same_weights

#: Episodes 0-1 with 2 other vehicles, 2-4 with 4, 5-7 with the task's 6 (CHECKPOINT_ENV).
PHASES = [
    {"episodes": 2, "env": {"vehicles_count": 2}},
    {"episodes": 3, "env": {"vehicles_count": 4, "vehicles_density": 1}},
]


def experiment(curriculum: Any = None, **changes: Any):
    return checkpoint_experiment(**{"curriculum": curriculum, **changes})


@pytest.fixture
def resets(monkeypatch):
    """Each reset's (configured vehicles_count, vehicles on the road besides the controlled ones)."""
    seen: list[tuple[int, int]] = []
    reset = HighwayMultiAgentEnv.reset

    def recording(self, *args, **kwargs):
        result = reset(self, *args, **kwargs)
        others = len(self.core.road.vehicles) - len(self.core.controlled_vehicles)
        seen.append((self.core.config["vehicles_count"], others))
        return result

    monkeypatch.setattr(HighwayMultiAgentEnv, "reset", recording)
    return seen


def test_phases_set_the_traffic_of_their_episodes(resets):
    torch.set_num_threads(1)
    result = train(experiment(PHASES))
    assert result.progress.episodes == 8
    assert [count for count, _ in resets] == [2, 2, 4, 4, 4, 6, 6, 6]
    assert [others for _, others in resets] == [2, 2, 4, 4, 4, 6, 6, 6]  # highway-env placed what was configured
    # The evaluations' env is the task's: the experiment's env is untouched.
    assert experiment(PHASES).env["vehicles_count"] == 6


def test_traffic_at_reads_phases_then_the_task():
    task = {"vehicles_count": 6, "vehicles_density": 2}
    assert [traffic_at(PHASES, e, task)["vehicles_count"] for e in range(7)] == [2, 2, 4, 4, 4, 6, 6]
    assert traffic_at(PHASES, 0, task) == {"vehicles_count": 2, "vehicles_density": 2}
    assert traffic_at(PHASES, 5, task) == task
    assert traffic_at([], 0, task) == {}


def test_a_phase_with_the_tasks_own_traffic_changes_nothing():
    torch.set_num_threads(1)
    plain = train(experiment())
    same = train(experiment([{"episodes": 3, "env": {"vehicles_count": CHECKPOINT_ENV["vehicles_count"]}}]))
    assert [r.__dict__ for r in plain.records] == [r.__dict__ for r in same.records]
    for agent, model in plain.models.items():
        assert same_weights(model, same.models[agent])
    other = train(experiment(PHASES))
    assert [r.__dict__ for r in other.records] != [r.__dict__ for r in plain.records]


def test_a_run_resumed_inside_a_phase_equals_the_uninterrupted_run(tmp_path, resets):
    """Checkpoint at episode 3 (inside phase 1), killed after episode 4, resumed: it drives phase 1's traffic to its
    end, then the task's, and ends with the uninterrupted run's weights and episodes."""
    torch.set_num_threads(1)
    uninterrupted = train(experiment(PHASES))
    resets.clear()
    resumed = resumed_after_interrupt(lambda: experiment(PHASES), tmp_path)
    # The killed run's episodes 0-3, then the resumed run's 3-7.
    assert [count for count, _ in resets] == [2, 2, 4, 4, 4, 4, 6, 6, 6]
    assert resumed.progress.episodes == uninterrupted.progress.episodes == 8
    for agent, model in uninterrupted.models.items():
        assert same_weights(resumed.models[agent], model), agent
    assert [r.__dict__ for r in resumed.records] == [r.__dict__ for r in uninterrupted.records if r.episode >= 3]


def test_the_curriculum_is_part_of_the_setup_hash():
    assert config_hash(vars(experiment())) == config_hash(vars(experiment([])))
    assert config_hash(vars(experiment(PHASES))) != config_hash(vars(experiment()))


@pytest.mark.parametrize(
    ("curriculum", "changes", "message"),
    [
        (PHASES, {"episodes": None, "timesteps": 100}, "curriculum needs an episode budget"),
        ([{"episodes": 2, "env": {"duration": 5}}], {}, "changes env.duration; a phase changes only highway-v0's"),
        ([{"episodes": 2, "env": {"vehicles_count": 2}, "seed": 1}], {}, "unknown curriculum phase 0 key 'seed'"),
        ([{"episodes": 0, "env": {"vehicles_count": 2}}], {}, "curriculum phase 0 episodes must be an integer >= 1"),
        ([{"episodes": 2, "env": {}}], {}, "curriculum phase 0 env must map traffic keys"),
        ([{"episodes": 2, "env": {"vehicles_density": -1}}], {}, "vehicles_density must be a number > 0"),
        ([{"episodes": 5, "env": {"vehicles_count": 2}}] * 2, {}, "take 10 of the 8 training episodes"),
        ({"episodes": 2}, {}, "curriculum must be a list of phases"),
    ],
)
def test_bad_curricula_are_one_line_errors(curriculum, changes, message):
    with pytest.raises(ConfigError, match=message) as error:
        experiment(curriculum, **changes)
    assert "\n" not in str(error.value)


def test_a_scenario_without_traffic_keys_refuses_any_phase():
    with pytest.raises(ConfigError, match="roundabout-v0's traffic: \\(none"):
        load_experiment(
            base={
                "env_id": "roundabout-v0",
                "episodes": 4,
                "curriculum": [{"episodes": 1, "env": {"vehicles_count": 2}}],
            }
        )


def test_parameter_sharing_refuses_a_curriculum():
    with pytest.raises(ConfigError, match="not with parameter sharing"):
        check_buildable(experiment(PHASES, algo="dqn"), shared=True)
    with pytest.raises(ConfigError, match="not with parameter sharing"):
        train(experiment(PHASES, algo="dqn"), shared=True)
