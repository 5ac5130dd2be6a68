"""Shared fixtures: small, fast env configs (the paper's observation and actions, fewer vehicles, short episodes)."""

from __future__ import annotations

import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
import torch

SMALL_ENV: dict[str, Any] = {"vehicles_count": 6, "duration": 12}


#: Tests of several seconds each (measured on the 2-core machine) that the default run leaves out: they carry the
#: ``expensive`` marker and run with ``pytest -m expensive`` (and in CI). Where a cheaper sibling exists (another
#: parameter, a shorter scene, the in-process variant) it stays in the default run. Node ids relative to tests/; a
#: listed id that no longer exists fails the collection of the whole suite, so the list cannot go stale.
EXPENSIVE = frozenset(
    {
        "test_benchmark.py::test_a_quick_check_does_not_land_in_the_experiments_board",
        "test_benchmark.py::test_cells_fill_the_leaderboard_and_rerun_resumes",
        "test_checkpoint.py::test_resume_refusals_are_one_line",
        "test_checkpoint.py::test_resumed_run_equals_uninterrupted_run[episode-train-freq]",
        "test_checkpoint.py::test_resumed_run_equals_uninterrupted_run[qrdqn-episode-train-freq]",
        "test_checkpoint.py::test_resumed_run_equals_uninterrupted_run[qrdqn-step-train-freq]",
        "test_cli.py::test_binary_config_has_no_traceback_from_the_command_line",
        "test_collisions.py::test_dense_traffic_trajectories_are_bit_identical_through_the_batch",
        "test_collisions.py::test_stock_fallback_is_bit_identical",
        "test_continuous.py::test_mixed_continuous_learners_train_and_their_records_evaluate",
        "test_coordinator.py::test_one_agent_run_is_sb3_learn_on_stock_highway_env[dqn-100]",
        "test_coordinator.py::test_one_agent_run_is_sb3_learn_on_stock_highway_env[qrdqn-100]",
        "test_coordinator.py::test_one_agent_run_is_sb3_learn_on_stock_highway_env[recurrentppo-70]",
        "test_crash_penalty.py::test_models_learn_from_the_close_call_penalty_and_records_keep_the_envs[independent]",
        "test_crash_penalty.py::test_models_learn_from_the_close_call_penalty_and_records_keep_the_envs[parameter-sharing]",
        "test_env.py::test_every_agent_gets_its_own_hand_computed_reward[False]",
        "test_evaluate.py::test_foreign_folder_is_rejected_without_traceback",
        "test_fast_sim.py::test_light_traffic_is_bit_identical",
        "test_heldout.py::test_a_resume_uses_the_recorded_curve_settings",
        "test_heldout.py::test_a_resumed_run_writes_the_uninterrupted_runs_evaluations",
        "test_heldout.py::test_evaluations_do_not_change_independent_training",
        "test_heldout.py::test_evaluations_do_not_change_parameter_sharing_training[ppo]",
        "test_heldout.py::test_the_last_point_is_the_saved_models_and_every_row_is_unique[episodes]",
        "test_heldout.py::test_the_last_point_is_the_saved_models_and_every_row_is_unique[timesteps]",
        "test_interrupts.py::test_repeated_ctrl_c_lets_the_run_finish_its_save[2]",
        "test_interrupts.py::test_repeated_ctrl_c_lets_the_run_finish_its_save[30]",
        "test_leaderboard.py::test_cli_on_the_issue_board_keeps_rankings_and_existing_plots",
        "test_leaderboard.py::test_cli_prints_ranked_table_and_writes_both_pngs",
        "test_leaderboard.py::test_sigkill_mid_append_leaves_only_complete_rows",
        "test_leaderboard_runs.py::test_cli_does_not_replace_figures_with_fewer_runs",
        "test_leaderboard_runs.py::test_cli_draws_the_figures_and_prints_the_tables",
        "test_observation.py::test_random_traffic_states[f0,normal=True,absolu=False,order=sorted,clip=True,see_be=False,vehicl=5,includ=True,observ=False,lazyrange]",
        "test_observation.py::test_whole_trajectories[shuffled-False]",
        "test_observation.py::test_whole_trajectories[shuffled-True]",
        "test_observation.py::test_whole_trajectories[sorted-True]",
        "test_replay.py::test_a_replayed_episode_is_the_evaluated_one_even_for_a_stateful_policy",
        "test_replay.py::test_replay_all_sorts_every_crash_of_the_evaluation",
        "test_replay.py::test_the_crash_search_finds_the_evaluations_crashes_in_order",
        "test_reproduce.py::test_a_row_is_made_again_equal_and_the_board_is_only_read",
        "test_reproduce.py::test_every_committed_row_is_made_by_a_committed_experiment",
        "test_run_cli.py::test_cli_errors_have_no_traceback",
        "test_run_cli.py::test_ctrl_c_keeps_the_models_and_episodes_trained_so_far",
        "test_scenario_intersection.py::test_every_agent_gets_its_own_reference_reward_and_end",
        "test_scenario_intersection.py::test_idm_baseline_keeps_routes_and_drives_through",
        "test_scenario_intersection.py::test_one_agent_equals_stock_intersection_env[False]",
        "test_scenario_intersection.py::test_one_agent_equals_stock_intersection_env[True]",
        "test_scenario_intersection.py::test_one_agent_equals_stock_with_highway_envs_own_idm_class",
        "test_scenario_intersection.py::test_pettingzoo_api_seed_and_fast_paths",
        "test_scenario_intersection.py::test_traffic_keeps_spawning_and_leaving",
        "test_scenario_merge.py::TestMergeContract::test_fast_observation_and_simulation_change_nothing",
        "test_scenario_merge.py::test_idm_baseline_drives_through_the_merge",
        "test_scenario_roundabout.py::TestRoundaboutContract::test_every_agent_gets_its_own_reference_reward",
        "test_scenario_roundabout.py::TestRoundaboutContract::test_fast_observation_and_simulation_change_nothing",
        "test_scenario_roundabout.py::TestRoundaboutContract::test_one_agent_equals_stock",
        "test_scenario_roundabout.py::TestRoundaboutContract::test_one_agent_training_is_sb3_learn_on_stock",
        "test_scenario_roundabout.py::test_idm_baseline_keeps_its_route_and_gets_through",
        "test_scenario_roundabout.py::test_leaving_by_the_exit_is_a_success",
        "test_tune.py::test_a_study_runs_the_registrys_own_space_and_exports[a2c-continuous]",
        "test_tune.py::test_a_study_runs_the_registrys_own_space_and_exports[ddpg-continuous]",
        "test_tune.py::test_a_study_runs_the_registrys_own_space_and_exports[dqn-discrete]",
        "test_tune.py::test_a_study_runs_the_registrys_own_space_and_exports[ppo-continuous]",
        "test_tune.py::test_a_study_runs_the_registrys_own_space_and_exports[ppo-discrete]",
        "test_tune.py::test_a_study_runs_the_registrys_own_space_and_exports[qrdqn-discrete]",
        "test_tune.py::test_a_study_runs_the_registrys_own_space_and_exports[recurrentppo-continuous]",
        "test_tune.py::test_a_study_runs_the_registrys_own_space_and_exports[recurrentppo-discrete]",
        "test_tune.py::test_a_study_runs_the_registrys_own_space_and_exports[td3-continuous]",
        "test_tune.py::test_a_study_runs_the_registrys_own_space_and_exports[trpo-continuous]",
        "test_tune.py::test_a_study_runs_the_registrys_own_space_and_exports[trpo-discrete]",
        "test_tune.py::test_export_of_another_study_is_never_replaced",
        "test_tune.py::test_hyperband_prunes_at_its_rungs_up_to_the_full_budget",
        "test_tune.py::test_study_end_to_end_outputs_export_and_resume",
        "test_tune.py::test_worker_processes_share_the_journal_study_and_its_budget",
        "test_tune.py::test_workers_started_together_on_new_sqlite_databases_all_open_it",
    }
)


