"""Benchmark matrix on a local Ray cluster: 2 cells at a time over 1 beside the local pool's 2 workers over 1, and
Ray's per-cell overhead, measured side by side in one run.

Scaling: the same IDQN cells (short paper-setup budget, one seed per cell) through ``python -m ind_sb3.benchmark``
with the local pool (1 and 2 workers) and with ``--ray`` on a local 2-CPU head, cells reserving 2 CPUs (one at a
time) and 1 CPU (two at a time); every run has its own empty leaderboard, and all four must hold the same scores
(placement changes nothing). Overhead: cells that
cost almost nothing (the ``idle`` baseline, one evaluation episode each) on one local worker vs one Ray CPU; the
difference per cell is what Ray adds (task submission, pickling the cell and its returned run folder, the
driver writing it). Needs ``pip install -e ".[ray]"``. The results go to ``benchmarks/results/bench_ray.yaml``
(:mod:`ind_sb3.results.readme_benchmarks`).

Usage: ``python -m benchmarks.bench_ray [--cells 4] [--episodes 15] [--quick]``
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import pandas as pd
import yaml

from ind_sb3.benchmark import main as benchmark_main
from ind_sb3.distributed.ray_cluster import LocalHead
from ind_sb3.results.readme_benchmarks import Measurement, load_average, write_result


def run(
    root: Path, label: str, config: Path, algo: str, cells: int, *backend: str, **budget: int
) -> tuple[float, pd.DataFrame]:
    out = root / label
    args = ["--config", str(config), "--algos", algo, "--seeds", *map(str, range(cells))]
    for key, value in budget.items():
        args += [f"--{key.replace('_', '-')}", str(value)]
    args += ["--out", str(out / "runs"), "--leaderboard", str(out / "board.csv"), "--no-progress", *backend]
    start = time.perf_counter()
    if benchmark_main(args) != 0:
        raise SystemExit(f"benchmark {label} failed")
    wall = time.perf_counter() - start
    return wall, pd.read_csv(out / "board.csv").sort_values("seed").reset_index(drop=True)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cells", type=int, default=4, help="IDQN cells (seeds) in the scaling matrix")
    parser.add_argument("--episodes", type=int, default=15, help="training episodes per cell")
    parser.add_argument("--trivial-cells", type=int, default=8, help="near-free cells for the overhead")
    parser.add_argument("--quick", action="store_true", help="2 cells of 5 episodes, 4 trivial cells")
    args = parser.parse_args(argv)
    load_at_start = load_average()
    if args.quick:
        args.cells, args.episodes, args.trivial_cells = 2, 5, 4
    matrix = {"episodes": args.episodes, "eval_episodes": 5}
    trivial = {"eval_episodes": 1}
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        config = root / "scaling.yaml"
        config.write_text(yaml.safe_dump({"name": "scaling", "algo": "dqn", "episodes": args.episodes}))
        walls, boards = {}, {}
        for workers in (1, 2):
            label = f"pool{workers}"
            walls[label], boards[label] = run(
                root, label, config, "idqn", args.cells, "--workers", str(workers), **matrix
            )
        overhead_local, _ = run(root, "free-pool", config, "idle", args.trivial_cells, "--workers", "1", **trivial)
        # One head with 2 CPUs: a cell reserving both runs one at a time (1 worker), reserving one runs two at a
        # time. (One process keeps the token of the first cluster it connected to, so one head serves all runs.)
        with LocalHead(num_cpus=2) as head:
            for cpus, per_cell in ((1, "2"), (2, "1")):
                label = f"ray{cpus}"
                backend = ("--ray", head.address, "--cpus-per-cell", per_cell)
                walls[label], boards[label] = run(root, label, config, "idqn", args.cells, *backend, **matrix)
            backend = ("--ray", head.address, "--cpus-per-cell", "2")
            overhead_ray, _ = run(root, "free-ray", config, "idle", args.trivial_cells, *backend, **trivial)
    scores = [board["score"].tolist() for board in boards.values()]
    same = all(s == scores[0] for s in scores)
    print(f"benchmark matrix: {args.cells} IDQN cells of {args.episodes} paper-setup episodes (+5 eval episodes)")
    for label, wall in walls.items():
        print(f"  {label:<6}: {wall:7.1f} s")
    print(f"  local pool, 2 workers / 1 worker: {walls['pool1'] / walls['pool2']:.2f}x (ideal 2.00x on 2 cores)")
    print(f"  Ray, 2 cells at a time / 1     : {walls['ray1'] / walls['ray2']:.2f}x (ideal 2.00x on 2 cores)")
    print(f"  Ray 2 CPUs over local pool 2 workers (wall): {walls['pool2'] / walls['ray2']:.2f}x")
    print(f"  same leaderboard scores on all four: {'yes' if same else 'NO'}")
    per_cell = (overhead_ray - overhead_local) / args.trivial_cells
    print(
        f"Ray overhead: {args.trivial_cells} near-free cells in {overhead_ray:.1f} s on Ray vs {overhead_local:.1f} s "
        f"on one local worker: {per_cell:+.2f} s per cell (connecting included)"
    )
    matrix_label = f"{args.cells} IDQN cells of {args.episodes} episodes"
    measurements = [
        Measurement(
            f"benchmark matrix ({matrix_label}), local pool, wall time with 1 worker and 2",
            reference=walls["pool1"],
            ours=walls["pool2"],
            unit="s",
            ratio=walls["pool1"] / walls["pool2"],
            same_results=same,
        ),
        Measurement(
            "the same matrix on a local 2-CPU Ray head, 1 cell at a time and 2",
            reference=walls["ray1"],
            ours=walls["ray2"],
            unit="s",
            ratio=walls["ray1"] / walls["ray2"],
            same_results=same,
        ),
        Measurement(
            f"{args.trivial_cells} near-free cells, one local worker and one Ray CPU (Ray's overhead)",
            reference=overhead_local,
            ours=overhead_ray,
            unit="s",
            ratio=overhead_local / overhead_ray,
        ),
    ]
    print(f"wrote {write_result('bench_ray', measurements, load_at_start, argv)}")


if __name__ == "__main__":
    main()
