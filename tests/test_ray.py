"""Benchmark cells and tuning workers on a real local Ray cluster (token authentication on, addressed as 127.0.0.1).

A test finds the processes of its own cells by the ids they record in their scratch folders, which are named after
the test's own --out folder, and signals only those.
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

import pandas as pd
import pytest
import yaml

from ind_sb3.benchmark import main
from ind_sb3.benchmark.row import ray_scratch_root
from ind_sb3.distributed.ray_cluster import LocalHead, free_port

from .helpers import cell_task_pids, is_cell_task

# Every test that starts a cluster is marked ray; the address checks need none and stay in the default run.

RAY = str(Path(sys.executable).parent / "ray")
METHODS = ("idle", "idqn")
HEAD_OPTIONS = ("--num-cpus", "2", "--include-dashboard=false", "--disable-usage-stats")


@pytest.fixture(scope="module")
def cluster():
    """A head node with 2 CPUs on 127.0.0.1, its own token and temporary folder; stopped afterwards."""
    with LocalHead(num_cpus=2) as head:
        yield {"address": head.address, "env": dict(os.environ)}


@pytest.fixture
def tiny(tmp_path):
    path = tmp_path / "tiny.yaml"
    name = f"tiny{uuid.uuid4().hex[:6]}"
    path.write_text(
        yaml.safe_dump(
            {
                "name": name,
                "env": {"vehicles_count": 5, "duration": 5, "controlled_vehicles": 2},
                "algo": "dqn",
                "episodes": 3,
                "hyperparams": {"dqn": {"learning_starts": 5}},
            }
        )
    )
    return path, name


def _args(
    config: Path, tmp_path: Path, label: str, *extra: str, algos: tuple[str, ...] = ("idle", "idqn")
) -> list[str]:
    return [
        "--config",
        str(config),
        "--algos",
        *algos,
        "--seeds",
        "0",
        "1",
        "--eval-episodes",
        "2",
        "--out",
        str(tmp_path / label / "runs"),
        "--leaderboard",
        str(tmp_path / label / "board.csv"),
        "--no-progress",
        *extra,
    ]


@pytest.mark.ray
def test_a_matrix_on_ray_gives_the_local_pools_scores(cluster, tiny, tmp_path, capsys):
    config, _ = tiny
    assert main(_args(config, tmp_path, "local", "--workers", "2")) == 0
    assert main(_args(config, tmp_path, "ray", "--ray", cluster["address"])) == 0
    assert "tasks on the Ray cluster at" in capsys.readouterr().err
    local = pd.read_csv(tmp_path / "local" / "board.csv").set_index(["algo", "seed"]).sort_index()
    on_ray = pd.read_csv(tmp_path / "ray" / "board.csv").set_index(["algo", "seed"]).sort_index()
    assert len(on_ray) == len(local) == 4
    for column in ("score", "crash_rate", "length", "train_env_steps", "config_hash"):
        assert on_ray[column].tolist() == local[column].tolist(), column
    # The driver wrote the run folders the tasks returned, under its own --out.
    for run_dir in on_ray.loc["idqn", "run_dir"]:
        folder = Path(run_dir)
        assert folder.is_relative_to(tmp_path / "ray" / "runs")
        assert (folder / "models" / "agent_0.zip").is_file() and (folder / "episodes.csv").is_file()
        assert len(pd.read_csv(folder / "episodes.csv")) == 3 * 2
    # Resume: finished cells are skipped on the cluster too.
    assert main(_args(config, tmp_path, "ray", "--ray", cluster["address"])) == 0
    assert "4 already on the leaderboard, 0 to run" in capsys.readouterr().err


@pytest.mark.ray
def test_a_killed_worker_is_retried_and_the_cell_lands_once(cluster, tiny, tmp_path):
    config, name = tiny
    data = yaml.safe_load(config.read_text())
    config.write_text(yaml.safe_dump({**data, "episodes": 40}))
    matrix = _args(config, tmp_path, "killed", "--ray", cluster["address"], algos=("idqn",))
    args = [sys.executable, "-m", "ind_sb3.benchmark", *matrix]
    process = subprocess.Popen(args, env=cluster["env"], stderr=subprocess.PIPE, text=True)
    out = tmp_path / "killed" / "runs"
    deadline = time.monotonic() + 120
    victim = None
    while victim is None and time.monotonic() < deadline:
        assert process.poll() is None, process.stderr.read() if process.stderr else ""
        # Only this benchmark's cells: the process id its seed-0 cell task wrote into its own scratch folder.
        running = cell_task_pids(out, f"{name}__idqn__s0__*")
        started = [pid for folder, pid in running.items() if any(folder.rglob("episodes.csv"))]
        victim = started[0] if started else None
        time.sleep(0.1)
    assert victim is not None and is_cell_task(victim), "no running cell task to kill"
    os.kill(victim, signal.SIGKILL)
    _, err = process.communicate(timeout=600)
    assert process.returncode == 0, err
    board = pd.read_csv(tmp_path / "killed" / "board.csv")
    assert sorted(board["seed"]) == [0, 1]  # each cell once: no duplicate, no torn row
    assert (board["train_episodes"] == 40).all()


@pytest.mark.ray
def test_ctrl_c_on_the_driver_cancels_the_running_cells_and_leaves_whole_rows(cluster, tiny, tmp_path):
    config, name = tiny
    data = yaml.safe_load(config.read_text())
    config.write_text(yaml.safe_dump({**data, "episodes": 400}))
    matrix = _args(config, tmp_path, "interrupted", "--ray", cluster["address"])  # 2 idle + 2 idqn cells
    process = subprocess.Popen(
        [sys.executable, "-m", "ind_sb3.benchmark", *matrix], env=cluster["env"], stderr=subprocess.PIPE, text=True
    )
    out = tmp_path / "interrupted" / "runs"
    scratch = ray_scratch_root(out)
    deadline = time.monotonic() + 120
    while not any(p for p in scratch.glob(f"{name}__idqn__s*") if any(p.rglob("episodes.csv"))):
        assert process.poll() is None and time.monotonic() < deadline, "no learner cell started"
        time.sleep(0.1)
    running = set(cell_task_pids(out).values())
    assert running, "no cell task recorded its process id"
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 130, err
    assert "interrupted: the finished cells are on the board" in err and "Traceback" not in err
    running |= set(cell_task_pids(out).values())
    deadline = time.monotonic() + 30
    while any(is_cell_task(pid) for pid in running):  # this benchmark's cell tasks, by the ids they recorded
        assert time.monotonic() < deadline, "a cancelled cell is still running"
        time.sleep(0.2)
    board = tmp_path / "interrupted" / "board.csv"
    if board.exists():  # only the cells that finished (the baselines), each once and whole
        rows = pd.read_csv(board)
        assert set(rows["algo"]) <= {"idle"} and not rows.duplicated(["algo", "seed"]).any()
        assert rows["score"].notna().all()


def _ancestors(pid: int) -> set[int]:
    """The process ids above ``pid`` (its parent, the parent's parent, ...)."""
    found: set[int] = set()
    while pid > 1:
        try:
            stat = Path(f"/proc/{pid}/stat").read_text()
        except OSError:
            break
        pid = int(stat.rpartition(")")[2].split()[1])
        found.add(pid)
    return found


def _kill_tree(root: int) -> None:
    """SIGKILL ``root`` and every process below it."""
    pids = [pid for pid in map(int, filter(str.isdigit, os.listdir("/proc"))) if root in _ancestors(pid)]
    for pid in [root, *pids]:
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)