@pytest.hookimpl(tryfirst=True)  # before -m deselects
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    found = set()
    for item in items:
        nodeid = item.nodeid.removeprefix("tests/")
        if nodeid in EXPENSIVE:
            item.add_marker(pytest.mark.expensive)
            found.add(nodeid)
    whole_suite = {Path(arg).resolve() for arg in config.args} == {Path(__file__).parent}
    stale = EXPENSIVE - found
    if whole_suite and stale and not config.option.keyword:
        raise pytest.UsageError(f"tests/conftest.py EXPENSIVE lists tests that do not exist: {sorted(stale)}")


def stock_single_agent_config(env_config: dict[str, Any]) -> dict[str, Any]:
    """The highway-env config of the stock single-agent env equal to ind_sb3's one-agent env."""
    config = dict(env_config)
    config["observation"] = dict(env_config["observation"])
    config["action"] = dict(env_config["action"])
    return config


@pytest.fixture
def small_env_config() -> dict[str, Any]:
    return dict(SMALL_ENV)


@pytest.fixture
def one_torch_thread() -> Iterator[None]:
    """One torch intra-op thread: bit-for-bit comparisons need the same count on both sides, and tiny networks on a
    busy machine lose more to thread contention than they gain."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def start_run_until_episodes(out: Path, args: list[str], episodes: int = 3) -> tuple[subprocess.Popen, Path]:
    """Start ``python -m ind_sb3.run ARGS --episodes 10000 --out OUT`` and wait until ``episodes`` shared episodes
    of its 3 agents are in its episodes.csv; return the process and that file."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "ind_sb3.run", *args, "--episodes", "10000", "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        found = list(out.glob("*/episodes.csv"))
        if found and len(found[0].read_text().splitlines()) > 3 * episodes:  # header + 3 agents x episodes
            return proc, found[0]
        time.sleep(0.2)
    raise AssertionError(f"no {episodes} episodes written: {proc.communicate()}")


