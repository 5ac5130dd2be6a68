"""Run every benchmark script in sequence: ``python -m benchmarks [--quick] [--only env,memory]``.

Each ``benchmarks/bench_*.py`` runs in its own interpreter (so that one's imports, threads and memory do not
affect the next), in name order; ``--quick`` gives each its short mode. The exit status is non-zero when any
script failed. Each script writes what it measured to ``benchmarks/results/<script>.yaml``, which
``python -m ind_sb3.leaderboard --readme`` renders into the performance page (docs/performance.md).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

#: Arguments of the short mode, for scripts whose short mode is not ``--quick``.
QUICK_ARGS: dict[str, list[str]] = {"bench_observation": ["--steps", "20", "--repeats", "2"]}


def scripts() -> list[str]:
    """The benchmark module names, ``bench_*.py`` next to this file, sorted."""
    return sorted(path.stem for path in Path(__file__).parent.glob("bench_*.py"))


def main(argv: list[str] | None = None) -> int:
    """Run the selected benchmarks; return the number of failed ones."""
    parser = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="short runs of every benchmark")
    parser.add_argument("--only", default="", help="comma-separated names, e.g. env,memory (default: all)")
    args = parser.parse_args(argv)
    names = scripts()
    if args.only:
        given = [name.strip().removeprefix("bench_") for name in args.only.split(",")]
        wanted = {f"bench_{name}" for name in given if name}
        unknown = wanted - set(names)
        if unknown:
            parser.error(f"unknown benchmark(s) {', '.join(sorted(unknown))}; available: {', '.join(names)}")
        names = [name for name in names if name in wanted]
    failed = []
    for name in names:
        extra = QUICK_ARGS.get(name, ["--quick"]) if args.quick else []
        print(f"== {name} {' '.join(extra)}".rstrip(), flush=True)
        start = time.perf_counter()
        done = subprocess.run([sys.executable, "-m", f"benchmarks.{name}", *extra], check=False)
        print(f"   ({time.perf_counter() - start:.0f} s)\n", flush=True)
        if done.returncode != 0:
            failed.append(name)
    if failed:
        print(f"failed: {', '.join(failed)}", file=sys.stderr)
    return len(failed)


if __name__ == "__main__":
    sys.exit(main())
