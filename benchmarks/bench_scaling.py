"""Benchmark scaling: the same benchmark matrix with 2 worker processes vs 1, measured side by side.

Both runs train and evaluate the same cells (IDQN on the paper setup, a short budget per cell, one seed per
cell) through ``python -m ind_sb3.benchmark``'s own code path, each into its own empty leaderboard; the
ratio is wall time with 1 worker over wall time with 2 workers (ideal on a 2-core machine: 2.0). The two
leaderboards must hold the same scores: workers change the speed, never the results. The result goes to
``benchmarks/results/bench_scaling.yaml`` (:mod:`ind_sb3.results.readme_benchmarks`).

Usage: ``python -m benchmarks.bench_scaling [--cells 4] [--episodes 15] [--quick]``
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import pandas as pd
import yaml

from ind_sb3.benchmark import main as benchmark_main
from ind_sb3.results.readme_benchmarks import Measurement, load_average, write_result


def run(workers: int, root: Path, config: Path, cells: int, episodes: int) -> tuple[float, pd.DataFrame]:
    out = root / f"w{workers}"
    args = [
        "--config",
        str(config),
        "--algos",
        "idqn",
        "--seeds",
        *map(str, range(cells)),
        "--episodes",
        str(episodes),
        "--eval-episodes",
        "5",
        "--workers",
        str(workers),
        "--out",
        str(out / "runs"),
        "--leaderboard",
        str(out / "board.csv"),
        "--no-progress",
    ]
    start = time.perf_counter()
    if benchmark_main(args) != 0:
        raise SystemExit(f"benchmark with {workers} worker(s) failed")
    wall = time.perf_counter() - start
    board = pd.read_csv(out / "board.csv").sort_values("seed").reset_index(drop=True)
    return wall, board


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cells", type=int, default=4, help="cells (seeds) in the matrix")
    parser.add_argument("--episodes", type=int, default=15, help="training episodes per cell")
    parser.add_argument("--quick", action="store_true", help="2 cells of 5 episodes")
    args = parser.parse_args(argv)
    load_at_start = load_average()
    if args.quick:
        args.cells, args.episodes = 2, 5
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        config = root / "scaling.yaml"
        config.write_text(yaml.safe_dump({"name": "scaling", "algo": "dqn", "episodes": args.episodes}))
        one, board_one = run(1, root, config, args.cells, args.episodes)
        two, board_two = run(2, root, config, args.cells, args.episodes)
    same = board_one["score"].tolist() == board_two["score"].tolist()
    print(f"benchmark matrix: {args.cells} IDQN cells of {args.episodes} paper-setup episodes (+5 eval episodes)")
    print(f"  1 worker : {one:7.1f} s")
    print(f"  2 workers: {two:7.1f} s")
    print(f"  scaling 2 workers / 1 worker: {one / two:.2f}x (ideal 2.00x on 2 cores)")
    print(f"  same leaderboard scores with 1 and 2 workers: {'yes' if same else 'NO'}")
    measurement = Measurement(
        f"benchmark matrix ({args.cells} IDQN cells of {args.episodes} episodes), wall time with 1 worker and 2",
        reference=one,
        ours=two,
        unit="s",
        ratio=one / two,
        same_results=same,
    )
    print(f"wrote {write_result('bench_scaling', [measurement], load_at_start, argv)}")


if __name__ == "__main__":
    main()
