"""Replaying an evaluation episode (``python -m ind_sb3.replay``): the same episode ``evaluate`` recorded, traced."""

from __future__ import annotations

import functools
import math

import pandas as pd
import pytest

from ind_sb3.config import evaluation_seeds
from ind_sb3.envs.multi_agent import HighwayMultiAgentEnv, make_env
from ind_sb3.evaluation.loop import evaluate_policy
from ind_sb3.evaluation.policies import BASELINES, RandomPolicy
from ind_sb3.evaluation.replay import (
    CRASH_KINDS,
    TRACE_COLUMNS,
    StepTrace,
    crash_kind_table,
    crash_kinds,
    film_replay,
    replay_evaluation,
    vehicle_situation,
)
from ind_sb3.replay import main
from ind_sb3.run import main as run_main

from .helpers import IDLE, place

# Light traffic, short: random actions crash in some episodes and not in others.
ENV = {"controlled_vehicles": 3, "vehicles_count": 6, "vehicles_density": 1, "duration": 12}


def small_env(**kwargs) -> HighwayMultiAgentEnv:
    return make_env("highway-v0", ENV, **kwargs)


def evaluated(seed: int, episodes: int) -> pd.DataFrame:
    env = small_env()
    frame = evaluate_policy(RandomPolicy(seed), env, evaluation_seeds(seed, episodes)).frame()
    env.close()
    return frame


def test_a_replayed_episode_is_the_evaluated_one_even_for_a_stateful_policy():
    rows = evaluated(3, 6)
    env = small_env()
    for episode in (0, 4):
        replay = replay_evaluation(functools.partial(RandomPolicy, 3), env, 3, episode=episode)
        expected = rows[rows["episode"] == episode].reset_index(drop=True)
        got = pd.DataFrame([r.__dict__ for r in replay.records])
        pd.testing.assert_frame_equal(got, expected, check_dtype=False)
        assert replay.env_seed == evaluation_seeds(3, 6)[episode]
        # The trace adds up to the records: one row per decision, the rewards summing to the score.
        trace = replay.trace
        assert list(trace.columns) == list(TRACE_COLUMNS)
        for record in replay.records:
            own = trace[trace["agent"] == record.agent]
            assert list(own["step"]) == list(range(1, record.length + 1))
            assert own["reward"].sum() == pytest.approx(record.score)
            assert bool(own["crashed"].iloc[-1]) == record.crashed
            assert not own["crashed"].iloc[:-1].any()
            assert own["crash_with"].iloc[-1] == record.crash_with
            assert set(own["action"]) <= {"LANE_LEFT", "IDLE", "LANE_RIGHT", "FASTER", "SLOWER"}
    env.close()


def test_the_crash_search_finds_the_evaluations_crashes_in_order():
    rows = evaluated(5, 12)
    chosen = rows[rows["crashed"] & ~rows["spawn_crash"]]
    crashed_episodes = sorted(set(chosen["episode"]))
    assert len(crashed_episodes) >= 2, "the fixture should crash in several episodes"
    env = small_env()
    make = functools.partial(RandomPolicy, 5)
    for k in (1, 2):
        replay = replay_evaluation(make, env, 5, crash=k, within=12)
        assert replay.episode == crashed_episodes[k - 1]
        assert set(replay.crashed_agents()) == set(chosen[chosen["episode"] == replay.episode]["agent"])
    agent_0 = sorted(set(chosen[chosen["agent"] == "agent_0"]["episode"]))
    if agent_0:
        assert replay_evaluation(make, env, 5, agent="agent_0", within=12).episode == agent_0[0]
    with pytest.raises(Exception, match=f"{len(crashed_episodes)} of the first 12 episodes"):
        replay_evaluation(make, env, 5, crash=len(crashed_episodes) + 1, within=12)
    env.close()


