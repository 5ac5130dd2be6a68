"""Every command block of README.md and of the documentation pages runs as written, with tiny budgets, in a fresh
copy of the project: each ``python -m ind_sb3.<command>`` line of a fenced block exits 0, each ``python`` block
runs, and no committed board, experiment, export or zoo file changes (marker ``expensive``: a few minutes).

What changes in a command: its budgets (:data:`TINY`: two training and evaluation episodes, two tuning trials, one
seed of a ``--seeds`` list), the reader's placeholders (``RUN_DIR``: the run folder of the page's last ``run``, else
a two-episode run made for the test; ``RUN_DIR2``: a second one; a resumed run: a run this test killed). What is
left out, and where it is tested instead: the install and test lines (they are CI itself), ``ray``/``--ray``
(tests/test_ray.py), ``--storage postgresql://`` (tests/test_tune_postgres.py), a study committed under
``tuning/results/`` resumed at its own budget (tests/test_tune.py resumes studies), shell lines that are not
ind_sb3's, and a ``python`` block that reads its command line (``sys.argv``). The commands run in one process of
the copy that forks a child per command (:data:`_RUNNER`), so a page's dozens of commands do not each pay the
imports.
"""

from __future__ import annotations

import json
import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from .doc_commands import COMMAND, documented_commands, documented_pages
from .helpers import PROJECT_ROOT

pytestmark = pytest.mark.expensive

#: Options whose value the test makes tiny, and the value.
TINY = {
    "--episodes": "2",
    "--eval-episodes": "2",
    "--curve-episodes": "2",
    "--trials": "2",
    "--evals": "1",
    "--timesteps": "64",
}

#: Commands whose ``--episodes`` are evaluation episodes, and theirs: not cross-play's 2, whose cells an evaluation
#: with the same settings would find and refuse to replace (the pages' own counts differ: 100 and 10).
_EVALUATIONS = ("evaluate", "zoo")
_EVALUATION_EPISODES = "3"

#: Options each command gets when its line has none of them (a default budget is the experiment's, minutes).
DEFAULTS = {
    "run": ["--episodes", "2"],
    "benchmark": ["--episodes", "2", "--eval-episodes", "2"],
    "evaluate": ["--episodes", "3"],
    "crossplay": ["--episodes", "2"],
    "zoo evaluate": ["--episodes", "3"],
    "tune": ["--trials", "2", "--episodes", "2", "--evals", "1", "--eval-episodes", "2"],
}

#: A command line left out when it holds one of these, with where it is tested instead.
LEFT_OUT = {
    "--ray": "tests/test_ray.py",
    "postgresql://": "tests/test_tune_postgres.py",
    "--storage tuning/results/": "tests/test_tune.py (a committed study, resumed at its own budget)",
}

#: A run folder name as the pages write it (``runs/light_traffic__dqn__s0__20261215-101500``): a run to resume.
_RUN_NAME = re.compile(r"runs/\w+__[\w,]+__s\d+__\d{8}-\d{6}")
_WROTE_RUN = re.compile(r"^\s+(runs/[^/\s]+)/config\.yaml$", re.MULTILINE)
#: Tracked files that no documented command may change (figures are drawn again by design).
_COMMITTED = re.compile(r"^(leaderboards/.*\.csv|experiments/.*|zoo/.*\.(zip|yaml|md)|tuning/.*\.yaml)$")


def _tiny(name: str, words: list[str]) -> list[str]:
    """The command's words with tiny budgets (:data:`TINY`, one seed) and :data:`DEFAULTS` where none is given."""
    out: list[str] = []
    i = 0
    while i < len(words):
        word = words[i]
        if word in TINY and i + 1 < len(words):
            out += [word, _EVALUATION_EPISODES if word == "--episodes" and name in _EVALUATIONS else TINY[word]]
            i += 2
            continue
        if word == "--seeds":
            out += words[i : i + 2]
            i += 2
            while i < len(words) and not words[i].startswith("-"):
                i += 1
            continue
        out.append(word)
        i += 1
    key = f"{name} {out[0]}" if name == "zoo" and out else name
    defaults = DEFAULTS.get(key, [])
    if "--resume" in out or "--timesteps" in out:
        defaults = []
    for option, value in zip(defaults[::2], defaults[1::2], strict=True):
        if option not in out:
            out += [option, value]
    return out


def _env(copy: Path) -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(copy), "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg"}


