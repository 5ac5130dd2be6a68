"""The benchmark scripts' results (``benchmarks/results/<script>.yaml``) and the performance table rendered from them.

Each script of ``benchmarks/`` measures ind_sb3 against a reference side by side in one run and, besides
printing, writes what it measured with :func:`write_result`: one file per script, rewritten by its latest run,
committed. A file records the command, the date, the code's commit, the machine (CPU, cores, the load average
before and after the run: other jobs on the machine slow wall-clock timings) and one :class:`Measurement` per
row. ``python -m ind_sb3.leaderboard --readme`` renders them into the blocks of the documentation pages::

    <!-- bench:performance -->
    | what | reference | ind_sb3 | ratio | same results | script |
    <!-- /bench -->

Kinds: ``performance``, every measurement (ratio) of every file; ``profile``, the share of a benchmark cell's
wall time per part, one column per profiled cell (``benchmarks/profile_cell.py``). Each is followed by one line per
file saying how and where it was measured.
"""

from __future__ import annotations

import datetime
import os
import platform
import re
import shlex
import sys
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any, Final

import yaml

from ind_sb3.results.atomic import atomic_write_text
from ind_sb3.results.run_folder import cpu_label, git_commit
from ind_sb3.results.schema import LeaderboardError

__all__ = [
    "BENCH_KINDS",
    "RESULTS_DIR",
    "RESULTS_DIR_VARIABLE",
    "BenchmarkResult",
    "Measurement",
    "find_bench_blocks",
    "performance_markdown",
    "profile_markdown",
    "read_results",
    "render_bench_blocks",
    "write_result",
]

#: Where the scripts write, below the checkout (the folder of ``benchmarks/``).
RESULTS_DIR: Final[Path] = Path("benchmarks") / "results"
#: An environment variable naming another folder to write to (a trial run that must leave the committed files be).
RESULTS_DIR_VARIABLE: Final[str] = "IND_SB3_BENCHMARK_RESULTS"

#: The kinds of ``bench:`` block.
BENCH_KINDS: Final[tuple[str, ...]] = ("performance", "profile")

_BLOCK: Final[re.Pattern[str]] = re.compile(r"<!-- bench:(?P<kind>[a-z]+) -->\n(?P<body>.*?)<!-- /bench -->", re.DOTALL)


@dataclass(frozen=True)
class Measurement:
    """One row of the performance table: one thing measured on both sides."""

    what: str
    """What was measured, as the table says it."""
    reference: float | None = None
    """The reference's value (stock highway-env, SB3's own ``learn()``, one worker...), in ``unit``."""
    ours: float | None = None
    """ind_sb3's value, in ``unit``."""
    unit: str = ""
    """Unit of both values (``ms``, ``steps/s``, ``MiB per agent``)."""
    ratio: float | None = None
    """The ratio the script prints (a speed-up: above 1 is faster)."""
    same_results: bool | None = None
    """Whether both sides gave the same results (``None``: not compared)."""


@dataclass(frozen=True)
class BenchmarkResult:
    """What one run of one benchmark script measured, and where."""

    script: str
    """The script's module name (``bench_env``)."""
    command: str
    """The command line that ran it."""
    date: str
    """When it finished (UTC, ISO 8601, to the second)."""
    commit: str
    """The checkout's commit (``-dirty`` with uncommitted code)."""
    machine: dict[str, Any]
    """CPU model, cores, platform, Python and the versions of the packages measured."""
    load_average: dict[str, list[float]]
    """The machine's 1-, 5- and 15-minute load averages at the ``start`` and at the ``end`` of the run."""
    measurements: list[Measurement] = field(default_factory=list)
    shares: dict[str, float] = field(default_factory=dict)
    """A profile's share of the cell's wall time per part (``profile_cell``), largest first."""
    cell: dict[str, Any] = field(default_factory=dict)
    """A profile's cell: experiment, method, episodes, training env steps, wall seconds (and extrapolated ones)."""