def test_front_and_rear_neighbours_are_measured_along_the_lane():
    env = make_env("highway-v0", {"controlled_vehicles": 3, "vehicles_count": 0, "lanes_count": 2})
    env.reset(seed=0)
    rear, middle, front = env.core.controlled_vehicles
    place(rear, 0, 100.0, 26.0)
    place(middle, 0, 130.0, 24.0)
    place(front, 0, 150.0, 20.0)
    row = vehicle_situation(env.core, middle)
    assert row["lane"] == 0 and row["speed"] == 24.0 and row["target_speed"] == 24.0
    assert row["front"] == "agent" and row["front_gap"] == pytest.approx(20.0 - middle.LENGTH)
    assert row["front_closing"] == pytest.approx(4.0)
    assert row["front_ttc"] == pytest.approx((20.0 - middle.LENGTH) / 4.0)
    assert row["rear"] == "agent" and row["rear_gap"] == pytest.approx(30.0 - middle.LENGTH)
    assert row["rear_closing"] == pytest.approx(2.0)  # the rear one is 2 m/s faster
    row = vehicle_situation(env.core, front)
    assert row["front"] == "" and math.isnan(row["front_gap"]) and math.isnan(row["front_ttc"])
    row = vehicle_situation(env.core, rear)
    assert row["front_closing"] == pytest.approx(2.0) and row["rear"] == ""
    place(front, 1, 150.0, 20.0)  # the other lane: no longer ahead of the middle one
    assert vehicle_situation(env.core, middle)["front"] == ""
    # The lanes beside: with lanes 0 and 1, lane 0 has no left lane and lane 1 no right one.
    place(front, 1, 134.0, 28.0)  # beside the middle one, 4 m ahead centre to centre: the cars overlap
    row = vehicle_situation(env.core, middle)
    assert math.isnan(row["left_front_gap"]) and math.isnan(row["left_rear_gap"])  # lane 0 is the leftmost
    assert row["right_front_gap"] == 0.0  # bumper to bumper: none
    assert row["right_front_closing"] == pytest.approx(24.0 - 28.0)
    assert math.isnan(row["right_rear_gap"])
    place(front, 1, 95.0, 28.0)  # behind the rear one in the other lane
    row = vehicle_situation(env.core, middle)
    assert math.isnan(row["right_front_gap"]) and row["right_rear_gap"] == pytest.approx(35.0 - middle.LENGTH)
    assert row["right_rear_closing"] == pytest.approx(4.0)  # it comes nearer at 4 m/s
    row = vehicle_situation(env.core, front)  # in lane 1, the rightmost: its left lane holds the other two
    assert math.isnan(row["right_front_gap"]) and math.isnan(row["right_rear_gap"])
    assert row["left_front_gap"] == pytest.approx(5.0 - middle.LENGTH) and math.isnan(row["left_rear_gap"])
    place(front, 0, 150.0, 20.0)
    # The trace records that state before each decision.
    trace = StepTrace()
    trace.episode_start(env, 0, 0)
    trace.before_step(env, {"agent_1": IDLE})
    assert trace._pending["agent_1"]["rear_gap"] == pytest.approx(30.0 - middle.LENGTH)
    assert trace._pending["agent_1"]["action"] == "IDLE"
    env.close()


def trace_row(agent: str, step: int, action: str, crashed: bool = True, **situation) -> dict:
    row = dict.fromkeys(TRACE_COLUMNS, math.nan)
    row.update(episode=0, agent=agent, step=step, action=action, shielded=False, braked=False, crashed=crashed)
    row.update(has_left=True, has_right=True)
    return {**row, **situation}


def test_crashes_are_sorted_by_the_decision_they_came_on():
    rows = [
        trace_row("agent_0", 5, "LANE_RIGHT", right_front_gap=2.0, front_ttc=9.0),  # next to a car
        trace_row("agent_0", 6, "LANE_LEFT", left_rear_gap=0.0, left_front_gap=40.0),  # one is alongside, behind
        trace_row("agent_2", 8, "LANE_LEFT", left_rear_gap=30.0, left_rear_closing=16.0),  # meets it in < 2 s
        trace_row("agent_1", 7, "LANE_LEFT", left_front_gap=30.0, front_ttc=0.8),  # room there, away from a car
        trace_row("agent_2", 3, "LANE_LEFT", left_front_gap=30.0, left_rear_gap=30.0, left_rear_closing=14.0),
        trace_row("agent_1", 3, "LANE_LEFT", left_front_gap=1.0, shielded=True, front_ttc=0.5),  # driven as IDLE
        trace_row("agent_0", 4, "LANE_LEFT", left_front_gap=1.0, braked=True, front_ttc=0.5),  # driven as SLOWER
        trace_row("agent_2", 4, "LANE_RIGHT", right_front_gap=1.0, has_right=False, front_ttc=1.0),  # edge no-op
        trace_row("agent_1", 9, "IDLE", front_ttc=1.9),
        trace_row("agent_1", 8, "FASTER", front_ttc=2.5),
        trace_row("agent_0", 7, "SLOWER"),  # hit from behind: nothing ahead
        trace_row("agent_2", 1, "IDLE", front_ttc=0.1),  # a spawn crash: not counted
        trace_row("agent_0", 2, "LANE_RIGHT", crashed=False, right_front_gap=0.0),  # no crash
    ]
    crashes = crash_kinds(pd.DataFrame(rows, columns=list(TRACE_COLUMNS)))
    assert list(crashes["kind"]) == [
        "cut-in",
        "cut-in",
        "cut-in",
        "late swerve",
        "lane change",
        "too close",
        "too close",
        "too close",
        "too close",
        "other",
        "other",
    ]
    table = crash_kind_table(crashes, ["agent_0", "agent_1", "agent_2"])
    assert list(table.index) == list(CRASH_KINDS)
    assert table.loc["cut-in"].tolist() == [2, 0, 1, 3]
    assert table.loc["too close"].tolist() == [1, 2, 1, 4]
    assert table.loc["other"].tolist() == [1, 1, 0, 2]
    assert int(table["all"].sum()) == 11
    empty = crash_kind_table(crash_kinds(pd.DataFrame(rows[-2:], columns=list(TRACE_COLUMNS))), ["agent_0"])
    assert int(empty.to_numpy().sum()) == 0


