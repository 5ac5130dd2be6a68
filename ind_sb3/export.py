"""``python -m ind_sb3.export``: boards as marl-eval's raw-data JSON, for marl-eval's and rliable's plots.

Example::

    python -m ind_sb3.export leaderboards/merge.csv leaderboards/roundabout.csv --out merge_roundabout.json
    python -m ind_sb3.leaderboard leaderboards/merge.csv --export marl-eval merge.json   # one board, the same JSON

Writes the JSON structure of InstaDeep's marl-eval (``{environment: {task: {algorithm: {run_<seed>: ...}}}}``):
every board row is a run of its task (the board's experiment) and algorithm (the board's algo, ``+rules:<rules>``
for rows behind rules), with its held-out learning curve (``step_<k>``) and its final evaluation per episode
(``absolute_metrics``) where its run folder is on this machine, else the board's own value of the run
(:mod:`ind_sb3.results.marl_eval`). Metrics: ``episode_return`` (the board's joint score), ``crash_rate``,
``success_rate``. Load it with ``marl_eval.utils.data_processing_utils.data_process_pipeline``. An existing
``--out`` is refused unless ``--force``.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from ind_sb3.cli import ArgumentParser, command
from ind_sb3.config import ConfigError
from ind_sb3.results.board_io import read_leaderboard
from ind_sb3.results.marl_eval import write_marl_eval
from ind_sb3.results.schema import LeaderboardError


@command(errors=(ConfigError, LeaderboardError))
def main(argv: Sequence[str] | None = None) -> int:
    parser = ArgumentParser(prog="python -m ind_sb3.export", description=__doc__)
    parser.add_argument("boards", nargs="+", metavar="BOARD", help="leaderboard CSVs, e.g. leaderboards/merge.csv")
    parser.add_argument("--out", required=True, metavar="FILE", help="the JSON file to write")
    parser.add_argument("--force", action="store_true", help="replace an existing --out")
    args = parser.parse_args(argv)
    out = Path(args.out)
    if out.exists() and not args.force:
        raise ConfigError(f"{out} exists; give --force to replace it, or another --out")
    print(write_marl_eval([read_leaderboard(board) for board in args.boards], out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