def _machine() -> dict[str, Any]:
    versions = {}
    for name in ("highway-env", "stable-baselines3", "torch", "numpy"):
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return {
        "cpu": cpu_label(),
        "cores": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "versions": versions,
    }


def load_average() -> list[float]:
    """The machine's 1-, 5- and 15-minute load averages, rounded to hundredths."""
    return [round(value, 2) for value in os.getloadavg()]


def write_result(
    script: str,
    measurements: Sequence[Measurement],
    load_at_start: list[float],
    argv: Sequence[str] | None = None,
    folder: Path | None = None,
    *,
    name: str | None = None,
    shares: dict[str, float] | None = None,
    cell: dict[str, Any] | None = None,
) -> Path:
    """Write a script's results to ``<folder>/<name>.yaml`` (atomically), replacing its previous run's.

    :param script: The script's module name (``bench_env``).
    :param measurements: What it measured.
    :param load_at_start: :func:`load_average` when the script started.
    :param argv: Its arguments (default: ``sys.argv[1:]``), recorded with the command.
    :param folder: Where (default: the folder :data:`RESULTS_DIR_VARIABLE` names, else :data:`RESULTS_DIR` of the
        checkout this package is in).
    :param name: The file's stem (default: ``script``; a profile names its cell, ``profile_cell__paper__idqn``).
    :param shares: A profile's share of wall time per part.
    :param cell: A profile's cell.
    :returns: The file.
    """
    checkout = Path(__file__).resolve().parents[2]
    if folder is None:
        folder = Path(os.environ.get(RESULTS_DIR_VARIABLE) or checkout / RESULTS_DIR)
    arguments = list(sys.argv[1:] if argv is None else argv)
    result = BenchmarkResult(
        script=script,
        command=shlex.join(["python", "-m", f"benchmarks.{script}", *arguments]),
        date=datetime.datetime.now(datetime.UTC).replace(microsecond=0).isoformat(),
        commit=git_commit(checkout),
        machine=_machine(),
        load_average={"start": load_at_start, "end": load_average()},
        measurements=list(measurements),
        shares=dict(shares or {}),
        cell=dict(cell or {}),
    )
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name or script}.yaml"
    atomic_write_text(path, yaml.safe_dump(asdict(result), sort_keys=False, allow_unicode=True))
    return path


def read_results(folder: Path) -> list[BenchmarkResult]:
    """The results files of a folder, by script name.

    :param folder: ``benchmarks/results``.
    :returns: One result per file (none when the folder does not exist).
    :raises LeaderboardError: If a file is not a results file.
    """
    results = []
    for path in sorted(folder.glob("*.yaml")) if folder.is_dir() else []:
        try:
            data = yaml.safe_load(path.read_text(encoding="utf-8"))
            measurements = [Measurement(**row) for row in data.pop("measurements", [])]
            results.append(BenchmarkResult(**data, measurements=measurements))
        except (yaml.YAMLError, AttributeError, KeyError, TypeError) as error:
            raise LeaderboardError(
                f"{path}: not a benchmark results file ({error}); rerun its script, python -m benchmarks.{path.stem}"
            ) from None
    return results


def _number(value: float) -> str:
    """A measured value as the table shows it: three significant digits, thousands separated."""
    if abs(value) >= 1000:
        return f"{value:,.0f}"
    return f"{value:.3g}"


def _value(value: float | None, unit: str) -> str:
    return "" if value is None else f"{_number(value)} {unit}".strip()


def _short(commit: str) -> str:
    """A commit as ``git log --oneline`` shows it, with ``-dirty`` kept."""
    return commit[:12] + ("-dirty" if commit.endswith("-dirty") else "")


def _load(values: list[float]) -> str:
    return f"{values[0]:.2f}"


def _provenance(results: Sequence[BenchmarkResult]) -> list[str]:
    """One line per results file: its command, date, commit, machine and load."""
    lines = []
    for result in results:
        machine = result.machine
        load = result.load_average
        lines.append(
            f"* `{result.command}` on {result.date.replace('T', ' ').removesuffix('+00:00')} UTC,"
            f" commit `{_short(result.commit)}`, {machine['cpu']} with {machine['cores']} cores,"
            f" load average {_load(load['start'])} before and {_load(load['end'])} after"
        )
    return lines


