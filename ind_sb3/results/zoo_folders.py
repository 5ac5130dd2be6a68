"""The zoo's folder layout, ``zoo/<board>/<algo>/s<seed>/``, read without the zoo command (which sits above the
results layer): the board pages' zoo block and ``python -m ind_sb3.zoo`` both list entries through it."""

from __future__ import annotations

from pathlib import Path

from ind_sb3.results.run_paths import RunPaths

__all__ = ["zoo_entries", "zoo_seed_runs"]


def zoo_seed_runs(zoo: Path, board: str, algo: str) -> dict[int, Path]:
    """Seed -> zoo run folder (``s<seed>`` holding ``models/``) of a board row; empty when the zoo has none.

    :param zoo: The zoo folder.
    :param board: The board's stem.
    :param algo: The row's algo.
    :returns: The row's zoo runs by seed.
    """
    found = {}
    for run in sorted((zoo / board / algo).glob("s*")):
        if run.is_dir() and run.name[1:].isdigit() and RunPaths(run).models.is_dir():
            found[int(run.name[1:])] = run
    return found


def zoo_entries(zoo: Path, board: str | None = None) -> list[tuple[str, str, list[int]]]:
    """The zoo's entries as (board, algo, seeds), by board and algo: those holding at least one seed's models.

    :param zoo: The zoo folder (none there: no entries).
    :param board: One board's entries only (its stem); ``None`` for every board's.
    :returns: The entries.
    """
    found = []
    for folder in sorted(p for p in zoo.glob("*/*") if p.is_dir()) if zoo.is_dir() else []:
        seeds = sorted(zoo_seed_runs(zoo, folder.parent.name, folder.name))
        if seeds and (board is None or folder.parent.name == board):
            found.append((folder.parent.name, folder.name, seeds))
    return found
