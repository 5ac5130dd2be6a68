"""``python -m ind_sb3.tune`` on PostgreSQL: workers sharing a study and its budget; a killed worker's trial.

Needs the server at 127.0.0.1:5432 (user postgres, database test). Without it these tests are skipped, except
when the environment variable CI is set: then a missing server is a failure.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path
from typing import Any

import optuna
import pytest
import yaml
from optuna.storages import RetryHeartbeatStaleTrialCallback
from optuna.trial import TrialState

from ind_sb3 import tune

pytestmark = pytest.mark.postgres

URL = "postgresql://postgres@127.0.0.1:5432/test"
REPO = Path(__file__).resolve().parents[1]

EXPERIMENT: dict[str, Any] = {
    "name": "tiny",
    "env_id": "highway-fast-v0",
    "env": {"controlled_vehicles": 2, "vehicles_count": 5, "duration": 5, "vehicles_density": 1},
    "algo": "dqn",
    "episodes": 4,
    "seed": 0,
}


def _server_reachable() -> str | None:
    import psycopg2

    try:
        connection = psycopg2.connect(host="127.0.0.1", port=5432, user="postgres", dbname="test", connect_timeout=3)
    except psycopg2.OperationalError as exc:
        return str(exc).strip().splitlines()[0]
    connection.close()
    return None


@pytest.fixture
def study_name() -> Any:
    problem = _server_reachable()
    if problem is not None:
        message = f"PostgreSQL at {URL} is not reachable: {problem}"
        if os.environ.get("CI"):
            pytest.fail(message + " (CI is set: the postgres tests must run)")
        pytest.skip(message)
    name = f"test-tune-{uuid.uuid4().hex[:12]}"
    yield name
    with contextlib.suppress(KeyError):  # the test failed before the study was created
        optuna.delete_study(study_name=name, storage=tune._rdb_url(URL))


@pytest.fixture
def config(tmp_path: Path) -> Path:
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(EXPERIMENT, sort_keys=False))
    return path


def tune_args(config: Path, study: str, out: Path, *extra: str) -> list[str]:
    return [
        "--algo",
        "dqn",
        "--config",
        str(config),
        "--storage",
        URL,
        "--study",
        study,
        "--out",
        str(out),
        "--export",
        str(out / "tuned.yaml"),
        "--eval-episodes",
        "2",
        "--evals",
        "2",
        *extra,
    ]


def spawn(args: list[str]) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "ind_sb3.tune", *args],
        cwd=REPO,
        text=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
    )


def load(study: str) -> optuna.Study:
    return optuna.load_study(study_name=study, storage=tune._rdb_url(URL))


def test_two_workers_share_one_study_and_budget(config, study_name, tmp_path):
    # Two commands started together, as on two machines: the first trial of each (with its warm-up) outlasts
    # the difference in start-up times, so both commands take part.
    args = tune_args(config, study_name, tmp_path / "out", "--trials", "4", "--episodes", "4")
    workers = [spawn([*args, "--sampler-seed", str(seed)]) for seed in (0, 100)]
    outputs = [worker.communicate(timeout=120)[0] for worker in workers]
    assert [worker.returncode for worker in workers] == [0, 0], outputs
    trials = load(study_name).trials
    assert [t.state for t in trials] == [TrialState.COMPLETE] * 4, outputs  # no trial beyond the budget
    assert sorted(t.number for t in trials) == [0, 1, 2, 3]
    assert sum(t.user_attrs.get("defaults", False) for t in trials) == 1, outputs  # one creator enqueued them
    assert len({t.user_attrs["worker"] for t in trials}) == 2, outputs  # both commands ran trials
    done = [line for output in outputs for line in output.splitlines() if line.startswith("trial ")]
    assert sorted(int(line.split()[1]) for line in done) == [0, 1, 2, 3]  # each trial reported once


def test_killed_worker_trial_is_failed_by_heartbeat_and_retried(config, study_name, tmp_path):
    args = tune_args(
        config,
        study_name,
        tmp_path / "out",
        "--trials",
        "1",
        "--episodes",
        "24",
        "--heartbeat",
        "1",
        "--grace-period",
        "2",
    )
    worker = spawn(args)
    try:
        deadline = time.monotonic() + 60
        running: list[optuna.trial.FrozenTrial] = []
        while not running:
            assert time.monotonic() < deadline and worker.poll() is None, "no trial started"
            time.sleep(0.2)
            with contextlib.suppress(KeyError):  # the worker has not created the study yet
                running = load(study_name).get_trials(states=(TrialState.RUNNING,))
        time.sleep(0.5)  # well inside the trial, which takes seconds
    finally:
        worker.send_signal(signal.SIGKILL)
        worker.communicate()
    (killed,) = running
    assert load(study_name).trials[killed.number].state == TrialState.RUNNING  # nobody told the storage
    time.sleep(3)  # past the grace period: the trial's heartbeat is stale

    assert tune.main(args) == 0
    trials = load(study_name).trials
    assert trials[killed.number].state == TrialState.FAIL
    retried = RetryHeartbeatStaleTrialCallback.retried_trial_number
    (retry,) = [t for t in trials if retried(t) == killed.number]
    assert retry.state == TrialState.COMPLETE and retry.params == trials[killed.number].params
    assert retry.user_attrs["train_episodes"] == 24
    assert len(trials) == 2  # the killed trial and its retry: the budget of 1 finished trial is met