#: The runner of the documented commands: a Python process in the copy that imports the heavy packages once, then
#: forks one child per command, which runs ``python -m ind_sb3.<command>`` (:func:`runpy.run_module`, as ``-m``
#: does) or a python block with its output in files, and exits with the command's code: the pages' commands as a
#: shell runs them, without paying a dozen seconds of imports for each.
_RUNNER = """
import json, os, runpy, sys
import highway_env, matplotlib, pandas, stable_baselines3, torch  # noqa: F401 (imported once, before the forks)
import ind_sb3.cli  # noqa: F401
for line in sys.stdin:
    job = json.loads(line)
    pid = os.fork()
    if pid == 0:
        for fd, path in ((1, job["out"]), (2, job["err"])):
            os.dup2(os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC), fd)
        code = 0
        try:
            if job["module"]:
                sys.argv = ["-m", *job["argv"]]
                runpy.run_module(job["module"], run_name="__main__", alter_sys=True)
            else:
                sys.argv = ["-c"]
                exec(compile(job["code"], "<block>", "exec"), {"__name__": "__main__"})
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
            if not isinstance(exc.code, (int, type(None))):
                print(exc.code, file=sys.stderr)
        except BaseException:
            import traceback
            traceback.print_exc()
            code = 1
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    _, status = os.waitpid(pid, 0)
    print(json.dumps({"code": os.waitstatus_to_exitcode(status)}), flush=True)
"""


class _Runner:
    """The forking runner (:data:`_RUNNER`), started in the copy by this test and stopped by it."""

    def __init__(self, copy: Path) -> None:
        self.copy = copy
        self.process = subprocess.Popen(
            [sys.executable, "-c", _RUNNER],
            cwd=copy,
            env=_env(copy),
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )
        self.serial = 0

    def run(self, module: str | None, argv: list[str], code: str = "") -> subprocess.CompletedProcess[str]:
        self.serial += 1
        out, err = self.copy / f".out{self.serial}", self.copy / f".err{self.serial}"
        job = {"module": module, "argv": argv, "code": code, "out": str(out), "err": str(err)}
        assert self.process.stdin is not None and self.process.stdout is not None
        self.process.stdin.write(json.dumps(job) + "\n")
        self.process.stdin.flush()
        reply = self.process.stdout.readline()
        assert reply, "the runner of the documented commands died"
        done = subprocess.CompletedProcess(argv, json.loads(reply)["code"], out.read_text(), err.read_text())
        out.unlink()
        err.unlink()
        return done

    def close(self) -> None:
        assert self.process.stdin is not None
        self.process.stdin.close()
        self.process.wait(timeout=60)


def _python(copy: Path, args: list[str], timeout: float = 600) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, *args], cwd=copy, env=_env(copy), capture_output=True, text=True, timeout=timeout
    )