def test_replay_all_sorts_every_crash_of_the_evaluation(tmp_path, capsys):
    config = tmp_path / "small.yaml"
    config.write_text("name: small\nepisodes: 1\nenv:\n  vehicles_count: 6\n  vehicles_density: 1\n  duration: 12\n")
    args = ["--baseline", "random", "--config", str(config), "--seed", "5", "--out", str(tmp_path / "random")]
    assert main([*args, "--all", "--within", "12"]) == 0
    out = capsys.readouterr().out
    rows = evaluated(5, 12)
    chosen = rows[rows["crashed"] & ~rows["spawn_crash"]]
    assert out.startswith(f"12 episodes of evaluation seed 5: {len(chosen)} crashes after the first step in 36 ")
    assert "| kind | agent_0 | agent_1 | agent_2 | all | what |" in out
    folder = tmp_path / "random" / "replay" / "seed5__all12"
    crashes = pd.read_csv(folder / "crashes.csv")
    pairs = sorted(zip(crashes["episode"], crashes["agent"], strict=True))
    assert pairs == sorted(zip(chosen["episode"], chosen["agent"], strict=True))
    assert set(crashes["kind"]) <= set(CRASH_KINDS)
    for kind, n in crashes["kind"].value_counts().items():
        assert f"| {kind} | " in out and f" | {n} | {CRASH_KINDS[kind]} |" in out
    assert len(pd.read_csv(folder / "trace.csv")) == int(rows["length"].sum())
    assert "lane_change_shield refused" not in out
    before = (folder / "crashes.csv").read_bytes()
    assert main([*args, "--all", "--within", "12"]) == 2
    assert "already holds a replay of these episodes" in capsys.readouterr().err
    assert (folder / "crashes.csv").read_bytes() == before


def test_the_filmed_episode_is_the_replayed_one(tmp_path):
    import imageio.v2 as imageio

    config = {**ENV, "duration": 2}
    env = make_env("highway-v0", config, render_mode="rgb_array")
    make = BASELINES["idm"]
    replay = replay_evaluation(functools.partial(make, 0), env, 0, episode=1, driver="idm")
    assert set(replay.trace["action"]) == {"idm"}
    film_replay(functools.partial(make, 0), env, replay, tmp_path / "replay.mp4", driver="idm")
    reader = imageio.get_reader(tmp_path / "replay.mp4")
    assert reader.count_frames() >= 2 * 15 and reader.get_data(0).shape[0] == 3 * 150
    reader.close()
    # A replay that does not match what was filmed is an error, not a silent wrong video.
    other = replay_evaluation(functools.partial(make, 0), env, 0, episode=0, driver="idm")
    with pytest.raises(RuntimeError, match="differs from the first replay"):
        film_replay(
            functools.partial(make, 0), env, type(replay)(0, 1, replay.records, other.trace), tmp_path / "x.mp4"
        )
    env.close()


