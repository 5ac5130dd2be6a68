"""``python -m ind_sb3.tune`` on PostgreSQL: workers sharing a study and its budget; a killed worker's trial;
workers started together on a new database.

Needs the server at 127.0.0.1:5432 (user postgres, database test). Without it these tests are skipped, except
when the environment variable CI is set: then a missing server is a failure.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import os
import signal
import subprocess
import sys
import time
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import optuna
import pandas as pd
import pytest
import yaml
from optuna.storages import RetryHeartbeatStaleTrialCallback
from optuna.trial import TrialState

from ind_sb3 import tune
from ind_sb3.config import ConfigError
from ind_sb3.tuning.settings import TuneSettings
from ind_sb3.tuning.storage import CREATION_LOCK_KEY, open_storage, rdb_url
from ind_sb3.tuning.study import create_or_load_study

from .helpers import run_together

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


def _require_server() -> None:
    problem = _server_reachable()
    if problem is not None:
        message = f"PostgreSQL at {URL} is not reachable: {problem}"
        if os.environ.get("CI"):
            pytest.fail(message + " (CI is set: the postgres tests must run)")
        pytest.skip(message)


def _admin(sql: str, dbname: str = "postgres") -> list[tuple[Any, ...]]:
    """Run one statement outside a transaction (CREATE / DROP DATABASE need that); its rows, if any."""
    import psycopg2

    connection = psycopg2.connect(host="127.0.0.1", port=5432, user="postgres", dbname=dbname, connect_timeout=3)
    connection.autocommit = True
    try:
        with connection.cursor() as cursor:
            cursor.execute(sql)
            return cursor.fetchall() if cursor.description else []
    finally:
        connection.close()


@pytest.fixture
def study_name() -> Any:
    _require_server()
    name = f"test-tune-{uuid.uuid4().hex[:12]}"
    yield name
    with contextlib.suppress(KeyError):  # the test failed before the study was created
        optuna.delete_study(study_name=name, storage=rdb_url(URL))


@contextlib.contextmanager
def _storage(url: str) -> Iterator[optuna.storages.RDBStorage]:
    """The storage at ``url``; its connections are closed afterwards, so that the database drops quickly."""
    storage = optuna.storages.RDBStorage(rdb_url(url))
    try:
        yield storage
    finally:
        storage.engine.dispose()


@pytest.fixture
def new_database() -> Any:
    """A factory of freshly created, empty databases (their URLs); all are dropped after the test."""
    _require_server()
    names: list[str] = []

    def create() -> str:
        names.append(f"test_tune_{uuid.uuid4().hex[:12]}")
        _admin(f"CREATE DATABASE {names[-1]}")
        return URL.rsplit("/", 1)[0] + "/" + names[-1]

    yield create
    # Each DROP DATABASE waits for a checkpoint: drops started together share one. FORCE: a failed test's
    # workers may still be connected.
    with concurrent.futures.ThreadPoolExecutor(max(len(names), 1)) as pool:
        list(pool.map(lambda name: _admin(f"DROP DATABASE IF EXISTS {name} WITH (FORCE)"), names))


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
    return optuna.load_study(study_name=study, storage=rdb_url(URL))


def running_trials(study: str, worker: subprocess.Popen[str], what: str) -> list[optuna.trial.FrozenTrial]:
    """Wait (60 s at most, while ``worker`` lives) until ``study`` exists and has a running trial; its running
    trials."""
    deadline = time.monotonic() + 60
    while True:
        assert time.monotonic() < deadline and worker.poll() is None, what
        with contextlib.suppress(KeyError):  # the study is not created yet
            running = load(study).get_trials(states=(TrialState.RUNNING,))
            if running:
                return running
        time.sleep(0.2)


def test_two_workers_share_one_study_and_budget(config, study_name, tmp_path):
    # Two commands on one study, as on two machines. A trial here lasts about a second, less than a command's
    # start-up: the first command is paused in its first trial until the second one runs a trial, so that
    # both take part on any machine. The grace period outlasts the pause (its heartbeats stop meanwhile).
    args = tune_args(config, study_name, tmp_path / "out", "--trials", "4", "--episodes", "4", "--grace-period", "600")
    first = spawn([*args, "--sampler-seed", "0"])
    workers = [first]
    try:
        running_trials(study_name, first, "the first command started no trial")
        first.send_signal(signal.SIGSTOP)
        workers.append(spawn([*args, "--sampler-seed", "100"]))
        while len(running_trials(study_name, workers[1], "the second command started no trial")) < 2:
            time.sleep(0.2)
    finally:
        first.send_signal(signal.SIGCONT)
    outputs = [worker.communicate(timeout=180)[0] for worker in workers]
    assert [worker.returncode for worker in workers] == [0, 0], outputs
    trials = load(study_name).trials
    counted = [t for t in trials if t.state == TrialState.COMPLETE]
    assert sorted(t.number for t in counted) == [0, 1, 2, 3], outputs  # the budget, no trial beyond it
    # A command that starts a trial as the other one uses up the budget fails it uncounted, without training
    # (Objective._check_budget), and stops.
    extra = [t for t in trials if t not in counted]
    assert all(t.state == TrialState.FAIL and t.user_attrs.get("over_budget") for t in extra), outputs
    assert len(extra) <= len(workers), outputs
    assert sum(t.user_attrs.get("defaults", False) for t in trials) == 1, outputs  # one creator enqueued them
    assert len({t.user_attrs["worker"] for t in counted}) == 2, outputs  # both commands ran trials
    done = [line for output in outputs for line in output.splitlines() if line.startswith("trial ")]
    assert sorted(int(line.split()[1]) for line in done) == [0, 1, 2, 3]  # each trial reported once


def test_a_postgresql_study_is_copied_to_a_journal_a_clone_reads(config, study_name, tmp_path, capsys):
    copy = tmp_path / "results" / "study.log"
    args = tune_args(config, study_name, tmp_path / "out", "--trials", "3", "--episodes", "4")
    assert tune.main([*args, "--copy-to", str(copy)]) == 0
    source = load(study_name)
    journal = optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(copy)))
    copied = optuna.load_study(study_name=study_name, storage=journal)
    assert copied.user_attrs == source.user_attrs and copied.user_attrs["ind_sb3"]["episodes"] == 4
    assert [(t.number, t.state, t.params, t.value, t.intermediate_values, t.user_attrs) for t in copied.trials] == [
        (t.number, t.state, t.params, t.value, t.intermediate_values, t.user_attrs) for t in source.trials
    ]
    # Resumed with more trials, the copy is replaced by the newer one; a clone reports from the copy alone.
    assert (
        tune.main(
            [
                *tune_args(config, study_name, tmp_path / "out", "--trials", "4", "--episodes", "4"),
                "--copy-to",
                str(copy),
            ]
        )
        == 0
    )
    report = [
        a if a != URL else str(copy) for a in tune_args(config, study_name, tmp_path / "clone", "--episodes", "4")
    ]
    assert tune.main([*report, "--report", "--export", str(tmp_path / "clone.yaml")]) == 0
    assert len(pd.read_csv(tmp_path / "clone" / "trials.csv")) == 4
    # A file holding another study is refused before any trial runs.
    capsys.readouterr()
    other = tune_args(config, study_name + "-b", tmp_path / "b", "--trials", "1", "--episodes", "4")
    assert tune.main([*other, "--copy-to", str(copy)]) == 2
    err = capsys.readouterr().err
    assert f"holds {study_name!r}, not only study" in err and err.count("\n") == 1
    assert study_name + "-b" not in optuna.get_all_study_names(rdb_url(URL))  # refused before it was created


# Long enough that the trial is still running when the test kills its worker, even on a fast idle machine (24
# episodes once finished within the test's polling).
KILLED_TRIAL_EPISODES = 200


def test_killed_worker_trial_is_failed_by_heartbeat_and_retried(config, study_name, tmp_path):
    args = tune_args(
        config,
        study_name,
        tmp_path / "out",
        "--trials",
        "1",
        "--episodes",
        str(KILLED_TRIAL_EPISODES),
        "--heartbeat",
        "1",
        "--grace-period",
        "2",
    )
    worker = spawn(args)
    try:
        running = running_trials(study_name, worker, "no trial started")
        time.sleep(0.5)  # past the trial's first heartbeat, well before its end (it takes many seconds)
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
    assert retry.user_attrs["train_episodes"] == KILLED_TRIAL_EPISODES
    assert len(trials) == 2  # the killed trial and its retry: the budget of 1 finished trial is met


def _settings(argv: list[str]) -> TuneSettings:
    return tune.settings_from_args(tune.build_parser().parse_args(argv), argv)


def test_workers_started_together_on_new_databases_create_tables_and_study_once(config, new_database, tmp_path):
    # Four workers released together through a barrier on a database nobody has used, in 5 rounds: without
    # the creation lock three of the four fail (UniqueViolation on pg_type) in every round.
    rounds = [
        _settings(tune_args(config, "s", tmp_path / "out", "--storage", new_database(), "--trials", "1"))
        for _ in range(5)
    ]
    for settings, outcomes in zip(rounds, run_together(list(rounds), processes=4), strict=True):
        assert outcomes == [(0, "")] * 4, outcomes
        database = settings.storage.rsplit("/", 1)[1]
        assert _admin("SELECT count(*) FROM alembic_version", database) == [(1,)]  # stamped once
        with _storage(settings.storage) as storage:
            assert optuna.get_all_study_names(storage) == ["s"]
            study = optuna.load_study(study_name="s", storage=storage)
            assert study.user_attrs["ind_sb3"] == settings.identity()
            (trial,) = study.trials  # the defaults, enqueued by the study's creator only
            assert trial.state == TrialState.WAITING and trial.user_attrs["defaults"] is True


def test_tune_commands_started_together_on_a_new_database_all_succeed(config, new_database, tmp_path):
    # The README's "same command on every machine", four machines at once, twice: each command (tune.main, what
    # python -m ind_sb3.tune runs, with outputs of its own) opens the storage, creates or loads the study and
    # runs trials until the shared budget of 4 is used.
    rounds = []
    for number in range(2):
        url = new_database()
        out = tmp_path / f"round{number}" / "{process}"
        rounds.append((url, [*tune_args(config, "s", out, "--storage", url), "--trials", "4"]))
    argvs = [
        [*argv, "--episodes", "1", "--evals", "1", "--eval-episodes", "1", "--sampler-seed", "0"] for _, argv in rounds
    ]
    for (url, _), outcomes in zip(rounds, run_together(list(argvs), processes=4), strict=True):
        assert [code for code, _ in outcomes] == [0] * 4, outcomes
        assert not any("error" in output for _, output in outcomes), outcomes
        with _storage(url) as storage:
            trials = optuna.load_study(study_name="s", storage=storage).trials
        complete = [t for t in trials if t.state == TrialState.COMPLETE]
        assert len(complete) == 4, [(t.number, t.state, t.user_attrs) for t in trials]
        # A trial started as others used up the budget fails uncounted (see Objective._check_budget).
        assert all(t.user_attrs.get("over_budget") for t in trials if t not in complete)
        (defaults,) = [t for t in trials if t.user_attrs.get("defaults")]  # enqueued once, and it ran
        assert defaults in complete


def test_a_held_creation_lock_makes_workers_wait_then_say_so(config, new_database, tmp_path, monkeypatch):
    url = new_database()
    settings = _settings(tune_args(config, "s", tmp_path / "out", "--storage", url, "--trials", "1"))
    monkeypatch.setattr("ind_sb3.tuning.storage.CREATION_LOCK_TIMEOUT_S", 1)
    database = url.rsplit("/", 1)[1]
    import psycopg2

    holder = psycopg2.connect(host="127.0.0.1", port=5432, user="postgres", dbname=database)
    try:
        with holder.cursor() as cursor:
            cursor.execute("SELECT pg_advisory_lock(%s)", (CREATION_LOCK_KEY,))
        holder.commit()
        with pytest.raises(ConfigError) as error:
            open_storage(settings)
        assert str(error.value).startswith(f"storage {url}: waited 1 s for another worker to finish creating")
        assert _admin("SELECT count(*) FROM pg_tables WHERE schemaname = 'public'", database) == [(0,)]
    finally:
        holder.close()  # the server releases the lock with the connection, as when a worker is killed
    storage = open_storage(settings)  # the lock is free again: this worker creates the tables
    create_or_load_study(settings, storage)
    assert optuna.get_all_study_names(storage) == ["s"]