def _killed_run(copy: Path) -> str:
    """A run folder of an unfinished run: started for 40 episodes and killed (by its process, which this test
    started) once its first checkpoint is written."""
    before = set((copy / "runs").glob("*")) if (copy / "runs").is_dir() else set()
    process = subprocess.Popen(
        [sys.executable, "-m", "ind_sb3.run", "--episodes", "40", "--seed", "5", "--no-progress"],
        cwd=copy,
        env=_env(copy),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline:
            new = [p for p in (copy / "runs").glob("*") if p not in before] if (copy / "runs").is_dir() else []
            if new and (new[0] / "checkpoints" / "latest").exists():
                return str(new[0].relative_to(copy))
            assert process.poll() is None, "the run to kill ended before its first checkpoint"
            time.sleep(0.05)
        raise AssertionError("no checkpoint within 300 s")
    finally:
        process.send_signal(signal.SIGKILL)
        process.wait()


def _made_run(copy: Path, seed: int) -> str:
    done = _python(copy, ["-m", "ind_sb3.run", "--episodes", "2", "--seed", str(seed), "--no-progress"])
    assert done.returncode == 0, done.stderr
    return _WROTE_RUN.findall(done.stdout)[0]


@pytest.fixture(scope="module")
def project(tmp_path_factory) -> Iterator[dict[str, object]]:
    """A fresh copy of the project's files (tracked and new, as git lists them), in a git repository of its own so
    that a changed committed file shows; two finished runs and one killed run in it."""
    copy = tmp_path_factory.mktemp("fresh") / "ind_sb3"
    listed = subprocess.run(
        ["git", "ls-files", "--cached", "--others", "--exclude-standard", "-z"],
        cwd=PROJECT_ROOT,
        capture_output=True,
        check=True,
    ).stdout.decode()
    for name in filter(None, listed.split("\0")):
        source = PROJECT_ROOT / name
        if source.is_file():
            (copy / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, copy / name)
    git = ["git", "-c", "user.name=t", "-c", "user.email=t@t", "-c", "commit.gpgsign=false"]
    subprocess.run([*git, "init", "-q"], cwd=copy, check=True)
    subprocess.run([*git, "add", "-A"], cwd=copy, check=True)
    subprocess.run([*git, "commit", "-q", "-m", "fresh"], cwd=copy, check=True)
    runner = _Runner(copy)
    yield {
        "copy": copy,
        "runner": runner,
        "RUN_DIR": _made_run(copy, 0),
        "RUN_DIR2": _made_run(copy, 1),
        "UNFINISHED": _killed_run(copy),
    }
    runner.close()


def _blocks(page: Path) -> list[tuple[int, str, str]]:
    """A page's fenced commands and python blocks, in page order: (line, kind, text)."""
    text = page.read_text(encoding="utf-8")
    found = [(number, "command", command) for number, command in documented_commands(text, fenced_only=True)]
    for match in re.finditer(r"^```python\n(.*?)^```", text, re.MULTILINE | re.DOTALL):
        found.append((text[: match.start()].count("\n") + 1, "python", match.group(1)))
    return sorted(found)


def _runs(kind: str, text: str) -> bool:
    """Whether the test runs a block: not a python block that reads its command line, not a line left out."""
    return "sys.argv" not in text if kind == "python" else _left_out(text) is None


def _pages_with_blocks() -> list[Path]:
    return [page for page in documented_pages() if any(_runs(kind, text) for _, kind, text in _blocks(page))]


def _left_out(command: str) -> str | None:
    if "pytest" in command or "pip install" in command:
        return "CI itself"
    for marker, where in LEFT_OUT.items():
        if marker in command:
            return where
    return None


def _run_command(project: dict[str, object], command: str, run_dir: str) -> subprocess.CompletedProcess[str]:
    match = COMMAND.search(command)
    assert match, command
    name = match.group(1)
    rest = _RUN_NAME.sub("UNFINISHED", match.group(2))
    places = {"RUN_DIR": run_dir, "RUN_DIR2": str(project["RUN_DIR2"]), "UNFINISHED": str(project["UNFINISHED"])}
    words = [places.get(word, word) for word in shlex.split(rest)]
    words = [re.sub(r"^RUN_DIR2(?=:)", str(project["RUN_DIR2"]), word) for word in words]
    argv = ["-m", f"ind_sb3.{name}", *_tiny(name, words)]
    ran = project.setdefault("ran", set())
    assert isinstance(ran, set)
    if tuple(argv) in ran:  # the same line on another page (e.g. a board's leaderboard command): ran already
        return subprocess.CompletedProcess(argv, 0, "", "")
    runner = project["runner"]
    assert isinstance(runner, _Runner)
    done = runner.run(f"ind_sb3.{name}", argv[2:])
    if done.returncode == 0:
        ran.add(tuple(argv))
    return done


@pytest.mark.parametrize("page", _pages_with_blocks(), ids=lambda p: str(p.relative_to(PROJECT_ROOT)))
def test_a_pages_command_blocks_run_as_written(page: Path, project: dict[str, object]) -> None:
    copy = Path(str(project["copy"]))
    run_dir = str(project["RUN_DIR"])
    for number, kind, text in _blocks(page):
        where = f"{page.relative_to(PROJECT_ROOT)}:{number}"
        started = time.monotonic()
        if not _runs(kind, text):
            continue
        if kind == "python":
            runner = project["runner"]
            assert isinstance(runner, _Runner)
            done = runner.run(None, [], text)
        else:
            done = _run_command(project, text, run_dir)
            made = _WROTE_RUN.findall(done.stdout) if " ind_sb3.run " in f" {text} " else []
            if made and "--resume" not in text:
                run_dir = made[0]
        assert done.returncode == 0, f"{where}: {text!r} exited {done.returncode}:\n{done.stderr[-3000:]}"
        assert "Traceback" not in done.stderr, f"{where}: {text!r}:\n{done.stderr[-3000:]}"
        print(f"{where}: {time.monotonic() - started:.1f} s")  # shown with pytest -s
    changed = subprocess.run(
        ["git", "status", "--porcelain", "--untracked-files=no"], cwd=copy, capture_output=True, text=True, check=True
    ).stdout.split("\n")
    touched = [line[3:] for line in changed if line and _COMMITTED.match(line[3:])]
    assert not touched, f"{page}: documented commands changed committed files: {touched}"


def test_tiny_budgets_replace_the_documented_ones() -> None:
    words = shlex.split("--config experiments/merge.yaml --algos idle idqn --seeds 0 1 2 --episodes 1000 --workers 2")
    assert _tiny("benchmark", words) == [
        *["--config", "experiments/merge.yaml", "--algos", "idle", "idqn", "--seeds", "0"],
        *["--episodes", "2", "--workers", "2", "--eval-episodes", "2"],
    ]
    assert _tiny("run", ["--resume", "runs/x"]) == ["--resume", "runs/x"]
    assert _tiny("zoo", ["evaluate", "a/b"]) == ["evaluate", "a/b", "--episodes", "3"]
    assert _tiny("evaluate", ["r", "--episodes", "10"]) == ["r", "--episodes", "3"]
    assert _tiny("tune", ["--algo", "dqn", "--trials", "40"])[:4] == ["--algo", "dqn", "--trials", "2"]
    assert _left_out("python -m ind_sb3.tune --storage postgresql://postgres@db-host:5432/optuna")
    assert _RUN_NAME.sub("UNFINISHED", "--resume runs/light_traffic__dqn__s0__20261215-101500") == "--resume UNFINISHED"