def performance_markdown(results: Sequence[BenchmarkResult]) -> str:
    """The performance table of every measurement, then how and where each script measured.

    :param results: :func:`read_results`; those without measurements (profiles) are left out.
    :returns: Markdown, empty without results.
    """
    results = [result for result in results if result.measurements]
    if not results:
        return ""
    lines = ["| what | reference | ind_sb3 | ratio | same results | script |", "| --- | --- | --- | --- | --- | --- |"]
    for result in results:
        for row in result.measurements:
            ratio = "" if row.ratio is None else f"{row.ratio:.2f}x" if row.ratio < 10 else f"{row.ratio:.3g}x"
            same = {True: "yes", False: "**no**", None: ""}[row.same_results]
            lines.append(
                f"| {row.what} | {_value(row.reference, row.unit)} | {_value(row.ours, row.unit)} | {ratio} | {same}"
                f" | `{result.script}` |"
            )
    return "\n".join([*lines, "", *_provenance(results)])


def profile_markdown(results: Sequence[BenchmarkResult]) -> str:
    """The share of wall time per part, one column per profiled cell, then how and where each was profiled.

    :param results: :func:`read_results`; only profiles (those with shares) are shown.
    :returns: Markdown, empty without profiles.
    """
    profiles = [result for result in results if result.shares]
    if not profiles:
        return ""
    parts = list(dict.fromkeys(part for result in profiles for part in result.shares))
    columns = [f"{Path(str(p.cell.get('config', '?'))).stem}, {p.cell.get('method', '?')}" for p in profiles]
    lines = ["| part | " + " | ".join(columns) + " |", "| --- |" + " ---: |" * len(profiles)]
    for part in parts:
        cells = [f"{100 * p.shares[part]:.1f}%" if part in p.shares else "" for p in profiles]
        lines.append(f"| {part} | " + " | ".join(cells) + " |")
    budget = []
    for p in profiles:
        wall = p.cell.get("extrapolated_wall_s", p.cell.get("wall_s"))
        steps = p.cell.get("extrapolate_steps") or p.cell.get("train_env_steps") or 0
        budget.append(f"{_number(float(wall))} s for {_number(float(steps))} training env steps" if wall else "")
    lines.append("| cell wall time | " + " | ".join(budget) + " |")
    return "\n".join([*lines, "", *_provenance(profiles)])


def find_bench_blocks(text: str) -> list[tuple[str, int, int]]:
    """The ``bench:`` blocks of a page: (kind, start of the body, end of the body)."""
    return [(m["kind"], m.start("body"), m.end("body")) for m in _BLOCK.finditer(text)]


def render_bench_blocks(text: str, folder: Path) -> tuple[str, list[str]]:
    """A page with its ``bench:`` blocks rewritten from the results files of ``folder``.

    :param text: The page.
    :param folder: ``benchmarks/results``.
    :returns: The new text and the labels of the blocks that changed.
    :raises LeaderboardError: If a block's kind is unknown or a results file is malformed.
    """
    blocks = find_bench_blocks(text)
    if not blocks:
        return text, []
    results = read_results(folder)
    changed: list[str] = []
    pieces: list[str] = []
    position = 0
    for kind, start, end in blocks:
        if kind not in BENCH_KINDS:
            raise LeaderboardError(
                f"block bench:{kind}: unknown kind {kind!r}; expected one of {', '.join(BENCH_KINDS)}"
            )
        body = {"performance": performance_markdown, "profile": profile_markdown}[kind](results)
        body = body + "\n" if body else ""
        if body != text[start:end]:
            changed.append(f"bench:{kind}")
        pieces += [text[position:start], body]
        position = end
    pieces.append(text[position:])
    return "".join(pieces), changed