@pytest.mark.ray
def test_a_lost_node_is_retried_on_another_and_resumes_from_its_checkpoint(tiny, tmp_path, monkeypatch):
    """A head without CPUs and two 1-CPU worker nodes; the node running the cell dies mid-cell (every process
    of it killed), and with ``--shared-fs`` the retry on the other node continues from the last checkpoint to
    the score of an uninterrupted run."""
    config, name = tiny
    data = yaml.safe_load(config.read_text())
    config.write_text(yaml.safe_dump({**data, "episodes": 40}))
    single = ("--algos", "idqn", "--seeds", "0")
    reference = _args(config, tmp_path, "reference", "--workers", "1")
    assert main([*reference, *single]) == 0
    # Ray notices a silent node after a few missed health checks (Ray's own setting names): seconds, not a minute.
    monkeypatch.setenv("RAY_health_check_period_ms", "500")
    monkeypatch.setenv("RAY_health_check_failure_threshold", "4")
    with LocalHead(num_cpus=0) as head:
        env = dict(os.environ)
        nodes: list[subprocess.Popen[bytes]] = []
        try:
            for _ in range(2):  # one after the other: nodes starting at once on one host can pick the same port
                nodes.append(_join_worker_node(head.address, env, cpus=len(nodes) + 1))
            _kill_the_cells_node_and_finish(config, name, tmp_path, head.address, env, nodes, single)
        finally:
            for node in nodes:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(node.pid, signal.SIGTERM)  # --block: stops what it started
                with contextlib.suppress(subprocess.TimeoutExpired):
                    node.wait(timeout=30)
                _kill_tree(node.pid)
    board = pd.read_csv(tmp_path / "node" / "board.csv")
    assert len(board) == 1 and board.loc[0, "train_episodes"] == 40  # once, whole
    run_dir = Path(board.loc[0, "run_dir"])
    summary = yaml.safe_load((run_dir / "summary.yaml").read_text())
    assert summary["resumed_from_episode"] >= 4  # continued from a checkpoint, not from the start
    expected = pd.read_csv(tmp_path / "reference" / "board.csv")
    for column in ("score", "crash_rate", "length", "train_env_steps"):
        assert board.loc[0, column] == expected.loc[0, column], column
    episodes = pd.read_csv(run_dir / "episodes.csv")
    reference_run = Path(expected.loc[0, "run_dir"])
    pd.testing.assert_frame_equal(episodes, pd.read_csv(reference_run / "episodes.csv"))


