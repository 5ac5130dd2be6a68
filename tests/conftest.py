"""Fixtures and collection hooks of the tests: the ``expensive`` marker of the slow tests, one torch thread.

Shared helper functions live in tests/helpers.py (no test module imports another, nor this file).
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
import torch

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
        "test_crash_penalty.py::test_models_learn_from_the_close_call_penalty_and_records_keep_the_envs[independent]",
        "test_crash_penalty.py::test_models_learn_from_the_close_call_penalty_and_records_keep_the_envs[parameter-sharing]",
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
        "test_scenario_highway.py::TestHighwayContract::test_fast_observation_and_simulation_change_nothing",
        "test_scenario_highway.py::TestHighwayContract::test_one_agent_training_is_sb3_learn_on_stock[dqn-100]",
        "test_scenario_highway.py::TestHighwayContract::test_one_agent_training_is_sb3_learn_on_stock[qrdqn-100]",
        "test_scenario_highway.py::TestHighwayContract::test_one_agent_training_is_sb3_learn_on_stock[recurrentppo-70]",
        "test_scenario_intersection.py::TestIntersectionContract::test_every_agent_gets_its_own_reference_signals",
        "test_scenario_intersection.py::TestIntersectionContract::test_fast_observation_and_simulation_change_nothing",
        "test_scenario_intersection.py::TestIntersectionContract::test_one_agent_equals_stock[False]",
        "test_scenario_intersection.py::TestIntersectionContract::test_one_agent_equals_stock[True]",
        "test_scenario_intersection.py::TestIntersectionContract::test_one_agent_training_is_sb3_learn_on_stock[dqn-100]",
        "test_scenario_intersection.py::TestIntersectionContract::test_pettingzoo_api",
        "test_scenario_intersection.py::test_idm_baseline_keeps_routes_and_drives_through",
        "test_scenario_intersection.py::test_one_agent_equals_stock_with_highway_envs_own_idm_class",
        "test_scenario_intersection.py::test_traffic_keeps_spawning_and_leaving",
        "test_scenario_merge.py::TestMergeContract::test_fast_observation_and_simulation_change_nothing",
        "test_scenario_merge.py::test_idm_baseline_drives_through_the_merge",
        "test_scenario_roundabout.py::TestRoundaboutContract::test_every_agent_gets_its_own_reference_signals",
        "test_scenario_roundabout.py::TestRoundaboutContract::test_fast_observation_and_simulation_change_nothing",
        "test_scenario_roundabout.py::TestRoundaboutContract::test_one_agent_equals_stock[False]",
        "test_scenario_roundabout.py::TestRoundaboutContract::test_one_agent_equals_stock[True]",
        "test_scenario_roundabout.py::TestRoundaboutContract::test_one_agent_training_is_sb3_learn_on_stock[dqn-100]",
        "test_scenario_roundabout.py::TestRoundaboutContract::test_one_agent_training_is_sb3_learn_on_stock[ppo-70]",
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


@pytest.fixture
def one_torch_thread() -> Iterator[None]:
    """One torch intra-op thread: bit-for-bit comparisons need the same count on both sides, and tiny networks on a
    busy machine lose more to thread contention than they gain."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)