def test_replay_cli_on_a_run_folder(tmp_path, capsys):
    args = ["--episodes", "1", "--out", str(tmp_path), "--no-progress"]
    args += ["--set", "env.vehicles_count=5", "--set", "env.duration=6"]
    assert run_main(args) == 0
    (run_dir,) = tmp_path.iterdir()
    capsys.readouterr()
    assert main([str(run_dir), "--episode", "1", "--last", "0"]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"episode 1 of evaluation seed 0 (env seed {evaluation_seeds(0, 2)[1]}): agent_0 ")
    assert out.count("| step | t [s] | action |") == 3  # every agent with --episode
    written = run_dir / "replay" / "seed0__episode1" / "trace.csv"
    assert f"wrote: {written}" in out
    trace = pd.read_csv(written)
    # The saved models' own evaluation of the same scenes agrees with the replay.
    from ind_sb3.evaluate import main as evaluate_main

    assert evaluate_main([str(run_dir), "--episodes", "2"]) == 0
    rows = pd.read_csv(run_dir / "eval" / "seed0__ep2" / "eval.csv")
    scores = trace.groupby("agent")["reward"].sum()
    for row in rows[rows["episode"] == 1].itertuples():
        assert scores[row.agent] == pytest.approx(row.score, abs=1e-5)
    # The same episode again is refused (nothing replaced) unless --force.
    before = written.read_bytes()
    capsys.readouterr()
    assert main([str(run_dir), "--episode", "1"]) == 2
    err = capsys.readouterr().err
    assert "already holds a replay of this episode" in err and "--force" in err and err.count("\n") == 1
    assert written.read_bytes() == before
    assert main([str(run_dir), "--episode", "1", "--force"]) == 0
    assert written.read_bytes() == before  # deterministic


def test_replay_cli_on_a_baseline_prints_the_crash(tmp_path, capsys):
    config = tmp_path / "small.yaml"
    config.write_text("name: small\nepisodes: 1\nenv:\n  vehicles_count: 6\n  vehicles_density: 1\n  duration: 12\n")
    args = ["--baseline", "random", "--config", str(config), "--seed", "5", "--out", str(tmp_path / "random")]
    assert main([*args, "--last", "3"]) == 0
    out = capsys.readouterr().out
    rows = evaluated(5, 12)
    first = int(rows[rows["crashed"] & ~rows["spawn_crash"]]["episode"].min())
    assert out.startswith(f"episode {first} of evaluation seed 5")
    assert "crashed into" in out and "| step | t [s] | action |" in out
    assert (tmp_path / "random" / "replay" / f"seed5__episode{first}" / "trace.csv").is_file()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["does/not/exist"], "run folder 'does/not/exist' does not exist"),
        ([], "give a run folder, or --baseline NAME"),
        (["--baseline", "expert"], "unknown baseline 'expert'"),
        (["--baseline", "idle", "--crash", "0"], "the crash number must be an integer >= 1"),
        (["--baseline", "idle", "--episode", "-1"], "the episode must be between 0 and"),
        (["--baseline", "idle", "--agent", "agent_7", "--episode", "0"], "unknown agent 'agent_7'"),
        (["--baseline", "idle", "--last", "-2"], "--last must be an integer >= 0"),
        (["--baseline", "idle", "--within", "0"], "the episodes to search must be an integer >= 1"),
        (["--baseline", "idm", "--within", "1"], "0 of the first 1 episodes of evaluation seed 0"),
        (["--baseline", "idle", "--episode", "1", "--crash", "2"], "not allowed with argument"),
        (["--baseline", "idle", "--all", "--video"], "--all sorts the crashes of every agent"),
        (["--baseline", "idle", "--all", "--within", "0"], "--within must be an integer >= 1"),
    ],
)
def test_cli_errors(args, message, capsys, tmp_path):
    assert main([*args, "--out", str(tmp_path)] if args and args[0] == "--baseline" else args) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not (tmp_path / "replay").exists()


def test_replay_cli_films_the_episode(tmp_path, capsys):
    config = tmp_path / "short.yaml"
    config.write_text("name: short\nepisodes: 1\nenv:\n  vehicles_count: 4\n  duration: 2\n")
    out = tmp_path / "idle"
    assert main(["--baseline", "idle", "--config", str(config), "--episode", "0", "--video", "--out", str(out)]) == 0
    folder = out / "replay" / "seed0__episode0"
    assert f"wrote: {folder / 'trace.csv'}, {folder / 'replay.mp4'}" in capsys.readouterr().out
    assert (folder / "replay.mp4").stat().st_size > 1000
    assert set(pd.read_csv(folder / "trace.csv")["action"]) == {"IDLE"}