def _join_worker_node(address: str, env: dict[str, str], cpus: int) -> subprocess.Popen[bytes]:
    """Start a 1-CPU worker node of the cluster at ``address``; return once the cluster has ``cpus`` CPUs."""
    start = [RAY, "start", "--block", "--address", address, "--node-ip-address", "127.0.0.1"]
    node = subprocess.Popen(
        [*start, "--num-cpus", "1", "--disable-usage-stats"],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    # Polled in a subprocess: a process keeps the token of the first cluster it connected to, and this one may
    # have connected to the module's cluster.
    wait = (
        "import ray, sys, time; ray.init(address=sys.argv[1], logging_level='ERROR'); deadline = time.time() + 60\n"
        "while ray.cluster_resources().get('CPU', 0) < int(sys.argv[2]) and time.time() < deadline: time.sleep(0.2)\n"
        "sys.exit(0 if ray.cluster_resources().get('CPU', 0) >= int(sys.argv[2]) else 1)"
    )
    joined = subprocess.run([sys.executable, "-c", wait, address, str(cpus)], env=env, capture_output=True, text=True)
    assert joined.returncode == 0, "a worker node did not join: " + joined.stderr[-500:]
    return node


def _kill_the_cells_node_and_finish(
    config: Path,
    name: str,
    tmp_path: Path,
    address: str,
    env: dict[str, str],
    nodes: list[subprocess.Popen[bytes]],
    single: tuple[str, ...],
) -> None:
    matrix = _args(config, tmp_path, "node", "--ray", address, "--shared-fs", "--max-retries", "2")
    process = subprocess.Popen(
        [sys.executable, "-m", "ind_sb3.benchmark", *matrix, *single], env=env, stderr=subprocess.PIPE, text=True
    )
    out = tmp_path / "node" / "runs"
    checkpoints = out / name
    deadline = time.monotonic() + 180
    victim = None
    while victim is None and time.monotonic() < deadline:
        assert process.poll() is None, process.stderr.read() if process.stderr else ""
        if any(checkpoints.glob("*/checkpoints/latest")):
            found = cell_task_pids(out).values()  # the process id this benchmark's cell task recorded
            owners = [node for node in nodes for pid in found if node.pid in _ancestors(pid)]
            victim = owners[0] if owners else None
        time.sleep(0.05)
    assert victim is not None, "no cell running on a worker node after its first checkpoint"
    _kill_tree(victim.pid)  # the whole node dies: `ray start`, its raylet and object store, the cell's worker
    _, err = process.communicate(timeout=600)
    assert process.returncode == 0, err


def test_bad_addresses_get_one_line(tiny, tmp_path, capsys, monkeypatch):
    config, _ = tiny
    closed = free_port()
    assert main(_args(config, tmp_path, "bad", "--ray", f"127.0.0.1:{closed}")) == 2
    err = capsys.readouterr().err
    assert "cannot reach the Ray cluster at 127.0.0.1:" in err and err.count("error:") == 1
    assert "Traceback" not in err
    assert main(_args(config, tmp_path, "bad", "--ray", "no-port-here")) == 2
    assert "bad Ray address 'no-port-here'" in capsys.readouterr().err
    assert not (tmp_path / "bad" / "board.csv").exists()


@pytest.mark.ray
def test_a_driver_without_the_token_is_refused(cluster, tiny, tmp_path):
    # A subprocess: Ray keeps the token it read for the life of a process that has connected once.
    config, _ = tiny
    env = {**cluster["env"], "RAY_AUTH_TOKEN_PATH": str(tmp_path / "no-such-token")}
    args = [sys.executable, "-m", "ind_sb3.benchmark", *_args(config, tmp_path, "notoken", "--ray", cluster["address"])]
    refused = subprocess.run(args, env=env, capture_output=True, text=True, timeout=300)
    assert refused.returncode == 2, refused.stderr
    assert "cannot connect to the Ray cluster" in refused.stderr and "token" in refused.stderr.lower()
    assert "Traceback" not in refused.stderr


@pytest.mark.ray
def test_a_driver_with_another_ray_version_gets_one_line(cluster, tiny, tmp_path):
    """Ray's own version check against the real cluster; only the driver's reported version is changed."""
    config, _ = tiny
    script = (
        "import sys, ray._private.utils as u\n"
        "real = u.compute_version_info\n"
        "u.compute_version_info = lambda: ('0.0.1', real()[1])\n"
        "from ind_sb3.benchmark import main\n"
        "sys.exit(main(sys.argv[1:]))"
    )
    args = [sys.executable, "-c", script, *_args(config, tmp_path, "mismatch", "--ray", cluster["address"])]
    refused = subprocess.run(args, env=cluster["env"], capture_output=True, text=True, timeout=300)
    assert refused.returncode == 2, refused.stderr
    line = [x for x in refused.stderr.splitlines() if x.startswith("error:")]
    assert len(line) == 1 and "Version mismatch" in line[0], refused.stderr
    assert "Ray: 2." in line[0] and "Ray: 0.0.1" in line[0]  # both sides' versions, on the one line
    assert "Traceback" not in refused.stderr
    assert not (tmp_path / "mismatch" / "board.csv").exists()


@pytest.mark.ray
@pytest.mark.postgres
def test_tuning_workers_run_as_ray_tasks_on_one_postgresql_study(cluster, tiny, tmp_path, capsys):
    """``tune --ray --workers 2 --storage postgresql://...``: two tasks share the study and its trial budget."""
    import optuna
    import psycopg2

    from ind_sb3 import tune
    from ind_sb3.tuning.storage import rdb_url

    config, name = tiny
    database = f"test_ray_{uuid.uuid4().hex[:10]}"
    admin = psycopg2.connect(host="127.0.0.1", port=5432, user="postgres", dbname="postgres", connect_timeout=3)
    admin.autocommit = True
    with admin.cursor() as cursor:
        cursor.execute(f"CREATE DATABASE {database}")
    url = f"postgresql://postgres@127.0.0.1:5432/{database}"
    try:
        argv = ["--algo", "dqn", "--config", str(config), "--storage", url, "--trials", "4", "--workers", "2"]
        argv += ["--episodes", "2", "--evals", "1", "--eval-episodes", "1", "--out", str(tmp_path / "out")]
        argv += ["--export", str(tmp_path / "tuned.yaml"), "--ray", cluster["address"]]
        assert tune.main(argv) == 0, capsys.readouterr().err
        storage = optuna.storages.RDBStorage(rdb_url(url))
        study = optuna.load_study(study_name=f"{name}-dqn", storage=storage)
        done = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED)
        finished = [t for t in study.trials if t.state in done]
        assert len(finished) == 4
        workers = {t.user_attrs["worker"] for t in finished}
        assert len(workers) >= 1 and f":{os.getpid()}" not in "".join(workers)  # run by tasks, not the driver
        storage.engine.dispose()
    finally:
        with admin.cursor() as cursor:
            cursor.execute(f"DROP DATABASE IF EXISTS {database} WITH (FORCE)")
        admin.close()