def assert_same_episodes(env_a: Any, env_b: Any, seeds: list[int], n_actions: int) -> int:
    """Drive two multi-agent envs with the same seeded random actions; every returned value must be equal.

    :return: the number of steps compared
    """
    import numpy as np

    rng = np.random.default_rng(0)
    steps = 0
    for seed in seeds:
        obs_a, _ = env_a.reset(seed=seed)
        obs_b, _ = env_b.reset(seed=seed)
        assert obs_a.keys() == obs_b.keys() and all(np.array_equal(obs_a[a], obs_b[a]) for a in obs_a)
        while env_a.agents:
            actions = {agent: int(rng.integers(n_actions)) for agent in env_a.agents}
            result_a, result_b = env_a.step(actions), env_b.step(actions)
            steps += 1
            assert all(np.array_equal(result_a[0][a], result_b[0][a]) for a in result_a[0])
            assert result_a[1:] == result_b[1:]  # rewards, terminations, truncations, infos
            assert env_a.agents == env_b.agents
        assert not env_b.agents
    return steps


def check_scenario_env(env_id: str, config: dict[str, Any], num_cycles: int, seeds: list[int]) -> None:
    """PettingZoo's API and seed tests, and the same episodes with ind_sb3's fast paths on and off."""
    from pettingzoo.test import parallel_api_test, parallel_seed_test

    from ind_sb3.envs.multi_agent import make_env

    parallel_api_test(make_env(env_id, config=config), num_cycles=num_cycles)
    parallel_seed_test(lambda: make_env(env_id, config=config), num_cycles=num_cycles // 2)
    fast = make_env(env_id, config=config, fast_observation=True, fast_simulation=True)
    stock = make_env(env_id, config=config, fast_observation=False, fast_simulation=False)
    assert assert_same_episodes(fast, stock, seeds, n_actions=int(fast.action_space("agent_0").n)) > 10
    # A deep copy of the highway-env env (which highway-env supports) spawns on its own road, not the original's.
    import copy

    vehicles = list(fast.core.road.vehicles)
    copied = copy.deepcopy(fast.core)
    copied.reset(seed=seeds[0])
    assert fast.core.road.vehicles == vehicles
    assert all(v.road is copied.road and v in copied.road.vehicles for v in copied.controlled_vehicles)


def compare_with_stock(
    env: Any, stock: Any, seeds: list[int], choose: Callable[[], int], to_stock: Callable[[int], Any] = int
) -> list[dict[str, Any]]:
    """Step ind_sb3's one-agent env and the stock env alike; observations, rewards and ends must be equal.

    :param choose: the next action of the agent
    :param to_stock: the stock env's form of that action
    :return: the agent's last info of every episode
    """
    import numpy as np

    last_infos = []
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        stock_obs, _ = stock.reset(seed=seed)
        assert np.array_equal(obs["agent_0"], stock_obs)
        done = False
        while not done:
            action = choose()
            obs, rewards, terminations, truncations, infos = env.step({"agent_0": action})
            stock_obs, reward, terminated, truncated, _ = stock.step(to_stock(action))
            assert np.array_equal(obs["agent_0"], stock_obs)
            assert rewards["agent_0"] == reward
            assert terminations["agent_0"] == terminated
            assert truncations["agent_0"] == (truncated and not terminated)
            done = terminated or truncated
            assert (env.agents == []) == done
        last_infos.append(infos["agent_0"])
    return last_infos
