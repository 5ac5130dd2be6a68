"""Peak memory of a 3-agent DQN training run: ind_sb3's replay buffer size vs SB3's default of 1,000,000.

Paper setup (highway-v0, 3 agents, 10 other vehicles, density 5), a fixed number of shared episodes, trained
with ``ind_sb3.learners.training.train``. Each configuration runs in a fresh child process, which reports its own peak
resident set size (``resource.getrusage(RUSAGE_SELF).ru_maxrss``) before and after training and the bytes of
every NumPy array of each agent's ``model.replay_buffer``.

The buffers are allocated with ``np.zeros``: the operating system maps their pages lazily, so the resident
memory grows with the transitions actually stored, not with the nominal size, until the buffer has been filled
once (a long run, or saving the buffer, touches all of it).

The result goes to ``benchmarks/results/bench_memory.yaml`` (:mod:`ind_sb3.results.readme_benchmarks`).

Usage: ``python benchmarks/bench_memory.py [--episodes 30] [--quick]``
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from typing import Any

MARKER = "BENCH_MEMORY_RESULT "
SB3_DEFAULT_BUFFER = 1_000_000


def child(buffer_size: int | None, episodes: int, seed: int) -> None:
    """Train once and print the measurements as one JSON line (runs in the child process)."""
    import numpy as np

    from ind_sb3.experiment import load_experiment
    from ind_sb3.learners.training import train

    hyperparams = {} if buffer_size is None else {"dqn": {"buffer_size": buffer_size}}
    base = {
        "name": "bench-memory",
        "algo": "dqn",
        "episodes": episodes,
        "seed": seed,
        "hyperparams": hyperparams,
    }
    exp = load_experiment(base=base)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    start = time.perf_counter()
    result = train(exp)
    elapsed = time.perf_counter() - start
    buffers: dict[str, dict[str, Any]] = {}
    for agent, model in result.models.items():
        buffer = model.replay_buffer  # type: ignore[attr-defined]
        arrays = {name: value.nbytes for name, value in vars(buffer).items() if isinstance(value, np.ndarray)}
        stored = int(buffer.buffer_size if buffer.full else buffer.pos)
        buffers[agent] = {"size": int(buffer.buffer_size), "bytes": sum(arrays.values()), "stored": stored}
    report = {
        "rss_before_kib": before,
        "rss_peak_kib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
        "seconds": elapsed,
        "env_steps": result.progress.env_steps,
        "buffers": buffers,
    }
    print(MARKER + json.dumps(report), flush=True)


def measure(buffer_size: int | None, episodes: int, seed: int) -> dict[str, Any]:
    """Run :func:`child` in a fresh interpreter and return its report."""
    command = [sys.executable, __file__, "--child", "--episodes", str(episodes), "--seed", str(seed)]
    if buffer_size is not None:
        command += ["--buffer-size", str(buffer_size)]
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    for line in done.stdout.splitlines():
        if line.startswith(MARKER):
            report: dict[str, Any] = json.loads(line[len(MARKER) :])
            return report
    raise RuntimeError(f"memory benchmark child failed:\n{done.stdout[-2000:]}\n{done.stderr[-4000:]}")


def main(argv: list[str] | None = None) -> None:
    """Measure both buffer sizes and print them side by side."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=30, help="shared training episodes per run")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--quick", action="store_true", help="8 episodes")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--buffer-size", type=int, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        child(args.buffer_size, args.episodes, args.seed)
        return
    from ind_sb3.results.readme_benchmarks import Measurement, load_average, write_result

    load_at_start = load_average()
    if args.quick:
        args.episodes = 8

    from ind_sb3.learners.agents import DEFAULT_HYPERPARAMS

    ours_size = int(DEFAULT_HYPERPARAMS["dqn"]["buffer_size"])
    seed = args.seed
    runs = {
        f"ind_sb3 default buffer_size={ours_size:,}": measure(None, args.episodes, seed),
        f"SB3 default buffer_size={SB3_DEFAULT_BUFFER:,}": measure(SB3_DEFAULT_BUFFER, args.episodes, seed),
    }
    mib = 1024 * 1024
    print(f"3-agent DQN training, paper setup, {args.episodes} episodes, fresh process per run:")
    columns = ("peak RSS", 10), ("RSS before", 11), ("buffer/agent", 13), ("3 buffers", 10), ("stored", 7)
    print(f"  {'':44s}" + "".join(f" {title:>{width}s}" for title, width in columns))
    for name, report in runs.items():
        buffers = list(report["buffers"].values())
        per_agent = buffers[0]["bytes"]
        total = sum(b["bytes"] for b in buffers)
        stored = max(b["stored"] for b in buffers)
        print(
            f"  {name:44s} {report['rss_peak_kib'] / 1024:8.0f} MiB"
            f" {report['rss_before_kib'] / 1024:7.0f} MiB"
            f" {per_agent / mib:9.1f} MiB {total / mib:6.0f} MiB {stored:7d}"
        )
    (small, large) = runs.values()
    extra_rss = (large["rss_peak_kib"] - small["rss_peak_kib"]) / 1024
    extra_nominal = (
        sum(b["bytes"] for b in large["buffers"].values()) / mib
        - sum(b["bytes"] for b in small["buffers"].values()) / mib
    )
    print(
        f"  1M buffers: {extra_nominal:+.0f} MiB allocated, {extra_rss:+.0f} MiB peak RSS in this run"
        " (pages of np.zeros become resident only once written)"
    )
    sides = {"ours": small, "sb3": large}
    per_agent = {side: next(iter(run["buffers"].values()))["bytes"] / mib for side, run in sides.items()}
    peak = {side: run["rss_peak_kib"] / 1024 for side, run in sides.items()}
    measurements = [
        Measurement(
            f"3-agent DQN replay buffers, size {ours_size:,} (ind_sb3) and SB3's default {SB3_DEFAULT_BUFFER:,}",
            reference=per_agent["sb3"],
            ours=per_agent["ours"],
            unit="MiB per agent",
            ratio=per_agent["sb3"] / per_agent["ours"],
        ),
        Measurement(
            f"peak RSS of a 3-agent DQN run of {args.episodes} episodes with those buffers (untouched pages stay out)",
            reference=peak["sb3"],
            ours=peak["ours"],
            unit="MiB",
            ratio=peak["sb3"] / peak["ours"],
        ),
    ]
    print(f"wrote {write_result('bench_memory', measurements, load_at_start, argv)}")


if __name__ == "__main__":
    main()
